"""Parity: our particle envs in ``reference`` mode reproduce mpe2's simple_tag / simple_push.

Both simulators start from the same states and get the same actions for whole 75-step episodes;
positions, velocities, rewards and observations must agree within 1e-5 at every step. Our env
runs the episodes as ``B`` copies of one batched env (float64), mpe2 as ``B`` separate envs
(float64 internally). Half the episodes start with forced contacts (prey-predator,
agent-obstacle, predator-predator; agent-adversary in keep-away) and the predators chase the
prey, so contact forces and speed caps are exercised; the test asserts that they were.

Action mapping. mpe2's continuous action (``continuous_actions=True``) is 5-D in [0, 1]:
``[noop, left, right, down, up]``; ``SimpleEnv._set_action`` turns it into the force
``u = (a5[2] - a5[1], a5[4] - a5[3]) * sensitivity`` with ``sensitivity = agent.accel``
(simple_tag: 4 for prey, 3 for predators) or 5.0 where accel is unset (simple_push); ``noop``
is ignored. Our 2-D action ``a`` in [-1, 1]^2 gives ``u = a * accel``, so the 5-D action
``a5`` equals our ``a = (a5[2] - a5[1], a5[4] - a5[3])``. Below, every 2-D action is encoded
as a random 5-D action with that difference (random noop, random split between the opposite
directions), sent to mpe2 as float32, and our env gets the difference computed from those very
float32 numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from smarl.envs.particle import KeepAwayConfig, KeepAwayEnv, PredatorPreyConfig, PredatorPreyEnv
from smarl.envs.particle.core import ParticleEnv
from smarl.envs.particle.mpe2_reference import mpe2_scenario

# mpe2 is a dev dependency: without it this test fails rather than skips. The newest installed
# scenario versions (simple_tag_v3 on mpe2 1.1, v4 on 1.2; simple_push_v3 on both) are compared.
simple_tag = mpe2_scenario("simple_tag")
simple_push = mpe2_scenario("simple_push")

EPISODES = 20
STEPS = 75
TOL = 1e-5


GRID = 2.0**-12  # 5-D components on this grid: their float32 differences are exact


def encode_5d(action_2d: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A random 5-D mpe2 action ``[noop, left, right, down, up]`` whose force is ``action_2d``.

    For each axis, ``negative`` is drawn in ``[max(0, -a), min(1, 1 - a)]`` and
    ``positive = negative + a``, so ``positive - negative = a`` with both in [0, 1]. Everything
    is rounded to :data:`GRID` so that mpe2's float32 subtraction is exact and both simulators
    see bit-identical forces (the dynamics amplify even 1e-9 differences during contacts).
    """
    a = np.round(np.clip(action_2d, -1.0, 1.0) / GRID) * GRID
    low, high = np.maximum(0.0, -a), np.minimum(1.0, 1.0 - a)
    negative = np.clip(
        np.round((low + rng.random(a.shape) * (high - low)) / GRID) * GRID, low, high
    )
    positive = negative + a
    noop = rng.random(a.shape[:-1] + (1,))
    five = np.concatenate(
        [noop, negative[..., :1], positive[..., :1], negative[..., 1:], positive[..., 1:]], -1
    )
    return five.astype(np.float32)


def decode_2d(action_5d: np.ndarray) -> np.ndarray:
    """Our 2-D action for an mpe2 5-D one (what ``_set_action`` computes, before accel)."""
    a = action_5d.astype(np.float64)
    return np.stack([a[..., 2] - a[..., 1], a[..., 4] - a[..., 3]], axis=-1)


@dataclass
class Contacts:
    """How often (agent-steps) bodies overlapped, and agents moved at their speed cap."""

    agent_agent: int = 0
    agent_landmark: int = 0
    caught: int = 0  # prey-predator overlaps (keep_away: agent-adversary)
    capped_prey: int = 0  # agent-steps at the speed cap (simple_tag: prey 1.3, predators 1.0)
    capped_predators: int = 0


