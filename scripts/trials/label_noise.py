"""Issue 33 probe: how much of a label is the branches' luck?

A decision state's gains are one branched rollout per choice (common random numbers across
the choices, the stream seeded by the decision index). On highway_easy the future holds
obstacle spawns (60-90 ahead, random lane and speed), which the observation cannot hold.
This labels every decision state of one episode twice, with two streams, and scores the
picks of stream A against stream B's gains: if A's picks regret as much under B as the
learners' do on held-out states, the labels' own noise bounds what a learner can fit.

    python scripts/trials/label_noise.py /work/hw/easy_maddpg_s0 entities_h16 1
        (the run, its smarl-improve folder, the depth: 1 = label over step 1's learners)
"""

import json
import sys

import torch

from smarl.improve import (
    ChoicePolicy,
    ImproveConfig,
    RolloutLabeller,
    action_grid,
    follow_vehicles,
    learner_heads,
    load_run,
    pick,
)
from smarl.runner import make_env

torch.set_num_threads(1)


def regret(mine, gains):
    col = (mine % gains.shape[1])[:, None]
    best = gains.gather(1, (pick(gains, margin) % gains.shape[1])[:, None])
    return (best - gains.gather(1, col)).squeeze(1)


run, folder, depth = sys.argv[1], sys.argv[2], int(sys.argv[3])
saved = json.load(open(f"{run}/{folder}/summary.json"))["config"]
cfg = ImproveConfig(**saved)
margin = cfg.margin
run_cfg, env, algo, _ = load_run(run, cfg.copies)
spec = env.spec
grids = [action_grid(d, cfg.levels) for d in spec.act_dims]
n_choices = [g.shape[0] + 1 for g in grids]
policy = ChoicePolicy(lambda o: algo.act(o, explore=False), grids, cfg.decision_interval, margin)
for s in range(1, depth + 1):
    states = torch.load(f"{run}/{folder}/step_{s}.pt")
    policy.steps.append(learner_heads(spec, n_choices, cfg, states))
labeller = RolloutLabeller(env, lambda n: make_env(run_cfg, n), policy, depth, cfg)

obs = env.reset(seed=777)
alive = torch.ones(env.num_envs, dtype=torch.bool)
pairs = [[] for _ in range(spec.n_roles)]
for t0 in range(0, spec.episode_length, cfg.decision_interval):
    decisions = policy.decide(obs)
    snapshot = env.state_dict()
    a = labeller.label(snapshot, obs, t0, decisions)
    b = labeller.label(snapshot, obs, t0 + 50_000, decisions)
    env.load_state_dict(snapshot)
    for k in range(spec.n_roles):
        pairs[k].append((a[k][alive], b[k][alive]))
    for _ in range(cfg.decision_interval):
        step = env.step(policy.act(obs, decisions))
        decisions = follow_vehicles(decisions, step.next_role)
        alive &= ~step.done
        obs = step.obs
    if not alive.any():
        break

for k, name in enumerate(spec.names):
    ga = torch.cat([p[0] for p in pairs[k]])
    gb = torch.cat([p[1] for p in pairs[k]])
    pa, pb = pick(ga, margin), pick(gb, margin)
    base = torch.full_like(pa, -1)
    print(
        f"{name}: {len(ga)} states; picks agree {float((pa == pb).float().mean()):.2f}; "
        f"under B's gains: base regret {float(regret(base, gb).mean()):.2f}, "
        f"A's picks {float(regret(pa, gb).mean()):.2f}; "
        f"under A's: base {float(regret(base, ga).mean()):.2f}, B's picks "
        f"{float(regret(pb, ga).mean()):.2f}; gains' A-B spread (mean |diff|) "
        f"{float((ga - gb).abs().mean()):.2f}",
        flush=True,
    )
