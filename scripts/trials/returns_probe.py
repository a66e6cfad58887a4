"""Discounted return-to-go of every replay row (64 copies interleaved), per 20k rows: how many
rows have G above the following policy's value (-68)."""
import sys, torch
torch.set_num_threads(1)
from smarl.config import typed_config
from smarl.evaluate import find_checkpoint
from smarl.runner import make_env
from smarl.buffer import ReplayBuffer
_, state = find_checkpoint(sys.argv[1]); cfg = typed_config(state["config"])
env = make_env(cfg, 1)
buf = ReplayBuffer(env.spec, int(cfg.buffer_size), "cpu"); buf.load_state_dict(state["buffer"])
n = len(buf); b = buf.gather(torch.arange(n)); C = int(cfg.num_envs)
r = b.reward[:, 0].view(-1, C); term = b.done[:, 0].view(-1, C)
# episode ends: terminated or truncated; truncation is not stored as done -> use the time feature
x_time = b.obs[0][:, 2].view(-1, C); nxt = b.next_obs[0][:, 2].view(-1, C)
end = (term > 0) | (nxt < x_time - 0.05)  # reset: position (time proxy) jumps back
G = torch.zeros_like(r); g = torch.zeros(C)
for t in range(r.shape[0] - 1, -1, -1):
    g = torch.where(end[t], torch.zeros(C), g)
    g = r[t] + 0.99 * g * (term[t] == 0)
    G[t] = g
G = G.flatten(); speed = b.obs[0][:, 4] * 20
for s in range(0, n, 20000):
    sl = slice(s, min(n, s + 20000)); Gs = G[sl]
    print(f"rows {s//1000:3d}k: G mean {Gs.mean():7.1f}; G > -40: {(Gs > -40).float().mean():.3f}, > -20: {(Gs > -20).float().mean():.3f}; speed {speed[sl].mean():.1f}; crashes {int(term.flatten()[sl].sum())}")
