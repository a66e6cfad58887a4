"""Batched MPE particle world shared by ``predator_prey`` and ``keep_away`` (SPEC 5.2, 5.3).

The physics is that of the ``mpe2`` package (``mpe2/_mpe_utils/core.py``), written once for
``B`` copies as tensor operations:

* action force ``u = a * accel`` (SPEC 5.2; mpe2's continuous mapping
  ``u = (a5[2] - a5[1], a5[4] - a5[3]) * sensitivity`` is the same map seen through its 5-D
  ``[noop, left, right, down, up]`` action, with ``sensitivity = accel`` or 5.0 when unset),
* soft contact between every colliding pair ``(i, j)``: ``F_ij = c (p_i - p_j) / |p_i - p_j|
  * k * logaddexp(0, -(|p_i - p_j| - (s_i + s_j)) / k)`` with ``c = 1e2``, ``k = 1e-3``,
  evaluated for all pairs at once over ``[B, n_agents, n_entities]`` (landmarks never move),
* integration ``p += v dt; v = v (1 - damping) + F / m dt``; speeds above ``max_speed`` are
  scaled back to it.

:class:`ParticleEnv` implements the batched env contract of :mod:`smarl.envs.base` (episode
bookkeeping, truncation at the time limit, auto-reset of finished copies inside ``step``,
checkpointable state, rendering); a task subclass only samples initial states and defines its
rewards and observations.
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import Tensor

from smarl.config import ConfigError
from smarl.envs.base import BatchedEnv, EnvSpec, Step
from smarl.envs.particle.render import rasterise_circles

DT = 0.1  # seconds per step
DAMPING = 0.25  # fraction of velocity lost per step
CONTACT_FORCE = 1e2
CONTACT_MARGIN = 1e-3  # softness k of the contact penetration
MASS = 1.0  # every mpe2 entity has initial_mass 1
PENETRATION_FLOOR = 40.0  # see soft_penetration

DTYPES = {"float32": torch.float32, "float64": torch.float64}


def resolve_dtype(name: str) -> torch.dtype:
    """The torch dtype for a config's ``dtype`` string (float64 is for exact parity tests)."""
    if name not in DTYPES:
        raise ConfigError(f"env.dtype must be one of {sorted(DTYPES)}, got {name!r}")
    return DTYPES[name]


def soft_penetration(x: Tensor) -> Tensor:
    """``logaddexp(0, x)`` as in mpe2's contact model, computed as
    ``max(x, 0) + log(1 + exp(-min(|x|, PENETRATION_FLOOR)))``.

    Equal to ``logaddexp`` within one rounding of ``1`` (the clamp drops terms below
    ``exp(-40) = 4e-18``); written out because torch's CPU ``log1p``/``logaddexp`` kernels are
    several times slower than ``exp`` and ``log``, and ``exp`` of very negative numbers hits the
    slow denormal range.
    """
    return x.clamp(min=0.0) + (-x.abs().clamp(max=PENETRATION_FLOOR)).exp().add(1.0).log()


def boundary_penalty(x: Tensor) -> Tensor:
    """MPE simple_tag's soft boundary penalty of ``x = |coordinate|`` (SPEC 5.2).

    ``0`` inside 0.9, linear ``10 (x - 0.9)`` up to 1, then ``min(exp(2x - 2), 10)``.
    """
    return torch.where(
        x < 0.9,
        torch.zeros_like(x),
        torch.where(x < 1.0, (x - 0.9) * 10.0, torch.exp(2.0 * x - 2.0).clamp(max=10.0)),
    )


@dataclass
class Geometry:
    """Pairwise geometry of all copies at one instant, shared by forces, rewards, observations.

    ``offset[b, i, j] = p_j - p_i``: where entity ``j`` (agents, then landmarks) is seen from
    agent ``i``, ``[B, n_agents, n_entities, 2]``; ``dist`` its Euclidean norm,
    ``[B, n_agents, n_entities]``.
    """

    offset: Tensor
    dist: Tensor


