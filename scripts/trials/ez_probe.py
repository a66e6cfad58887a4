"""Passes per episode of a trained one-car policy under ez-greedy options (Dabney et al. 2021):
with prob eps per step (outside an option) a uniform random action is held for n ~ zeta(mu) steps."""
import sys, math, torch
from smarl.config import typed_config
from smarl.evaluate import find_checkpoint
from smarl.runner import make_algo, make_env

def run(env, algo, eps, mu, seed, copies, max_len=40):
    n = env.n_agents
    obs = env.reset(seed=seed)
    g = torch.Generator().manual_seed(seed)
    active = torch.ones(copies, dtype=torch.bool); crashed = torch.zeros(copies, dtype=torch.bool)
    passes = torch.zeros(copies); ret = torch.zeros(copies)
    left = torch.zeros(copies, dtype=torch.long); held = torch.zeros(copies, 2)
    # zeta(mu) over 1..max_len
    ks = torch.arange(1, max_len + 1, dtype=torch.float); pk = ks.pow(-mu); pk /= pk.sum()
    for t in range(env.cfg.episode_length):
        s = env.state; dx0 = s.x[:, n:] - s.x[:, :1]
        with torch.no_grad():
            a = algo.act(obs, explore=False)[0]
        start = (left == 0) & (torch.rand(copies, generator=g) < eps)
        if start.any():
            left[start] = torch.multinomial(pk, int(start.sum()), replacement=True, generator=g) + 1
            held[start] = torch.rand(int(start.sum()), 2, generator=g) * 2 - 1
        use = left > 0
        a = torch.where(use[:, None], held, a); left = (left - 1).clamp(min=0)
        step = env.step([a]); s = env.state
        done = step.terminated[:, 0] | step.truncated | step.info["crashed"][:, 0]
        dx1 = s.x[:, n:] - s.x[:, :1]
        ok = active & ~done
        passes += torch.where(ok, ((dx0 > 0) & (dx1 <= 0)).sum(1).float(), torch.zeros(copies))
        ret += torch.where(active, step.reward[:, 0], torch.zeros(copies))
        crashed |= active & step.info["crashed"][:, 0]; active &= ~done
        obs = step.obs
        if not active.any(): break
    return ret.mean().item(), crashed.float().mean().item(), passes.mean().item()

_, state = find_checkpoint(sys.argv[1])
cfg = typed_config(state["config"])
copies = 64
env = make_env(cfg, copies); algo = make_algo(cfg, env); algo.load_state_dict(state["algo"])
for eps, mu in [(0, 2), (0.01, 2), (0.03, 2), (0.1, 2), (0.03, 1.5), (0.1, 1.5), (0.3, 2)]:
    r, c, p = run(env, algo, eps, mu, 0, copies)
    print(f"eps {eps} mu {mu}: return {r:.1f} crash {c:.2f} passes/ep {p:.2f}", flush=True)
