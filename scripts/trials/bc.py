"""Behaviour cloning of a hand driver into the preset's actor network: can the actor represent it?"""
import sys
import torch
from smarl.cli import compose
from smarl.runner import make_env
from smarl.envs.highway_drivers import drive
from smarl.nets import Actor

torch.manual_seed(0)
overrides = ["env=highway_easy", "env.n_agents=1"] + sys.argv[2:]
driver = sys.argv[1]  # overtake | laneline
cfg = compose(overrides)
env = make_env(cfg, 256)

def driver_actions(env):
    if driver == "overtake":
        return drive(env, overtake=True)[:, 0]
    import math
    s = env.state; y = s.y[:, 0]; v = s.speed[:, 0].clamp(min=1.0)
    line = torch.where(y < 3.75, torch.full_like(y, 2.5), torch.full_like(y, 5.0))
    lat = (-4.0 * (y - line)).clamp(-3, 3)
    a1 = (torch.atan(lat * env.cfg.wheelbase / (2 * v)) / math.radians(env.cfg.max_steering)).clamp(-1, 1)
    return torch.stack([torch.ones_like(a1), a1], -1)

def collect(policy=None, noise=0.0, episodes=2):
    X, Y = [], []
    for ep in range(episodes):
        obs = env.reset(seed=100 + ep)
        for t in range(240):
            a_star = driver_actions(env)
            X.append(obs[0]); Y.append(a_star)
            if policy is None:
                a = a_star
            else:
                with torch.no_grad():
                    a = policy(obs[0])
            a = (a + noise * torch.randn_like(a)).clamp(-1, 1)
            obs = env.step([a]).obs
    return torch.cat(X), torch.cat(Y)

def evaluate(policy):
    obs = env.reset(seed=7); ret = torch.zeros(256); crashed = torch.zeros(256, dtype=torch.bool)
    active = torch.ones(256, dtype=torch.bool); speed = 0.0
    for t in range(240):
        with torch.no_grad():
            a = policy(obs[0])
        st = env.step([a]); r = st.reward[:, 0]
        ret += torch.where(active, r, torch.zeros_like(r))
        crashed |= active & st.info["crashed"][:, 0]
        speed += float(env.state.speed[:, 0][active].sum()) / 256
        active &= ~(st.terminated[:, 0] | st.truncated)
        obs = st.obs
    return float(ret.mean()), float(crashed.float().mean()), speed / 240

hidden = [128, 128]
actor = Actor(env.spec.obs_dims[0], 2, hidden, "relu") if True else None
opt = torch.optim.Adam(actor.parameters(), lr=1e-3)
X, Y = collect(None, noise=0.1, episodes=3)
for rnd in range(3):  # DAgger rounds
    for it in range(3000):
        idx = torch.randint(len(X), (512,))
        loss = (actor(X[idx]) - Y[idx]).pow(2).mean()
        opt.zero_grad(); loss.backward(); opt.step()
    r, c, v = evaluate(actor)
    print(f"round {rnd}: {len(X)} samples, loss {loss.item():.5f}, BC greedy return {r:.1f} crash {c:.2f} m/s {v:.1f}", flush=True)
    X2, Y2 = collect(actor, noise=0.05, episodes=2)
    X, Y = torch.cat([X, X2]), torch.cat([Y, Y2])
