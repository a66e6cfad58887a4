"""The hierarchy: levels -> leaders / followers / peers, and level-by-level acting (SPEC 1, 3.1).

Every policy receives the actions of all its leaders: ``a_i = mu_i(o_i, a_L(i))``, with the
leaders' actions concatenated in ascending role order. :meth:`Hierarchy.cascade` evaluates the
levels top-down, feeding each level's actions to the levels below; the same routine serves
acting (with exploration), the critic target (target policies, SPEC 3.2) and the actor update's
response cascade (followers recomputed with the leader's action live, SPEC 3.3).

MADDPG uses :meth:`Hierarchy.flat`: every agent on one level, nobody sees another's action.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import torch
from torch import Tensor

# (role, policy input) -> action; the policy input is obs_i followed by the leaders' actions.
ActFn = Callable[[int, Tensor], Tensor]


class Hierarchy:
    """Leader / follower / peer sets of a fixed level structure (levels: one per role)."""

    def __init__(self, levels: Sequence[int]) -> None:
        self.levels = tuple(int(lv) for lv in levels)
        n = len(self.levels)
        self.n = n
        self.leaders = tuple(
            tuple(j for j in range(n) if self.levels[j] < self.levels[i]) for i in range(n)
        )
        self.followers = tuple(
            tuple(j for j in range(n) if self.levels[j] > self.levels[i]) for i in range(n)
        )
        self.peers = tuple(
            tuple(j for j in range(n) if j != i and self.levels[j] == self.levels[i])
            for i in range(n)
        )
        # Roles grouped by level, top level first: the order in which actions are committed.
        self.by_level = tuple(
            tuple(i for i in range(n) if self.levels[i] == lv) for lv in sorted(set(self.levels))
        )

    @classmethod
    def flat(cls, n: int) -> Hierarchy:
        return cls([0] * n)

    @property
    def n_levels(self) -> int:
        return len(self.by_level)

    def policy_input_dim(self, role: int, obs_dims: Sequence[int], act_dims: Sequence[int]) -> int:
        return obs_dims[role] + sum(act_dims[j] for j in self.leaders[role])

    def policy_input(self, role: int, obs: Tensor, actions: Sequence[Tensor | None]) -> Tensor:
        """``(o_i, a_L(i))`` for role ``i``; every leader's action must already be known."""
        leader_actions = [actions[j] for j in self.leaders[role]]
        if not leader_actions:
            return obs
        return torch.cat([obs, *leader_actions], dim=-1)  # type: ignore[list-item]

    def cascade(
        self,
        act: ActFn,
        obs: Sequence[Tensor],
        given: Mapping[int, Tensor] | None = None,
    ) -> list[Tensor]:
        """Actions of every role, computed level by level from the top.

        Roles in ``given`` keep the given action (committed leaders, buffer actions); every other
        role ``i`` acts ``act(i, (o_i, a_L(i)))`` on the actions already fixed above it.
        """
        given = given or {}
        actions: list[Tensor | None] = [None] * self.n
        for level in self.by_level:
            for i in level:  # peers do not see each other, so their order does not matter
                actions[i] = (
                    given[i] if i in given else act(i, self.policy_input(i, obs[i], actions))
                )
        return actions  # type: ignore[return-value]
