"""Issue 33 probe: how noisy are smarl-improve's rollout labels on two cars?

Drives one episode of B copies by the rollout policy over a run's greedy actors (as round 0
of step 1 does) and labels every decision state with three independent branch random
streams A, B, C (the same state, the others holding the same decisions). Regret is scored on
C: a pick from one sample (A), from the mean of two (A, B), always the base.

    python scripts/trials/label_noise.py /work/hw/easy_maddpg_s0
"""

import sys

import torch

from smarl.improve import (
    BASE,
    ChoicePolicy,
    ImproveConfig,
    RolloutLabeller,
    action_grid,
    follow_vehicles,
    load_run,
    pick,
)
from smarl.runner import make_env

torch.set_num_threads(1)


def score(gains, decisions):
    col = (decisions % gains.shape[1])[:, None]
    best = gains.gather(1, pick(gains, 0.5)[:, None] % gains.shape[1])
    return float((best - gains.gather(1, col)).mean())


def main(path):
    cfg = ImproveConfig()
    run_cfg, env, algo, _ = load_run(path, cfg.copies)
    grids = [action_grid(d, cfg.levels) for d in env.spec.act_dims]
    policy = ChoicePolicy(lambda o: algo.act(o, explore=False), grids, 8, cfg.margin)
    labeller = RolloutLabeller(env, lambda n: make_env(run_cfg, n), policy, 0, cfg)
    obs = env.reset(seed=0)
    alive = torch.ones(env.num_envs, dtype=torch.bool)
    rows = {k: {"A": [], "B": [], "C": []} for k in range(env.spec.n_roles)}
    for t0 in range(0, env.spec.episode_length, 8):
        snapshot = env.state_dict()
        first = labeller.label(snapshot, obs, t0, None)  # the rollout policy's sequential picks
        base = labeller.base(obs)
        decisions = [pick(g, cfg.margin, b) for g, b in zip(first, base, strict=True)]
        for k in range(env.spec.n_roles):
            for name, stream in (("A", 1000 + t0), ("B", 2000 + t0), ("C", 3000 + t0)):
                rows[k][name].append(labeller.gains(snapshot, k, decisions, stream)[alive])
        for _ in range(8):
            step = env.step(policy.act(obs, decisions))
            decisions = follow_vehicles(decisions, step.next_role)
            alive &= ~step.done
            obs = step.obs
        print(f"t={t0}: alive {int(alive.sum())}", flush=True)
        if not alive.any():
            break
    for k, name in enumerate(env.spec.names):
        a, b, c = (torch.cat(rows[k][s]) for s in "ABC")
        base = torch.full((len(c),), BASE)
        print(
            f"{name}: {len(c)} states; regret on C of: always the base {score(c, base):.2f}, "
            f"A's pick {score(c, pick(a, cfg.margin)):.2f}, "
            f"the mean of A and B's pick {score(c, pick((a + b) / 2, cfg.margin)):.2f}; "
            f"label noise sd per choice {((a - b).std(0) / 2**0.5).mean():.1f}, "
            f"gains sd {c.std(0).mean():.1f}, A-B agreement "
            f"{float((pick(a, cfg.margin) == pick(b, cfg.margin)).float().mean()):.2f}",
            flush=True,
        )


if __name__ == "__main__":
    main(sys.argv[1])
