"""SMARL: Stackelberg MADDPG (SPEC 3; thesis chapters 3-4, Alg. 2).

MADDPG plus three Stackelberg parts:

1. **Hierarchy** (SPEC 3.1): policies see their leaders' actions, ``a_i = mu_i(o_i, a_L(i))``,
   and act level by level. The critic target's next actions come from the target policies
   level by level (eq. 3.8) -- both inherited from MADDPG, which only swaps in the env's levels.
2. **Response cascade** (SPEC 3.3): in agent ``i``'s actor update, every follower's action is
   recomputed level by level below ``i`` with ``a_i`` live in its inputs: ``a_F = a_F(a_i)``.
3. **Follower gradient** (eq. 3.6, 3.7, 4.2, 4.3): with leaders' and peers' actions from the
   buffer (SPEC 3.3; ``algo.peer_actions=policy``: peers at their current policies instead,
   MADDPG's ``update_context``),

       g_p = grad_theta_i [-mean Q_i(x, a_L, a_i, a_F^*)]               (the primary term)
       g_f = grad_theta_i [-mean Q_i(x, a_L, stop_grad(a_i), a_F(a_i))] (sum_j dQ_i/da_j da_j/da_i)
       g   = g_p + s * n(g_f),   s = alpha/M or alpha,   n = unit | cap | none

   The primary term's followers ``a_F^*`` are the buffer's (``algo.primary_followers=buffer``,
   the thesis: sec. 4.1 calls ``g_p`` "equivalent to the MADDPG actor update") or their
   recomputed responses, detached (``response``). With ``response``, ``s = alpha``,
   ``n = none``, ``alpha = 1``, ``g`` is exactly the gradient of ``-Q_i(x, a_L, a_i, a_F(a_i))``:
   the Stackelberg total derivative.

The followers' response ``a_F(a_i)`` is their actors' (``algo.follower_response=policy``) or,
with ``implicit``, their actors' actions with the slope ``da_F/da_i`` their critics' best-response
condition gives (implicit function theorem, :mod:`smarl.implicit`), so that the leader's
gradient does not depend on how well the followers' actors have learned the response's shape.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from typing import Any

import torch
from torch import Tensor

from smarl.algos.base import TrainContext
from smarl.algos.maddpg import MADDPG
from smarl.buffer import Batch
from smarl.config import Activation, AlgoConfig, ConfigError, CriticHead
from smarl.hierarchy import Hierarchy
from smarl.implicit import implicit_slopes
from smarl.registry import ALGOS


class FollowerScale(str, Enum):
    alpha_over_m = "alpha_over_m"  # s = alpha / M, M = |F(i)| (thesis eq. 4.2)
    alpha = "alpha"  # s = alpha


class FollowerNorm(str, Enum):
    unit = "unit"  # g / ||g||            (thesis eq. 4.3)
    cap = "cap"  # g / max(||g||, 1)      (author's code)
    none = "none"  # g


class PrimaryFollowers(str, Enum):
    buffer = "buffer"  # a_F^* = the buffer's follower actions (thesis sec. 4.1, Table 4.1)
    response = "response"  # a_F^* = stop_grad(a_F(a_i)): with g_f, the exact total derivative


class FollowerResponse(str, Enum):
    policy = "policy"  # da_F/da_i through the followers' actors (thesis)
    implicit = "implicit"  # da_F/da_i from the followers' critics (IFT, smarl.implicit)


@dataclass
class SmarlConfig(AlgoConfig):
    name: str = "smarl"
    follower_scale: FollowerScale = FollowerScale.alpha_over_m
    follower_norm: FollowerNorm = FollowerNorm.unit
    # The followers' actions in the primary term g_p (SPEC 3.3): the thesis's are the buffer's.
    primary_followers: PrimaryFollowers = PrimaryFollowers.buffer
    # How the follower gradient differentiates the followers' response a_F(a_i): through their
    # actors (policy), or with the slope of their critics' argmax (implicit; falls back to the
    # actors, per sample, where a critic has no maximum in its own action: ift_fallback).
    follower_response: FollowerResponse = FollowerResponse.policy
    # implicit only: a sample also falls back where one Newton step from the followers' actions
    # to their critics' argmax is longer than this (action units); null = no such check. 0.1:
    # without it a market leader collapsed to q = 0 in 2 of 8 four-structure runs, with it in
    # none of 66 (one market collapsed otherwise: implicit_max_slope below; docs/implicit.md).
    implicit_max_newton_step: float | None = 0.1
    # implicit only: a sample also falls back where a follower's slope da_j/da_i has an entry
    # larger than this in magnitude (action units per action unit); null = no bound. A nearly
    # singular Hessian that still passes the definiteness check gives slopes of 20-100 where
    # the market's are below 1, and on the 4-level chain seed 1 such slopes collapsed the
    # market (90% off); 5 took it to 15% and seed 0 from 2.31% to 0.77% (docs/implicit.md).
    implicit_max_slope: float | None = None
    # Two timescales: each level learns leader_lr_ratio times as fast as the level below it
    # (actor lr of level h = actor_lr * ratio^(H-1-h)). Leaders that move slower than their
    # followers respond see followers near their best response, as the Stackelberg gradient
    # assumes (Fiez et al. 2020, "Implicit learning dynamics in Stackelberg games"); 1 = off.
    leader_lr_ratio: float = 1.0


def normalise(grad: list[Tensor], norm: FollowerNorm) -> list[Tensor]:
    """``n(g)`` with ``||g||`` the L2 norm of the whole flattened parameter gradient (SPEC 3.3)."""
    if norm is FollowerNorm.none:
        return grad
    length = torch.sqrt(sum(g.pow(2).sum() for g in grad))
    denom = length.clamp_min(1e-12) if norm is FollowerNorm.unit else length.clamp_min(1.0)
    return [g / denom for g in grad]


def l1_norm(grad: list[Tensor]) -> Tensor:
    return sum(g.abs().sum() for g in grad)


@ALGOS.register("smarl", config=SmarlConfig)
class SMARL(MADDPG):
    """MADDPG with the env's hierarchy, the response cascade and the follower gradient."""

    uses_schedule = True  # alpha of the follower term (thesis eqs. 4.2, 4.3) comes from it

    def __init__(self, cfg: Any, ctx: TrainContext) -> None:
        if ctx.schedule is None:
            raise ConfigError("smarl needs an alpha schedule (the `schedule` config group)")
        if type(self).adversarial_joint is not MADDPG.adversarial_joint:
            # SMARL's actor update (eq. 3.7) evaluates the response cascade, not the buffer's
            # follower actions, and has no worst-case step: an M3DDPG perturbation would reach
            # the critic target only. Refuse the mixture rather than train half of it.
            raise ConfigError(
                f"{type(self).__name__}: SMARL does not combine with M3DDPG's adversarial "
                "perturbation (its actor update never applies it); use algo=smarl or algo=m3ddpg"
            )
        self.scale = FollowerScale(cfg.follower_scale)
        self.norm = FollowerNorm(cfg.follower_norm)
        self.primary_followers = PrimaryFollowers(cfg.primary_followers)
        self.follower_response = FollowerResponse(cfg.follower_response)
        for key in ("implicit_max_newton_step", "implicit_max_slope"):
            bound = getattr(cfg, key)
            if bound is not None and not bound > 0:
                raise ConfigError(f"algo.{key} must be > 0 (action units) or null, got {bound}")
        critic_activation = cfg.model.critic_activation or cfg.model.activation
        if (
            self.follower_response is FollowerResponse.implicit
            and CriticHead(cfg.model.critic_head) is CriticHead.mlp
            and Activation(critic_activation) is Activation.relu
        ):
            # a ReLU MLP is piecewise linear: its Hessian in the actions is zero wherever it
            # exists, so every sample would fall back to the policy path (measured:
            # predator_prey's ReLU critics, ift_fallback 1.0 throughout)
            raise ConfigError(
                "algo.follower_response=implicit needs critics curved in the actions, but the "
                "critics' activation is relu (zero second derivative): set "
                "algo.model.critic_activation=silu|elu|tanh or algo.model.critic_head=quadratic"
            )
        super().__init__(cfg, ctx)
        bounds = torch.tensor([0, *self.spec.act_dims]).cumsum(0).tolist()
        self.action_slices = [slice(a, b) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
        self.schedule = ctx.schedule

    def make_hierarchy(self) -> Hierarchy:
        hierarchy = Hierarchy(self.spec.levels)
        if hierarchy.n_levels < 2:
            # With one level nobody leads or follows: no leader inputs, no follower gradient,
            # which is MADDPG exactly. Refuse rather than silently run MADDPG under another name.
            raise ConfigError(
                f"smarl needs at least two hierarchy levels, but every role of this env is on "
                f"level {hierarchy.levels[0]}; there SMARL is identical to MADDPG: use algo=maddpg"
            )
        return hierarchy

    def actor_param_groups(self) -> list[dict[str, Any]]:
        ratio = float(self.cfg.leader_lr_ratio)
        if not 0.0 < ratio <= 1.0:
            raise ConfigError(f"algo.leader_lr_ratio must be in (0, 1], got {ratio}")
        depth = {lv: d for d, lv in enumerate(sorted(set(self.hierarchy.levels), reverse=True))}
        groups = super().actor_param_groups()
        for group, level in zip(groups, self.hierarchy.levels, strict=True):
            group["lr"] = self.cfg.actor_lr * ratio ** depth[level]
        return groups

    @property
    def alpha(self) -> float:
        return self.schedule(self.env_steps)

    def observe_episodes(self, returns: Tensor) -> None:
        """The top level's mean return per ended episode goes to the schedule (feedback
        schedules such as ``adaptive`` use it)."""
        if self.schedule.feedback:  # schedules of t alone need nothing on the rollout path
            self.schedule.observe(returns[:, list(self.hierarchy.by_level[0])].mean(dim=1))

    def state_dict(self) -> dict[str, Any]:
        return {**super().state_dict(), "schedule": self.schedule.state_dict()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        super().load_state_dict(state)
        self.schedule.load_state_dict(state.get("schedule", {}))

    def response_cascade(
        self, batch: Batch, leader: int, action: Tensor, others: list[Tensor] | None = None
    ) -> dict[int, Tensor]:
        """``a_F(a_i)``: the followers of ``leader`` recomputed level by level with ``action``
        live in their inputs; everyone else keeps its action in ``others`` (default: the
        buffer's; SPEC 3.3).

        The followers' parameters are detached, so the result depends on the leader's
        parameters only through ``action``: each leader's follower loss then differentiates
        to its own ``g_f`` even when all leaders are backpropagated together.
        """
        followers = set(self.hierarchy.followers[leader])
        others = list(batch.act) if others is None else others
        given = {k: a for k, a in enumerate(others) if k not in followers}
        given[leader] = action
        actions = self.hierarchy.cascade(lambda j, x: self.actors[j].frozen(x), batch.obs, given)
        return {j: actions[j] for j in followers}

    def implicit_responses(
        self,
        batch: Batch,
        leader: int,
        action: Tensor,
        others: list[Tensor],
        policy: dict[int, Tensor],
    ) -> tuple[dict[int, Tensor], Tensor]:
        """The followers' actions ``policy`` (the response cascade's values) with the implicit
        slope ``da_F/da_i`` of their critics' argmax at the joint action they form with
        ``action`` and ``others``; the policy path where a sample's slope is not valid
        (:func:`smarl.implicit.implicit_slopes`). Returns them and the fallback fraction."""
        followers = self.hierarchy.followers[leader]
        at = self.with_action(others, {leader: action, **policy})
        joint = torch.cat([a.detach() for a in at], dim=1)  # [B, D]

        def q_of_joint(a: Tensor) -> Tensor:
            return self.critic_values(self.critic, batch.obs, a.expand(self.n, -1, -1))

        levels = [lv for lv in self.hierarchy.by_level if lv[0] in followers]
        slopes, ok = implicit_slopes(
            q_of_joint,
            joint,
            self.action_slices,
            leader,
            levels,
            self.cfg.implicit_max_newton_step,
            self.cfg.implicit_max_slope,
        )
        step = (action - action.detach())[..., None]  # zero, with a_i's gradient
        responses = {
            j: torch.where(
                ok[:, None], policy[j].detach() + (slopes[j] @ step).squeeze(-1), policy[j]
            )
            for j in followers
        }
        return responses, 1.0 - ok.to(action.dtype).mean()

    def actor_gradients(self, batch: Batch) -> tuple[list[list[Tensor]], dict[str, Tensor]]:
        live, preact_penalty = self.live_actions(batch)  # a_i = mu_i(o_i, a_L)
        context = self.update_context(batch, live)  # leaders from the buffer; peers per config
        responses = [self.response_cascade(batch, i, live[i], context[i]) for i in range(self.n)]
        fallback = torch.full((self.n,), torch.nan, device=live[0].device)
        if self.follower_response is FollowerResponse.implicit:
            for i in range(self.n):
                if self.hierarchy.followers[i]:
                    responses[i], fallback[i] = self.implicit_responses(
                        batch, i, live[i], context[i], responses[i]
                    )
        if self.primary_followers is PrimaryFollowers.buffer:  # Q_i(x, a_L, a_i, a_F buffer)
            primary = [self.with_action(context[i], {i: live[i]}) for i in range(self.n)]
        else:  # Q_i(x, a_L, a_i, stop_grad(a_F(a_i)))
            primary = [
                self.with_action(
                    context[i], {i: live[i], **{j: a.detach() for j, a in responses[i].items()}}
                )
                for i in range(self.n)
            ]
        follower = [  # Q_i(x, a_L, stop_grad(a_i), a_F(a_i))
            self.with_action(context[i], {i: live[i].detach(), **responses[i]})
            for i in range(self.n)
        ]
        loss_p = -self.critic_values(self.critic, batch.obs, self.joint_actions(primary)).mean(1)
        loss_f = -self.critic_values(self.critic, batch.obs, self.joint_actions(follower)).mean(1)
        # the regulariser belongs to the primary term; a_i's graph is shared with loss_f
        grads_p = self.actor_grads(
            loss_p + self.cfg.actor_preact_reg * preact_penalty, retain_graph=True
        )
        grads_f = self.actor_grads(loss_f)

        alpha = self.alpha
        grads = []
        for i in range(self.n):
            m = len(self.hierarchy.followers[i])
            if m == 0:  # bottom level: a plain (leader-conditioned) MADDPG actor update
                grads.append(grads_p[i])
                continue
            scale = alpha / m if self.scale is FollowerScale.alpha_over_m else alpha
            g_f = normalise(grads_f[i], self.norm)
            grads.append([gp + scale * gf for gp, gf in zip(grads_p[i], g_f, strict=True)])

        # SPEC 3.5 diagnostics, per role; NaN for the roles that lead nobody. g_p is the primary
        # gradient as applied, so it includes the pre-activation regulariser's (MADDPG's actor
        # loss carries it too); L_p is the critic term alone.
        leads = torch.tensor([bool(f) for f in self.hierarchy.followers], device=loss_p.device)

        def leaders_only(values: Tensor) -> Tensor:
            return torch.where(leads, values.detach(), torch.nan)

        metrics = {
            "actor_loss": loss_p.detach(),
            "L_p": leaders_only(loss_p),
            "L_f": leaders_only(loss_f),
            "g_p_l1": leaders_only(torch.stack([l1_norm(g) for g in grads_p])),
            "g_f_l1": leaders_only(torch.stack([l1_norm(g) for g in grads_f])),
            "alpha": torch.tensor(alpha),
        }
        if self.follower_response is FollowerResponse.implicit:
            metrics["ift_fallback"] = fallback  # per leader: samples on the policy path
        return grads, metrics
