import sys, torch
from smarl.config import typed_config
from smarl.evaluate import find_checkpoint
from smarl.runner import make_algo, make_env
_, state = find_checkpoint(sys.argv[1]); cfg = typed_config(state["config"])
env = make_env(cfg, 16); algo = make_algo(cfg, env); algo.load_state_dict(state["algo"])
obs = env.reset(seed=0); n = env.n_agents
for t in range(240):
    with torch.no_grad(): a = algo.act(obs, explore=False)
    st = env.step(a); obs = st.obs
    if t in (60, 120, 200):
        s = env.state
        print("t", t)
        for b in range(6):
            dx = s.x[b, n:] - s.x[b, 0]
            keep = dx.abs() < 200
            print("  car y %.2f v %.1f | obstacles (dx, y, v): %s" % (s.y[b, 0], s.speed[b, 0],
                  [(round(float(d),1), round(float(y),2), round(float(v),1)) for d, y, v in zip(dx[keep], s.y[b, n:][keep], s.speed[b, n:][keep])]))
