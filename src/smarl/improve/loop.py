"""The policy iteration (:func:`improve`): DAgger rounds per step, their rows, the resumable
progress; and loading a run and an improved policy back (:func:`load_improved`)."""

from __future__ import annotations

import csv
import json
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, fields, replace
from pathlib import Path
from typing import Any

import torch

from smarl.algos.base import Algorithm
from smarl.checkpoint import save_atomic
from smarl.config import ConfigError
from smarl.envs.base import BatchedEnv
from smarl.improve.config import ImproveConfig, improve_config
from smarl.improve.learners import fit_head, learner_heads
from smarl.improve.policy import ChoicePolicy, choice_counts, greedy_choice_policy
from smarl.improve.rollout import RolloutLabeller, require_state_copy, run_episode


def load_run(
    path: str | Path, copies: int, env_overrides: Sequence[str] = ()
) -> tuple[Any, BatchedEnv, Algorithm, Path]:
    """A run's saved config (with ``env.KEY=VALUE`` overrides), an env of ``copies`` copies,
    its algorithm loaded, the run folder."""
    from smarl.config import typed_config
    from smarl.evaluate import find_checkpoint, load_policies, with_env_overrides
    from smarl.runner import make_algo, make_env

    checkpoint, state = find_checkpoint(path)
    cfg = typed_config(with_env_overrides(state["config"], env_overrides))
    cfg.device = "cpu"  # the improvement's rollouts, labels and learners live on the CPU
    env = make_env(cfg, copies)
    algo = make_algo(cfg, env)
    load_policies(algo, state["algo"], env_overrides)
    run_dir = checkpoint.parent.parent if checkpoint.is_file() else checkpoint
    return cfg, env, algo, run_dir


def is_improved(path: str | Path) -> bool:
    """Whether ``path`` is a folder that ``smarl-improve`` wrote (``<run>/<out>``) with at
    least one finished step."""
    path = Path(path)
    return (path / "step_1.pt").is_file() and (path / "rounds.csv").is_file()


def load_improved(
    folder: str | Path, copies: int, env_overrides: Sequence[str] = ()
) -> tuple[Any, BatchedEnv, ChoicePolicy, ImproveConfig]:
    """The improved policy in ``folder`` (``<run>/<out>``, written by :func:`improve`): the
    learners of every finished step (``step_<s>.pt``) stacked over the run's greedy actors,
    deciding as in the fits' evaluations. Returns the run's config, an env of ``copies``
    copies, the policy and the improvement's settings."""
    folder = Path(folder)
    if not is_improved(folder):
        raise ConfigError(f"{folder} holds no finished step of smarl-improve (step_1.pt)")
    summary = folder / "summary.json"
    saved = (
        json.loads(summary.read_text())["config"]
        if summary.is_file()
        else torch.load(folder / "progress.pt", weights_only=True)["config"]
    )
    known = {f.name for f in fields(ImproveConfig)}
    cfg = ImproveConfig(**{k: v for k, v in saved.items() if k in known})
    run_cfg, env, algo, _ = load_run(folder.parent, copies, env_overrides)
    policy, n_choices = greedy_choice_policy(algo, env.spec, cfg)
    step = 1
    while (folder / f"step_{step}.pt").is_file():
        states = torch.load(folder / f"step_{step}.pt", weights_only=True)
        # runs saved before `head` was a setting hold MLP heads: the state's keys say which
        head = "entities" if any("encoder." in key for key in states[0]) else "mlp"
        heads = learner_heads(env.spec, n_choices, replace(cfg, head=head), states)
        policy.steps.append(heads)
        step += 1
    return run_cfg, env, policy, cfg


def check_improvable(values: Mapping[str, Any], env: BatchedEnv) -> ImproveConfig:
    """What a run with ``improve=`` checks before it trains: the settings, and that its env
    can copy its state (and, for ``head=entities``, has an entity block)."""
    cfg = improve_config(values)
    require_state_copy(env)
    learner_heads(env.spec, choice_counts(env.spec, cfg.levels), cfg)
    return cfg