@dataclass(frozen=True)
class ObservationGroup:
    """Agents (a contiguous role slice) whose observations share one layout:
    ``[own vel, own pos (optional), relative positions of entities, velocities of agents]``.

    ``entities`` holds flat indices ``i * n_entities + j`` into ``offset`` viewed as
    ``[B, n_agents * n_entities, 2]``, ``velocities`` agent indices into ``vel``, each the
    members' rows one after another, so one ``index_select`` gathers a part for the whole
    group in every copy.
    """

    members: slice
    own_position: bool
    entities: Tensor  # [m * k_entities] long
    velocities: Tensor  # [m * k_velocities] long
    obs_dim: int

    @property
    def size(self) -> int:
        return self.members.stop - self.members.start


def observation_group(
    members: range,
    n_landmarks: int,
    agent_order: Sequence[int],
    sees_velocity_of: Sequence[int],
    own_position: bool,
    device: torch.device,
) -> ObservationGroup:
    """Each member sees its velocity, optionally its position, every landmark (index order),
    every other agent (listed in ``agent_order``), and the velocities of the other agents that
    are in ``sees_velocity_of`` (same order)."""
    n_agents = len(agent_order)
    n_entities = n_agents + n_landmarks
    entities, velocities = [], []
    for i in members:
        others = [j for j in agent_order if j != i]
        landmarks = range(n_agents, n_entities)
        entities += [i * n_entities + j for j in (*landmarks, *others)]
        velocities += [j for j in others if j in set(sees_velocity_of)]
    as_index = {"dtype": torch.long, "device": device}
    m = len(members)
    return ObservationGroup(
        members=slice(members.start, members.stop),
        own_position=own_position,
        entities=torch.tensor(entities, **as_index),
        velocities=torch.tensor(velocities, **as_index),
        obs_dim=2 + 2 * own_position + 2 * (len(entities) + len(velocities)) // max(m, 1),
    )


