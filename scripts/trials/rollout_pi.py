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


for it in range(iterations + 1):
    r, c, v = evaluate(1000 + it)
    print(f"iteration {it}: pi greedy return {r:.1f}, crash {c:.2f}, {v:.1f} m/s", flush=True)
    if it == iterations:
        break
    # the rollout policy's own episode, recorded
    obs = env.reset(seed=it)
    ret, alive = torch.zeros(B), torch.ones(B, dtype=torch.bool)
    crash = torch.zeros(B, dtype=torch.bool)
    data_o, data_a, improved = [], [], 0
    for t0 in range(0, 240, K):
        snap = snapshot()
        base = branch(snap, None)
        gains = torch.stack([branch(snap, g.expand(B, 2).clone()) for g in grid]) - base  # [9, B]
        best_gain, best = gains.max(0)
        use = best_gain > MARGIN
        improved += int(use.sum())
        env.load_state_dict(snap)
        obs = env.observe()
        for t in range(K):
            a = torch.where(use[:, None], grid[best], pi(obs))
            data_o.append(obs[0][alive]); data_a.append(a[alive])
            st = env.step([a])
            ret += alive * st.reward[:, 0]
            crash |= alive & st.info["crashed"][:, 0]
            alive &= ~(st.terminated.any(1) | st.truncated)
            obs = st.obs
        if not alive.any():
            break
    print(f"  rollout policy: return {ret.mean():.1f}, crash {crash.float().mean():.2f}, "
          f"improved decisions {improved} of {B * 240 // K}", flush=True)
    # distil the rollout policy's actions into the actor
    o, a = torch.cat(data_o), torch.cat(data_a)
    opt = torch.optim.Adam(actor.parameters(), lr=1e-3)
    for step in range(DISTIL):
        idx = torch.randint(len(o), (512,))
        loss = (actor(o[idx]) - a[idx]).pow(2).mean()
        opt.zero_grad(); loss.backward(); opt.step()
    print(f"  distilled {len(o)} pairs, loss {loss.item():.4f}", flush=True)
