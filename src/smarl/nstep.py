"""n-step transitions for the replay buffer (``n_step`` in the root config).

The critic target of an n-step row is ``y = R + gamma^m (1 - done) Q'(x_t+m, a'_t+m)`` with
``R = sum_{j<m} gamma^j r_t+j`` (Sutton & Barto sec. 7.1; used by DDPG variants such as D4PG).
It moves the reward of ``m`` steps into one update instead of ``m`` rounds of bootstrapping,
and a critic's bias in ``Q'`` enters discounted by ``gamma^m``, so the bias a learned critic
feeds back into itself grows as ``1 / (1 - gamma^m)`` rather than ``1 / (1 - gamma)``. The
rewards are those of the exploring policy (no off-policy correction, as in D4PG), a small
bias while the exploration noise is small.

:class:`NStepWindow` keeps the last ``n`` steps of every env copy and emits, once per step, the
row of the oldest one, ``m = n`` steps long, or shorter where the copy's episode ended within
the window (``m`` = steps to the end; ``done`` there says whether it bootstraps).

Position-based roles (SPEC 1): a row for role ``k`` follows *one vehicle* through the window.
The vehicle holding role ``k`` at ``t`` holds ``rho_1 = next_role_t[k]`` at ``t+1``,
``rho_2 = next_role_t+1[rho_1]`` at ``t+2`` and so on; its rewards, final observation, ``done``
and next role are read at those roles. The emitted row has the same layout as a 1-step one
(``next_obs`` in the role order of ``t``, ``next_role`` = the vehicle's role at ``t+m``), so the
critic target is unchanged apart from the discount ``gamma^m`` stored with the row.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import torch
from torch import Tensor


@dataclass
class StepRecord:
    """One env step of all copies, as the runner saw it (roles in the order of ``t``)."""

    obs: list[Tensor]
    act: list[Tensor]
    reward: Tensor  # [B, N]
    next_obs: list[Tensor]
    terminated: Tensor  # [B, N] bool: role k does not bootstrap
    ended: Tensor  # [B] bool: the copy's episode ended (terminated or truncated)
    next_role: Tensor | None  # [B, N] long, position-based roles only


@dataclass
class NStepRow:
    """What :meth:`ReplayBuffer.add` stores for the oldest step of the window."""

    obs: list[Tensor]
    act: list[Tensor]
    reward: Tensor  # [B, N]: discounted reward sum along each role's agent
    next_obs: list[Tensor]  # the agent's observation after its last step, role order of t
    done: Tensor  # [B, N] bool
    next_role: Tensor | None  # [B, N]: the agent's role after its last step
    discount: Tensor  # [B]: gamma^m


class NStepWindow:
    """The last ``n`` steps of ``num_envs`` copies; see the module docstring."""

    def __init__(self, n: int, gamma: float) -> None:
        if n < 1:
            raise ValueError(f"n_step must be >= 1, got {n}")
        self.n = n
        self.gamma = float(gamma)
        self.window: list[StepRecord] = []

    def push(self, record: StepRecord) -> NStepRow | None:
        """Add one step; once ``n`` steps are held, return the oldest one's row and drop it."""
        self.window.append(record)
        if len(self.window) < self.n:
            return None
        row = self.oldest_row()
        self.window.pop(0)
        return row

    def oldest_row(self) -> NStepRow:
        first = self.window[0]
        b, n_roles = first.reward.shape
        device = first.reward.device
        role = torch.arange(n_roles, device=device).expand(b, n_roles)  # rho_j per row
        alive = torch.ones(b, dtype=torch.bool, device=device)  # episode not ended before j
        weight = torch.ones(b, device=device)  # gamma^j
        reward = torch.zeros_like(first.reward)
        # the first step's values; torch.where below makes new tensors, nothing is written
        next_obs, done, next_role = list(first.next_obs), first.terminated, first.next_role
        discount = torch.full((b,), self.gamma, device=device)
        for record in self.window:
            live = alive[:, None]
            reward += torch.where(live, weight[:, None] * record.reward.gather(1, role), 0.0)
            # where the episode still runs, this step is (so far) the agent's last one
            seen = record.next_obs if next_role is None else self.follow(record.next_obs, role)
            for k, obs in enumerate(seen):
                next_obs[k] = torch.where(live, obs, next_obs[k])
            done = torch.where(live, record.terminated.gather(1, role), done)
            if record.next_role is not None:
                roles_next = record.next_role.gather(1, role)
                next_role = torch.where(live, roles_next, next_role)  # type: ignore[arg-type]
                role = roles_next
            weight = weight * self.gamma
            discount = torch.where(alive, weight, discount)
            alive = alive & ~record.ended
        return NStepRow(first.obs, first.act, reward, next_obs, done, next_role, discount)

    @staticmethod
    def follow(per_role: list[Tensor], role: Tensor) -> list[Tensor]:
        """``per_role`` (role order of one step) read at ``role[b, k]`` for every row role k."""
        stacked = torch.stack(per_role, dim=1)  # [B, N, o]: role-based envs have equal sizes
        index = role.unsqueeze(-1).expand(-1, -1, stacked.shape[-1])
        return list(stacked.gather(1, index).unbind(dim=1))

    # ------------------------------------------------------------------ checkpoints
    def state_dict(self) -> dict[str, Any]:
        return {
            "records": [
                {f.name: getattr(record, f.name) for f in fields(StepRecord)}
                for record in self.window
            ]
        }

    def load_state_dict(self, state: dict[str, Any], device: str | torch.device = "cpu") -> None:
        """Restore the window onto ``device`` (checkpoints are read onto the CPU)."""
        self.window = [
            StepRecord(**{key: _to(value, device) for key, value in record.items()})
            for record in state["records"]
        ]


def _to(value: Any, device: str | torch.device) -> Any:
    """A record field (a tensor, a list of tensors or None) on ``device``."""
    if isinstance(value, Tensor):
        return value.to(device)
    if isinstance(value, list):
        return [v.to(device) for v in value]
    return value
