"""Issue 33 probe: why the rollout policy over highway_easy's two-car base crashes (smarl-improve
step 1 round 0: 0.35, against 0.02 on rung 1's one car). At the last decision before each crash:
did the chosen window foresee the crash, and did every choice's window crash (no way out within
the choice set and its base continuation)?

usage: python rollout_crash.py RUN [copies] [horizon] [seed] [fixed_speed]
(fixed_speed: every obstacle cruises at that speed, so nothing random acts within a window;
0 keeps the run's). PASSES=2 in the environment: the roles pick again given each other's
picks (the first pass is Bertsekas' sequential one)."""

import sys

import torch

torch.set_num_threads(1)
from smarl.improve import (  # noqa: E402
    BASE,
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
horizon = int(sys.argv[3]) if len(sys.argv) > 3 else 40
seed = int(sys.argv[4]) if len(sys.argv) > 4 else 0
cfg = ImproveConfig(copies=copies, horizon=horizon)
run_cfg, env, algo, _ = load_run(run, copies)
import os  # noqa: E402

passes = int(os.environ.get("PASSES", "1"))
if len(sys.argv) > 5 and float(sys.argv[5]) > 0:
    run_cfg.env.obstacle_speed_min = run_cfg.env.obstacle_speed_max = float(sys.argv[5])
    env = make_env(run_cfg, copies)
grids = [action_grid(d, cfg.levels) for d in env.spec.act_dims]
policy = ChoicePolicy(
    lambda o: algo.act(o, explore=False), grids, cfg.decision_interval, cfg.margin
)
labeller = RolloutLabeller(env, lambda n: make_env(run_cfg, n), policy, 0, cfg)
raw: list[torch.Tensor] = []
orig = labeller.rollout


cuts: list[torch.Tensor] = []


def rollout(branches, held, role):
    # the same window as RolloutLabeller.rollout, noting where another role's crash cut it
    done_before = torch.zeros(branches.num_envs, dtype=torch.bool)
    cut_by_other = torch.zeros(branches.num_envs, dtype=torch.bool)
    step_fn = branches.step

    def step(actions):
        nonlocal done_before
        out = step_fn(actions)
        term = out.terminated_per_role()
        other = term.any(1) & ~term[:, role] & ~done_before
        cut_by_other.logical_or_(other)
        done_before = done_before | out.done
        return out

    branches.step = step
    try:
        r = orig(branches, held, role)
    finally:
        del branches.step
    raw.append(r.view(-1, copies).T.clone())  # [copies, C]
    cuts.append(cut_by_other.view(-1, copies).T.clone())
    return r


labeller.rollout = rollout
n_roles = env.spec.n_roles
obs = env.reset(seed=seed)
alive = torch.ones(copies, dtype=torch.bool)
returns = torch.zeros(copies, n_roles)
records = {}  # decision t0 -> (chosen per role, raw per role)
role_of_vehicle = torch.arange(n_roles).repeat(copies, 1)  # [copies, vehicles]
roles_at = {}
snaps = {}
events = []
for t0 in range(0, env.spec.episode_length, cfg.decision_interval):
    raw.clear()
    cuts.clear()
    snap = env.state_dict()
    labels = labeller.label(snap, obs, t0, None)
    base = labeller.base(obs)
    decisions = [pick(g, cfg.margin, b) for g, b in zip(labels, base, strict=True)]
    for _ in range(passes - 1):
        raw.clear()
        labels = labeller.label(snap, obs, t0, decisions)
        decisions = [pick(g, cfg.margin, b) for g, b in zip(labels, base, strict=True)]
    records[t0] = (
        [d.clone() for d in decisions],
        [r.clone() for r in raw],
        [c.clone() for c in cuts],
    )
    roles_at[t0] = role_of_vehicle.clone()
    snaps[t0] = (snap, [d.clone() for d in decisions], [o.clone() for o in obs])
    for t in range(t0, t0 + cfg.decision_interval):
        step = env.step(policy.act(obs, decisions))
        hit = alive[:, None] & step.terminated_per_role() & ~step.truncated[:, None]
        for b, k in hit.nonzero().tolist():
            vehicle = int((role_of_vehicle[b] == k).nonzero()[0, 0])
            k0 = int(roles_at[t0][b, vehicle])  # the role this vehicle held at the decision
            if k0 != k:
                print(f"copy {b}: the crashing vehicle held role {k0} at t0={t0}, {k} at t={t}")
            events.append((b, k0, t, t0))
        if step.next_role is not None:
            role_of_vehicle = step.next_role.gather(1, role_of_vehicle)
        decisions = follow_vehicles(decisions, step.next_role)
        returns += step.reward * alive[:, None]
        alive &= ~step.done
        obs = step.obs
    if not alive.any():
        break
crashed_copies = sorted({b for b, *_ in events})
print(
    f"horizon {horizon}: returns {returns.mean(0).tolist()}, crashed copies "
    f"{len(crashed_copies)}/{copies}"
)
tally = {"chosen window foresaw it": 0, "every choice's window crashed": 0, "chosen safe": 0}
for b, k, t, t0 in events:
    chosen, windows, cut = records[t0]
    c = int(chosen[k][b])
    w = windows[k][b]
    col = w.shape[0] - 1 if c == BASE else c
    crash_w = w < -100
    tally["chosen window foresaw it"] += int(crash_w[col])
    tally["every choice's window crashed"] += int(crash_w.all())
    tally["chosen safe"] += int(~crash_w[col])
    tally["chosen safe, its window cut by the other's crash"] = tally.get(
        "chosen safe, its window cut by the other's crash", 0
    ) + int(~crash_w[col] & cut[k][b, col])
    print(
        f"copy {b} role {k} crash at t={t} (decided t0={t0}, {t - t0} steps in): chose "
        f"{'base' if c == BASE else c}, window returns {[round(x) for x in w.tolist()]}"
    )
print(tally, "events", len(events))
alive_at = {}
cut_share = torch.zeros(n_roles)
chosen_cut = torch.zeros(n_roles)
n_dec = 0
for chosen, windows, cut in records.values():
    for k in range(n_roles):
        col = torch.where(chosen[k] == BASE, windows[k].shape[1] - 1, chosen[k])
        cut_share[k] += cut[k].float().mean()
        chosen_cut[k] += cut[k].gather(1, col[:, None]).float().mean()
    n_dec += 1
print(
    "share of windows cut by the other role's crash, per role:",
    (cut_share / n_dec).tolist(),
    "of the chosen windows:",
    (chosen_cut / n_dec).tolist(),
)
if os.environ.get("TRACE"):
    for b, k, t, t0 in events:
        prev = t0 - cfg.decision_interval if t == t0 else t0
        chosen, windows, _ = records[prev]
        cs = [int(c[b]) for c in chosen]
        cols = [windows[j].shape[1] - 1 if c == BASE else c for j, c in enumerate(cs)]
        print(
            f"copy {b} role {k} t={t}: at t0={prev} picks {cs}, their windows "
            f"{[round(float(windows[j][b, cols[j]])) for j in range(n_roles)]}"
        )

if os.environ.get("REPLAY"):  # copy,t0: the leader's window with the follower on base / its pick
    b, t0 = (int(x) for x in os.environ["REPLAY"].split(","))
    snap, decisions, obs0 = snaps[t0]
    branches = labeller.branch_env(2)
    branches.load_state_dict(env.tile_state(snap, 2))
    branches.generator.manual_seed(cfg.branch_stream + t0)
    base = policy.decide(branches.observe())
    held = [decisions[0].repeat(2), torch.cat([base[1][:copies], decisions[1]])]
    o = branches.observe()
    sim = branches._sim
    for t in range(cfg.decision_interval):
        step = branches.step(policy.act(o, held))
        o = step.obs
        for tile in (0, 1):
            i = tile * copies + b
            print(
                f"t+{t + 1} tile {tile} ({'follower base' if tile == 0 else 'follower pick'}): "
                f"x {[round(v, 1) for v in sim.x[:, i].tolist()]} "
                f"y {[round(v, 2) for v in sim.y[:, i].tolist()]} "
                f"v {[round(v, 1) for v in sim.speed[:, i].tolist()]} done {bool(step.done[i])}"
            )
    raw.clear()
    g = labeller.gains(snap, 0, decisions, t0)
    print("recomputed leader windows at", t0, [round(x) for x in raw[0][b].tolist()])
    print(
        "stored",
        [round(x) for x in records[t0][1][0][b].tolist()],
        "decisions",
        [int(d[b]) for d in decisions],
    )
    print("obs leader", [round(x, 3) for x in obs0[0][b].tolist()])
