"""Action gap at the greedy policy's states: the true value of deviating from mu for k steps
(then following mu), by rollouts from copies of the same state with the same random numbers,
against the critic's Q(s, a_dev) - Q(s, mu(s)) for one step.

usage: python gap_probe.py RUN_DIR [T0 ...]"""
import sys
import torch
torch.set_num_threads(1)
from smarl.config import typed_config
from smarl.evaluate import find_checkpoint
from smarl.runner import make_algo, make_env

_, state = find_checkpoint(sys.argv[1])
cfg = typed_config(state["config"])
starts = [int(t) for t in sys.argv[2:]] or [60, 120]
B, H, GAMMA = 128, 120, 0.99
env = make_env(cfg, B)
algo = make_algo(cfg, env)
algo.load_state_dict(state["algo"])
n = env.n_agents
lane_width = env.cfg.lane_width


def greedy(obs):
    with torch.no_grad():
        return algo.act(obs, explore=False)


def bootstrapped(snapshot, deviation, k):
    """k steps of `deviation` (rewards), then the critic's Q(s_k, mu(s_k)) (0 after a crash)."""
    env.load_state_dict(snapshot)
    obs = env.observe()
    ret = torch.zeros(B)
    alive = torch.ones(B, dtype=torch.bool)
    for t in range(k):
        a = greedy(obs)
        dim, value = deviation
        a[0][:, dim] = value
        st = env.step(a)
        ret += alive * GAMMA**t * st.reward[:, 0]
        alive &= ~(st.terminated.any(1) | st.truncated)
        obs = st.next_obs
    with torch.no_grad():
        a = greedy(obs)
        q = algo.critic_values(algo.critic, algo.normalise_obs(obs), algo.joint_actions([a]))[0]
    return ret + alive * GAMMA**k * q.view(-1)


def rollout(snapshot, deviation, k):
    """Discounted return of role 0 over H steps: `deviation` for k steps, then mu."""
    env.load_state_dict(snapshot)
    obs = env.observe()
    ret = torch.zeros(B)
    alive = torch.ones(B, dtype=torch.bool)
    crashed_any = torch.zeros(B, dtype=torch.bool)
    for t in range(H):
        a = greedy(obs)
        if t < k and deviation is not None:
            dim, value = deviation
            a[0][:, dim] = value
        st = env.step(a)
        ret += alive * GAMMA**t * st.reward[:, 0]
        crashed_any |= alive & st.info["crashed"][:, 0]
        alive &= ~(st.terminated.any(1) | st.truncated)
        obs = st.obs
    return ret, crashed_any


obs = env.reset(seed=0)
t = 0
deviations = {
    "throttle +1": (0, 1.0),
    "brake -1": (0, -1.0),
    "steer +1": (1, 1.0),
    "steer -1": (1, -1.0),
}
for t0 in starts:
    while t < t0:
        st = env.step(greedy(obs))
        obs = st.obs
        t += 1
    snapshot = {"generator": env.generator.get_state(), "highway": vars(env.state.clone())}
    s = env.state
    own_lane = (s.y[:, 0] / lane_width).floor()
    dx = s.x[:, n:] - s.x[:, :1]
    same_lane = ((s.y[:, n:] / lane_width).floor() == own_lane[:, None]) & s.active
    ahead = torch.where(same_lane & (dx > 0), dx, torch.full_like(dx, 999.0)).min(1).values
    free = ahead > 40
    speed = s.speed[:, 0]
    base, base_crash = rollout(snapshot, None, 0)
    print(f"\n== t0={t0}: speed {speed.mean():.1f} m/s, own lane free > 40 m in {int(free.sum())}/{B}, "
          f"V(mu) by rollout {base.mean():.2f} (crash {base_crash.float().mean():.2f})")
    obs0 = [o.clone() for o in env.observe()] if False else None
    env.load_state_dict(snapshot)
    o = env.observe()
    with torch.no_grad():
        a_mu = greedy(o)
        x = algo.normalise_obs(o)
        q_mu = algo.critic_values(algo.critic, x, algo.joint_actions([a_mu]))[0]
    print(f"   critic Q(mu) {q_mu.mean():.2f}")
    for name, dev in deviations.items():
        a_dev = [a.clone() for a in a_mu]
        a_dev[0][:, dev[0]] = dev[1]
        with torch.no_grad():
            q_dev = algo.critic_values(algo.critic, x, algo.joint_actions([a_dev]))[0]
        dq = (q_dev - q_mu).view(-1)
        line = f"   {name:12s} critic dQ {dq.mean():+.3f}; k-step then critic, gain:"
        for k in (1, 3, 8, 20):
            est = bootstrapped(snapshot, dev, k) - bootstrapped(snapshot, (0, float('nan')), 0)
            line += f" k={k}: {est.mean():+.3f}"
        line += ";  true gain"
        for k in (1, 3, 8, 20):
            ret, crash = rollout(snapshot, dev, k)
            gain = ret - base
            line += f"  k={k}: {gain.mean():+.3f} (crash {crash.float().mean():.2f})"
        print(line)
    env.load_state_dict(snapshot)
    obs = env.observe()
