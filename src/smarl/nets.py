"""Networks: per-agent actors and an ensemble of centralized critics.

All critics of a run see the same kind of input (every observation and every action, SPEC 2), so
they are stored as one *ensemble*: member ``i`` is agent ``i``'s critic, and one batched matmul
evaluates all of them. Adam is elementwise, so one optimiser over the ensemble is exactly one
optimiser per critic.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import Tensor, nn
from torch.nn import functional as F

ACTIVATIONS: dict[str, type[nn.Module]] = {
    "relu": nn.ReLU,  # the thesis's choice (SPEC 6)
    # Smooth activations give smooth critics: a ReLU net's action-gradient is piecewise
    # constant, which limits how exactly a policy gradient can locate an optimum.
    "elu": nn.ELU,
    "silu": nn.SiLU,
    "tanh": nn.Tanh,
}


def activation(name: str) -> nn.Module:
    try:
        return ACTIVATIONS[name]()
    except KeyError:
        raise ValueError(
            f"unknown activation {name!r}; valid: {', '.join(sorted(ACTIVATIONS))}"
        ) from None


def mlp(in_dim: int, hidden: Sequence[int], out_dim: int, act: str = "relu") -> nn.Sequential:
    """An MLP with ``act`` between the layers (ReLU by default, SPEC 6)."""
    layers: list[nn.Module] = []
    for width in hidden:
        layers += [nn.Linear(in_dim, width), activation(act)]
        in_dim = width
    layers.append(nn.Linear(in_dim, out_dim))
    return nn.Sequential(*layers)


def clip(pre: Tensor) -> Tensor:
    return pre.clamp(-1.0, 1.0)


SQUASHES = {"tanh": torch.tanh, "clip": clip}


def frozen_mlp(net: nn.Sequential, x: Tensor) -> Tensor:
    """``net(x)`` with its parameters held constant: gradients reach ``x`` only.

    The same arithmetic as ``net(x)`` (``F.linear`` is what ``nn.Linear`` calls) at a fraction
    of the cost of ``torch.func.functional_call`` with detached parameters.
    """
    for layer in net:
        if isinstance(layer, nn.Linear):
            x = F.linear(x, layer.weight.detach(), layer.bias.detach())
        else:
            x = layer(x)
    return x


class AffineResponse(nn.Module):
    """A pre-activation affine in the leaders' actions: ``b(o) + W(o) a_L``, where ``b`` and
    ``W`` are one MLP of the observation ``o`` (``algo.model.actor_head=affine``).

    The function class of a quadratic critic's argmax (:class:`QuadraticCriticEnsemble`): if
    ``Q_i`` is second order in the joint action and every follower of ``i`` responds affinely,
    ``argmax_{a_i} Q_i`` is affine in ``a_L(i)``, with coefficients that depend on ``o`` only. An
    MLP of ``(o, a_L)`` can only approximate that line along the leaders' explored range, and
    its bend there is what the firms above differentiate. Input ``[..., obs_dim + leader_dim]``
    as :meth:`smarl.hierarchy.Hierarchy.policy_input` builds it; a role without leaders
    (``leader_dim = 0``) is an MLP of ``o``.
    """

    def __init__(
        self, obs_dim: int, leader_dim: int, act_dim: int, hidden: Sequence[int], act: str
    ) -> None:
        super().__init__()
        self.obs_dim, self.leader_dim, self.act_dim = obs_dim, leader_dim, act_dim
        self.coef = mlp(obs_dim, hidden, act_dim * (1 + leader_dim), act)

    def forward(self, x: Tensor, frozen: bool = False) -> Tensor:
        obs, leaders = x[..., : self.obs_dim], x[..., self.obs_dim :]
        coef = frozen_mlp(self.coef, obs) if frozen else self.coef(obs)
        coef = coef.unflatten(-1, (self.act_dim, 1 + self.leader_dim))
        return coef[..., 0] + (coef[..., 1:] * leaders.unsqueeze(-2)).sum(-1)


HEADS = ("mlp", "affine")


class Actor(nn.Module):
    """Deterministic policy ``mu_i(o_i, a_L(i)) = squash(net(o_i, a_L(i)))`` in [-1, 1].

    ``head`` is ``mlp`` (``net`` one MLP of the input) or ``affine`` (:class:`AffineResponse`:
    affine in the last ``leader_dim`` inputs, the leaders' actions).

    ``squash`` is ``tanh`` (DDPG, the thesis) or ``clip``, ``clamp(pre, -1, 1)``: the identity
    inside the box, so that a response affine in the leaders' actions is an affine
    pre-activation, where tanh needs ``atanh`` of it (steeply bent near the bounds, where small
    firms sit). Outside the box ``clip`` passes no gradient; the pre-activation penalty
    (``algo.actor_preact_reg``) pulls it back.

    ``final_init`` > 0 draws the output layer's weights and biases from
    ``U(-final_init, final_init)`` (DDPG, Lillicrap et al. 2016, sec. 7: 3e-3, so that the
    initial actions are near zero); ``None`` keeps PyTorch's default initialisation.
    """

    def __init__(
        self,
        in_dim: int,
        act_dim: int,
        hidden: Sequence[int],
        act: str = "relu",
        final_init: float | None = None,
        squash: str = "tanh",
        head: str = "mlp",
        leader_dim: int = 0,
    ) -> None:
        super().__init__()
        try:
            self.squash = SQUASHES[squash]
        except KeyError:
            raise ValueError(
                f"unknown actor squash {squash!r}; valid: {', '.join(SQUASHES)}"
            ) from None
        if head not in HEADS:
            raise ValueError(f"unknown actor head {head!r}; valid: {', '.join(HEADS)}")
        if not 0 <= leader_dim < in_dim:
            raise ValueError(
                f"actor leader_dim must be in [0, in_dim = {in_dim}), got {leader_dim}"
            )
        self.net: nn.Module
        if head == "affine":
            self.net = AffineResponse(in_dim - leader_dim, leader_dim, act_dim, hidden, act)
            output = self.net.coef[-1]
        else:
            self.net = mlp(in_dim, hidden, act_dim, act)
            output = self.net[-1]
        if final_init is not None:
            if final_init <= 0:
                raise ValueError(f"actor final_init must be > 0, got {final_init}")
            nn.init.uniform_(output.weight, -final_init, final_init)
            nn.init.uniform_(output.bias, -final_init, final_init)

    def forward(self, x: Tensor) -> Tensor:
        return self.squash(self.net(x))

    def frozen(self, x: Tensor) -> Tensor:
        """The same policy with its parameters held constant: gradients reach ``x`` only.

        What SMARL's response cascade needs of a follower (:func:`frozen_mlp`)."""
        if isinstance(self.net, AffineResponse):
            return self.squash(self.net(x, frozen=True))
        return self.squash(frozen_mlp(self.net, x))


class EnsembleLinear(nn.Module):
    """``E`` independent linear layers applied to ``[E, B, in]`` with one batched matmul."""

    def __init__(self, members: int, in_dim: int, out_dim: int) -> None:
        super().__init__()
        bound = 1.0 / math.sqrt(in_dim)  # nn.Linear's default initialisation
        self.weight = nn.Parameter(torch.empty(members, in_dim, out_dim).uniform_(-bound, bound))
        self.bias = nn.Parameter(torch.empty(members, 1, out_dim).uniform_(-bound, bound))

    def forward(self, x: Tensor) -> Tensor:
        return torch.baddbmm(self.bias, x, self.weight)


def ensemble_mlp(
    members: int, in_dim: int, hidden: Sequence[int], out_dim: int, act: str
) -> nn.Sequential:
    """:func:`mlp` with ``members`` independent copies: ``[E, B, in]`` -> ``[E, B, out]``."""
    layers: list[nn.Module] = []
    for width in hidden:
        layers += [EnsembleLinear(members, in_dim, width), activation(act)]
        in_dim = width
    layers.append(EnsembleLinear(members, in_dim, out_dim))
    return nn.Sequential(*layers)


class CriticEnsemble(nn.Module):
    """``N`` centralized critics ``Q_i(x, a_0, ..., a_N-1)``: ``[N, B, D]`` -> ``[N, B]``."""

    def __init__(self, members: int, in_dim: int, hidden: Sequence[int], act: str = "relu") -> None:
        super().__init__()
        self.members = members
        self.net = ensemble_mlp(members, in_dim, hidden, 1, act)

    def check_input(self, x: Tensor) -> None:
        if x.dim() != 3 or x.shape[0] != self.members:
            raise ValueError(
                f"{type(self).__name__} expects [{self.members}, B, D] inputs, got {tuple(x.shape)}"
            )

    def forward(self, x: Tensor) -> Tensor:
        self.check_input(x)
        return self.net(x).squeeze(-1)

    def member_grad_norms(self) -> Tensor:
        """L2 norm of each member's gradient, ``[N]``."""
        sq = sum(p.grad.pow(2).flatten(1).sum(1) for p in self.parameters() if p.grad is not None)
        return torch.as_tensor(sq).sqrt()

    def clip_member_grads_(self, max_norm: float) -> Tensor:
        """Clip each member's gradient to ``max_norm`` separately; returns the norms before."""
        norms = self.member_grad_norms()
        scale = (max_norm / (norms + 1e-6)).clamp(max=1.0)
        for p in self.parameters():
            if p.grad is not None:
                p.grad.mul_(scale.view(-1, *([1] * (p.grad.dim() - 1))))
        return norms


class QuadraticCriticEnsemble(CriticEnsemble):
    """``N`` critics quadratic in the joint action: ``Q_i(x, a) = c_i(x) + g_i(x) . a +
    sum_{j<=k} h_i,jk(x) a_j a_k``, with ``c, g, h`` one MLP of the observations
    (``algo.model.critic_head=quadratic``).

    A second-order model of each critic in the actions, as NAF's advantage is (Gu et al. 2016),
    without NAF's negative-definite constraint: in a game a critic's curvature in the *other*
    agents' actions can have either sign. For a one-shot game whose payoffs are quadratic in
    the actions (the market of SPEC 5.1) it is the reward's own function class, so the critic's
    argmax responds linearly to its leaders' actions, as the closed form's does.
    """

    def __init__(
        self, members: int, obs_dim: int, act_dim: int, hidden: Sequence[int], act: str = "relu"
    ) -> None:
        nn.Module.__init__(self)  # not CriticEnsemble's: its MLP of (x, a) is not wanted here
        self.members = members
        self.obs_dim = obs_dim
        rows, cols = torch.triu_indices(act_dim, act_dim)
        self.register_buffer("pair_rows", rows, persistent=False)
        self.register_buffer("pair_cols", cols, persistent=False)
        n_coef = 1 + act_dim + len(rows)  # constant, linear, upper-triangular products
        self.net = ensemble_mlp(members, obs_dim, hidden, n_coef, act)

    def forward(self, x: Tensor) -> Tensor:
        self.check_input(x)
        obs, a = x[..., : self.obs_dim], x[..., self.obs_dim :]
        products = a[..., self.pair_rows] * a[..., self.pair_cols]
        features = torch.cat([torch.ones_like(a[..., :1]), a, products], dim=-1)
        return (self.net(obs) * features).sum(-1)


@torch.no_grad()
def polyak_update_(target: nn.Module, source: nn.Module, tau: float) -> None:
    """``theta' <- tau * theta + (1 - tau) * theta'`` for every parameter, in one fused op."""
    torch._foreach_lerp_(list(target.parameters()), list(source.parameters()), tau)
