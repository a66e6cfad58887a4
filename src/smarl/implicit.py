"""Implicit (IFT) follower responses from the followers' critics (follower_response=implicit).

A follower ``j`` at its critic's argmax satisfies the stationarity condition
``dQ_j/da_j (x, a) = 0``. Differentiating it along the leader's action ``a_i`` (implicit
function theorem; Fiez, Chasnov and Ratliff 2020, "Implicit learning dynamics in Stackelberg
games"; Zheng et al. 2022, "Stackelberg actor-critic") gives the response slope

    da_S/da_i = -[d2Q_S/da_S da_S]^-1  d2Q_S/(da_S da_above) . da_above/da_i

for the followers ``S`` of one level, solved jointly (the rows of the block matrix are each
follower's own-action gradient ``dQ_j/da_j``, differentiated in every action, so peers on a
level enter each other's rows as in their Nash game). Levels are chained from the top: a
level's ``da_above/da_i`` stacks the identity for ``a_i`` and the slopes already found for
the levels between ``i`` and it; the levels below are held fixed in each level's condition.

The response is stationary for a maximum only where ``d2Q_S/da_S da_S`` is negative definite
(its symmetric part; for one follower, a negative second derivative). Where it is not, in any
level, the sample falls back to the policy path (``da_F/da_i`` through the followers' actors),
and the fraction of such samples is reported (``ift_fallback``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import torch
from torch import Tensor

# joint action [B, D] -> Q of every role's critic at it, [N, B]
QOfJoint = Callable[[Tensor], Tensor]


def stationarity_rows(
    q_of_joint: QOfJoint, joint: Tensor, own: dict[int, slice]
) -> tuple[Tensor, Tensor]:
    """``(rows [B, d, D], gradient [B, d])``: for every role ``j`` in ``own`` (in its order)
    and every dimension of its own action ``a_j = joint[:, own[j]]``, the derivative of
    ``dQ_j/da_j`` in the whole joint action, and ``dQ_j/da_j`` itself, at ``joint`` (detached;
    no gradient reaches the critics' parameters)."""
    a = joint.detach().requires_grad_(True)
    with torch.enable_grad():
        q = q_of_joint(a)  # [N, B]
        rows, gradient = [], []
        for j, dims in own.items():
            grad_j = torch.autograd.grad(q[j].sum(), a, create_graph=True)[0]  # [B, D]
            for d in range(dims.start, dims.stop):
                # samples are independent, so the batch sum's gradient is per sample
                rows.append(torch.autograd.grad(grad_j[:, d].sum(), a, retain_graph=True)[0])
                gradient.append(grad_j[:, d].detach())
    return torch.stack(rows, dim=1), torch.stack(gradient, dim=1)


def negative_definite(matrix: Tensor, tol: float = 1e-8) -> Tensor:
    """``[B]`` bool: the symmetric part of each ``[B, d, d]`` matrix is negative definite."""
    sym = 0.5 * (matrix + matrix.transpose(1, 2))
    return torch.linalg.eigvalsh(sym)[:, -1] < -tol


def implicit_slopes(
    q_of_joint: QOfJoint,
    joint: Tensor,
    slices: Sequence[slice],
    leader: int,
    levels_below: Sequence[Sequence[int]],
    max_newton_step: float | None = None,
) -> tuple[dict[int, Tensor], Tensor]:
    """``({j: da_j/da_leader [B, d_j, d_leader]}, ok [B])`` for every follower ``j`` of
    ``leader``, level by level (``levels_below``: the follower levels, top first). ``slices[k]``
    is role ``k``'s block of the joint action. ``ok`` is False where some level's own-action
    Hessian is not negative definite (the sample's slopes are then not to be used), or, with
    ``max_newton_step``, where the followers' actions are farther than that from their critics'
    argmax by one Newton step (``max |H^-1 dQ_S/da_S|``, action units): the theorem holds at a
    stationary point, and a young critic whose argmax is far from the actors' actions gives
    slopes of a point the followers do not stand at."""
    batch = joint.shape[0]
    d_leader = slices[leader].stop - slices[leader].start
    eye = torch.eye(d_leader, dtype=joint.dtype, device=joint.device)
    above: dict[int, Tensor] = {leader: eye.expand(batch, -1, -1)}
    ok = torch.ones(batch, dtype=torch.bool, device=joint.device)
    slopes: dict[int, Tensor] = {}
    for level in levels_below:
        own = {j: slices[j] for j in level}
        rows, gradient = stationarity_rows(q_of_joint, joint, own)  # [B, d_S, D], [B, d_S]
        own_cols = torch.cat([torch.arange(s.start, s.stop) for s in own.values()])
        hessian = rows[:, :, own_cols]  # [B, d_S, d_S]
        # d(dQ_S/da_S) along a_leader: through a_leader itself and the levels above this one
        rhs = sum(rows[:, :, slices[k]] @ da_k for k, da_k in above.items())
        good = negative_definite(hessian)
        ok &= good
        # singular or indefinite blocks are replaced by -I so that the solve stays finite;
        # their samples are flagged in ``ok`` and never used
        eye_s = torch.eye(len(own_cols), dtype=hessian.dtype, device=hessian.device)
        safe = torch.where(good[:, None, None], hessian, -eye_s.expand_as(hessian))
        level_slope = -torch.linalg.solve(safe, rhs)  # [B, d_S, d_leader]
        if max_newton_step is not None:
            newton = torch.linalg.solve(safe, gradient[..., None]).squeeze(-1)  # [B, d_S]
            ok &= newton.abs().amax(dim=1) <= max_newton_step
        start = 0
        for j, dims in own.items():
            width = dims.stop - dims.start
            slopes[j] = level_slope[:, start : start + width]
            above[j] = slopes[j]
            start += width
    return slopes, ok