def improve(run: str | Path, cfg: ImproveConfig, log: Callable[[str], None] = print) -> dict:
    """Run :class:`ImproveConfig`'s policy iteration over ``run``'s actors (module doc);
    resumes from ``<run>/<out>/progress.pt``. Returns the summary written to summary.json."""
    torch.manual_seed(cfg.seed)
    from smarl.runner import make_env

    run_cfg, env, algo, run_dir = load_run(run, cfg.at_step("copies", 0))
    require_state_copy(env)
    spec = env.spec
    out = run_dir / cfg.out
    out.mkdir(parents=True, exist_ok=True)
    policy, n_choices = greedy_choice_policy(algo, spec, cfg)
    learner_heads(spec, n_choices, cfg)  # a head this env cannot take fails here, not later
    generator = torch.Generator().manual_seed(cfg.seed)
    progress_path = out / "progress.pt"
    progress: dict[str, Any] = {"config": asdict(cfg), "done_steps": [], "step": 0, "round": -1}
    if progress_path.exists():
        progress = torch.load(progress_path, weights_only=True)
        # a key added to ImproveConfig after the run was saved resumes at its default
        if asdict(ImproveConfig()) | progress["config"] != asdict(cfg):
            raise ConfigError(f"{out} holds a run with other settings; use out=...")
        progress["config"] = asdict(cfg)
        generator.set_state(progress["generator"])
        log(f"resuming {out}: step {progress['step']}, after round {progress['round']}")
    rows_log = RoundsLog(out, len(progress.get("rows", [])))
    for saved in progress["done_steps"]:
        policy.steps.append(learner_heads(spec, n_choices, cfg, saved))

    def evaluate(tag: str, env: BatchedEnv, first_seed: int = 10_000) -> dict[str, Any]:
        results = [run_episode(env, policy, first_seed + e) for e in range(cfg.eval_episodes)]
        returns = [sum(r.returns[k] for r in results) / len(results) for k in range(spec.n_roles)]
        info = {"terminated": sum(r.terminated for r in results) / len(results)}
        info |= {
            key: sum(float(r.info[key]) for r in results) / len(results)
            for key in results[0].info
            if isinstance(results[0].info[key], int | float)
        }
        text = ", ".join(f"{n}={x:.1f}" for n, x in zip(spec.names, returns, strict=True))
        log(f"{tag}: {text} {json.dumps(info)}")
        return {"returns": returns, "info": info}

    if progress["step"] == 0 and progress["round"] == -1 and not progress["done_steps"]:
        base = evaluate("base (the run's greedy actors)", env)
        progress["base"] = base
        progress["rows"] = [_row(spec.names, {"step": 0, "round": -1, "labels": 0}, base)]
        rows_log.write(progress["rows"])
    for step in range(len(progress["done_steps"]), cfg.steps):
        if env.num_envs != cfg.at_step("copies", step):
            env = make_env(run_cfg, cfg.at_step("copies", step))
        depth = len(policy.steps)
        labeller = RolloutLabeller(env, lambda n: make_env(run_cfg, n), policy, depth, cfg)
        heads = learner_heads(spec, n_choices, cfg, progress.get("heads"), step)
        policy.steps.append(heads)
        data = progress.get("data") or {
            "obs": [None] * spec.n_roles,
            "gains": [None] * spec.n_roles,
        }
        for rnd in range(progress["round"] + 1, cfg.at_step("rounds", step) + 1):
            # round 0: the rollout policy drives (its states); later: the learners alone.
            started = time.perf_counter()
            episode = run_episode(
                env,
                policy,
                seed=cfg.seed * 1000 + 100 * step + rnd,
                labeller=labeller,
                follow_labels=rnd == 0,
            )
            for k in range(spec.n_roles):
                for key, new in (("obs", episode.obs[k]), ("gains", episode.gains[k])):
                    old = data[key][k]
                    data[key][k] = new if old is None else torch.cat([old, new])
            drove = ", ".join(
                f"{n}={x:.1f}" for n, x in zip(spec.names, episode.returns, strict=True)
            )
            who = "the rollout labels" if rnd == 0 else "the learners"
            log(
                f"step {step + 1} round {rnd}, {who} drove: {drove}, "
                f"terminated {episode.terminated:.2f}"
            )
            fits = [
                fit_head(heads[k], data["obs"][k], data["gains"][k], cfg, generator)
                for k in range(spec.n_roles)
            ]
            result = evaluate(f"step {step + 1} fit {rnd}", env)
            row = {"step": step + 1, "round": rnd, "labels": len(data["obs"][0])}
            row["seconds"] = round(time.perf_counter() - started, 1)  # labels, fits, evaluation
            row.update({f"drove_{n}": x for n, x in zip(spec.names, episode.returns, strict=True)})
            row["drove_terminated"] = episode.terminated
            row.update({f"drove_{key}": value for key, value in episode.info.items()})
            for name, fit in zip(spec.names, fits, strict=True):
                row.update({f"{key}_{name}": value for key, value in fit.items()})
            progress["rows"].append(_row(spec.names, row, result))
            rows_log.write(progress["rows"])
            score = sum(result["returns"]) / spec.n_roles
            if cfg.select == "best" and score > progress.get("best", {}).get("score", -math.inf):
                states = [{k: v.clone() for k, v in h.state_dict().items()} for h in heads]
                progress["best"] = {"score": score, "round": rnd, "heads": states}
            progress.update(
                step=step,
                round=rnd,
                data=data,
                heads=[h.state_dict() for h in heads],
                last=result,
                generator=generator.get_state(),
            )
            save_atomic(progress, progress_path)
        if cfg.select == "best":
            best = progress.pop("best")
            for head, state in zip(heads, best["heads"], strict=True):
                head.load_state_dict(state)
            test = evaluate(
                f"step {step + 1} fit {best['round']}, the best, on test seeds", env, 20_000
            )
            row = {"step": step + 1, "round": "test", "labels": len(data["obs"][0])}
            row["selected_round"] = best["round"]
            progress["rows"].append(_row(spec.names, row, test))
            rows_log.write(progress["rows"])
            progress["last"] = test
        save_atomic([h.state_dict() for h in heads], out / f"step_{step + 1}.pt")
        save_atomic(data, out / f"labels_{step + 1}.pt")  # for offline probes of the fits
        progress["done_steps"].append([h.state_dict() for h in heads])
        progress.update(
            step=step + 1, round=-1, data=None, heads=None, generator=generator.get_state()
        )
        save_atomic(progress, progress_path)
    summary = {
        "config": asdict(cfg),
        "roles": list(spec.names),
        "base": progress.get("base"),
        "improved": progress.get("last"),
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    rows_log.close()
    return summary


def _row(names: Sequence[str], row: dict, result: dict) -> dict:
    row = dict(row)
    row.update({f"return_{n}": x for n, x in zip(names, result["returns"], strict=True)})
    row.update(result["info"])
    return row


class RoundsLog:
    """``rounds.csv`` (all rows so far; the base row lacks the fits' columns, left empty) and
    TensorBoard scalars in ``<out>/tb``: each row's numbers as ``improve/<column>`` against the
    row's index (0: the base, then one per fit). A resumed run drops the events that a killed
    process wrote after its last saved row."""

    def __init__(self, out: Path, saved_rows: int) -> None:
        from torch.utils.tensorboard import SummaryWriter

        self.path, self.logged = out / "rounds.csv", saved_rows
        self.writer = SummaryWriter(log_dir=str(out / "tb"), purge_step=saved_rows)

    def write(self, rows: list[dict]) -> None:
        columns = list(dict.fromkeys(key for row in rows for key in row))
        with self.path.open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=columns)
            writer.writeheader()
            writer.writerows(rows)
        for index in range(self.logged, len(rows)):
            for key, value in rows[index].items():
                number = isinstance(value, int | float) and not isinstance(value, bool)
                if number and key not in ("step", "round", "selected_round"):
                    self.writer.add_scalar(f"improve/{key}", value, index)
        self.logged = len(rows)
        self.writer.flush()

    def close(self) -> None:
        self.writer.close()
