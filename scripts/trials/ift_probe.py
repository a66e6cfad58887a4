import sys, torch
from smarl.config import typed_config
from smarl.evaluate import find_checkpoint
from smarl.runner import make_algo, make_env
from smarl.buffer import ReplayBuffer
from smarl.implicit import implicit_slopes
_, state = find_checkpoint(sys.argv[1]); cfg = typed_config(state["config"])
env = make_env(cfg, 1); algo = make_algo(cfg, env); algo.load_state_dict(state["algo"])
buf = ReplayBuffer(env.spec, int(cfg.buffer_size), "cpu"); buf.load_state_dict(state["buffer"])
batch = buf.gather(torch.arange(len(buf) - 512, len(buf)))
live, _ = algo.live_actions(batch)
ctx = algo.update_context(batch, live)
pol = algo.response_cascade(batch, 0, live[0], ctx[0])
at = algo.with_action(ctx[0], {0: live[0], **pol})
joint = torch.cat([a.detach() for a in at], 1)
q = lambda a: algo.critic_values(algo.critic, batch.obs, a.expand(algo.n, -1, -1))
levels = [lv for lv in algo.hierarchy.by_level if lv[0] in algo.hierarchy.followers[0]]
slopes, ok = implicit_slopes(q, joint, algo.action_slices, 0, levels)
from smarl.implicit import stationarity_rows
rows = stationarity_rows(q, joint, {j: algo.action_slices[j] for j in levels[0]})
print("ok", ok.float().mean().item())
for j, sl in slopes.items():
    v = sl[ok][:, 0, 0]
    print(f"follower {j}: IFT slope median {v.median():.3f} q10 {v.quantile(.1):.3f} q90 {v.quantile(.9):.3f} max|.| {v.abs().max():.1f}")
# policy slope by autograd through the actor
a0 = live[0].detach().requires_grad_(True)
pol2 = algo.response_cascade(batch, 0, a0, ctx[0])
for j, a in pol2.items():
    g = torch.autograd.grad(a.sum(), a0, retain_graph=True)[0][:, 0]
    print(f"follower {j}: actor slope median {g.median():.3f}")
H = rows[:, :, [1, 2]]
print("own-action Hessian diag median", H[:, 0, 0].median().item(), H[:, 1, 1].median().item(), "offdiag", H[:, 0, 1].median().item(), "cross to leader", rows[:, 0, 0].median().item())
