"""The highway envs through the generic PettingZoo wrapper (smarl.envs.pettingzoo_api)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from pettingzoo.test import parallel_api_test

from smarl.envs.pettingzoo_api import make_parallel_env


@pytest.mark.parametrize("dynamics", ["author", "bicycle"])
@pytest.mark.parametrize("name", ["highway_easy", "highway_hard"])
def test_parallel_api(name: str, dynamics: str) -> None:
    offset = 0.65 if name == "highway_hard" else 0.0
    env = make_parallel_env(name, obstacle_offset=offset, dynamics=dynamics)
    parallel_api_test(env, num_cycles=300)


@pytest.mark.parametrize("dynamics", ["author", "bicycle"])
def test_physical_agents_keep_their_identity_through_an_overtake(dynamics: str) -> None:
    """PettingZoo agents are physical vehicles: after vehicle 0 overtakes, agent_0's
    observation is still vehicle 0's and its role label changes to the leader."""
    env = make_parallel_env(
        "highway_easy", render_mode="rgb_array", n_obstacles=0, dynamics=dynamics
    )
    env.reset(seed=0)
    highway = env.env
    highway.set_state(
        x=torch.tensor([[3.0, 0.0]]),
        y=torch.tensor([[6.25, 1.25]]),
        heading=0.0,
        speed=torch.tensor([[5.0, 20.0]]),
        acceleration=0.0,
        steering=0.0,
    )  # vehicle 0 leads (role 0 = agent_0, as at reset), vehicle 1 is faster
    obs, _, _, _, infos = env.step({"agent_0": np.zeros(2), "agent_1": np.zeros(2)})
    assert highway.vehicle_of_role.tolist() == [[1, 0]]
    progress = 2  # own x / (max_speed * 60 s)
    for agent, vehicle in (("agent_0", 0), ("agent_1", 1)):
        assert obs[agent][progress] * 1200.0 == pytest.approx(
            highway.state.x[0, vehicle].item(), abs=1e-3
        )
    assert infos["agent_0"]["role"] == "follower_1" and infos["agent_1"]["role"] == "leader"
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3
