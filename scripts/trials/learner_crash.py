"""Issue 33 probe: where the step-2 learners on highway_easy crash (smarl-improve, ghost labels:
crash 0.30-0.48 in every DAgger round, where rung 1's falls to 0.05). At the decision before
each crash of a learner-driven episode: did the step-2 heads override the step-1 stack, and did
that decision's own label window (DAgger's label, the others at their decisions) crash?

usage: python learner_crash.py RUN [out] [copies]"""

import sys

import torch

torch.set_num_threads(1)
from smarl.improve import (  # noqa: E402
    BASE,
    ChoicePolicy,
    ImproveConfig,
    RolloutLabeller,
    _heads,
    action_grid,
    follow_vehicles,
    load_run,
)
from smarl.runner import make_env  # noqa: E402

run = sys.argv[1]
out = sys.argv[2] if len(sys.argv) > 2 else "improve_ghost"
copies = int(sys.argv[3]) if len(sys.argv) > 3 else 64
cfg = ImproveConfig(copies=copies)
run_cfg, env, algo, run_dir = load_run(run, copies)
spec = env.spec
grids = [action_grid(d, cfg.levels) for d in spec.act_dims]
n_choices = [g.shape[0] + 1 for g in grids]
steps = [
    _heads(spec.obs_dims, n_choices, cfg, torch.load(run_dir / out / f"step_{s}.pt"))
    for s in (1, 2)
]
actor = lambda o: algo.act(o, explore=False)  # noqa: E731
policy = ChoicePolicy(actor, grids, cfg.decision_interval, cfg.margin, steps=steps)
labeller = RolloutLabeller(env, lambda n: make_env(run_cfg, n), policy, 1, cfg)
raw: list[torch.Tensor] = []
orig = labeller.rollout


def rollout(branches, held, role):
    r = orig(branches, held, role)
    raw.append(r.view(-1, copies).T.clone())
    return r


labeller.rollout = rollout
obs = env.reset(seed=10_000)
alive = torch.ones(copies, dtype=torch.bool)
records, events = {}, []
for t0 in range(0, spec.episode_length, cfg.decision_interval):
    raw.clear()
    decisions = policy.decide(obs)
    below = policy.decide(obs, 1)  # the step-1 stack's decisions
    labeller.label(env.state_dict(), obs, t0, decisions)
    records[t0] = (decisions, below, list(raw))
    for _ in range(cfg.decision_interval):
        step = env.step(policy.act(obs, decisions))
        hit = alive[:, None] & step.terminated_per_role() & ~step.truncated[:, None]
        events += [(b, k, t0) for b, k in hit.nonzero().tolist()]
        decisions = follow_vehicles(decisions, step.next_role)
        alive &= ~step.done
        obs = step.obs
    if not alive.any():
        break
tally: dict[str, int] = {}
for b, k, t0 in events:
    decisions, below, windows = records[t0]
    c, c1 = int(decisions[k][b]), int(below[k][b])
    w = windows[k][b]
    col = w.shape[0] - 1 if c == BASE else c
    override = c != c1
    key = (
        f"{'step-2 override' if override else 'step-1 stack'}, chosen window "
        f"{'crashed' if w[col] < -100 else 'safe'}, base window "
        f"{'crashed' if w[-1] < -100 else 'safe'}, a safe choice "
        f"{'existed' if (w > -100).any() else 'did not exist'}"
    )
    tally[key] = tally.get(key, 0) + 1
print(f"crashed copies {len({b for b, *_ in events})}/{copies}, events {len(events)}")
for key, n in sorted(tally.items(), key=lambda kv: -kv[1]):
    print(f"{n:3d}  {key}")
