"""Implicit (IFT) follower responses from the followers' critics (follower_response=implicit).

A follower ``j`` at its critic's argmax satisfies a stationarity condition, and
differentiating it along the leader's action ``a_i`` (implicit function theorem; Fiez, Chasnov
and Ratliff 2020, "Implicit learning dynamics in Stackelberg games"; Zheng et al. 2022,
"Stackelberg actor-critic") gives the response slope ``da_j/da_i``. The followers of one level
``S`` are solved jointly (peers play a Nash game: each holds the others fixed), and the levels
are solved from the bottom up, because a follower with followers of its own is itself a
Stackelberg leader (SMARL trains it with the follower gradient): its condition is the total
derivative through the levels below,

    g_j = dQ_j/da_j + (da_W/da_j)^T dQ_j/da_W = 0,     W = the levels below j's,

with ``a_W`` moving along its (linearised) response. With ``C`` the response map of the levels
below (``dx = C dz``: a change of the actions ``z`` of ``S`` and the levels above moves the
joint action ``x`` by ``C dz``, the levels below following), the rows ``P^T H_j`` of each
follower's Hessian along its own directions ``P = C[:, a_j]`` give

    da_S/da_U = -[P^T H C_S]^-1 P^T H C_U          (U = the leader and the levels above S)

and ``S``'s slope extends ``C`` to the level above. For the bottom level ``P`` is the unit
directions and this is ``-[d2Q_S/da_S da_S]^-1 d2Q_S/(da_S da_U)``. The curvature of the
lower responses is left out (exact where they are linear: quadratic critics).

A sample's slopes are used only where the theorem holds for a maximum inside the action box;
elsewhere it falls back to the policy path (``da_F/da_i`` through the followers' actors), and
the fraction of such samples is reported (``ift_fallback``). A sample falls back where, at
some level,

- the block ``P^T H C_S`` (its symmetric part) is not negative definite, by more than the
  precision of the solve (the largest eigenvalue must lie below ``-eps * d * scale``, the
  rank tolerance of ``numpy.linalg.matrix_rank``, with ``scale`` the largest entry of the
  system): no maximum there, or one too flat to locate;
- one Newton step ``a_S - [P^T H C_S]^-1 g`` leaves ``[-1, 1]``: the argmax lies on the box's
  edge, where the constrained response does not move (slope 0, as a saturated actor's) and
  the unconstrained slope would mislead the leader;
- with ``max_newton_step``, that step is longer than it (the followers stand away from their
  critics' argmax, so the slopes are of a point they do not stand at);
- with ``max_slope``, some entry of a follower's slope ``da_j/da_leader`` is larger than it in
  magnitude (a block negative definite but nearly singular: its solve amplifies the critics'
  errors into a response far steeper than any the followers' actors make).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import torch
from torch import Tensor

# joint action [B, D] -> Q of every role's critic at it, [N, B]
QOfJoint = Callable[[Tensor], Tensor]


def stationarity_rows(
    q_of_joint: QOfJoint, joint: Tensor, directions: dict[int, Tensor]
) -> tuple[Tensor, Tensor]:
    """``(rows [B, d, D], gradient [B, d])``: for every role ``j`` in ``directions`` (in its
    order) and every column ``p`` of its directions ``[B, D, d_j]``, the derivative of
    ``p . dQ_j/dx`` in the whole joint action (``p^T H_j``, ``H_j`` the Hessian of ``Q_j``), and
    ``p . dQ_j/dx`` itself, at ``joint`` (detached; no gradient reaches the critics'
    parameters)."""
    a = joint.detach().requires_grad_(True)
    with torch.enable_grad():
        q = q_of_joint(a)  # [N, B]
        rows, gradient = [], []
        for j, p_j in directions.items():
            grad_j = torch.autograd.grad(q[j].sum(), a, create_graph=True)[0]  # [B, D]
            for col in range(p_j.shape[2]):
                along = (grad_j * p_j[:, :, col]).sum(dim=1)  # [B]
                # samples are independent, so the batch sum's gradient is per sample
                rows.append(torch.autograd.grad(along.sum(), a, retain_graph=True)[0])
                gradient.append(along.detach())
    return torch.stack(rows, dim=1), torch.stack(gradient, dim=1)


def negative_definite(matrix: Tensor, scale: Tensor) -> Tensor:
    """``[B]`` bool: the symmetric part of each ``[B, d, d]`` matrix is negative definite by
    more than the rank tolerance ``eps * d * scale`` (``scale [B]``: the system's size)."""
    sym = 0.5 * (matrix + matrix.transpose(1, 2))
    tol = torch.finfo(matrix.dtype).eps * matrix.shape[-1] * scale
    return torch.linalg.eigvalsh(sym)[:, -1] < -tol


def columns(slices: Sequence[slice], roles: Sequence[int], device: torch.device) -> Tensor:
    """The joint action's columns of ``roles``, in their order."""
    return torch.cat([torch.arange(slices[k].start, slices[k].stop, device=device) for k in roles])


def implicit_slopes(
    q_of_joint: QOfJoint,
    joint: Tensor,
    slices: Sequence[slice],
    leader: int,
    levels_below: Sequence[Sequence[int]],
    max_newton_step: float | None = None,
    max_slope: float | None = None,
) -> tuple[dict[int, Tensor], Tensor]:
    """``({j: da_j/da_leader [B, d_j, d_leader]}, ok [B])`` for every follower ``j`` of
    ``leader`` (``levels_below``: its follower levels, top first; ``slices[k]``: role ``k``'s
    block of the joint action, which lies in ``[-1, 1]``). ``ok`` is False where a sample's
    slopes are not to be used (the module docstring says when)."""
    batch, width = joint.shape
    device = joint.device
    free = columns(slices, [leader, *(j for level in levels_below for j in level)], device)
    # the response map dx = C dz of the levels solved so far (none yet: the free actions move
    # alone, everyone else's are held)
    response = torch.zeros(batch, width, width, dtype=joint.dtype, device=device)
    response[:, free, free] = 1.0
    ok = torch.ones(batch, dtype=torch.bool, device=device)
    for depth in reversed(range(len(levels_below))):
        level = levels_below[depth]
        own = columns(slices, level, device)
        upper = columns(slices, [leader, *(j for lv in levels_below[:depth] for j in lv)], device)
        directions = {j: response[:, :, columns(slices, [j], device)] for j in level}
        rows, gradient = stationarity_rows(q_of_joint, joint, directions)  # [B, d_S, D], [B, d_S]
        hessian = rows @ response[:, :, own]  # d g_S / d a_S      [B, d_S, d_S]
        rhs = rows @ response[:, :, upper]  # d g_S / d a_U        [B, d_S, d_U]
        scale = torch.cat([hessian, rhs], dim=2).abs().amax(dim=(1, 2))
        good = negative_definite(hessian, scale)
        # singular or indefinite blocks are replaced by -I so that the solve stays finite;
        # their samples are flagged in ``ok`` and never used
        eye = torch.eye(len(own), dtype=hessian.dtype, device=device)
        safe = torch.where(good[:, None, None], hessian, -eye.expand_as(hessian))
        level_slope = -torch.linalg.solve(safe, rhs)  # da_S/da_U   [B, d_S, d_U]
        newton = torch.linalg.solve(safe, gradient[..., None]).squeeze(-1)  # [B, d_S]
        inside = (joint[:, own] - newton).abs().amax(dim=1) <= 1.0
        ok &= good & inside
        if max_newton_step is not None:
            ok &= newton.abs().amax(dim=1) <= max_newton_step
        # S now follows the levels above: dz_S = slope dz_U
        extended = response.clone()
        extended[:, :, upper] = response[:, :, upper] + response[:, :, own] @ level_slope
        extended[:, :, own] = 0.0
        response = extended
    lead = slices[leader]
    followers = [j for level in levels_below for j in level]
    slopes = {j: response[:, slices[j], lead] for j in followers}
    if max_slope is not None:
        steepest = torch.stack([s.abs().amax(dim=(1, 2)) for s in slopes.values()]).amax(0)
        ok &= steepest <= max_slope
    return slopes, ok
