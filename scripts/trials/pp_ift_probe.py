import sys, torch
from smarl.config import typed_config
from smarl.evaluate import find_checkpoint
from smarl.runner import make_algo, make_env
from smarl.buffer import ReplayBuffer
from smarl.implicit import stationarity_rows, negative_definite
_, state = find_checkpoint(sys.argv[1]); cfg = typed_config(state["config"])
env = make_env(cfg, 1); algo = make_algo(cfg, env); algo.load_state_dict(state["algo"])
buf = ReplayBuffer(env.spec, int(cfg.buffer_size), "cpu"); buf.load_state_dict(state["buffer"])
batch = buf.gather(torch.arange(len(buf) - 1024, len(buf)))
obs = algo.normalise_obs(batch.obs)
live, _ = algo.live_actions(batch._replace(obs=obs) if hasattr(batch, "_replace") else batch)
ctx = algo.update_context(batch, live)
pol = algo.response_cascade(batch, 0, live[0], ctx[0])
at = algo.with_action(ctx[0], {0: live[0], **pol})
joint = torch.cat([a.detach() for a in at], 1)
q = lambda a: algo.critic_values(algo.critic, batch.obs, a.expand(algo.n, -1, -1))
fol = algo.hierarchy.followers[0]
rows, grad = stationarity_rows(q, joint, {j: algo.action_slices[j] for j in fol})
cols = torch.cat([torch.arange(algo.action_slices[j].start, algo.action_slices[j].stop) for j in fol])
H = rows[:, :, cols]
print("joint block ND:", negative_definite(H).float().mean().item())
start = 0
for j in fol:
    w = algo.action_slices[j].stop - algo.action_slices[j].start
    blk = H[:, start:start+w, start:start+w]
    print(f"follower {j} own block ND: {negative_definite(blk).float().mean().item():.3f}; eig median {torch.linalg.eigvalsh(0.5*(blk+blk.transpose(1,2))).median(0).values.tolist()}")
    start += w
print("actions at bound (|a|>0.99):", (joint.abs() > 0.99).float().mean().item())
