"""Typed config schemas (Hydra structured configs).

The root schema :class:`Config` holds the runner settings; each plugin registers its own group
schema (``algo/maddpg_schema``, ``env/market_schema``, ...) via :mod:`smarl.registry`, and
``conf/<group>/<name>.yaml`` lists it first in its defaults. Hydra then rejects unknown keys and
wrong types when the config is composed, before any training starts.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, OmegaConf


class ConfigError(ValueError):
    """An invalid or incompatible combination of settings, reported in one line."""


@dataclass
class EnvConfig:
    """Fields every environment config has; envs subclass this with their own settings."""

    name: str = MISSING


@dataclass
class ScheduleConfig:
    """Fields every alpha schedule has (SPEC 3.4)."""

    name: str = MISSING
    alpha_max: float = 1.0  # the schedule's value in [0, 1] is multiplied by this
    horizon: int | None = None  # T in p = t / T; None = the run's total_steps


@dataclass
class AlgoConfig:
    """Fields shared by the actor-critic algorithms (SPEC 2, 6)."""

    name: str = MISSING
    actor_hidden: list[int] = field(default_factory=lambda: [64, 64])
    # Output layer of the actors from U(-v, v) (DDPG's 3e-3: initial actions near 0, e.g. a
    # car that drives straight on instead of steering off the road); null = PyTorch default.
    actor_final_init: float | None = None
    critic_hidden: list[int] = field(default_factory=lambda: [64, 64])
    # Clipped double-Q (TD3, Fujimoto et al. 2018): two critics per role, trained on the same
    # target, the target bootstraps from the smaller; counters the overestimation that an actor
    # exploiting one critic's errors causes. The actors follow the first critic.
    twin_critics: bool = False
    # Target policy smoothing (TD3): the critic target's next actions get Gaussian noise of
    # this std, clipped to +-target_noise_clip, then clamped to [-1, 1]; the target then
    # averages Q' over a small action neighbourhood, so that the actors cannot exploit a
    # narrow peak of critic error. 0 disables it (MADDPG, thesis).
    target_noise: float = 0.0
    target_noise_clip: float = 0.5
    # Delayed policy updates (TD3): actors and all targets move once every policy_delay
    # critic updates, so the critics track a slower-moving policy. 1 = every update.
    policy_delay: int = 1
    # Hidden activation of actors and critics: elu | relu (the thesis's) | silu | tanh. Smooth
    # activations make the critic's action-gradient smooth, which the policy gradient needs to
    # land on an equilibrium exactly (measured on the market game, see README).
    activation: str = "elu"
    actor_lr: float = 1e-3
    critic_lr: float = 1e-3
    # Both learning rates decay linearly to lr_final times their start value over total_steps
    # (1 = constant): less SGD jitter at the end, so the final policies sit on the fixed point.
    lr_final: float = 1.0
    gamma: float = 0.95
    tau: float = 0.01  # Polyak rate: theta' <- tau * theta + (1 - tau) * theta'
    grad_clip: float = 0.5  # max L2 norm per agent's gradient; 0 disables clipping
    # Clip the bootstrap value Q'(x', a') to the range a discounted return can have, from the
    # env's reward bounds (EnvSpec.reward_bounds, e.g. the highway's rewards <= 0 give
    # Q' <= 0): [min(r_lo, 0), max(r_hi, 0)] / (1 - gamma). A critic extrapolating far outside
    # it (next states that never occur as inputs, such as the last state of an episode another
    # agent ended) cannot feed that value back into its targets (cf. the target clipping of
    # the HER code, Andrychowicz et al. 2017).
    bound_bootstrap: bool = False
    # Critic regression loss: mse (thesis eq. 2.8) | huber (quadratic within huber_delta of
    # the target, linear beyond). With rare large rewards (a -250 crash among steps in
    # [-1, 0]) the squared errors of the few rare rows set the whole gradient's direction
    # and the bulk of rows stays off its target; Huber bounds each row's pull by huber_delta.
    critic_loss: str = "mse"
    huber_delta: float = 1.0
    # Actor loss + actor_preact_reg * mean(pre-tanh activation^2), as in the MADDPG authors' code:
    # keeps policies out of tanh saturation, where the policy gradient vanishes and an actor
    # pushed to a bound (e.g. a firm at quantity 0) could not come back. 0 disables it.
    actor_preact_reg: float = 1e-3
    # gaussian (action noise) | ou (correlated action noise) | param_noise (smarl.exploration)
    exploration: str = "gaussian"
    noise_std: float = 0.3  # Gaussian action noise at the start of training
    noise_std_final: float = 0.1  # ... annealed linearly to this value
    noise_anneal: float = 0.5  # ... over this fraction of total_steps
    ou_theta: float = 0.15  # exploration=ou: mean reversion per step (correlation ~1/theta steps)
    # Per action dimension factor on the action noise (gaussian, ou) and on the target
    # smoothing noise and its clip (e.g. [1.0, 0.1]: a tenth of the noise on the highway's
    # steering, where noise drives cars off the road before anything is learnt). null = 1.
    noise_scale: list[float] | None = None
    # exploration=param_noise: adaptive parameter noise (thesis sec. 5.2; Plappert et al. 2018)
    param_noise_std: float = 0.2  # initial sigma of the weight noise (the thesis's 0.2)
    param_noise_target: float = 0.2  # target RMS action distance, perturbed vs unperturbed policy
    param_noise_adapt: float = 1.01  # sigma is multiplied / divided by this after every step
    param_noise_interval: int = 0  # exploring steps between new perturbations; 0 = one episode
    param_noise_groups: int = 0  # independent perturbations over the env copies; 0 = one each
    # Running observation normalisation (SPEC 6, author's code; smarl.normalization)
    obs_norm: bool = False
    obs_norm_clip: float = 5.0  # normalised observations are clipped to [-clip, clip]


@dataclass
class Config:
    """Root config: runner settings; ``algo``, ``env`` and ``schedule`` come from their groups."""

    algo: Any = MISSING
    env: Any = MISSING
    schedule: Any = MISSING
    seed: int = 0
    device: str = "cpu"
    total_steps: int = 20_000  # environment steps, counting every copy
    num_envs: int = 64  # copies simulated together (B)
    batch_size: int = 256
    buffer_size: int = 100_000
    # Replay rows of n steps along each agent (smarl.nstep): critic target
    # r_t + ... + gamma^(n-1) r_t+n-1 + gamma^n Q'; 1 = the one-step target of thesis eq. 2.8.
    n_step: int = 1
    warmup_steps: int = 1_000  # no updates before this many steps, acting as warmup_actions says
    # uniform: uniform random actions in [-1, 1] | policy: the (untrained) policies with their
    # exploration noise. Where uniform actions crash at once (the highway's steering), policy
    # warm-up fills the buffer with the states the policies will see.
    warmup_actions: str = "uniform"
    updates_per_step: float = 0.25  # gradient updates per environment step (fractions carry over)
    eval_interval: int = 5_000  # env steps between deterministic evaluations; 0 = only at the end
    eval_episodes: int = 16
    log_interval: int = 1_000  # env steps between TensorBoard scalar writes
    checkpoint_interval: int = 0  # env steps between checkpoints; 0 = only at the end
    keep_checkpoints: int = 3
    progress: bool | None = None  # progress bar; None = only when stderr is a terminal
    torch_threads: int = 1  # one is fastest for these sizes on a small CPU; 0 = torch default
    # A run folder to continue (smarl-run resume=<run folder>): its saved config and newest valid
    # checkpoint are used, in that folder; see README "Resume". null = a new run.
    resume: str | None = None


def steps_for_firms(two_firms: int, per_extra_firm: int, levels: Sequence[int]) -> int:
    """``two_firms + per_extra_firm * (n - 2)`` env steps for ``n = len(levels)`` firms: the
    step rule of ``+experiment=stackelberg_exact`` (``${smarl.steps_for_firms:...}``; each
    extra firm adds a peer or a level whose response the others must learn first)."""
    return int(two_firms) + int(per_extra_firm) * max(len(levels) - 2, 0)


# registered on import, so that every way of reading a config (smarl-run, resume, smarl-eval,
# tests) resolves it
if not OmegaConf.has_resolver("smarl.steps_for_firms"):
    OmegaConf.register_new_resolver("smarl.steps_for_firms", steps_for_firms)


def register_root_schema() -> None:
    ConfigStore.instance().store(name="smarl_schema", node=Config)
