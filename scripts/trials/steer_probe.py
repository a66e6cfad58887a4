"""At the states k steps before each greedy crash: the critic's Q over a steering grid (throttle as the policy's)."""
import sys, torch
from smarl.config import typed_config
from smarl.evaluate import find_checkpoint
from smarl.runner import make_algo, make_env
_, state = find_checkpoint(sys.argv[1]); cfg = typed_config(state["config"])
B = 64
env = make_env(cfg, B); algo = make_algo(cfg, env); algo.load_state_dict(state["algo"])
obs = env.reset(seed=0)
alive = torch.ones(B, dtype=torch.bool); O, A = [], []; crash_t = torch.full((B,), -1)
for t in range(240):
    with torch.no_grad(): a = algo.act(obs, explore=False)
    O.append(obs[0].clone()); A.append(a[0].clone())
    st = env.step(a); obs = st.obs
    c = st.info["crashed"][:, 0] & alive
    crash_t[c] = t
    alive &= ~(st.done if st.done.dim() == 1 else st.done.any(1))
    if not alive.any(): break
grid = torch.linspace(-1, 1, 41)
print("crashed copies:", int((crash_t >= 0).sum()), "of", B)
for k in (1, 2, 4, 6, 8, 12):
    rows = [(b, int(crash_t[b]) - k) for b in range(B) if crash_t[b] - k >= 0]
    if not rows: continue
    o = torch.stack([O[t][b] for b, t in rows]); a = torch.stack([A[t][b] for b, t in rows])
    n = len(rows)
    with torch.no_grad():
        x = algo.normalise_obs([o])
        q_mu = algo.critic_values(algo.critic, x, algo.joint_actions([[a]]))[0]
        og = o.repeat_interleave(41, 0); ag = a.repeat_interleave(41, 0).clone(); ag[:, 1] = grid.repeat(n)
        qg = algo.critic_values(algo.critic, algo.normalise_obs([og]), algo.joint_actions([[ag]]))[0].view(n, 41)
    best, idx = qg.max(1)
    print(f"k={k:2d} ({n} states): policy steer {a[:,1].mean():+.2f}, Q(mu) {q_mu.mean():.1f}; best steer {grid[idx].mean():+.2f} (|.|>0.5 in {(grid[idx].abs()>0.5).float().mean():.2f}), Q(best) {best.mean():.1f}; Q at steer -1/0/+1: {qg[:,0].mean():.1f} / {qg[:,20].mean():.1f} / {qg[:,40].mean():.1f}")
