"""The algorithm interface the generic runner drives.

The runner knows nothing algorithm-specific: it calls :meth:`Algorithm.act` during rollouts and
evaluation, :meth:`Algorithm.update` on replay batches, :meth:`Algorithm.set_progress` with the
number of environment steps so far (noise annealing, alpha schedules), and the ``state_dict``
pair for checkpoints. Everything is in role order (see :mod:`smarl.envs.base`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import torch
from torch import Tensor

from smarl.buffer import Batch
from smarl.envs.base import EnvSpec


@dataclass
class TrainContext:
    """What an algorithm needs to know about the run it is part of."""

    spec: EnvSpec
    total_steps: int
    device: torch.device
    seed: int = 0
    schedule: Any = None  # an alpha schedule (smarl.schedules), used by SMARL


class Algorithm(ABC):
    """A multi-agent learner over the roles of one env spec."""

    # Whether the learner reads ``ctx.schedule`` (an alpha schedule): SMARL does, MADDPG and
    # M3DDPG do not, so their runs' ``schedule.*`` settings name no difference (smarl.plot).
    uses_schedule: ClassVar[bool] = False

    def __init__(self, cfg: Any, ctx: TrainContext) -> None:
        self.cfg = cfg
        self.ctx = ctx
        self.spec = ctx.spec
        self.device = ctx.device
        self.env_steps = 0

    @abstractmethod
    def act(self, obs: list[Tensor], explore: bool) -> list[Tensor]:
        """Actions per role ``[B, act_dims[k]]`` in [-1, 1]; ``explore=False`` is greedy."""

    @abstractmethod
    def update(self, batch: Batch) -> dict[str, Tensor]:
        """One gradient update; returns diagnostics (tensors, per role where it applies)."""

    def set_progress(self, env_steps: int) -> None:
        self.env_steps = env_steps

    def observe(self, obs: list[Tensor]) -> None:
        """Called by the runner with every training observation (per role) the rollout
        produces, before it is acted on; e.g. for running observation statistics."""
        return None

    def observe_episodes(self, returns: Tensor) -> None:
        """Called by the runner with the training returns ``[k, n_roles]`` of the ``k`` episodes
        that ended in the last rollout step, once warm-up is over (none: not called); e.g. for
        feedback schedules."""
        return None

    def critic_estimates(self, batch: Batch) -> dict[str, Tensor]:
        """What the critics make of stored rows, for ``smarl-diagnose``: ``target`` (the TD
        targets ``y``, ``[B, N]``), ``q`` (``Q(x, a)`` on the stored actions, ``[N, B]``) and
        ``q_next`` (the bootstrap values ``Q'(x', a')``, ``[N, B]`` in the role order of
        ``t+1``). Algorithms without critics keep this default, which says so."""
        raise NotImplementedError(f"{type(self).__name__} has no critics to diagnose")

    @abstractmethod
    def state_dict(self) -> dict[str, Any]: ...

    @abstractmethod
    def load_state_dict(self, state: dict[str, Any]) -> None: ...
