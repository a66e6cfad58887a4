"""Speed goal of issue 5: at B = 1024, >= 300x highway-env's env steps per second (slow)."""

from __future__ import annotations

import time

import pytest
import torch

from smarl.envs.highway import HighwayConfig, HighwayEnv
from smarl.envs.highway_reference import highway_env_steps_per_s


@pytest.mark.slow
def test_batched_highway_is_300x_highway_env_at_1024_copies() -> None:
    pytest.importorskip("highway_env")
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # like highway-env: one core (and no OpenMP contention)
    try:
        batch, steps = 1024, 50
        env = HighwayEnv(HighwayConfig(name="highway_hard", obstacle_offset=0.65), batch)
        env.reset(seed=0)
        generator = torch.Generator().manual_seed(0)
        actions = [torch.rand(batch, 2, generator=generator) * 2 - 1 for _ in range(2)]
        for _ in range(5):
            env.step(actions)
        start = time.perf_counter()
        for _ in range(steps):
            env.step(actions)
        ours = batch * steps / (time.perf_counter() - start)
    finally:
        torch.set_num_threads(threads)
    reference = highway_env_steps_per_s("highway_hard", 1, 200, 0)
    assert ours >= 300.0 * reference, f"{ours:.0f} vs highway-env {reference:.1f} steps/s"
