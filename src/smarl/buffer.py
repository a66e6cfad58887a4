"""Replay buffer in role order, preallocated tensors, batched writes (no loop per transition).

A row stores the transition of one physical agent per role at time ``t``:
``(o_t, a_t, r_t, o_t+1, terminated, next_role)``, ``terminated`` per role; ``next_role[k]`` is
the role that the agent holding role ``k`` at ``t`` holds at ``t+1`` (position-based
hierarchies only, SPEC 1). With ``store_discount`` (n-step rows, :mod:`smarl.nstep`) a row
also keeps its bootstrap discount ``gamma^m``; then ``o_t+1`` stands for the agent's
observation after its last step in the row, and ``next_role`` for its role there.
Observations and actions of all roles are stored side by side in one flat row, so a write or a
sample is one indexing operation per field, whatever the number of agents.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch
from torch import Tensor

from smarl.envs.base import EnvSpec


@dataclass
class Batch:
    """A sample of transitions; lists are per role. ``done`` is 1.0 where no bootstrap."""

    obs: list[Tensor]
    act: list[Tensor]
    reward: Tensor  # [b, n_roles]
    next_obs: list[Tensor]
    done: Tensor  # [b, n_roles]: 1.0 where role k does not bootstrap
    next_role: Tensor | None = None  # [b, n_roles] long
    discount: Tensor | None = None  # [b]: gamma^m of n-step rows; None = the algo's gamma

    @property
    def size(self) -> int:
        return self.reward.shape[0]


class ReplayBuffer:
    """Ring buffer of ``capacity`` transitions for an env with spec ``spec``."""

    def __init__(
        self,
        spec: EnvSpec,
        capacity: int,
        device: str | torch.device = "cpu",
        generator: torch.Generator | None = None,
        store_discount: bool = False,
    ) -> None:
        if capacity < 1:
            raise ValueError(f"buffer capacity must be >= 1, got {capacity}")
        self.spec = spec
        self.capacity = capacity
        self.device = torch.device(device)
        self.generator = generator or torch.Generator(device=self.device)
        self.obs_dims = list(spec.obs_dims)
        self.act_dims = list(spec.act_dims)
        n, obs_total, act_total = spec.n_roles, sum(spec.obs_dims), sum(spec.act_dims)
        kw: dict[str, Any] = {"device": self.device}
        self.obs = torch.zeros(capacity, obs_total, **kw)
        self.act = torch.zeros(capacity, act_total, **kw)
        self.reward = torch.zeros(capacity, n, **kw)
        self.next_obs = torch.zeros(capacity, obs_total, **kw)
        self.done = torch.zeros(capacity, n, **kw)
        self.next_role = (
            torch.zeros(capacity, n, dtype=torch.long, **kw) if spec.role_based else None
        )
        self.discount = torch.zeros(capacity, **kw) if store_discount else None
        self.pos = 0  # next row to write
        self.size = 0

    def __len__(self) -> int:
        return self.size

    def add(
        self,
        obs: list[Tensor],
        act: list[Tensor],
        reward: Tensor,
        next_obs: list[Tensor],
        terminated: Tensor,
        next_role: Tensor | None = None,
        discount: Tensor | None = None,
    ) -> None:
        """Append ``B`` transitions (one per env copy), wrapping around when full.

        ``terminated`` is ``[B]`` (all roles) or ``[B, n_roles]`` (per role)."""
        b = reward.shape[0]
        if b > self.capacity:
            raise ValueError(f"cannot add {b} transitions to a buffer of capacity {self.capacity}")
        rows = (torch.arange(b, device=self.device) + self.pos) % self.capacity
        self.obs[rows] = torch.cat(obs, dim=1)
        self.act[rows] = torch.cat(act, dim=1)
        self.reward[rows] = reward
        self.next_obs[rows] = torch.cat(next_obs, dim=1)
        if terminated.dim() == 1:
            terminated = terminated.unsqueeze(1)
        self.done[rows] = terminated.to(self.done.dtype).expand(b, self.spec.n_roles)
        if self.next_role is not None:
            if next_role is None:
                raise ValueError("a role-based env must report next_role with every step")
            self.next_role[rows] = next_role
        if self.discount is not None:
            if discount is None:
                raise ValueError("this buffer stores n-step rows: add() needs their discount")
            self.discount[rows] = discount
        self.pos = (self.pos + b) % self.capacity
        self.size = min(self.size + b, self.capacity)

    def sample(self, batch_size: int) -> Batch:
        """A uniform sample (with replacement) of ``batch_size`` stored transitions."""
        if self.size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        idx = torch.randint(
            0, self.size, (batch_size,), device=self.device, generator=self.generator
        )
        return self.gather(idx)

    def gather(self, idx: Tensor) -> Batch:
        return Batch(
            obs=list(self.obs[idx].split(self.obs_dims, dim=1)),
            act=list(self.act[idx].split(self.act_dims, dim=1)),
            reward=self.reward[idx],
            next_obs=list(self.next_obs[idx].split(self.obs_dims, dim=1)),
            done=self.done[idx],
            next_role=None if self.next_role is None else self.next_role[idx],
            discount=None if self.discount is None else self.discount[idx],
        )

    def state_dict(self) -> dict[str, Any]:
        state: dict[str, Any] = {
            "obs": self.obs[: self.size],
            "act": self.act[: self.size],
            "reward": self.reward[: self.size],
            "next_obs": self.next_obs[: self.size],
            "done": self.done[: self.size],
            "pos": self.pos,
            "size": self.size,
            "generator": self.generator.get_state(),
        }
        if self.next_role is not None:
            state["next_role"] = self.next_role[: self.size]
        if self.discount is not None:
            state["discount"] = self.discount[: self.size]
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        size = int(state["size"])
        for name in ("obs", "act", "reward", "next_obs", "done", "next_role", "discount"):
            field = getattr(self, name)
            if field is not None:
                field[:size] = state[name]
        self.pos, self.size = int(state["pos"]), size
        self.generator.set_state(state["generator"])
