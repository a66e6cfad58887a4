"""PettingZoo in both directions: smarl envs as ``ParallelEnv`` (smarl.envs.pettingzoo_api)
and PettingZoo envs inside smarl (the ``pettingzoo`` adapter env)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from pettingzoo.test import parallel_api_test

from smarl.config import ConfigError
from smarl.envs.base import BatchedEnv, EnvSpec, Step
from smarl.envs.pettingzoo_adapter import PettingZooAdapter, PettingZooConfig
from smarl.envs.pettingzoo_api import BatchedEnvParallel, make_parallel_env


@pytest.mark.parametrize("name", ["predator_prey", "keep_away", "market"])
def test_parallel_api(name: str) -> None:
    parallel_api_test(make_parallel_env(name), num_cycles=200)


@pytest.mark.parametrize("name", ["predator_prey", "keep_away"])
def test_rgb_array_render(name: str) -> None:
    env = make_parallel_env(name, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert isinstance(frame, np.ndarray) and frame.dtype == np.uint8 and frame.shape[2] == 3
    # the env's own picture of the state reset made (its entities: tests/test_particle_envs.py)
    np.testing.assert_array_equal(frame, env.env.render(0))
    colours = {tuple(c) for c in frame.reshape(-1, 3)}
    assert len(colours) >= 4  # white, outlines and at least two entity colours


def test_wrapper_reports_what_the_batched_env_computes() -> None:
    env = make_parallel_env("predator_prey", num_predators=2)
    assert env.possible_agents == ["prey_0", "predator_0", "predator_1"]
    obs, infos = env.reset(seed=4)
    assert all(env.observation_space(a).contains(o) for a, o in obs.items())
    direct = env.env.__class__(env.env.cfg, 1)
    direct_obs = direct.reset(seed=4)
    np.testing.assert_allclose(obs["predator_1"], direct_obs[2][0].numpy())
    actions = {a: np.full(2, 0.5, np.float32) for a in env.agents}
    steps = 0
    while env.agents:
        obs, rewards, terms, truncs, _ = env.step(actions)
        step = direct.step([torch.full((1, 2), 0.5)] * 3)
        steps += 1
        for k, agent in enumerate(env.possible_agents):
            assert rewards[agent] == pytest.approx(float(step.reward[0, k]))
            np.testing.assert_allclose(obs[agent], step.next_obs[k][0].numpy())
    assert steps == 75 and all(truncs.values()) and not any(terms.values())
    assert env.state().shape == env.state_space.shape
    with pytest.raises(ValueError, match="reset"):
        env.step(actions)


def test_make_parallel_env_rejects_unknown_settings() -> None:
    with pytest.raises(ValueError, match="num_wolves"):
        make_parallel_env("predator_prey", num_wolves=2)


class RoleSwapEnv(BatchedEnv):
    """Two physical agents that swap roles every step (a position-based hierarchy in
    miniature). Each observation is ``[physical id, role]``; reward = physical id + 10 * role."""

    def __init__(self, num_envs: int = 1) -> None:
        super().__init__(num_envs)
        self.spec = EnvSpec(
            obs_dims=(2, 2),
            act_dims=(1, 1),
            levels=(0, 1),
            episode_length=6,
            role_based=True,
            names=("leader", "follower"),
        )
        self.holder = torch.tensor([[0, 1]])  # physical agent holding each role
        self.t = 0
        self.received: list[list[float]] = []

    def _obs(self) -> list[torch.Tensor]:
        return [torch.tensor([[float(self.holder[0, k]), float(k)]]) for k in range(2)]

    def reset(self, seed: int | None = None) -> list[torch.Tensor]:
        self.holder, self.t = torch.tensor([[0, 1]]), 0
        return self._obs()

    def step(self, actions: list[torch.Tensor]) -> Step:
        self.check_actions(actions)
        # role k's action came from physical agent holder[k]: record by physical agent
        received = [0.0, 0.0]
        for k in range(2):
            received[int(self.holder[0, k])] = float(actions[k][0, 0])
        self.received.append(received)
        reward = torch.tensor([[float(self.holder[0, k]) + 10.0 * k for k in range(2)]])
        next_obs = [torch.tensor([[float(self.holder[0, k]), float(1 - k)]]) for k in range(2)]
        self.holder = self.holder.flip(1)
        self.t += 1
        truncated = torch.tensor([self.t >= self.spec.episode_length])
        return Step(
            obs=self._obs(),
            next_obs=next_obs,
            reward=reward,
            terminated=torch.zeros(1, dtype=torch.bool),
            truncated=truncated,
            next_role=torch.tensor([[1, 0]]),
        )


def test_role_based_env_exposes_physical_agents() -> None:
    inner = RoleSwapEnv()
    env = BatchedEnvParallel(inner)
    assert env.possible_agents == ["agent_0", "agent_1"]
    obs, infos = env.reset()
    assert infos["agent_0"]["role"] == "leader"
    for step_index in range(6):
        obs, rewards, _, _, infos = env.step({"agent_0": np.array([0.0]), "agent_1": [1.0]})
        assert inner.received[-1] == [0.0, 1.0]  # each agent's action reached it
        assert obs["agent_0"][0] == 0.0 and obs["agent_1"][0] == 1.0  # follows the agent
        leader = "agent_0" if step_index % 2 == 0 else "agent_1"
        assert rewards[leader] == pytest.approx(float(leader[-1]))  # earned as leader (role 0)
        if env.agents:
            assert infos[leader]["role"] == "follower"  # roles swapped for the next step
    assert not env.agents


# ------------------------------------------------------------------ the pettingzoo adapter
# mpe2 is a dev dependency (the adapter's reference env): without it these tests fail, not skip.


def simple_tag_adapter(num_envs: int, **settings) -> PettingZooAdapter:
    settings.setdefault("kwargs", {"continuous_actions": True, "max_cycles": 25})
    return PettingZooAdapter(PettingZooConfig(id="mpe2.simple_tag", **settings), num_envs)


def test_adapter_runs_mpe2_simple_tag_with_levels() -> None:
    env = simple_tag_adapter(3, levels=[1, 1, 1, 0], episode_length=4)
    spec = env.spec
    assert spec.names == ("adversary_0", "adversary_1", "adversary_2", "agent_0")
    assert spec.levels == (1, 1, 1, 0) and spec.obs_dims == (16, 16, 16, 14)
    assert spec.act_dims == (5,) * 4
    obs = env.reset(seed=0)
    assert [o.shape for o in obs] == [(3, 16)] * 3 + [(3, 14)]
    for step_index in range(1, 6):
        step = env.step([torch.rand(3, 5) * 2 - 1 for _ in range(4)])
        assert step.reward.shape == (3, 4) and [o.shape for o in step.next_obs] == [
            o.shape for o in obs
        ]
        assert step.truncated.tolist() == [step_index == 4] * 3  # our time limit, then reset
    assert env.t.tolist() == [1, 1, 1]


def test_adapter_rescales_actions_onto_the_box() -> None:
    env = simple_tag_adapter(1)
    low, high = np.zeros(5), np.ones(5)  # mpe2's continuous actions live in [0, 1]^5
    np.testing.assert_allclose(env.to_env_action(0, -np.ones(5)), low)
    np.testing.assert_allclose(env.to_env_action(0, np.ones(5)), high)
    np.testing.assert_allclose(env.to_env_action(0, np.zeros(5)), 0.5 * high)
    env.reset(seed=1)
    world = env.envs[0].unwrapped.world
    for agent in world.agents:
        agent.state.p_pos = np.array([10.0 * (1 + world.agents.index(agent)), 0.0])  # apart
    right = torch.tensor([[-1.0, -1.0, 1.0, -1.0, -1.0]])  # -> [0, 0, 1, 0, 0]: move right
    env.step([right] * 4)
    for agent in world.agents:  # v = accel * dt along +x
        np.testing.assert_allclose(agent.state.p_vel, [agent.accel * 0.1, 0.0], atol=1e-6)


def test_adapter_seed_fixes_the_episodes() -> None:
    first = simple_tag_adapter(2).reset(seed=3)
    again = simple_tag_adapter(2).reset(seed=3)
    other = simple_tag_adapter(2).reset(seed=4)
    assert all(torch.equal(a, b) for a, b in zip(first, again, strict=True))
    assert not torch.equal(first[0], other[0])
    assert not torch.equal(first[0][0], first[0][1])  # copies differ from each other


def test_adapter_needs_box_actions_and_matching_levels() -> None:
    with pytest.raises(ConfigError, match="Box"):
        simple_tag_adapter(1, kwargs={"continuous_actions": False})
    with pytest.raises(ConfigError, match="one entry per agent"):
        simple_tag_adapter(1, levels=[0, 1])
    with pytest.raises(ConfigError, match="cannot import"):
        PettingZooAdapter(PettingZooConfig(id="no_such_module_xyz"), 1)
    # a version the installed mpe2 lacks: the error names the versions it has
    missing = r"simple_tag_v1 is not installed; this mpe2 has mpe2\.simple_tag_v"
    with pytest.raises(ConfigError, match=missing):
        PettingZooAdapter(PettingZooConfig(id="mpe2.simple_tag_v1"), 1)
    with pytest.raises(ConfigError, match="not in PettingZoo's parallel registry"):
        PettingZooAdapter(PettingZooConfig(id="registry:nowhere/nothing-v0"), 1)


def test_adapter_takes_an_explicit_version_and_a_registry_id() -> None:
    import pettingzoo

    from smarl.envs.particle.mpe2_reference import mpe2_scenario

    versioned = mpe2_scenario("simple_tag").__name__  # e.g. mpe2.simple_tag_v4
    explicit = PettingZooAdapter(PettingZooConfig(id=versioned), 1)
    assert explicit.spec.obs_dims == simple_tag_adapter(1).spec.obs_dims
    registry_id = "smarl_test/simple_tag-v0"
    if registry_id not in pettingzoo.parallel_registry:
        pettingzoo.register("parallel", registry_id, entry_point=f"{versioned}:parallel_env")
    registered = PettingZooAdapter(
        PettingZooConfig(id=f"registry:{registry_id}", kwargs={"continuous_actions": True}), 2
    )
    assert registered.spec.act_dims == (5,) * 4
    assert [o.shape for o in registered.reset(seed=0)] == [(2, 16)] * 3 + [(2, 14)]


def test_adapter_composes_from_the_command_line(compose) -> None:
    from smarl.runner import make_env

    cfg = compose(
        [
            "env=pettingzoo",
            "env.id=mpe2.simple_tag",
            "env.kwargs={continuous_actions:true,max_cycles:10}",
            "env.levels=[1,1,1,0]",
            "env.episode_length=10",
            "num_envs=2",
        ]
    )
    env = make_env(cfg, num_envs=2)
    assert isinstance(env, PettingZooAdapter) and env.spec.levels == (1, 1, 1, 0)
