"""Benchmark reference for the highway envs: the ``highway-env`` package (optional dependency).

``smarl-bench env highway_easy --batch B --reference highway-env`` compares our batched
simulation (:mod:`smarl.envs.highway`) with ``highway-env`` in its configuration closest to
SPEC 5.4: 3 lanes, 2 controlled vehicles with continuous actions (``MultiAgentAction`` of
``ContinuousAction``), 3 other vehicles, 36 Hz simulation, 4 Hz policy, 60 s episodes, no
rendering. Differences that remain: highway-env's other vehicles follow IDM/MOBIL driver models
(ours drive straight at constant speed) and its road is a lane network, so per step it does more
work than we do; it is the nearest off-the-shelf simulator, not an identical one.

``highway-env`` (``pip install smarl[bench]``) is imported inside the function, so this module,
and smarl, import without it.
"""

from __future__ import annotations

import time
from typing import Any

from smarl.registry import BENCH_REFERENCES


def highway_env_config(n_agents: int = 2, n_obstacles: int = 3) -> dict[str, Any]:
    """highway-env's ``highway-v0`` config closest to our highway (see the module docstring)."""
    return {
        "lanes_count": 3,
        "vehicles_count": n_obstacles,
        "controlled_vehicles": n_agents,
        "action": {"type": "MultiAgentAction", "action_config": {"type": "ContinuousAction"}},
        "observation": {
            "type": "MultiAgentObservation",
            "observation_config": {"type": "Kinematics"},
        },
        "simulation_frequency": 36,
        "policy_frequency": 4,
        "duration": 60,  # s, i.e. 240 policy steps
        "offscreen_rendering": True,
    }


@BENCH_REFERENCES.register("highway-env")
def highway_env_steps_per_s(env_name: str, batch: int, n_steps: int, seed: int) -> float:
    """Env steps per second of ``batch`` sequential highway-env copies under random actions.

    ``env_name`` is the smarl env being compared (``highway_easy``/``highway_hard``; both map to
    the same highway-env setup, which has no lateral obstacle offset). Each of the ``n_steps``
    rounds steps every copy once, resetting copies whose episode ended, so ``batch * n_steps``
    env steps are timed (construction and the first reset are not). Cost grows linearly in
    ``batch``: highway-env has no batching, so ``batch = 1`` already gives its rate.
    """
    if not env_name.startswith("highway"):
        raise ValueError(f"the highway-env reference compares highway envs, not {env_name!r}")
    try:
        import gymnasium as gym
        import highway_env  # noqa: F401  (registers highway-v0)
    except ImportError as error:
        raise RuntimeError(
            "the highway-env reference needs the optional package: pip install 'smarl[bench]'"
        ) from error
    envs = [gym.make("highway-v0", config=highway_env_config()) for _ in range(batch)]
    for i, env in enumerate(envs):
        env.reset(seed=seed + i)
        env.action_space.seed(seed + i)
    start = time.perf_counter()
    for _ in range(n_steps):
        for env in envs:
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            if terminated or truncated:
                env.reset()
    elapsed = time.perf_counter() - start
    for env in envs:
        env.close()
    return batch * n_steps / elapsed
