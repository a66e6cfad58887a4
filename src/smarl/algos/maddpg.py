"""MADDPG (SPEC 2; thesis sec. 2.2.1, Alg. 1; Lowe et al. 2017).

Per role ``i``: an actor ``mu_i`` and a centralized critic ``Q_i(x, a_0, ..., a_N-1)`` that sees the
global state ``x`` (all observations) and **every** agent's action, with Polyak-averaged targets.

* critic:  minimise ``(Q_i(x, a) - y_i)^2``, ``y_i = r_i + gamma (1 - done) Q'_i(x', a')``,
  ``a'_k = mu'_k(o'_k)``                                                      (thesis eq. 2.8)
* actor:   minimise ``-Q_i(x, a_0, .., a_i = mu_i(o_i), .., a_N-1)``, others from the buffer

MADDPG runs with every agent on one level (:meth:`Hierarchy.flat`): nobody sees another's action.
SMARL (:mod:`smarl.algos.smarl`) subclasses this with the env's hierarchy and adds the
Stackelberg parts; the helpers below are written for any hierarchy so that both share them.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import torch
from torch import Tensor, nn
from torch.nn import functional as F

from smarl.algos.base import Algorithm, TrainContext
from smarl.buffer import Batch
from smarl.config import (
    ActorHead,
    ActorSquash,
    AlgoConfig,
    ConfigError,
    CriticHead,
    CriticLoss,
    PeerActions,
)
from smarl.exploration import Exploration, ExplorationSetup, make_exploration
from smarl.hierarchy import Hierarchy
from smarl.nets import Actor, CriticEnsemble, QuadraticCriticEnsemble, polyak_update_
from smarl.normalization import ActionStandardizer, ObservationNormalizer
from smarl.registry import ALGOS


@dataclass
class MaddpgConfig(AlgoConfig):
    name: str = "maddpg"


def make_adam(params: Any, lr: float, weight_decay: float = 0.0) -> torch.optim.Adam:
    """Adam with the fused kernel (one op for all parameters: several times faster for the
    small networks used here than the per-tensor loop)."""
    return torch.optim.Adam(params, lr=lr, weight_decay=weight_decay, fused=True)


def reorder_to_next_roles(next_obs: list[Tensor], next_role: Tensor | None) -> list[Tensor]:
    """Put ``o_t+1`` (stored in the role order of ``t``) into the role order of ``t+1``.

    ``next_role[b, k]`` is the role at ``t+1`` of the agent that held role ``k`` at ``t``
    (SPEC 1, position-based hierarchy). ``None`` means the roles did not change.
    """
    if next_role is None:
        return next_obs
    stacked = torch.stack(next_obs, dim=1)  # [B, N, o]; role-based envs have equal obs sizes
    index = next_role.unsqueeze(-1).expand_as(stacked)
    return list(torch.zeros_like(stacked).scatter_(1, index, stacked).unbind(dim=1))


@ALGOS.register("maddpg", config=MaddpgConfig)
class MADDPG(Algorithm):
    """Multi-agent DDPG with centralized critics; the base of SMARL and M3DDPG."""

    def __init__(self, cfg: Any, ctx: TrainContext) -> None:
        super().__init__(cfg, ctx)
        self.check_update_settings()
        spec = self.spec
        self.n = spec.n_roles
        self.hierarchy = self.make_hierarchy()
        self.actors = nn.ModuleList(
            Actor(
                self.hierarchy.policy_input_dim(i, spec.obs_dims, spec.act_dims),
                spec.act_dims[i],
                cfg.model.actor_hidden,
                cfg.model.activation,
                cfg.model.actor_final_init,
                ActorSquash(cfg.model.actor_squash).value,
                ActorHead(cfg.model.actor_head).value,
                leader_dim=self.hierarchy.policy_input_dim(i, spec.obs_dims, spec.act_dims)
                - spec.obs_dims[i],
            )
            for i in range(self.n)
        ).to(self.device)
        # each actor's parameters, listed once: the update's gradient plumbing walks them
        # every step (load_state_dict copies into these tensors, so the lists stay valid)
        self.actor_params = [list(actor.parameters()) for actor in self.actors]
        self.heads = 2 if cfg.critic.twin else 1  # critics per role; member h * N + i
        members, obs_dim, act_dim = self.heads * self.n, sum(spec.obs_dims), sum(spec.act_dims)
        hidden = cfg.model.critic_hidden
        critic_activation = cfg.model.critic_activation or cfg.model.activation
        if CriticHead(cfg.model.critic_head) is CriticHead.quadratic:
            critic: CriticEnsemble = QuadraticCriticEnsemble(
                members, obs_dim, act_dim, hidden, critic_activation
            )
        else:
            critic = CriticEnsemble(members, obs_dim + act_dim, hidden, critic_activation)
        self.critic = critic.to(self.device)
        self.target_actors = copy.deepcopy(self.actors).requires_grad_(False)
        self.target_critic = copy.deepcopy(self.critic).requires_grad_(False)
        # Adam is elementwise: one optimiser over all actors equals one optimiser per actor.
        self.actor_opt = make_adam(self.actor_param_groups(), cfg.actor_lr)
        self.critic_opt = make_adam(self.critic.parameters(), cfg.critic_lr, cfg.critic.l2)
        # the configured (start) learning rates, which lr_final decays from; kept outside the
        # optimisers' param_groups, so that loading an optimiser state does not replace them
        self.base_lrs = [
            group["lr"] for group in [*self.actor_opt.param_groups, *self.critic_opt.param_groups]
        ]
        self.noise_scale = self.make_noise_scale()
        self.exploration = self.make_exploration()
        self.bootstrap_bounds = self.make_bootstrap_bounds()
        # target policy smoothing noise (algo.critic.target_noise), its own stream so that
        # turning it on does not change the exploration noise
        self.target_noise_rng = torch.Generator(device=self.device)
        self.target_noise_rng.manual_seed(self.ctx.seed + 104729)
        # Running observation statistics (SPEC 6); None = the networks see raw observations.
        self.obs_normalizer = (
            ObservationNormalizer(spec.obs_dims, cfg.obs_norm_clip, self.device)
            if cfg.obs_norm
            else None
        )
        # The critics' action standardisation (algo.critic.action_norm_rate); None = raw actions.
        rate = float(cfg.critic.action_norm_rate)
        if not 0.0 <= rate <= 1.0:
            raise ConfigError(f"algo.critic.action_norm_rate must be in [0, 1], got {rate}")
        self.action_norm = (
            ActionStandardizer(sum(spec.act_dims), rate, self.device) if rate > 0 else None
        )
        self.updates = 0

    # ------------------------------------------------------------------ construction hooks
    def make_hierarchy(self) -> Hierarchy:
        """MADDPG ignores the env's levels: all agents act simultaneously (SPEC 2)."""
        return Hierarchy.flat(self.spec.n_roles)

    def actor_param_groups(self) -> list[dict[str, Any]]:
        """One optimiser parameter group per actor, each with its learning rate."""
        return [{"params": params, "lr": self.cfg.actor_lr} for params in self.actor_params]

    def make_exploration(self) -> Exploration:
        """``algo.exploration`` (a registered strategy, :mod:`smarl.exploration`)."""
        generator = torch.Generator(device=self.device)
        generator.manual_seed(self.ctx.seed + 7919)
        setup = ExplorationSetup(
            self.actors,
            self.ctx.total_steps,
            self.spec.episode_length,
            generator,
            self.noise_scale,
        )
        return make_exploration(self.cfg.exploration, setup)

    def make_noise_scale(self) -> Tensor | None:
        """``algo.noise_scale`` as a ``[act_dim]`` tensor (one factor per action dimension)."""
        scale = self.cfg.noise_scale
        if scale is None:
            return None
        dims = set(self.spec.act_dims)
        if len(dims) != 1 or len(scale) != self.spec.act_dims[0]:
            raise ConfigError(
                f"algo.noise_scale has {len(scale)} factors; it needs one per action dimension "
                f"and equal action sizes for all roles (this env's: {list(self.spec.act_dims)})"
            )
        if any(f < 0 for f in scale):
            raise ConfigError(f"algo.noise_scale factors must be >= 0, got {list(scale)}")
        return torch.tensor([float(f) for f in scale], device=self.device)

    def check_update_settings(self) -> None:
        """One clear error for an invalid setting (learning rates, actor init, TD3, critic loss,
        critic L2, the observation clip)."""
        cfg = self.cfg
        for key in ("actor_lr", "critic_lr"):
            if not getattr(cfg, key) > 0:
                raise ConfigError(f"algo.{key} must be > 0, got {getattr(cfg, key)}")
        if not 0.0 <= cfg.tau <= 1.0:  # 0: frozen targets
            raise ConfigError(f"algo.tau must be in [0, 1], got {cfg.tau}")
        if not 0.0 <= cfg.gamma <= 1.0:
            raise ConfigError(f"algo.gamma must be in [0, 1], got {cfg.gamma}")
        if cfg.grad_clip < 0:
            raise ConfigError(f"algo.grad_clip must be >= 0 (0 = off), got {cfg.grad_clip}")
        if not 0.0 < cfg.lr_final <= 1.0:
            raise ConfigError(f"algo.lr_final must be in (0, 1], got {cfg.lr_final}")
        critic = cfg.critic
        if critic.target_noise < 0 or critic.target_noise_clip < 0:
            raise ConfigError(
                f"algo.critic.target_noise ({critic.target_noise}) and "
                f"algo.critic.target_noise_clip ({critic.target_noise_clip}) must be >= 0"
            )
        if cfg.model.actor_final_init is not None and cfg.model.actor_final_init <= 0:
            raise ConfigError(
                f"algo.model.actor_final_init must be > 0 or null, got {cfg.model.actor_final_init}"
            )
        if critic.policy_delay < 1:
            raise ConfigError(f"algo.critic.policy_delay must be >= 1, got {critic.policy_delay}")
        if critic.huber_delta <= 0:
            raise ConfigError(f"algo.critic.huber_delta must be > 0, got {critic.huber_delta}")
        if critic.l2 < 0:
            raise ConfigError(f"algo.critic.l2 must be >= 0 (0 = off), got {critic.l2}")
        if not cfg.obs_norm_clip > 0:
            raise ConfigError(f"algo.obs_norm_clip must be > 0, got {cfg.obs_norm_clip}")

    def make_bootstrap_bounds(self) -> tuple[float, float] | None:
        """``algo.critic.bound_bootstrap``: the range of a discounted return, from the rewards."""
        if not self.cfg.critic.bound_bootstrap:
            return None
        if self.spec.reward_bounds is None:
            raise ConfigError(
                "algo.critic.bound_bootstrap=true needs an env that declares its reward bounds "
                "(EnvSpec.reward_bounds); this one does not"
            )
        if not 0.0 <= self.cfg.gamma < 1.0:
            raise ConfigError(
                f"algo.critic.bound_bootstrap=true needs gamma < 1, got {self.cfg.gamma}"
            )
        low, high = self.spec.reward_bounds
        horizon = 1.0 / (1.0 - self.cfg.gamma)
        return min(low, 0.0) * horizon, max(high, 0.0) * horizon

    # ------------------------------------------------------------------ acting
    @torch.no_grad()
    def act(self, obs: list[Tensor], explore: bool) -> list[Tensor]:
        """Level by level, each level's executed (noisy) actions fed to the levels below (3.1).

        Observations are normalised with the statistics as they are (acting never updates
        them: only :meth:`observe` does, so evaluation sees frozen statistics)."""
        obs = self.normalise_obs(obs)
        if not explore:
            return self.hierarchy.cascade(lambda i, x: self.actors[i](x), obs)
        self.exploration.begin_step()
        return self.hierarchy.cascade(
            lambda i, x: self.exploration.action(i, self.actors[i], x), obs
        )

    def observe(self, obs: list[Tensor]) -> None:
        """The runner's training observations update the running statistics (SPEC 6)."""
        if self.obs_normalizer is not None:
            self.obs_normalizer.update(obs)

    def normalise_obs(self, obs: Sequence[Tensor]) -> list[Tensor]:
        """What the networks see of ``obs``: normalised and clipped if ``algo.obs_norm``."""
        return list(obs) if self.obs_normalizer is None else self.obs_normalizer(obs)

    def set_progress(self, env_steps: int) -> None:
        super().set_progress(env_steps)
        self.exploration.env_steps = env_steps
        # linear learning-rate decay (algo.lr_final); a function of env_steps, so resumable
        progress = min(env_steps / max(self.ctx.total_steps, 1), 1.0)
        factor = 1.0 - (1.0 - self.cfg.lr_final) * progress
        groups = [*self.actor_opt.param_groups, *self.critic_opt.param_groups]
        for group, base_lr in zip(groups, self.base_lrs, strict=True):
            group["lr"] = base_lr * factor

    # ------------------------------------------------------------------ shared helpers
    def joint_actions(self, per_member: Sequence[Sequence[Tensor]]) -> Tensor:
        """Critic action input ``[N, B, sum(act_dims)]``: member ``i`` sees ``per_member[i]``."""
        return torch.stack([torch.cat(list(actions), dim=1) for actions in per_member])

    def critic_heads(self, critic: CriticEnsemble, obs: Sequence[Tensor], joint: Tensor) -> Tensor:
        """``Q_i(x, joint[i])`` of every critic head and role: ``[heads, N, B]``."""
        state = torch.cat(list(obs), dim=1)
        if self.action_norm is not None:
            joint = self.action_norm(joint)
        members = self.heads * self.n
        inputs = torch.cat([state.expand(members, -1, -1), joint.repeat(self.heads, 1, 1)], dim=2)
        return critic(inputs).view(self.heads, self.n, -1)

    def critic_values(self, critic: CriticEnsemble, obs: Sequence[Tensor], joint: Tensor) -> Tensor:
        """``Q_i(x, joint[i])`` for every role ``i`` (first head): ``[N, B]``; ``x`` = all
        observations. What the actors (and M3DDPG's adversary) differentiate."""
        return self.critic_heads(critic, obs, joint)[0]

    def live_actions(self, batch: Batch) -> tuple[list[Tensor], Tensor]:
        """``a_i = mu_i(o_i, a_L(i))`` for every role (leaders' actions from the buffer), and the
        pre-tanh penalty ``mean(pre_i^2)`` per role ``[N]`` (see ``actor_preact_reg``)."""
        pre = [
            self.actors[i].net(self.hierarchy.policy_input(i, batch.obs[i], batch.act))
            for i in range(self.n)
        ]
        actions = [actor.squash(p) for actor, p in zip(self.actors, pre, strict=True)]
        return actions, torch.stack([p.pow(2).mean() for p in pre])

    def target_actions(self, next_obs: list[Tensor]) -> list[Tensor]:
        """Target policies' actions at ``x'``, level by level (SPEC 3.2; flat for MADDPG).

        With ``algo.critic.target_noise`` each action is smoothed (TD3) before the levels below see
        it, as executed actions are when acting."""
        return self.hierarchy.cascade(
            lambda i, x: self.smooth_target_action(self.target_actors[i](x)), next_obs
        )

    def smooth_target_action(self, action: Tensor) -> Tensor:
        """``clamp(a + clip(eps, -c, c), -1, 1)``, ``eps ~ N(0, target_noise^2)`` (TD3); with
        ``algo.noise_scale`` both the noise and the clip ``c`` are scaled per dimension."""
        if self.cfg.critic.target_noise == 0:
            return action
        noise = torch.randn(
            action.shape, generator=self.target_noise_rng, device=action.device
        ).mul_(self.cfg.critic.target_noise)
        clip = self.cfg.critic.target_noise_clip
        noise.clamp_(-clip, clip)
        if self.noise_scale is not None:
            noise.mul_(self.noise_scale)  # scaling after clipping = clipping at c * scale
        return (action + noise).clamp_(-1.0, 1.0)

    # ------------------------------------------------------------------ update
    def update(self, batch: Batch) -> dict[str, Tensor]:
        # The buffer holds raw observations; the current statistics apply to o_t here and to
        # o_t+1 in critic_target, after it is put into the role order of t+1 (whose role
        # statistics then apply).
        batch = replace(batch, obs=self.normalise_obs(batch.obs))
        metrics = self.critic_update(batch)
        if self.updates % self.cfg.critic.policy_delay == 0:  # TD3's delayed policy update
            metrics.update(self.actor_update(batch))
            polyak_update_(self.target_actors, self.actors, self.cfg.tau)
            polyak_update_(self.target_critic, self.critic, self.cfg.tau)
        metrics.update(self.exploration.diagnostics())
        self.updates += 1
        return metrics

    def adversarial_joint(
        self, critic: CriticEnsemble, obs: Sequence[Tensor], joint: Tensor
    ) -> Tensor:
        """The critic's action input after any adversarial change of the *other* agents'
        actions; the hook M3DDPG overrides (SPEC 4). MADDPG keeps the actions as they are.

        ``joint[i]`` is member ``i``'s joint action ``[B, sum(act_dims)]``, evaluated by
        ``critic`` at the observations ``obs``; the result must keep member ``i``'s own action.
        """
        return joint

    @torch.no_grad()
    def critic_target(self, batch: Batch) -> Tensor:
        """``y_i = r_i + gamma (1 - done) Q'_j(x', a')`` per role ``i``: ``[B, N]``.

        ``x'`` and ``a'`` are in the role order of ``t+1``; ``j`` is the role that role ``i``'s
        agent holds at ``t+1`` (``j = i`` unless the hierarchy is position-based).

        Position-based hierarchy (SPEC 1, thesis 3.2.3): a row's ``r_i`` and ``o'_i`` belong to
        the physical agent that held role ``i`` at ``t``, and ``next_role[b, i]`` is the role it
        holds at ``t+1``. So ``o'`` is put into the role order of ``t+1`` first (and normalised
        with the statistics of those roles); target policy ``k`` then acts on the observation
        of the agent holding role ``k`` at ``t+1``, after the target actions of its leaders at
        ``t+1`` (SMARL, eq. 3.8); every target critic is evaluated on that ``(x', a')``; and
        role ``i``'s bootstrap is ``Q'_j`` of its agent's new role ``j``, the value of where
        that agent actually stands. Checked by hand in tests/test_highway_training.py.
        """
        not_done = 1.0 - batch.done  # [B, N]: per role, e.g. only the vehicle that crashed
        if not bool(not_done.any()):
            # no row bootstraps (one-step episodes: the market): y = r exactly, and the target
            # networks' pass, a third of a critic update, is skipped
            return batch.reward
        return self.td_target(batch, self.bootstrap_values(batch))

    @torch.no_grad()
    def bootstrap_values(self, batch: Batch) -> Tensor:
        """``Q'_k(x', a')`` for every role ``k`` of ``t+1``, ``[B, N]``: the target actors act
        (after M3DDPG's perturbation, eq. 2.10), the smaller of twin critics (clipped double-Q),
        inside ``bootstrap_bounds`` when set."""
        next_obs = self.normalise_obs(reorder_to_next_roles(batch.next_obs, batch.next_role))
        next_actions = self.target_actions(next_obs)
        joint = self.joint_actions([next_actions] * self.n)
        joint = self.adversarial_joint(self.target_critic, next_obs, joint)  # M3DDPG eq. 2.10
        q_next = self.critic_heads(self.target_critic, next_obs, joint).amin(dim=0).T
        if self.bootstrap_bounds is not None:
            q_next = q_next.clamp(*self.bootstrap_bounds)
        return q_next

    def td_target(self, batch: Batch, q_next: Tensor) -> Tensor:
        """``y_i = r_i + gamma (1 - done_i) Q'_j``, ``j`` role ``i``'s agent's role at ``t+1``."""
        not_done = 1.0 - batch.done
        if batch.next_role is not None:
            q_next = q_next.gather(1, batch.next_role)
        # gamma, or gamma^m for n-step rows (smarl.nstep: r is then an m-step reward sum)
        discount = self.cfg.gamma if batch.discount is None else batch.discount[:, None]
        return batch.reward + discount * not_done * q_next

    def critic_update(self, batch: Batch) -> dict[str, Tensor]:
        if self.action_norm is not None:
            self.action_norm.update(torch.cat(list(batch.act), dim=1))
        q = self.critic_heads(self.critic, batch.obs, self.joint_actions([batch.act] * self.n))
        target = self.critic_target(batch).T.expand_as(q)  # [heads, N, B]
        if self.cfg.critic.loss == CriticLoss.huber:
            errors = F.huber_loss(q, target, reduction="none", delta=self.cfg.critic.huber_delta)
        else:
            errors = (q - target).pow(2)
        loss = errors.mean(dim=2)  # [heads, N], one TD loss per critic
        self.critic_opt.zero_grad(set_to_none=True)
        loss.sum().backward()  # members are independent: the sum gives each its own gradient
        if self.cfg.grad_clip > 0:
            self.critic.clip_member_grads_(self.cfg.grad_clip)
        self.critic_opt.step()
        return {"critic_loss": loss.detach().mean(dim=0), "q_mean": q.detach().mean(dim=(0, 2))}

    def actor_update(self, batch: Batch) -> dict[str, Tensor]:
        grads, metrics = self.actor_gradients(batch)
        self.apply_actor_grads(grads)
        return metrics

    def actor_gradients(self, batch: Batch) -> tuple[list[list[Tensor]], dict[str, Tensor]]:
        """Per-actor gradient of ``-Q_i(x, a_i = mu_i(o_i, a_L), a_-i per update_context)``
        (thesis Alg. 1), before clipping; and the losses."""
        live, preact_penalty = self.live_actions(batch)
        per_member = [
            self.with_action(others, {i: live[i]})
            for i, others in enumerate(self.update_context(batch, live))
        ]
        joint = self.adversarial_joint(self.critic, batch.obs, self.joint_actions(per_member))
        q = self.critic_values(self.critic, batch.obs, joint)  # M3DDPG eq. 2.9 if perturbed
        loss = -q.mean(dim=1)  # [N]; loss[i] depends on actor i only
        regularised = loss + self.cfg.actor_preact_reg * preact_penalty
        return self.actor_grads(regularised), {"actor_loss": loss.detach()}

    # ------------------------------------------------------------------ gradient plumbing
    def update_context(self, batch: Batch, live: Sequence[Tensor]) -> list[list[Tensor]]:
        """Per role ``i``, every role's action as ``i``'s actor update sees it before its own
        (and, in SMARL, its followers') are swapped in: the buffer's, with ``i``'s peers at
        their current policies' actions ``live`` (detached) where ``algo.peer_actions`` is
        ``policy``."""
        if PeerActions(self.cfg.peer_actions) is PeerActions.buffer:
            return [list(batch.act)] * self.n
        now = [a.detach() for a in live]
        return [
            self.with_action(batch.act, {k: now[k] for k in self.hierarchy.peers[i]})
            for i in range(self.n)
        ]

    @staticmethod
    def with_action(actions: Sequence[Tensor], replace: dict[int, Tensor]) -> list[Tensor]:
        """A copy of ``actions`` with the roles in ``replace`` swapped for the given tensors."""
        return [replace.get(k, a) for k, a in enumerate(actions)]

    def actor_grads(self, loss: Tensor, retain_graph: bool = False) -> list[list[Tensor]]:
        """Gradient of ``loss.sum()`` w.r.t. each actor's parameters, grouped per actor.

        Valid as per-actor gradients only where ``loss[i]`` depends on no other actor's
        parameters (callers arrange that with ``stop_grad`` / detached parameters).
        """
        params = self.actor_params
        flat = torch.autograd.grad(
            loss.sum(),
            [p for ps in params for p in ps],
            retain_graph=retain_graph,
            allow_unused=True,
        )
        grads, k = [], 0
        for ps in params:
            pairs = zip(ps, flat[k : k + len(ps)], strict=True)
            grads.append([torch.zeros_like(p) if g is None else g for p, g in pairs])
            k += len(ps)
        return grads

    def apply_actor_grads(self, grads: list[list[Tensor]]) -> None:
        """Set the actors' gradients, clip each actor's separately, take an optimiser step."""
        for params, actor_grads in zip(self.actor_params, grads, strict=True):
            for p, g in zip(params, actor_grads, strict=True):
                p.grad = g
            if self.cfg.grad_clip > 0:
                nn.utils.clip_grad_norm_(params, self.cfg.grad_clip, foreach=True)
        self.actor_opt.step()

    # ------------------------------------------------------------------ checkpoints
    @torch.no_grad()
    def critic_estimates(self, batch: Batch) -> dict[str, Tensor]:
        """See :meth:`Algorithm.critic_estimates`; ``batch`` holds raw observations."""
        batch = Batch(**{**vars(batch), "obs": self.normalise_obs(batch.obs)})
        q_next = self.bootstrap_values(batch)  # the very values (and noise) the targets use
        target = self.td_target(batch, q_next)
        q = self.critic_values(self.critic, batch.obs, self.joint_actions([batch.act] * self.n))
        return {"target": target, "q": q, "q_next": q_next.T}

    def state_dict(self) -> dict[str, Any]:
        return {
            "actors": self.actors.state_dict(),
            "critic": self.critic.state_dict(),
            "target_actors": self.target_actors.state_dict(),
            "target_critic": self.target_critic.state_dict(),
            "actor_opt": self.actor_opt.state_dict(),
            "critic_opt": self.critic_opt.state_dict(),
            "exploration": self.exploration.state_dict(),
            "obs_norm": None if self.obs_normalizer is None else self.obs_normalizer.state_dict(),
            "action_norm": None if self.action_norm is None else self.action_norm.state_dict(),
            "target_noise_rng": self.target_noise_rng.get_state(),
            "updates": self.updates,
            "env_steps": self.env_steps,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.actors.load_state_dict(state["actors"])
        self.critic.load_state_dict(state["critic"])
        self.target_actors.load_state_dict(state["target_actors"])
        self.target_critic.load_state_dict(state["target_critic"])
        self.actor_opt.load_state_dict(state["actor_opt"])
        self.critic_opt.load_state_dict(state["critic_opt"])
        self.exploration.load_state_dict(state["exploration"])
        if self.obs_normalizer is not None:
            if state.get("obs_norm") is None:
                raise ValueError("checkpoint has no observation statistics but algo.obs_norm=true")
            self.obs_normalizer.load_state_dict(state["obs_norm"])
        if self.action_norm is not None:
            if state.get("action_norm") is None:
                raise ValueError(
                    "checkpoint has no action statistics but algo.critic.action_norm_rate > 0"
                )
            self.action_norm.load_state_dict(state["action_norm"])
        if "target_noise_rng" in state:  # absent in checkpoints from before TD3 smoothing
            self.target_noise_rng.set_state(state["target_noise_rng"])
        self.updates = int(state["updates"])
        self.set_progress(int(state["env_steps"]))
