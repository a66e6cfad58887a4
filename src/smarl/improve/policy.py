"""The choice policy: every K steps each role holds a constant action of a grid or follows its
base, a stack of learners deciding over the run's actors (:class:`ChoicePolicy`)."""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import Tensor, nn

from smarl.algos.base import Algorithm
from smarl.envs.base import EnvSpec
from smarl.improve.config import ImproveConfig

BASE = -1  # a role's decision "follow the base policy" (choice index C - 1 in a learner's output)


Actor = Callable[[list[Tensor]], list[Tensor]]  # observations per role -> actions per role


def action_grid(act_dim: int, levels: int) -> Tensor:
    """``[levels**act_dim, act_dim]``: every constant action with each component in
    ``linspace(-1, 1, levels)`` (the first component varies slowest)."""
    axis = torch.linspace(-1.0, 1.0, levels)
    return torch.cartesian_prod(*([axis] * act_dim)).reshape(-1, act_dim)


def choice_counts(spec: EnvSpec, levels: int) -> list[int]:
    """Choices per role: the ``levels**act_dim`` constant actions of :func:`action_grid` and
    the base."""
    return [levels**d + 1 for d in spec.act_dims]


def pick(gains: Tensor, margin: float, base: Tensor | None = None) -> Tensor:
    """``[B]`` decisions from ``[B, C]`` gains (the last column is the base): the best constant
    action where it beats the base by ``margin``, else the base's decision ``base`` (BASE, the
    actor's, where not given)."""
    best_gain, best = gains[:, :-1].max(dim=1)
    keep = torch.full_like(best, BASE) if base is None else base
    return torch.where(best_gain > margin, best, keep)


class ChoicePolicy:
    """A stack of learners over an actor, deciding every ``interval`` steps: step s's learners
    decide first, and where one keeps the base the step below decides, down to the actor
    (:meth:`decide`, a constant-action index per role or BASE). :meth:`act` turns the decisions
    into actions, asking the actor only for the roles that follow it."""

    def __init__(
        self,
        actor: Actor,
        grids: list[Tensor],
        interval: int,
        margin: float,
        steps: list[list[nn.Module]] | None = None,
    ) -> None:
        self.actor, self.grids, self.interval, self.margin = actor, grids, interval, margin
        self.steps = [] if steps is None else steps

    @torch.no_grad()
    def decide(self, obs: list[Tensor], depth: int | None = None) -> list[Tensor]:
        """Decisions per role of the top ``depth`` steps (all by default; 0: the actor's)."""
        steps = self.steps if depth is None else self.steps[:depth]
        decisions = [torch.full((o.shape[0],), BASE, dtype=torch.long) for o in obs]
        for heads in reversed(steps):
            for k, head in enumerate(heads):
                keep = decisions[k] == BASE
                if keep.any():
                    decisions[k] = torch.where(keep, pick(head(obs[k]), self.margin), decisions[k])
        return decisions

    @torch.no_grad()
    def act(self, obs: list[Tensor], decisions: list[Tensor]) -> list[Tensor]:
        held = [d != BASE for d in decisions]
        base = self.actor(obs) if any(bool((~h).any()) for h in held) else None
        actions = []
        for k, (d, h) in enumerate(zip(decisions, held, strict=True)):
            constant = self.grids[k][d.clamp(min=0)]
            actions.append(constant if base is None else torch.where(h[:, None], constant, base[k]))
        return actions


def follow_vehicles(decisions: list[Tensor], next_role: Tensor | None) -> list[Tensor]:
    """The decisions per role at t+1: each vehicle keeps its own through a role swap (a
    position-based hierarchy's overtake; ``next_role`` None: fixed roles)."""
    if next_role is None:
        return decisions
    now = torch.stack(decisions, dim=1)  # [B, roles at t]
    return list(torch.empty_like(now).scatter_(1, next_role, now).unbind(1))


def greedy_choice_policy(
    algo: Algorithm, spec: EnvSpec, cfg: ImproveConfig
) -> tuple[ChoicePolicy, list[int]]:
    """A :class:`ChoicePolicy` without learners over ``algo``'s greedy actors, and the number
    of choices per role (the constant actions of ``cfg.levels`` and the base)."""
    grids = [action_grid(d, cfg.levels) for d in spec.act_dims]
    actor = lambda obs: algo.act(obs, explore=False)  # noqa: E731
    policy = ChoicePolicy(actor, grids, cfg.decision_interval, cfg.margin)
    return policy, choice_counts(spec, cfg.levels)
