"""Benchmark reference: how fast mpe2 itself steps the scenarios our particle envs batch.

``smarl-bench env predator_prey --batch B --reference mpe2`` calls :func:`mpe2_steps_per_s`.
mpe2 is an optional dependency (``pip install smarl[bench]``), imported only when timing.
"""

from __future__ import annotations

import time
from types import ModuleType
from typing import Any

import numpy as np

from smarl.envs.versioned import import_env_module
from smarl.registry import BENCH_REFERENCES

EPISODE_LENGTH = 75  # as our envs (SPEC 5.2, 5.3)


def mpe2_scenario(base: str) -> ModuleType:
    """The newest installed version of mpe2's scenario module ``base`` (``simple_tag`` ->
    ``mpe2.simple_tag_v4`` on mpe2 1.2, ``simple_tag_v3`` on 1.1): the physics, rewards and
    observations our parity test checks are the same in both (docs/particle.md)."""
    return import_env_module(f"mpe2.{base}")


def make_mpe2_env(env_name: str) -> Any:
    """mpe2's parallel env for one of our particle envs, with continuous actions.

    ``predator_prey`` -> ``simple_tag`` (1 prey, 3 predators, 2 obstacles, our defaults);
    ``keep_away`` -> ``simple_push`` (mpe2 fixes it at 1 adversary and 2 landmarks, while
    our default has 2 adversaries).
    """
    if env_name == "predator_prey":
        return mpe2_scenario("simple_tag").parallel_env(
            num_good=1,
            num_adversaries=3,
            num_obstacles=2,
            max_cycles=EPISODE_LENGTH,
            continuous_actions=True,
        )
    if env_name == "keep_away":
        return mpe2_scenario("simple_push").parallel_env(
            max_cycles=EPISODE_LENGTH, continuous_actions=True
        )
    raise ValueError(f"mpe2 reference: no mpe2 scenario for env {env_name!r}")


@BENCH_REFERENCES.register("mpe2")
def mpe2_steps_per_s(env_name: str, batch: int, n_steps: int, seed: int) -> float:
    """Env steps per second of ``batch`` sequential mpe2 copies under uniform random actions.

    Every copy counts: the result is ``batch * n_steps / seconds``. Copies that finish an
    episode are reset (inside the timing, as our envs reset inside ``step``).
    """
    envs = [make_mpe2_env(env_name) for _ in range(batch)]
    for i, env in enumerate(envs):
        env.reset(seed=seed + i)
    agents = list(envs[0].possible_agents)
    act_dim = envs[0].action_space(agents[0]).shape[0]
    rng = np.random.default_rng(seed)
    start = time.perf_counter()
    for _ in range(n_steps):
        actions = rng.random((batch, len(agents), act_dim), dtype=np.float32)
        for env, action in zip(envs, actions, strict=True):
            env.step({agent: action[k] for k, agent in enumerate(agents)})
            if not env.agents:
                env.reset()
    return batch * n_steps / (time.perf_counter() - start)
