"""The interface between the highway env and its vehicle models (SPEC 5.4).

:class:`smarl.envs.highway.HighwayEnv` owns what every model shares: the state tensors, the
actions, rewards, roles, observations and resets. A :class:`MotionModel` owns what differs
between the thesis author's simulator (:mod:`smarl.envs.highway_author`) and our kinematic
bicycle (:mod:`smarl.envs.highway_bicycle`): how vehicles move in one physics substep, when a
learning vehicle has crashed, where an episode starts, how obstacles come and go, and what
velocities the observation reports. Both work in place on the env's vehicle-major state
``env._sim`` (``[V, B]``; learning vehicles first, then the obstacle slots), vectorised over
the ``B`` copies.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import TYPE_CHECKING

import torch
from torch import Tensor

if TYPE_CHECKING:
    from smarl.envs.highway import HighwayConfig, HighwayEnv
    from smarl.envs.highway_author import AuthorDynamics
    from smarl.envs.highway_bicycle import BicycleDynamics


def descending_ranks(values: Tensor) -> Tensor:
    """Rank of each of the ``N`` entries of ``values`` [N, B] in descending order, per column:
    0 for the largest, ties to the lower index; a permutation of ``0..N-1`` per column.

    Counting the entries ahead of each one (``[N, N, B]`` comparisons) is several times faster
    on CPU than ``argsort`` along a short leading dimension, and needs no Python loop.
    """
    n = values.shape[0]
    index = torch.arange(n, device=values.device)
    lower_index = (index[:, None] < index[None, :])[..., None]  # [q, p, 1]: q precedes p
    ahead = values[:, None] > values[None, :]  # [q, p, B]: q is ahead of p
    ahead.logical_or_((values[:, None] == values[None, :]).logical_and_(lower_index))
    return ahead.sum(dim=0)


class MotionModel(ABC):
    """One vehicle model of the highway env (``HighwayConfig.dynamics``).

    Class attributes say what the env needs to know before it builds its state; the methods
    run on the env's state (``self.env._sim``), learning vehicles ``[:n_agents]``, obstacle
    slots ``[n_agents:]``.
    """

    name: str
    # A copy's remaining substeps of a step are skipped once a vehicle in it is done.
    stops_at_done: bool
    # What ``HighwayConfig.observe_leader_controls = None`` and ``obstacle_observation = None``
    # resolve to in this model.
    observe_leader_controls: bool
    obstacle_observation: str

    def __init__(self, env: HighwayEnv) -> None:
        self.env = env
        self.cfg = env.cfg
        block = self.constants(env.cfg)
        self.vehicle_length: float = block.vehicle_length
        self.vehicle_width: float = block.vehicle_width
        # Obstacles taken off the road early for want of a slot (author); a count, [] long.
        self.dropped = torch.zeros((), dtype=torch.long, device=env.device)

    # ------------------------------------------------------------------ before the state
    @staticmethod
    @abstractmethod
    def constants(cfg: HighwayConfig) -> AuthorDynamics | BicycleDynamics:
        """This model's block of ``cfg`` (``cfg.author`` or ``cfg.bicycle``)."""

    @staticmethod
    @abstractmethod
    def obstacle_slots(cfg: HighwayConfig) -> int:
        """Obstacle vehicles per copy in the state (active or not): ``V - n_agents``."""

    @staticmethod
    def problems(cfg: HighwayConfig) -> list[str]:
        """What is wrong with ``cfg`` for this model (empty if nothing)."""
        return []

    # ----------------------------------------------------------------------- episodes
    @abstractmethod
    def start_positions(self) -> dict[str, Tensor]:
        """A new episode's learning vehicles: ``x``, ``y`` [m], ``speed`` [m/s], ``[A, B]``."""

    @abstractmethod
    def spawn_obstacles(self, copies: Tensor) -> None:
        """Place a new episode's obstacles in the copies where ``copies`` [B] is True (the
        learning vehicles are at their start already)."""

    @abstractmethod
    def update_obstacles(self) -> None:
        """After a step: obstacles left behind are respawned ahead or leave the road."""

    # ------------------------------------------------------------------------ physics
    @abstractmethod
    def advance(
        self,
        acceleration_step: Tensor | None,
        steering_step: Tensor | None,
        live: Tensor | None,
    ) -> None:
        """One physics substep of ``env.dt``. ``acceleration_step``/``steering_step``
        ``[A, B]`` are the rate actions' increments (None in direct mode, where the env has
        set acceleration and steering); ``live`` [B] bool is False in the copies whose
        substeps have stopped (only given where ``stops_at_done``), which stay frozen."""

    @abstractmethod
    def crashed(self, substep: int = 1) -> Tensor:
        """``[A, B]`` bool: learning vehicles in a collision now (or off the road);
        ``substep`` is the index of the substep in its step."""

    # -------------------------------------------------------------------- observation
    @abstractmethod
    def velocities(self) -> tuple[Tensor, Tensor]:
        """``vx``, ``vy`` [m/s] of every vehicle, ``[V, B]`` each, as the observation
        reports them (road frame, ``vy`` towards larger ``y``)."""

    def obstacle_lanes(self) -> list[int]:
        """Each obstacle slot's lane, fixed for the slot's life, for the per-lane observation
        (``obstacle_observation = "per_lane"``; only models that keep obstacles in their
        lanes and an obstacle in every lane that has any)."""
        raise NotImplementedError(f"{self.name}: no per-lane obstacle observation")
