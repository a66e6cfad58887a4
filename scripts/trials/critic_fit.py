"""Policy evaluation to convergence: from a run's final checkpoint, the actors frozen, N critic
updates on its own replay; Q(mu) on greedy states, and the fitted checkpoint for gap_probe.py.

usage: python critic_fit.py RUN_DIR OUT_DIR UPDATES [TAU]"""
import json, shutil, sys, time
from dataclasses import replace
from pathlib import Path
import torch
torch.set_num_threads(1)
from smarl.buffer import ReplayBuffer
from smarl.config import typed_config
from smarl.evaluate import find_checkpoint
from smarl.nets import polyak_update_
from smarl.runner import make_algo, make_env

path, state = find_checkpoint(sys.argv[1])
out, updates = Path(sys.argv[2]), int(sys.argv[3])
tau = float(sys.argv[4]) if len(sys.argv) > 4 else None
cfg = typed_config(state["config"])
torch.manual_seed(0)
env = make_env(cfg, 128)
algo = make_algo(cfg, env)
algo.load_state_dict(state["algo"])
buf = ReplayBuffer(env.spec, int(cfg.buffer_size), "cpu")
buf.load_state_dict(state["buffer"])
tau = cfg.algo.tau if tau is None else tau
# greedy states for a Q(mu) readout
obs = env.reset(seed=0)
probe = []
for t in range(120):
    with torch.no_grad():
        a = algo.act(obs, explore=False)
    if t >= 40 and t % 20 == 0:
        probe.append((obs[0].clone(), a[0].clone()))
    obs = env.step(a).obs
po = torch.cat([p[0] for p in probe]); pa = torch.cat([p[1] for p in probe])


def q_probe():
    with torch.no_grad():
        return algo.critic_values(algo.critic, algo.normalise_obs([po]), algo.joint_actions([[pa]]))[0].mean().item()


start = time.time()
print(f"{len(buf)} rows, tau {tau}; Q(mu) on greedy states at 0: {q_probe():.2f}")
for u in range(1, updates + 1):
    batch = buf.sample(int(cfg.batch_size))
    batch = replace(batch, obs=algo.normalise_obs(batch.obs))
    m = algo.critic_update(batch)
    polyak_update_(algo.target_critic, algo.critic, tau)
    if u % 2000 == 0:
        print(f"  {u}: Q(mu) {q_probe():.2f}, loss {m['critic_loss'].mean():.3f}, q_mean {m['q_mean'].mean():.2f}, {time.time()-start:.0f}s", flush=True)
(out / "checkpoints").mkdir(parents=True, exist_ok=True)
state["algo"] = algo.state_dict()
state.pop("buffer", None)
torch.save(state, out / "checkpoints" / path.name)
meta = json.loads(path.with_suffix(".json").read_text())
data = (out / "checkpoints" / path.name).read_bytes()
meta.update(bytes=len(data), sha256=__import__("hashlib").sha256(data).hexdigest())
(out / "checkpoints" / path.with_suffix(".json").name).write_text(json.dumps(meta, indent=2))
