"""``smarl-bench``: benchmarks that print figures (the last line is one JSON object).

    smarl-bench train algo=smarl env=market total_steps=5000     # a short training run
    smarl-bench env predator_prey --batch 1024 --reference mpe2   # env stepping, side by side
    smarl-bench throughput --steps 20000                          # thesis Table 5.2, side by side

``train`` reports ``env_steps_per_s`` and ``updates_per_s`` of a real (short) run.
``throughput`` runs ``train`` for MADDPG, SMARL with a static alpha and SMARL with a schedule
on each env (its preset, fewer steps) one after another and prints the thesis's Table 5.2 (training
steps per second) as a markdown table.
``env`` steps our batched env with fixed random actions and, with ``--reference``, the
reference simulator registered under that name (mpe2, highway-env) in the same process, on the
same machine, and reports both rates and their ratio.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from typing import Any

import torch

from smarl.registry import BENCH_REFERENCES


def bench_train(overrides: list[str]) -> dict[str, Any]:
    from smarl.cli import compose
    from smarl.runner import train

    cfg = compose(["progress=false", *overrides])
    with tempfile.TemporaryDirectory(prefix="smarl-bench-") as run_dir:
        summary = train(cfg, run_dir)
    return {
        "algo": summary["algo"],
        "schedule": cfg.schedule.name,  # alpha's schedule (used by SMARL only)
        "env": summary["env"],
        "env_steps": summary["env_steps"],
        "updates": summary["updates"],
        "wall_s": summary["wall_s"],
        "env_steps_per_s": summary["env_steps_per_s"],
        "updates_per_s": summary["updates_per_s"],
        "update_s": summary["update_s"],
        "torch_threads": torch.get_num_threads(),
    }


# Table 5.2's three columns (thesis sec. 5.2): the baseline, SMARL static, SMARL scheduled.
THROUGHPUT_VARIANTS = {
    "MADDPG": ["algo=maddpg"],
    "SMARL static": ["algo=smarl", "schedule=static", "schedule.alpha=1.0"],
    "SMARL linear": ["algo=smarl", "schedule=linear"],
}
THROUGHPUT_ENVS = ("predator_prey", "keep_away", "highway_easy", "highway_hard")


def bench_throughput(envs: list[str], steps: int, overrides: list[str]) -> dict[str, Any]:
    """Env steps/s and updates/s of each variant on each env, at the env preset's cadence
    (only the run is shorter: ``steps`` env steps, a quarter of them warm-up, no evaluations)."""
    short = [
        f"total_steps={steps}",
        f"warmup_steps={steps // 4}",
        "eval_interval=0",
        "eval_episodes=1",
        "checkpoint_interval=0",
    ]
    rows = []
    for env in envs:
        for variant, choice in THROUGHPUT_VARIANTS.items():
            result = bench_train([f"env={env}", *choice, *short, *overrides])
            rows.append({"variant": variant, **result})
            print(
                f"{env:14s} {variant:13s} {result['env_steps_per_s']:10.1f} env steps/s "
                f"{result['updates_per_s']:8.1f} updates/s",
                file=sys.stderr,
            )
    return {"steps": steps, "torch_threads": torch.get_num_threads(), "rows": rows}


def throughput_table(result: dict[str, Any]) -> str:
    """Markdown: env steps per second (updates per second), one row per env."""
    lines = [
        "| env | " + " | ".join(THROUGHPUT_VARIANTS) + " |",
        "|---|" + "---|" * len(THROUGHPUT_VARIANTS),
    ]
    envs = dict.fromkeys(row["env"] for row in result["rows"])
    for env in envs:
        cells = [
            f"{row['env_steps_per_s']:.0f} ({row['updates_per_s']:.1f})"
            for row in result["rows"]
            if row["env"] == env
        ]
        lines.append(f"| {env} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def env_steps_per_s(
    env_name: str, batch: int, steps: int, seed: int, overrides: list[str]
) -> float:
    """Our env's steps per second, counting every copy, with fixed random actions."""
    from smarl.cli import compose
    from smarl.runner import make_env

    cfg = compose([f"env={env_name}", *overrides])
    env = make_env(cfg, batch)
    env.reset(seed=seed)
    g = torch.Generator().manual_seed(seed)
    actions = [torch.rand(batch, d, generator=g) * 2 - 1 for d in env.spec.act_dims]
    for _ in range(min(10, steps)):  # warm-up (allocator, caches)
        env.step(actions)
    start = time.perf_counter()
    for _ in range(steps):
        env.step(actions)
    return steps * batch / (time.perf_counter() - start)


def bench_env(args: argparse.Namespace) -> dict[str, Any]:
    if args.threads > 0:
        torch.set_num_threads(args.threads)
    steps = args.steps or max(20, min(2000, 200_000 // args.batch))
    ours = env_steps_per_s(args.env, args.batch, steps, args.seed, args.overrides)
    result: dict[str, Any] = {
        "env": args.env,
        "batch": args.batch,
        "steps": steps,
        "torch_threads": torch.get_num_threads(),
        "steps_per_s": round(ours, 1),
    }
    if args.reference:
        reference = BENCH_REFERENCES.get(args.reference)
        ref_steps = args.reference_steps or max(200, min(steps * args.batch, 3000))
        ref = reference(args.env, 1, ref_steps, args.seed)
        result.update(
            reference=args.reference,
            reference_steps_per_s=round(ref, 1),
            ratio=round(ours / ref, 1),
        )
    return result


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="smarl-bench", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p_train = sub.add_parser("train", help="a short training run; Hydra overrides follow")
    p_train.add_argument("overrides", nargs="*")
    p_tp = sub.add_parser("throughput", help="Table 5.2: train steps/s per algo and env")
    p_tp.add_argument("--envs", default=",".join(THROUGHPUT_ENVS), help="comma-separated")
    p_tp.add_argument("--steps", type=int, default=20_000, help="env steps per run")
    p_tp.add_argument("overrides", nargs="*", help="Hydra overrides for every run")
    p_env = sub.add_parser("env", help="env steps per second, optionally beside a reference")
    p_env.add_argument("env")
    p_env.add_argument("--batch", type=int, default=1024)
    p_env.add_argument("--steps", type=int, default=0, help="batched steps to time (0 = auto)")
    p_env.add_argument("--reference", default=None, help=f"one of {BENCH_REFERENCES.names()}")
    p_env.add_argument("--reference-steps", type=int, default=0)
    p_env.add_argument("--seed", type=int, default=0)
    p_env.add_argument(
        "--threads",
        type=int,
        default=1,
        help="torch threads (1: fastest on a small shared CPU; the references are single-threaded)",
    )
    p_env.add_argument("overrides", nargs="*", help="Hydra overrides for the env, e.g. env.x=1")
    args = parser.parse_args(argv)
    if args.command == "train":
        result = bench_train(args.overrides)
    elif args.command == "throughput":
        result = bench_throughput(args.envs.split(","), args.steps, args.overrides)
        print(throughput_table(result))
    else:
        result = bench_env(args)
    print(json.dumps(result))
    sys.stdout.flush()


if __name__ == "__main__":
    main()
