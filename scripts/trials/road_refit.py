"""Issue 33 probe: score a step's learner variants on the road, fitted on fixed DAgger data.

Held-out regret per decision has missed what the road measures twice (4x the copies a round
and 3 heads a role barely move it and move the road by 15-25 and 12). This probe refits the
last step of a finished smarl-improve run from scratch on that step's labels (all rounds),
with the run's settings changed by KEY=VALUE (e.g. `ensemble=3`, `margin=2`), and evaluates
the resulting policy (the steps below as the run left them) as smarl-improve does: greedy,
`eval_episodes` episodes of `copies` copies, seeds 10000+ (validation) and 20000+ (test).
No labelling, no DAgger: the learner's function class alone, on the road, in minutes.

    python scripts/trials/road_refit.py /work/hw/easy_maddpg_s0 entities_h16_c512_r12 \
        seeds=0,1,2 ensemble=3
"""

import sys
import time
from dataclasses import asdict

import torch

from smarl.improve import (
    ChoicePolicy,
    action_grid,
    fit_head,
    learner_heads,
    load_run,
    parse_args,
    run_episode,
)

torch.set_num_threads(1)


def main(run: str, src: str, keys: list[str]) -> None:
    seeds = [0]
    for key in list(keys):
        if key.startswith("seeds="):
            seeds = [int(s) for s in key[6:].split(",")]
            keys.remove(key)
    progress = torch.load(f"{run}/{src}/progress.pt", weights_only=False)
    stored = [f"{k}={v}" for k, v in progress["config"].items()]
    _, cfg = parse_args([run, *stored, *keys])
    changed = {k: v for k, v in asdict(cfg).items() if progress["config"].get(k) != v}
    steps = len(progress["done_steps"])
    copies = cfg.at_step("copies", steps - 1)
    run_cfg, env, algo, _ = load_run(run, copies)
    spec = env.spec
    grids = [action_grid(d, cfg.levels) for d in spec.act_dims]
    n_choices = [g.shape[0] + 1 for g in grids]
    actor = lambda obs: algo.act(obs, explore=False)  # noqa: E731
    below = [learner_heads(spec, n_choices, cfg, s) for s in progress["done_steps"][:-1]]
    data = torch.load(f"{run}/{src}/labels_{steps}.pt")
    print(f"# {run}/{src}: step {steps} refitted on {len(data['obs'][0])} labels, {changed}")
    own = learner_heads(spec, n_choices, cfg, progress["done_steps"][-1])
    evaluate("the run's own final learners", [*below, own], env, actor, grids, cfg)
    for seed in seeds:
        t = time.time()
        torch.manual_seed(seed)
        heads = learner_heads(spec, n_choices, cfg, None, steps - 1)
        generator = torch.Generator().manual_seed(seed)
        for k, head in enumerate(heads):
            fit_head(head, data["obs"][k], data["gains"][k], cfg, generator)
        evaluate(f"fit seed {seed}", [*below, heads], env, actor, grids, cfg)
        print(f"  ({time.time() - t:.0f} s)", flush=True)


def evaluate(tag, steps, env, actor, grids, cfg) -> None:
    """Greedy returns per role and crash share on validation and test seeds."""
    policy = ChoicePolicy(actor, grids, cfg.decision_interval, cfg.margin, steps)
    for first in (10_000, 20_000):
        results = [run_episode(env, policy, first + e) for e in range(cfg.eval_episodes)]
        returns = [sum(r.returns[k] for r in results) / len(results) for k in range(len(grids))]
        crash = sum(float(r.terminated) for r in results) / len(results)
        text = " / ".join(f"{x:.1f}" for x in returns)
        print(f"  {tag}, eval seeds {first}+: {text}, crash {crash:.3f}", flush=True)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], sys.argv[3:])
