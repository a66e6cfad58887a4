"""Issue 33 probe: in the rollout policy's episodes on two cars (smarl-improve round 0), which
car crashes, into what: a learner-learner collision crashes both at once.

usage: python who_crashes.py RUN [copies] [seed]"""

import sys

import torch

torch.set_num_threads(1)
from smarl.improve import (  # noqa: E402
    ChoicePolicy,
    ImproveConfig,
    RolloutLabeller,
    action_grid,
    follow_vehicles,
    load_run,
    pick,
)
from smarl.runner import make_env  # noqa: E402

run = sys.argv[1]
copies = int(sys.argv[2]) if len(sys.argv) > 2 else 64
seed = int(sys.argv[3]) if len(sys.argv) > 3 else 0
cfg = ImproveConfig(copies=copies)
run_cfg, env, algo, _ = load_run(run, copies)
grids = [action_grid(d, cfg.levels) for d in env.spec.act_dims]
policy = ChoicePolicy(
    lambda o: algo.act(o, explore=False), grids, cfg.decision_interval, cfg.margin
)
labeller = RolloutLabeller(env, lambda n: make_env(run_cfg, n), policy, 0, cfg)
for mode in ("base", "rollout"):
    obs = env.reset(seed=seed)
    alive = torch.ones(copies, dtype=torch.bool)
    first_crash = torch.full((copies, 2), -1)
    share = torch.zeros(2)
    for t0 in range(0, 240, cfg.decision_interval):
        decisions = policy.decide(obs)
        if mode == "rollout":
            snap, chosen = env.state_dict(), []
            for k in range(2):
                chosen.append(pick(labeller.gains(snap, k, chosen, stream=t0), cfg.margin))
            decisions = chosen
            share += torch.stack([(d != -1)[alive].float().mean() for d in decisions])
        for t in range(t0, t0 + cfg.decision_interval):
            step = env.step(policy.act(obs, decisions))
            crashed = step.info["crashed"]
            hit = alive[:, None] & crashed
            first_crash[hit] = t
            alive &= ~step.done
            decisions = follow_vehicles(decisions, step.next_role)
            obs = step.obs
    ended = (first_crash >= 0).any(1)
    both = (first_crash >= 0).all(1)
    print(
        f"{mode}: episodes ended by a crash {ended.float().mean():.2f}; "
        f"leader only {((first_crash[:, 0] >= 0) & ~both).float().mean():.2f}, "
        f"follower only {((first_crash[:, 1] >= 0) & ~both).float().mean():.2f}, "
        f"both at once {both.float().mean():.2f}; "
        f"crash steps {sorted(first_crash.max(1).values[ended].tolist())}; "
        f"share of decisions off the base {[round(x / 30, 2) for x in share.tolist()]}",
        flush=True,
    )
