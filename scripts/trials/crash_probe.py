import sys, torch
from smarl.config import typed_config
from smarl.evaluate import find_checkpoint
from smarl.runner import make_algo, make_env
_, state = find_checkpoint(sys.argv[1]); cfg = typed_config(state["config"])
B = 32
env = make_env(cfg, B); algo = make_algo(cfg, env); algo.load_state_dict(state["algo"])
obs = env.reset(seed=0); n = env.n_agents
alive = torch.ones(B, dtype=torch.bool)
hist = []
for t in range(240):
    s = env.state
    hist.append((s.y[:, 0].clone(), s.speed[:, 0].clone()))
    with torch.no_grad(): a = algo.act(obs, explore=False)
    prev = (s.x[:, n:] - s.x[:, :1]).clone(), s.y[:, n:].clone()
    st = env.step(a); obs = st.obs
    crashed = st.info["crashed"][:, 0] & alive
    for b in torch.nonzero(crashed).flatten().tolist()[:8]:
        dx, oy = prev[0][b], prev[1][b]
        keep = dx.abs() < 100
        ys = [round(float(hist[k][0][b]), 2) for k in range(max(0, t - 8), t + 1)]
        print(f"copy {b} crash at step {t}: car y last 9 steps {ys}, v {float(hist[-1][1][b]):.1f}; obstacles (dx, y) {[(round(float(d),1), round(float(y),2)) for d, y in zip(dx[keep], oy[keep])]}; action {[round(float(v),2) for v in a[0][b]]}")
    alive &= ~(st.done if st.done.dim() == 1 else st.done.any(1))
    if not alive.any(): break
