"""Issue 33 probe: one decision of the two-car rollout policy where the leader's chosen window
is safe with the follower on its base and crashes with the follower's own choice: both
windows side by side, step by step (positions, speeds, obstacles near the leader).

usage: python crash_trace.py RUN [copies] [seed]"""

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
actor = lambda o: algo.act(o, explore=False)  # noqa: E731
policy = ChoicePolicy(actor, grids, cfg.decision_interval, cfg.margin)
labeller = RolloutLabeller(env, lambda n: make_env(run_cfg, n), policy, 0, cfg)
obs = env.reset(seed=seed)
alive = torch.ones(copies, dtype=torch.bool)
for t0 in range(0, 240, cfg.decision_interval):
    snap = env.state_dict()
    chosen = labeller.base(obs)
    for k in range(2):
        chosen[k] = pick(labeller.gains(snap, k, chosen, t0), cfg.margin)
    base_f = labeller.base(obs)[1]
    branches = labeller.branch_env(2)
    branches.load_state_dict(env.tile_state(snap, 2))
    branches.generator.manual_seed(cfg.branch_stream + t0)
    held = [chosen[0].repeat(2), torch.cat([base_f, chosen[1]])]
    ret = labeller.rollout(branches, held, 0).view(2, copies)
    found = (alive & (ret[0] > -100) & (ret[1] < -100)).nonzero()[:, 0]
    if len(found):
        b = int(found[0])
        print(f"decision at step {t0}, copy {b}: leader holds {grids[0][chosen[0][b]].tolist() if chosen[0][b] >= 0 else 'base'}, "
              f"follower base {base_f[b].item()} vs its choice {chosen[1][b].item()}; windows {ret[:, b].tolist()}")
        for tile in (0, 1):
            branches.load_state_dict(env.tile_state(snap, 2))
            branches.generator.manual_seed(cfg.branch_stream + t0)
            o = branches.observe()
            dec = [h.clone() for h in held]
            i = tile * copies + b
            print(f"  tile {tile} (follower {'base' if tile == 0 else 'its choice'}):")
            for t in range(cfg.decision_interval + cfg.horizon):
                if t >= cfg.decision_interval and t % cfg.decision_interval == 0:
                    dec = labeller.base(o)
                st = branches.step(policy.act(o, dec))
                dec = follow_vehicles(dec, st.next_role)
                s = branches.state
                n = branches.n_agents
                lead = int(s.x[i, :n].argmax())
                obst = [(round(float(s.x[i, j] - s.x[i, lead]), 1), round(float(s.y[i, j]), 2))
                        for j in range(n, s.x.shape[1]) if bool(s.active[i, j - n]) and abs(float(s.x[i, j] - s.x[i, lead])) < 40]
                cars = [(round(float(s.x[i, v]), 1), round(float(s.y[i, v]), 2), round(float(s.speed[i, v]), 1)) for v in range(n)]
                print(f"    {t:2d} cars (x, y, v) {cars} obstacles near the leader (dx, y) {obst} "
                      f"reward {[round(float(r), 2) for r in st.reward[i]]} done {bool(st.done[i])}")
                o = st.obs
                if bool(st.done[i]):
                    break
        break
    for _ in range(cfg.decision_interval):
        st = env.step(policy.act(obs, chosen))
        chosen = follow_vehicles(chosen, st.next_role)
        alive &= ~st.done
        obs = st.obs