class ParticleEnv(BatchedEnv):
    """``B`` copies of an MPE particle world; agents are stored in role order.

    State tensors: ``pos`` ``[B, n_agents + n_landmarks, 2]`` (agents first, landmarks fixed),
    ``vel`` ``[B, n_agents, 2]``, ``t`` ``[B]`` (steps into the episode), plus whatever extra
    per-copy state a task samples in :meth:`sample_initial_state` (e.g. keep_away's ``goal``).
    """

    def __init__(
        self,
        num_envs: int,
        device: str | torch.device,
        dtype: str,
        agent_sizes: Sequence[float],
        agent_accels: Sequence[float],
        agent_max_speeds: Sequence[float | None],
        landmark_sizes: Sequence[float],
        landmarks_collide: bool,
    ) -> None:
        super().__init__(num_envs, device)
        self.dtype = resolve_dtype(dtype)
        self.n_agents = len(agent_sizes)
        self.n_landmarks = len(landmark_sizes)
        if self.n_agents < 1:
            raise ConfigError("particle env: needs at least one agent")
        n, n_entities = self.n_agents, self.n_agents + self.n_landmarks
        as_tensor = {"dtype": self.dtype, "device": self.device}
        self.sizes = torch.tensor([*agent_sizes, *landmark_sizes], **as_tensor)
        self._accel = torch.tensor(agent_accels, **as_tensor).view(1, n, 1)
        speeds = [float("inf") if s is None else s for s in agent_max_speeds]
        self._max_speed = torch.tensor(speeds, **as_tensor).view(1, n, 1)
        self._dist_min = self.sizes[:n, None] + self.sizes[None, :]  # [n, E]
        is_self = torch.eye(n, n_entities, dtype=torch.bool, device=self.device)
        collides = torch.tensor([True] * n + [landmarks_collide] * self.n_landmarks)
        contact = collides[:n, None] & collides[None, :] & ~is_self.cpu()
        # float masks: contacts that exist, and 1 on self-pairs so the division below is finite
        self._contact = contact.to(**as_tensor)
        self._self_pair = is_self.to(**as_tensor)
        self.pos = torch.zeros(num_envs, n_entities, 2, **as_tensor)
        self.vel = torch.zeros(num_envs, n, 2, **as_tensor)
        self.t = torch.zeros(num_envs, dtype=torch.long, device=self.device)
        self._geometry = self.geometry()
        self._metric_sums = torch.zeros(num_envs, len(self.metric_names), **as_tensor)
        self._last_metrics: Tensor | None = None

    # ----------------------------------------------------------------- task interface
    metric_names: tuple[str, ...] = ()  # per-episode sums reported by evaluation_info
    task_state_names: tuple[str, ...] = ()  # extra per-copy state tensors (e.g. ``goal``)

    @abstractmethod
    def sample_initial_state(self) -> dict[str, Tensor]:
        """Fresh episode starts for all ``B`` copies: ``pos``, ``vel`` and task state."""

    @abstractmethod
    def rewards(self, geom: Geometry) -> tuple[Tensor, Tensor]:
        """Reward per role ``[B, n_agents]`` in the current state, and this step's
        contributions ``[B, len(metric_names)]`` to the episode sums that
        :meth:`evaluation_info` reports (computed together: they share the work)."""

    @abstractmethod
    def observe(self, geom: Geometry) -> list[Tensor]:
        """Observation per role, each ``[B, obs_dims[k]]``, in the current state."""

    @abstractmethod
    def entity_colors(self, index: int) -> np.ndarray:
        """RGB colour in [0, 1] per entity ``[n_entities, 3]`` of copy ``index``, for render."""

    # ----------------------------------------------------------------- physics
    def geometry(self) -> Geometry:
        """Pairwise agent-entity offsets and distances at the current positions."""
        offset = self.pos[:, None, :, :] - self.pos[:, : self.n_agents, None, :]
        x, y = offset[..., 0], offset[..., 1]
        return Geometry(offset=offset, dist=(x * x + y * y).sqrt())

    def contact_forces(self, geom: Geometry) -> Tensor:
        """Sum of mpe2's soft contact forces on every agent ``[B, n_agents, 2]``.

        ``F_i = sum_j c * pen_ij / d_ij * (p_i - p_j)``, summed over entities ``j`` as one
        batched ``[1, E] @ [E, 2]`` product per agent (reductions over tiny dims are slow).
        """
        batch, n, n_entities = geom.dist.shape
        penetration = soft_penetration(-(geom.dist - self._dist_min) / CONTACT_MARGIN)
        weight = (penetration * CONTACT_MARGIN * self._contact) / (geom.dist + self._self_pair)
        weight = weight * (-CONTACT_FORCE)  # -offset = p_i - p_j: pushes i away from j
        force = torch.bmm(weight.view(-1, 1, n_entities), geom.offset.view(-1, n_entities, 2))
        return force.view(batch, n, 2)

    def observe_group(self, group: ObservationGroup, geom: Geometry) -> Tensor:
        """Observations ``[B, group.size, group.obs_dim]`` of one :class:`ObservationGroup`."""
        batch, m = self.num_envs, group.members
        parts = [self.vel[:, m]]
        if group.own_position:
            parts.append(self.pos[:, m])
        offsets = geom.offset.view(batch, -1, 2)
        parts.append(offsets.index_select(1, group.entities).view(batch, group.size, -1))
        if group.velocities.numel():
            parts.append(self.vel.index_select(1, group.velocities).view(batch, group.size, -1))
        return torch.cat(parts, dim=2)

    def integrate(self, force: Tensor) -> None:
        """mpe2's ``integrate_state`` for all agents: position, damping, force, speed cap."""
        self.pos[:, : self.n_agents] += self.vel * DT
        vel = self.vel * (1 - DAMPING) + (force / MASS) * DT
        speed = vel.square().sum(-1, keepdim=True).sqrt()
        self.vel = torch.where(speed > self._max_speed, vel / speed * self._max_speed, vel)

    # ----------------------------------------------------------------- BatchedEnv API
    def reset(self, seed: int | None = None) -> list[Tensor]:
        if seed is not None:
            self.seed(seed)
        self._reset_copies(None)
        self._geometry = self.geometry()
        return self.observe(self._geometry)

    def step(self, actions: list[Tensor]) -> Step:
        self.check_actions(actions)
        with torch.no_grad():
            action = torch.stack(actions, dim=1).to(self.dtype).clamp(-1.0, 1.0)
            self.integrate(action * self._accel + self.contact_forces(self._geometry))
            geom = self.geometry()
            reward, metrics = self.rewards(geom)
            next_obs = self.observe(geom)
            self._metric_sums += metrics
            self.t += 1
            truncated = self.t >= self.spec.episode_length
            obs = next_obs
            if bool(truncated.any()):
                self._last_metrics = self._metric_sums[truncated].mean(dim=0)
                self._reset_copies(truncated)
                geom = self.geometry()
                obs = self.observe(geom)
            self._geometry = geom
        return Step(
            obs=obs,
            next_obs=next_obs,
            reward=reward,
            terminated=torch.zeros_like(truncated),
            truncated=truncated,
        )

    def evaluation_info(self) -> dict[str, Any]:
        """Means over the copies that finished most recently of each per-episode metric."""
        if self._last_metrics is None:
            return {}
        return {
            name: round(float(value), 4)
            for name, value in zip(self.metric_names, self._last_metrics, strict=True)
        }

    def _state_names(self) -> list[str]:
        return ["pos", "vel", "t", *self.task_state_names]

    def _reset_copies(self, done: Tensor | None) -> None:
        """Start new episodes in the copies where ``done`` (all copies if ``None``)."""
        fresh = self.sample_initial_state()
        fresh["t"] = torch.zeros_like(self.t)
        for name, value in fresh.items():
            if done is not None:
                mask = done.view(-1, *([1] * (value.dim() - 1)))
                value = torch.where(mask, value, getattr(self, name))
            setattr(self, name, value)
        if done is None:
            self._metric_sums.zero_()
        else:
            self._metric_sums[done] = 0.0

    def set_state(
        self,
        agent_pos: Tensor,
        landmark_pos: Tensor,
        agent_vel: Tensor | None = None,
        **task_state: Tensor,
    ) -> list[Tensor]:
        """Place every copy in a given state (tests, parity checks); returns the observations.

        ``agent_pos``/``agent_vel``: ``[B, n_agents, 2]``; ``landmark_pos``:
        ``[B, n_landmarks, 2]``; ``task_state``: the task's extra state (e.g. ``goal``).
        The episode clock is not changed.
        """
        batch, n = self.num_envs, self.n_agents
        shapes = {
            "agent_pos": (agent_pos, (batch, n, 2)),
            "landmark_pos": (landmark_pos, (batch, self.n_landmarks, 2)),
        }
        if agent_vel is not None:
            shapes["agent_vel"] = (agent_vel, (batch, n, 2))
        for what, (value, shape) in shapes.items():
            if tuple(value.shape) != shape:
                raise ValueError(
                    f"set_state: {what} has shape {tuple(value.shape)}, expected {shape}"
                )
        as_state = {"dtype": self.dtype, "device": self.device}
        self.pos = torch.cat([agent_pos.to(**as_state), landmark_pos.to(**as_state)], dim=1)
        self.vel = (
            torch.zeros_like(self.vel) if agent_vel is None else agent_vel.to(**as_state).clone()
        )
        for name, value in task_state.items():
            if name not in self.task_state_names:
                raise KeyError(f"{type(self).__name__} has no task state {name!r}")
            setattr(self, name, value.to(getattr(self, name).device).clone())
        self._geometry = self.geometry()
        return self.observe(self._geometry)

    def state_dict(self) -> dict[str, Any]:
        state = super().state_dict()
        state.update({name: getattr(self, name).clone() for name in self._state_names()})
        state["metric_sums"] = self._metric_sums.clone()
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        super().load_state_dict(state)
        for name in self._state_names():
            setattr(self, name, state[name].to(self.device).clone())
        self._metric_sums = state["metric_sums"].to(self.device).clone()
        self._geometry = self.geometry()

    def render(self, index: int = 0, size: int = 400) -> np.ndarray:
        """Top-down RGB image ``[size, size, 3]`` (uint8) of copy ``index``; y points up."""
        return rasterise_circles(
            centres=self.pos[index].double().cpu().numpy(),
            radii=self.sizes.double().cpu().numpy(),
            colors=self.entity_colors(index),
            size=size,
        )


def make_spec(
    obs_dims: Sequence[int],
    levels: Sequence[int],
    teams: Sequence[int],
    names: Sequence[str],
    episode_length: int,
) -> EnvSpec:
    """The :class:`EnvSpec` of a particle task: 2-D actions for every role."""
    if episode_length < 1:
        raise ConfigError(f"env.episode_length must be >= 1, got {episode_length}")
    return EnvSpec(
        obs_dims=tuple(obs_dims),
        act_dims=(2,) * len(obs_dims),
        levels=tuple(levels),
        episode_length=episode_length,
        teams=tuple(teams),
        names=tuple(names),
    )
