"""Approximate policy iteration by simulator rollouts (a probe, not a learner): from the trained
actor pi, every K steps each copy tries 9 constant actions (throttle, steer in {-1, 0, 1}) held
for K steps and then pi for H steps, from copies of its state with the same random numbers, and
executes the best if it beats pi's own K steps by MARGIN. The executed trajectory is the rollout
policy's (one improvement step over pi); its (obs, action) pairs are distilled into the actor,
and the loop repeats.

usage: python rollout_pi.py RUN_DIR ITERATIONS"""
import sys
import torch
torch.set_num_threads(1)
from smarl.config import typed_config
from smarl.evaluate import find_checkpoint
from smarl.runner import make_algo, make_env

_, state = find_checkpoint(sys.argv[1])
iterations = int(sys.argv[2])
DISTIL = int(sys.argv[3]) if len(sys.argv) > 3 else 2000
cfg = typed_config(state["config"])
B, K, H, GAMMA, MARGIN = 128, 8, 40, 0.99, 0.5
env = make_env(cfg, B)
algo = make_algo(cfg, env)
algo.load_state_dict(state["algo"])
actor = algo.actors[0]
grid = torch.tensor([[a, s] for a in (-1.0, 0.0, 1.0) for s in (-1.0, 0.0, 1.0)])


def pi(obs):
    with torch.no_grad():
        return actor(obs[0])


def snapshot():
    return {"generator": env.generator.get_state(), "highway": vars(env.state.clone())}


def branch(snap, held):
    """Return of `held` ([B, 2] or None = pi) for K steps, then pi for H steps; the branches
    share one random stream that is not the real episode's (no foresight of future spawns)."""
    env.load_state_dict(snap)
    env.generator.manual_seed(int(snap["highway"]["t"][0]) + 7)
    obs = env.observe()
    ret, alive = torch.zeros(B), torch.ones(B, dtype=torch.bool)
    for t in range(K + H):
        a = held if (held is not None and t < K) else pi(obs)
        st = env.step([a])
        ret += alive * GAMMA**t * st.reward[:, 0]
        alive &= ~(st.terminated.any(1) | st.truncated)
        obs = st.obs
    return ret


def evaluate(episodes_seed):
    obs = env.reset(seed=episodes_seed)
    ret, alive, crash = torch.zeros(B), torch.ones(B, dtype=torch.bool), torch.zeros(B, dtype=torch.bool)
    speed = []
    for t in range(240):
        st = env.step([pi(obs)])
        ret += alive * st.reward[:, 0]
        crash |= alive & st.info["crashed"][:, 0]
        speed.append(env.state.speed[:, 0][alive].mean())
        alive &= ~(st.terminated.any(1) | st.truncated)
        obs = st.obs
    return ret.mean().item(), crash.float().mean().item(), torch.stack(speed).nanmean().item()



# one rollout-policy episode per seed, its choices recorded as classes (9 = keep pi's action)
def collect(seed):
    obs = env.reset(seed=seed)
    ret, alive = torch.zeros(B), torch.ones(B, dtype=torch.bool)
    crash = torch.zeros(B, dtype=torch.bool)
    data_o, data_c = [], []
    for t0 in range(0, 240, K):
        snap = snapshot()
        base = branch(snap, None)
        gains = torch.stack([branch(snap, g.expand(B, 2).clone()) for g in grid]) - base
        best_gain, best = gains.max(0)
        use = best_gain > MARGIN
        cls = torch.where(use, best, torch.full_like(best, 9))
        env.load_state_dict(snap)
        obs = env.observe()
        for t in range(K):
            a = torch.where(use[:, None], grid[best], pi(obs))
            data_o.append(obs[0][alive]); data_c.append(cls[alive])
            st = env.step([a])
            ret += alive * st.reward[:, 0]
            crash |= alive & st.info["crashed"][:, 0]
            alive &= ~(st.terminated.any(1) | st.truncated)
            obs = st.obs
    print(f"  rollout policy (seed {seed}): return {ret.mean():.1f}, crash {crash.float().mean():.2f}", flush=True)
    return torch.cat(data_o), torch.cat(data_c)

sets = [collect(s) for s in range(int(sys.argv[2]))]
o = torch.cat([d[0] for d in sets]); c = torch.cat([d[1] for d in sets])
clf = torch.nn.Sequential(torch.nn.Linear(o.shape[1], 256), torch.nn.ReLU(), torch.nn.Linear(256, 256), torch.nn.ReLU(), torch.nn.Linear(256, 10))
opt = torch.optim.Adam(clf.parameters(), lr=1e-3)
for step in range(DISTIL):
    idx = torch.randint(len(o), (512,))
    loss = torch.nn.functional.cross_entropy(clf(o[idx]), c[idx])
    opt.zero_grad(); loss.backward(); opt.step()
with torch.no_grad():
    acc = (clf(o).argmax(1) == c).float().mean().item()
print(f"classifier on {len(o)} pairs: loss {loss.item():.3f}, train accuracy {acc:.3f}")

def hybrid(obs):
    with torch.no_grad():
        k = clf(obs[0]).argmax(1)
        return torch.where((k < 9)[:, None], grid[k.clamp(max=8)], actor(obs[0]))

for seed in (1000, 1001):
    obs = env.reset(seed=seed)
    ret, alive, crash = torch.zeros(B), torch.ones(B, dtype=torch.bool), torch.zeros(B, dtype=torch.bool)
    for t in range(240):
        st = env.step([hybrid(obs)])
        ret += alive * st.reward[:, 0]
        crash |= alive & st.info["crashed"][:, 0]
        alive &= ~(st.terminated.any(1) | st.truncated)
        obs = st.obs
    print(f"classifier policy, seed {seed}: return {ret.mean():.1f}, crash {crash.float().mean():.2f}")
