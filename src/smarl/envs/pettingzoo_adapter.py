"""``pettingzoo``: bring your own env. Runs any PettingZoo ``ParallelEnv`` with continuous
(``Box``) actions inside smarl, with the hierarchy levels given in the config:

    smarl-run env=pettingzoo env.id=mpe2.simple_tag \
        'env.kwargs={continuous_actions:true,max_cycles:25}' env.levels=[1,1,1,0]

``env.id`` names one of
* a module with a ``parallel_env(**kwargs)`` factory (PettingZoo's convention), versioned
  (``mpe2.simple_tag_v4``) or not (``mpe2.simple_tag``: the newest version installed, see
  :mod:`smarl.envs.versioned`);
* ``package.module:factory``, any callable returning a ``ParallelEnv``;
* an id of PettingZoo's registry (``pettingzoo.make("parallel", id)``, PettingZoo >= 1.28),
  written ``registry:<id>``, e.g. ``registry:butterfly/pistonball-v6``.
 Roles are the env's
``possible_agents`` in order; ``env.levels`` (and optionally ``env.teams``) give one entry per
agent, ``[]`` meaning all on level 0 (MADDPG's flat setting).

Trade-off: the ``B`` copies are a Python list of independent ``ParallelEnv`` objects stepped one
after another, with numpy <-> torch conversion on every step. That is as correct as the wrapped
env and needs no porting, but it is not vectorised: steps per second grow at best linearly with
the CPU time spent, typically orders of magnitude slower than a native batched env (compare
``predator_prey`` with ``env.id=mpe2.simple_tag``). Use it to try a task; port the task to a
:class:`~smarl.envs.base.BatchedEnv` for long runs.

Details: actions in ``[-1, 1]`` are clipped and mapped affinely onto each agent's ``Box`` bounds;
observations are flattened to float32. A copy's episode ends when the env terminates or
truncates any agent, when it has no agents left, or after ``episode_length`` steps (our time
limit, which should not exceed the env's own, e.g. mpe2's ``max_cycles``); it is then reset with
a seed drawn from :attr:`generator`, so a seed fixes all episodes. ``terminated`` is reported
when any agent terminated, otherwise ``truncated``. An agent that left early (some PettingZoo
envs remove agents) keeps its last observation and gets reward 0 until the episode ends.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from torch import Tensor

from smarl.config import ConfigError, EnvConfig
from smarl.envs.base import BatchedEnv, EnvSpec, Step
from smarl.envs.versioned import import_env_module
from smarl.registry import ENVS

SEED_RANGE = 2**31 - 1
REGISTRY_PREFIX = "registry:"


@dataclass
class PettingZooConfig(EnvConfig):
    name: str = "pettingzoo"
    id: str = "mpe2.simple_tag"  # module with parallel_env(), "module:factory" or "registry:<id>"
    kwargs: dict[str, Any] = field(default_factory=lambda: {"continuous_actions": True})
    levels: list[int] = field(default_factory=list)  # per agent (possible_agents order); [] = 0
    teams: list[int] = field(default_factory=list)  # per agent; [] = every agent alone
    episode_length: int = 25  # our time limit (<= the env's own, e.g. mpe2's max_cycles)


def resolve_factory(env_id: str) -> Any:
    """The ``ParallelEnv`` factory that ``env_id`` names (see the module docstring)."""
    if env_id.startswith(REGISTRY_PREFIX):
        return _registry_factory(env_id)
    module_name, _, attr = env_id.partition(":")
    try:
        module = import_env_module(module_name)
    except ImportError as err:
        raise ConfigError(f"env.id={env_id!r}: cannot import {module_name!r} ({err})") from err
    attr = attr or "parallel_env"
    if not hasattr(module, attr):
        raise ConfigError(f"env.id={env_id!r}: module {module.__name__!r} has no {attr!r}")
    return getattr(module, attr)


def _registry_factory(env_id: str) -> Any:
    """``pettingzoo.make("parallel", <id>, **kwargs)`` as a factory (PettingZoo's registry)."""
    import pettingzoo

    registry_id = env_id[len(REGISTRY_PREFIX) :]
    if not hasattr(pettingzoo, "make"):
        raise ConfigError(f"env.id={env_id!r}: this PettingZoo has no registry (needs >= 1.28)")
    if registry_id not in pettingzoo.parallel_registry:
        raise ConfigError(
            f"env.id={env_id!r}: not in PettingZoo's parallel registry "
            f"(has: {', '.join(sorted(pettingzoo.parallel_registry))})"
        )
    return functools.partial(pettingzoo.make, "parallel", registry_id)


def _per_agent(values: list[int], n: int, what: str, default: list[int]) -> tuple[int, ...]:
    if not values:
        return tuple(default)
    if len(values) != n:
        raise ConfigError(f"env.{what} needs one entry per agent ({n}), got {list(values)}")
    return tuple(int(v) for v in values)


@ENVS.register("pettingzoo", config=PettingZooConfig)
class PettingZooAdapter(BatchedEnv):
    """``num_envs`` PettingZoo ParallelEnvs stepped in a Python loop; see the module docstring."""

    def __init__(self, cfg: PettingZooConfig, num_envs: int, device: str | torch.device = "cpu"):
        super().__init__(num_envs, device)
        import gymnasium

        self.cfg = cfg
        factory = resolve_factory(cfg.id)
        kwargs = dict(cfg.kwargs)
        self.envs = [factory(**kwargs) for _ in range(num_envs)]
        self.agents = list(self.envs[0].possible_agents)
        n = len(self.agents)
        obs_dims, self._low, self._high = [], [], []
        for agent in self.agents:
            act_space = self.envs[0].action_space(agent)
            if not isinstance(act_space, gymnasium.spaces.Box):
                raise ConfigError(
                    f"env.id={cfg.id!r}: agent {agent!r} has action space {act_space}; the adapter "
                    "needs continuous Box actions (mpe2: env.kwargs.continuous_actions=true)"
                )
            self._low.append(act_space.low.astype(np.float64).reshape(-1))
            self._high.append(act_space.high.astype(np.float64).reshape(-1))
            obs_dims.append(int(np.prod(self.envs[0].observation_space(agent).shape)))
        if cfg.episode_length < 1:
            raise ConfigError(f"env.episode_length must be >= 1, got {cfg.episode_length}")
        self.spec = EnvSpec(
            obs_dims=tuple(obs_dims),
            act_dims=tuple(len(low) for low in self._low),
            levels=_per_agent(cfg.levels, n, "levels", [0] * n),
            episode_length=cfg.episode_length,
            teams=_per_agent(cfg.teams, n, "teams", list(range(n))),
            names=tuple(self.agents),
        )
        self._obs = [np.zeros((num_envs, d), np.float32) for d in obs_dims]
        self.t = np.zeros(num_envs, dtype=np.int64)

    def _reset_copy(self, b: int) -> None:
        seed = int(torch.randint(SEED_RANGE, (), generator=self.generator))
        obs, _ = self.envs[b].reset(seed=seed)
        for k, agent in enumerate(self.agents):
            self._obs[k][b] = np.asarray(obs[agent], dtype=np.float32).reshape(-1)
        self.t[b] = 0

    def _tensors(self, arrays: list[np.ndarray]) -> list[Tensor]:
        return [torch.from_numpy(a.copy()).to(self.device) for a in arrays]

    def reset(self, seed: int | None = None) -> list[Tensor]:
        if seed is not None:
            self.seed(seed)
        for b in range(self.num_envs):
            self._reset_copy(b)
        return self._tensors(self._obs)

    def to_env_action(self, k: int, action: np.ndarray) -> np.ndarray:
        """Map actions ``[..., d]`` in [-1, 1] of role ``k`` onto its Box ``[low, high]``."""
        unit = (np.clip(action, -1.0, 1.0) + 1.0) / 2.0
        low, high = self._low[k], self._high[k]
        space = self.envs[0].action_space(self.agents[k])
        mapped = (low + unit * (high - low)).astype(space.dtype)
        return mapped.reshape(action.shape[:-1] + space.shape)

    def step(self, actions: list[Tensor]) -> Step:
        self.check_actions(actions)
        env_actions = [
            self.to_env_action(k, a.detach().cpu().double().numpy()) for k, a in enumerate(actions)
        ]
        n, batch = len(self.agents), self.num_envs
        reward = np.zeros((batch, n), np.float32)
        terminated = np.zeros(batch, bool)
        truncated = np.zeros(batch, bool)
        for b, env in enumerate(self.envs):
            live = set(env.agents)
            step_actions = {a: env_actions[k][b] for k, a in enumerate(self.agents) if a in live}
            obs, rew, term, trunc, _ = env.step(step_actions)
            for k, agent in enumerate(self.agents):
                if agent in obs:
                    self._obs[k][b] = np.asarray(obs[agent], dtype=np.float32).reshape(-1)
                reward[b, k] = float(rew.get(agent, 0.0))
            self.t[b] += 1
            terminated[b] = any(term.values())
            truncated[b] = not terminated[b] and (
                any(trunc.values()) or not env.agents or self.t[b] >= self.spec.episode_length
            )
        next_obs = self._tensors(self._obs)
        done = terminated | truncated
        for b in np.flatnonzero(done):
            self._reset_copy(int(b))
        obs = self._tensors(self._obs) if done.any() else next_obs
        return Step(
            obs=obs,
            next_obs=next_obs,
            reward=torch.from_numpy(reward).to(self.device),
            terminated=torch.from_numpy(terminated).to(self.device),
            truncated=torch.from_numpy(truncated).to(self.device),
        )

    def render(self, index: int = 0) -> Any:
        """The wrapped env's ``render()`` of copy ``index`` (pass ``render_mode`` in kwargs)."""
        return self.envs[index].render()
