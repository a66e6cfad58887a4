import sys, torch, smarl.implicit as imp, smarl.algos.smarl as sm
from smarl.cli import compose
from smarl.runner import train
stats = []
orig = imp.implicit_slopes
def wrapped(*a, **k):
    slopes, ok = orig(*a, **k)
    v = torch.cat([s[:, :, 0].flatten() for s in slopes.values()])
    stats.append((v.median().item(), v.abs().max().item(), (v > 0).float().mean().item(), ok.float().mean().item()))
    return slopes, ok
sm.implicit_slopes = wrapped
cfg = compose(["+experiment=stackelberg_exact", "env.levels=[0,1,1]", "seed=0", "progress=false", "eval_interval=0",
               "algo.model.critic_head=mlp", "algo.model.actor_head=mlp", "algo.follower_response=implicit", "total_steps=6000", "checkpoint_interval=0"])
import tempfile
train(cfg, tempfile.mkdtemp())
n = len(stats)
for i in list(range(0, min(n, 40), 4)) + list(range(40, n, max(1, n // 15))):
    print(i, [round(x, 3) for x in stats[i]])
