"""Issue 33 probe: which car crashes under a finished smarl-improve run's final learners, and
under whose decision (the top step's head, a step below, or the actor)?

Drives the learners greedily as smarl-improve evaluates them (2 x `copies` episodes, seeds
10000, 10001) and, at every crash, records the crashing role and which step's head made the
decision in force (a decision is held for K steps and follows its vehicle through role swaps).

    python scripts/trials/crash_sources.py /work/hw/easy_maddpg_s0 entities_h16_r12 [copies]
"""

import json
import sys
from pathlib import Path

import torch

from smarl.improve import (
    BASE,
    ChoicePolicy,
    ImproveConfig,
    action_grid,
    follow_vehicles,
    learner_heads,
    load_run,
    pick,
)

torch.set_num_threads(1)


def main(run: str, out: str, copies: int) -> None:
    saved = json.loads((Path(run) / out / "summary.json").read_text())["config"]
    cfg = ImproveConfig(**saved)
    _, env, algo, _ = load_run(run, copies)
    spec = env.spec
    grids = [action_grid(d, cfg.levels) for d in spec.act_dims]
    n_choices = [g.shape[0] + 1 for g in grids]
    steps = [
        learner_heads(spec, n_choices, cfg, torch.load(Path(run) / out / f"step_{s}.pt"))
        for s in range(1, cfg.steps + 1)
    ]
    policy = ChoicePolicy(
        lambda o: algo.act(o, explore=False), grids, cfg.decision_interval, cfg.margin, steps
    )
    counts: dict[str, int] = {}
    episodes = 0
    for seed in (10_000, 10_001):
        obs = env.reset(seed=seed)
        alive = torch.ones(env.num_envs, dtype=torch.bool)
        for _t0 in range(0, spec.episode_length, cfg.decision_interval):
            decisions = policy.decide(obs)
            # which step decided: the top step whose head overrides (0 = the actor)
            source = [torch.zeros(len(o), dtype=torch.long) for o in obs]
            with torch.no_grad():
                for s, heads in enumerate(steps, start=1):
                    for k, head in enumerate(heads):
                        over = pick(head(obs[k]), cfg.margin) != BASE
                        source[k] = torch.where(over, s, source[k])
            for _ in range(cfg.decision_interval):
                step = env.step(policy.act(obs, decisions))
                crashed = step.terminated_per_role() & alive[:, None]
                for k in range(spec.n_roles):
                    for s in source[k][crashed[:, k]].tolist():
                        key = f"{spec.names[k]} crashed, decided by step {s}"
                        counts[key] = counts.get(key, 0) + 1
                decisions = follow_vehicles(decisions, step.next_role)
                source = follow_vehicles(source, step.next_role)
                alive &= ~step.done
                obs = step.obs
        episodes += env.num_envs
    print(f"{run}/{out}: {episodes} episodes")
    for key in sorted(counts):
        print(f"  {key}: {counts[key]} ({counts[key] / episodes:.3f} per episode)")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]) if len(sys.argv) > 3 else 128)
