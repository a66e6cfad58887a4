"""Any smarl :class:`~smarl.envs.base.BatchedEnv` as a PettingZoo ``ParallelEnv`` (one copy).

    from smarl.envs.pettingzoo_api import make_parallel_env
    env = make_parallel_env("predator_prey", render_mode="rgb_array", num_predators=4)
    obs, infos = env.reset(seed=0)
    obs, rewards, terminations, truncations, infos = env.step(
        {agent: env.action_space(agent).sample() for agent in env.agents}
    )

Observations are float32 boxes, actions boxes in ``[-1, 1]^d`` (the batched env's own spaces).
When the copy's episode ends every agent leaves together: terminated if it terminated itself
(e.g. the highway vehicle that crashed), truncated otherwise; ``agents`` becomes
empty until the next :meth:`~BatchedEnvParallel.reset` (the batched env's own auto-reset is not
exposed; ``reset`` starts a fresh episode).

Agents are the env's roles (``spec.names``) for fixed hierarchies. For a position-based
hierarchy (``spec.role_based``, SPEC 1) PettingZoo's agents must be physical agents, so they are
called ``agent_0..`` (labelled by the role they hold at reset) and the wrapper follows each one
through role changes with ``Step.next_role``; ``infos[agent]["role"]`` names its current role.
Each agent receives the reward and the next observation of the role it acted in, which the
batched env contract attributes to that same physical agent.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import gymnasium
import numpy as np
import torch
from pettingzoo import ParallelEnv

from smarl.envs.base import BatchedEnv
from smarl.registry import ENVS


class BatchedEnvParallel(ParallelEnv):
    """PettingZoo parallel view of copy 0 of a batched env with ``num_envs == 1``."""

    metadata = {"render_modes": ["rgb_array"], "name": "smarl", "is_parallelizable": True}

    def __init__(self, env: BatchedEnv, render_mode: str | None = None) -> None:
        if env.num_envs != 1:
            raise ValueError(f"BatchedEnvParallel needs num_envs=1, got {env.num_envs}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.env = env
        self.render_mode = render_mode
        spec = env.spec
        self.metadata = {**self.metadata, "name": type(env).__name__}
        self.role_based = spec.role_based
        n = spec.n_roles
        names = [f"agent_{i}" for i in range(n)] if self.role_based else list(spec.names)
        self.possible_agents: list[str] = names
        self.agents: list[str] = []
        self.observation_spaces = {
            name: gymnasium.spaces.Box(-np.inf, np.inf, (dim,), dtype=np.float32)
            for name, dim in zip(names, spec.obs_dims, strict=True)
        }
        self.action_spaces = {
            name: gymnasium.spaces.Box(-1.0, 1.0, (dim,), dtype=np.float32)
            for name, dim in zip(names, spec.act_dims, strict=True)
        }
        self.state_space = gymnasium.spaces.Box(
            -np.inf, np.inf, (sum(spec.obs_dims),), dtype=np.float32
        )
        self._role_of = np.arange(n)  # role held by each (physical) agent
        self._last_obs: list[np.ndarray] = [np.zeros(d, np.float32) for d in spec.obs_dims]

    def observation_space(self, agent: str) -> gymnasium.spaces.Space:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> gymnasium.spaces.Space:
        return self.action_spaces[agent]

    @staticmethod
    def _to_numpy(x: torch.Tensor) -> np.ndarray:
        return x[0].detach().to(device="cpu", dtype=torch.float32).numpy().copy()

    def _infos(self) -> dict[str, dict[str, Any]]:
        if not self.role_based:
            return {agent: {} for agent in self.possible_agents}
        names, roles = self.env.spec.names, self._role_of
        return {a: {"role": names[r]} for a, r in zip(self.possible_agents, roles, strict=True)}

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        obs = self.env.reset(seed=seed)
        self._role_of = np.arange(self.env.spec.n_roles)
        self._last_obs = [self._to_numpy(o) for o in obs]
        self.agents = list(self.possible_agents)
        return dict(zip(self.agents, self._last_obs, strict=True)), self._infos()

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        missing = [agent for agent in self.agents if agent not in actions]
        if missing or not self.agents:
            raise ValueError(
                f"step needs an action for every live agent; missing {missing}"
                if self.agents
                else "step called after the episode ended; call reset() first"
            )
        role_actions: list[torch.Tensor] = [torch.empty(0)] * self.env.spec.n_roles
        for agent, role in zip(self.possible_agents, self._role_of, strict=True):
            action = np.asarray(actions[agent], dtype=np.float32).reshape(1, -1)
            role_actions[role] = torch.from_numpy(action).to(self.env.device)
        out = self.env.step(role_actions)
        rewards, next_obs, terminations = {}, {}, {}
        terminated_by_role = out.terminated_per_role()[0]
        for agent, role in zip(self.possible_agents, self._role_of, strict=True):
            rewards[agent] = float(out.reward[0, role])
            next_obs[agent] = self._to_numpy(out.next_obs[role])
            terminations[agent] = bool(terminated_by_role[role])
        if out.next_role is not None:
            self._role_of = out.next_role[0].cpu().numpy()[self._role_of]
        self._last_obs = [next_obs[a] for a in self.possible_agents]
        # The copy ends for everyone; an agent that did not terminate itself is truncated.
        episode_over = bool(out.done[0])
        truncations = {agent: episode_over and not terminations[agent] for agent in terminations}
        infos = self._infos()
        if episode_over:
            self.agents = []
        return next_obs, rewards, terminations, truncations, infos

    def state(self) -> np.ndarray:
        """Global state (SPEC 1): the concatenation of the latest observations, by role."""
        by_role = [np.empty(0, np.float32)] * len(self._last_obs)
        for agent_obs, role in zip(self._last_obs, self._role_of, strict=True):
            by_role[role] = agent_obs
        return np.concatenate(by_role)

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gymnasium.logger.warn("render() called without a render_mode")
            return None
        return np.asarray(self.env.render(0), dtype=np.uint8)

    def close(self) -> None:
        """Nothing to release: the batched env holds only tensors."""


def make_parallel_env(
    name: str, render_mode: str | None = None, device: str = "cpu", **settings: Any
) -> BatchedEnvParallel:
    """Build the registered env ``name`` with its config defaults overridden by ``settings``
    (e.g. ``num_predators=4``) and wrap one copy of it as a PettingZoo ``ParallelEnv``."""
    config_cls = ENVS.config(name)
    if config_cls is None:
        raise ValueError(f"env {name!r} has no config schema to build it from")
    known = {f.name for f in dataclasses.fields(config_cls)}
    unknown = sorted(set(settings) - known)
    if unknown:
        raise ValueError(f"env {name!r} has no settings {unknown}; known: {sorted(known)}")
    cfg = config_cls(**settings)
    return BatchedEnvParallel(ENVS.build(name, cfg, 1, device), render_mode=render_mode)
