"""Passes in the replay data over training: an observed obstacle's dx going from > 0 to <= 0
(within 10 m) on a row that does not end in a crash; per 10k env steps."""
import sys, torch
from smarl.config import typed_config
from smarl.evaluate import find_checkpoint
from smarl.runner import make_env
from smarl.buffer import ReplayBuffer
_, state = find_checkpoint(sys.argv[1]); cfg = typed_config(state["config"])
env = make_env(cfg, 1)
buf = ReplayBuffer(env.spec, int(cfg.buffer_size), "cpu"); buf.load_state_dict(state["buffer"])
n = len(buf); b = buf.gather(torch.arange(n))
o, o2, done = b.obs[0], b.next_obs[0], b.done[:, 0]
k = int(cfg.env.n_observed_obstacles)
dx = o[:, 6:6 + 4 * k:4]; dx2 = o2[:, 6:6 + 4 * k:4]
passed = ((dx > 0) & (dx2 <= 0) & (dx < 0.1)).any(1) & (done == 0)
speed = o[:, 4] * 20
rows_per_chunk = 10000  # rows are env steps (one role)
for start in range(0, n, 20000):
    sl = slice(start, min(n, start + 20000))
    print(f"rows {start//1000}k-{sl.stop//1000}k: passes {int(passed[sl].sum())}, crashes {int(done[sl].sum())}, mean speed {speed[sl].mean():.1f}")