def overlaps(env: ParticleEnv, contacts: Contacts, n_prey: int) -> None:
    """Count overlapping pairs (distance below the sum of sizes) in the current state."""
    geom = env.geometry()
    n = env.n_agents
    overlap = geom.dist < env.sizes[:n, None] + env.sizes[None, :]
    overlap[:, torch.arange(n), torch.arange(n)] = False
    contacts.agent_agent += int(overlap[:, :, :n].sum()) // 2
    contacts.agent_landmark += int(overlap[:, :, n:].sum())
    contacts.caught += int(overlap[:, :n_prey, n_prey:n].sum())
    at_cap = (env.vel.norm(dim=-1) - env._max_speed[..., 0]).abs() < 1e-9  # [B, n]
    contacts.capped_prey += int(at_cap[:, :n_prey].sum())
    contacts.capped_predators += int(at_cap[:, n_prey:].sum())


def place_near(anchor: torch.Tensor, distance: float, gen: torch.Generator) -> torch.Tensor:
    """A point at ``distance`` from ``anchor`` in a random direction."""
    angle = torch.rand((), generator=gen, dtype=torch.float64) * 2 * torch.pi
    return anchor + distance * torch.stack([angle.cos(), angle.sin()])


def write_mpe2_state(raw, env: ParticleEnv, b: int, to_mpe2: list[int]) -> None:
    """Copy copy ``b`` of our env's state into mpe2's world (agents mapped by name)."""
    n = env.n_agents
    for k in range(n):
        agent = raw.world.agents[to_mpe2[k]]
        agent.state.p_pos = env.pos[b, k].numpy().copy()
        agent.state.p_vel = env.vel[b, k].numpy().copy()
    for j, landmark in enumerate(raw.world.landmarks):
        landmark.state.p_pos = env.pos[b, n + j].numpy().copy()
    if isinstance(env, KeepAwayEnv):  # mpe2 drew its own target: use ours (goal and colour)
        goal = int(env.goal[b])
        for agent in raw.world.agents:
            agent.goal_a = raw.world.landmarks[goal]
            if not agent.adversary:
                agent.color = np.array([0.25, 0.25, 0.25])
                agent.color[goal + 1] += 0.5


def compare_step(raw, env: ParticleEnv, b: int, to_mpe2, obs, rewards, check_state) -> None:
    """Assert that copy ``b`` and mpe2's world agree (state, rewards, observations)."""
    world = raw.world
    for k, name in enumerate(env.spec.names):
        agent = world.agents[to_mpe2[k]]
        expected_obs = raw.scenario.observation(agent, world)
        np.testing.assert_allclose(obs[k][b].numpy(), expected_obs, atol=TOL, rtol=0, err_msg=name)
        if rewards is not None:
            assert abs(float(rewards[b, k]) - rewards_mpe2(raw, agent)) < TOL, name
        if check_state:
            np.testing.assert_allclose(env.pos[b, k].numpy(), agent.state.p_pos, atol=TOL, rtol=0)
            np.testing.assert_allclose(env.vel[b, k].numpy(), agent.state.p_vel, atol=TOL, rtol=0)


def rewards_mpe2(raw, agent) -> float:
    return float(raw.scenario.reward(agent, raw.world))


def chase_actions(env: ParticleEnv, n_prey: int, rng: np.random.Generator) -> np.ndarray:
    """2-D actions ``[B, n, 2]``: random, except predators steer at prey 0 in even copies."""
    actions = rng.uniform(-1.0, 1.0, size=(env.num_envs, env.n_agents, 2))
    to_prey = (env.pos[:, :1] - env.pos[:, n_prey : env.n_agents]).numpy()
    norm = np.linalg.norm(to_prey, axis=-1, keepdims=True) + 1e-9
    actions[::2, n_prey:] = np.clip(to_prey[::2] / norm[::2] + 0.3 * actions[::2, n_prey:], -1, 1)
    return actions


