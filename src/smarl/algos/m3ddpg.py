"""M3DDPG: minimax MADDPG (SPEC 4; thesis sec. 2.2.2, eq. 2.9, 2.10; Li et al. 2019).

Each agent ``i`` optimises against the worst case of the others, approximated by one linearised
step: per sample and per other agent ``j``, over ``j``'s action dimensions,

    eps_j = -rate_ij * grad_aj Q_i / ||grad_aj Q_i||_2,       a*_j = clip(a_j + eps_j, -1, 1)

with ``rate_ij = adv_eps`` when ``j`` is an opponent of ``i`` and ``adv_eps_s`` when ``j`` is a
teammate (teams from ``EnvSpec.teams`` or ``algo.teams``); ``i``'s own action is never perturbed.
The step is applied in two places, everything else is MADDPG's (the
:meth:`MADDPG.adversarial_joint` hook is the only override):

* **actor loss** (eq. 2.9): ``-Q_i(x, a*_-i, mu_i(o_i))``, the perturbation taken at the buffer
  actions of the others and ``a_i = mu_i(o_i)``, with ``Q_i`` the critic being trained. Unlike
  the original code (which computed this perturbed Q and then optimised the unperturbed one),
  the perturbed Q is the loss: the paper's intent (SPEC 4).
* **critic target** (eq. 2.10): ``y_i = r_i + gamma (1 - done) Q'_i(x', a'*_-i, a'_i)``, the
  perturbation taken at the target actions ``a'_k = mu'_k(o'_k)`` with the target critic
  ``Q'_i`` (as the original code does: the target is built from target networks only).

**Gradient flow.** The perturbation is a constant: it is computed from a detached copy of the
joint action (own action included) and its gradient does not reach any parameter. Hence the
actor gradient is ``d/dtheta_i Q_i(x, a*_-i, mu_i(o_i))`` with ``a*_-i`` fixed, as in eq. 2.9
(``a*_j`` in the paper is a function of ``a_i`` only through the linearisation point, which the
paper also treats as given), and the critic target stays a constant as in MADDPG.

The gradient ``grad_aj Q_i`` of one sample is the derivative of that sample's own ``Q_i``
(the batch sum, not the mean, is differentiated: the normalisation makes the scale irrelevant,
and the sum avoids a 1/B factor). A zero gradient gives no perturbation.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import torch
from torch import Tensor

from smarl.algos.base import TrainContext
from smarl.algos.maddpg import MADDPG, MaddpgConfig
from smarl.config import ConfigError
from smarl.nets import CriticEnsemble
from smarl.registry import ALGOS

GRAD_NORM_FLOOR = 1e-12  # ||grad|| below this is treated as this (a zero gradient -> eps = 0)


@dataclass
class M3ddpgConfig(MaddpgConfig):
    name: str = "m3ddpg"
    # Perturbation rates in our [-1, 1] action space (the original 1e-3 / 1e-5 were for a 5-dim
    # softmax action; here 0.05 is 2.5 % of the action range).
    adv_eps: float = 0.05  # rate for opponents (another team)
    adv_eps_s: float = 0.005  # rate for teammates (same team, other agent)
    teams: list[int] | None = None  # team per role; None = the env's EnvSpec.teams


def perturbation_rates(teams: Sequence[int], adv_eps: float, adv_eps_s: float) -> Tensor:
    """``rate[i, j]``: ``adv_eps`` if roles ``i`` and ``j`` are on different teams,
    ``adv_eps_s`` if on the same team, 0 on the diagonal (own action): ``[N, N]``."""
    team = torch.as_tensor(list(teams))
    same = team.unsqueeze(0) == team.unsqueeze(1)
    rates = torch.where(same, torch.tensor(float(adv_eps_s)), torch.tensor(float(adv_eps)))
    return rates.fill_diagonal_(0.0)


@ALGOS.register("m3ddpg", config=M3ddpgConfig)
class M3DDPG(MADDPG):
    """MADDPG whose critics evaluate the others' worst-case (one-step minimax) actions."""

    def __init__(self, cfg: Any, ctx: TrainContext) -> None:
        for key in ("adv_eps", "adv_eps_s"):
            value = float(getattr(cfg, key))
            if not math.isfinite(value) or value < 0:
                raise ConfigError(f"algo.{key} must be a finite number >= 0, got {value}")
        n = ctx.spec.n_roles
        teams = ctx.spec.teams if cfg.teams is None else tuple(cfg.teams)
        if len(teams) != n:
            raise ConfigError(
                f"algo.teams={list(teams)} needs one team per role ({n} roles: "
                f"{', '.join(ctx.spec.names)})"
            )
        super().__init__(cfg, ctx)
        self.teams = tuple(int(t) for t in teams)
        rates = perturbation_rates(self.teams, cfg.adv_eps, cfg.adv_eps_s)
        # Column c of a joint action [.., sum(act_dims)] belongs to role role_of_column[c].
        self.role_of_column = torch.repeat_interleave(
            torch.arange(n), torch.tensor(self.spec.act_dims)
        ).to(self.device)
        # Per member i and column c: the rate of the column's role, and whether it is i's own.
        self.column_rates = rates.to(self.device)[:, self.role_of_column].unsqueeze(1)  # [N,1,A]
        self.own_columns = (
            self.role_of_column.unsqueeze(0) == torch.arange(n, device=self.device).unsqueeze(1)
        ).unsqueeze(1)  # [N, 1, A] bool

    def perturbation(self, critic: CriticEnsemble, obs: Sequence[Tensor], joint: Tensor) -> Tensor:
        """``eps`` for every member, sample and column: ``[N, B, sum(act_dims)]``, detached.

        Per member ``i``, sample ``b`` and role ``j``: ``-rate_ij g / ||g||_2`` with ``g`` the
        gradient of ``Q_i(x_b, joint[i, b])`` w.r.t. role ``j``'s columns (eq. 2.9, 2.10).
        """
        with torch.enable_grad():
            point = joint.detach().requires_grad_(True)
            q = self.critic_values(critic, [o.detach() for o in obs], point)
            # Members and samples are independent, so the gradient of the sum w.r.t.
            # point[i, b] is the gradient of Q_i at sample b alone.
            (grad,) = torch.autograd.grad(q.sum(), point)
        squares = torch.zeros(*grad.shape[:2], self.n, dtype=grad.dtype, device=grad.device)
        squares.index_add_(2, self.role_of_column, grad.pow(2))  # per role: sum over its dims
        norms = squares.sqrt()[..., self.role_of_column]  # [N, B, A], each column its role's norm
        return -self.column_rates * grad / norms.clamp_min(GRAD_NORM_FLOOR)

    def adversarial_joint(
        self, critic: CriticEnsemble, obs: Sequence[Tensor], joint: Tensor
    ) -> Tensor:
        """Member ``i`` sees ``clip(a_j + eps_j)`` for every other role ``j`` (constants) and
        its own action ``joint[i]``'s columns of role ``i`` unchanged (live, with gradient)."""
        perturbed = (joint.detach() + self.perturbation(critic, obs, joint)).clamp(-1.0, 1.0)
        return torch.where(self.own_columns, joint, perturbed)
