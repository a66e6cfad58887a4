"""Issue 33 probe: in the rollout policy's episodes on two cars (smarl-improve round 0), which
car crashes, into what: a learner-learner collision crashes both at once.

usage: python who_crashes.py RUN [copies] [seed] [modes: base,rollout,leader,follower]"""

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
for mode in sys.argv[4].split(",") if len(sys.argv) > 4 else ("base", "rollout"):
    obs = env.reset(seed=seed)
    alive = torch.ones(copies, dtype=torch.bool)
    first_crash = torch.full((copies, 2), -1)
    share = torch.zeros(2)
    last_swap = torch.full((copies,), -100)
    at_crash = []
    check = torch.zeros(4, dtype=torch.long)
    for t0 in range(0, 240, cfg.decision_interval):
        decisions = policy.decide(obs)
        if mode != "base":  # rollout: both roles; leader / follower: that role alone
            snap = env.state_dict()
            if mode == "rollout":
                chosen = [pick(g, cfg.margin) for g in labeller.label(snap, obs, t0, None)]
            elif mode == "sequential":  # the first pass alone: roles below on the base
                chosen = labeller.base(obs)
                for k in range(2):
                    chosen[k] = pick(labeller.gains(snap, k, chosen, t0), cfg.margin)
            else:
                chosen = list(decisions)
                k = ("leader", "follower").index(mode)
                chosen[k] = pick(labeller.gains(snap, k, chosen, t0), cfg.margin)
            share += torch.stack([(d != -1)[alive].float().mean() for d in chosen])
            decisions = chosen
            if mode != "base" and "--check" in sys.argv:  # the leader's window, two ways
                branches = labeller.branch_env(2)
                branches.load_state_dict(env.tile_state(snap, 2))
                branches.generator.manual_seed(cfg.branch_stream + t0)
                base_f = policy.decide(branches.observe())[1][:copies]
                held = [chosen[0].repeat(2), torch.cat([base_f, chosen[1]])]
                ret = labeller.rollout(branches, held, 0).view(2, copies)
                crash_base, crash_real = ret[0] < -100, ret[1] < -100
                check += torch.tensor(
                    [
                        (crash_base & alive).sum(),
                        (crash_real & alive).sum(),
                        (~crash_base & crash_real & alive).sum(),
                        alive.sum(),
                    ]
                )
            share += torch.stack([(d != -1)[alive].float().mean() for d in decisions])
        for t in range(t0, t0 + cfg.decision_interval):
            step = env.step(policy.act(obs, decisions))
            crashed = step.info["crashed"]
            hit = alive[:, None] & crashed
            swapped = step.next_role[:, 0] != 0
            last_swap = torch.where(swapped & alive, t, last_swap)
            for b in hit.any(1).nonzero()[:, 0].tolist():
                k = int(hit[b].nonzero()[0, 0])
                held = int(decisions[k][b])  # roles at t: before follow_vehicles
                other_dx = float(step.next_obs[k][b, 6])  # the other car, / observation_range
                at_crash.append((t, t - int(last_swap[b]), k, held, round(other_dx, 2)))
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
    if check[3]:
        print(
            f"  leader's window crashes: follower on base {check[0] / check[3]:.3f}, "
            f"follower on its choice {check[1] / check[3]:.3f}, "
            f"only with the follower's choice {check[2] / check[3]:.3f} ({check[3]} decisions)"
        )
    for row in at_crash[:12]:
        print("  crash: step, steps since a role swap, crashed role, its decision, dx other:", row)
