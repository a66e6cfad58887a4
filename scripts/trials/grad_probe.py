"""At greedy states: the critic's dQ/da at mu (autograd) and its argmax over a throttle/steer grid."""
import sys, torch
exec(open('gap_probe.py').read().split("obs = env.reset(seed=0)")[0])
obs = env.reset(seed=0)
rows = []
for t in range(200):
    with torch.no_grad(): a = greedy(obs)
    s = env.state
    dx = s.x[:, n:] - s.x[:, :1]
    lane = (s.y[:, 0] / lane_width).floor()
    same = ((s.y[:, n:] / lane_width).floor() == lane[:, None]) & s.active
    ahead = torch.where(same & (dx > 0), dx, torch.full_like(dx, 999.0)).min(1).values
    rows.append((obs[0].clone(), a[0].clone(), ahead.clone(), s.speed[:, 0].clone()))
    obs = env.step(a).obs
o = torch.cat([r[0] for r in rows]); a = torch.cat([r[1] for r in rows]); ahead = torch.cat([r[2] for r in rows]); v = torch.cat([r[3] for r in rows])
x = algo.normalise_obs([o])
a_req = a.clone().requires_grad_(True)
q = algo.critic_values(algo.critic, x, algo.joint_actions([[a_req]]))[0]
g, = torch.autograd.grad(q.sum(), a_req)
grid = torch.linspace(-1, 1, 21)
for lo, hi in ((0, 10), (10, 20), (20, 40), (40, 70), (70, 1000)):
    m = (ahead >= lo) & (ahead < hi)
    if m.sum() == 0: continue
    om, am = o[m], a[m]; k = int(m.sum())
    with torch.no_grad():
        best = []
        for d in (0, 1):
            ag = am.repeat_interleave(21, 0).clone(); ag[:, d] = grid.repeat(k)
            qg = algo.critic_values(algo.critic, algo.normalise_obs([om.repeat_interleave(21, 0)]), algo.joint_actions([[ag]]))[0].view(k, 21)
            best.append((grid[qg.argmax(1)].mean().item(), (qg.max(1).values - qg[:, 10]).mean().item()))
    print(f"ahead {lo:3d}-{hi:4d} m: {k:5d} states, v {v[m].mean():.1f}, mu throttle {am[:,0].mean():+.2f} steer {am[:,1].mean():+.2f}, "
          f"dQ/da throttle {g[m,0].mean():+.3f} (>0 in {(g[m,0]>0).float().mean():.2f}) steer {g[m,1].mean():+.3f}; "
          f"argmax throttle {best[0][0]:+.2f} steer {best[1][0]:+.2f}")