def run_parity(env: ParticleEnv, make_mpe2, to_mpe2: list[int], n_prey: int, seed: int):
    """Run ``env.num_envs`` episodes in both simulators and compare every step."""
    rng = np.random.default_rng(seed)
    mpe2_envs = [make_mpe2() for _ in range(env.num_envs)]
    raws = [e.unwrapped for e in mpe2_envs]
    for b, e in enumerate(mpe2_envs):
        e.reset(seed=seed + b)
    contacts = Contacts()
    obs = env.observe(env.geometry())
    for b, raw in enumerate(raws):
        write_mpe2_state(raw, env, b, to_mpe2)
        compare_step(raw, env, b, to_mpe2, obs, None, check_state=True)
    for t in range(STEPS):
        actions_5d = encode_5d(chase_actions(env, n_prey, rng), rng)  # [B, n, 5] float32
        ours = torch.from_numpy(decode_2d(actions_5d))
        step = env.step(list(ours.unbind(1)))
        last = t == STEPS - 1
        for b, (e, raw) in enumerate(zip(mpe2_envs, raws, strict=True)):
            names = [raw.world.agents[to_mpe2[k]].name for k in range(env.n_agents)]
            _, rew, _, trunc, _ = e.step({names[k]: actions_5d[b, k] for k in range(env.n_agents)})
            # after the last step our copy has been reset: compare state via next_obs only
            compare_step(raw, env, b, to_mpe2, step.next_obs, step.reward, check_state=not last)
            for k in range(env.n_agents):  # the public (float32) API agrees too
                assert abs(rew[names[k]] - float(step.reward[b, k])) < TOL
            assert all(trunc.values()) == bool(step.truncated[b]) == last
        if not last:
            overlaps(env, contacts, n_prey)
    return contacts


def force_contacts(env: ParticleEnv, n_prey: int, seed: int) -> None:
    """Random starts with random velocities; in even copies, bodies start overlapping."""
    env.reset(seed=seed)
    gen = torch.Generator().manual_seed(seed)
    pos, n = env.pos.clone(), env.n_agents
    landmarks = pos[:, n:]
    for b in range(0, env.num_envs, 2):
        pos[b, n_prey] = place_near(pos[b, 0], 0.09, gen)  # first predator touches the prey
        if n > 2:  # agent inside a landmark's reach, another agent touching it
            pos[b, n - 1] = place_near(landmarks[b, 0], 0.22, gen)
            pos[b, n - 2] = place_near(pos[b, n - 1], 0.12, gen)
    vel = (torch.rand(env.vel.shape, generator=gen, dtype=torch.float64) - 0.5) * 1.0
    kwargs = {"goal": env.goal} if isinstance(env, KeepAwayEnv) else {}
    env.set_state(pos[:, :n], landmarks, vel, **kwargs)


def test_predator_prey_matches_mpe2_simple_tag() -> None:
    cfg = PredatorPreyConfig(reference=True, dtype="float64", episode_length=STEPS)
    env = PredatorPreyEnv(cfg, num_envs=EPISODES)
    force_contacts(env, n_prey=1, seed=11)
    # ours: prey_0, predator_0..2; mpe2's world.agents: adversary_0..2, agent_0
    to_mpe2 = [3, 0, 1, 2]
    contacts = run_parity(
        env,
        lambda: simple_tag.parallel_env(max_cycles=STEPS, continuous_actions=True),
        to_mpe2,
        n_prey=1,
        seed=11,
    )
    assert contacts.caught > 20, contacts
    assert contacts.agent_landmark > 20, contacts
    assert contacts.agent_agent > contacts.caught, contacts  # predator-predator contacts too
    assert contacts.capped_prey > 0 and contacts.capped_predators > 0, contacts  # speed caps


def test_keep_away_matches_mpe2_simple_push() -> None:
    cfg = KeepAwayConfig(num_adversaries=1, reference=True, dtype="float64", episode_length=STEPS)
    env = KeepAwayEnv(cfg, num_envs=EPISODES)
    force_contacts(env, n_prey=1, seed=5)
    # ours: agent, adversary_0; mpe2's world.agents: adversary_0, agent_0
    contacts = run_parity(
        env,
        lambda: simple_push.parallel_env(max_cycles=STEPS, continuous_actions=True),
        to_mpe2=[1, 0],
        n_prey=1,
        seed=5,
    )
    assert contacts.caught > 20, contacts  # the agent and the adversary pushed each other
