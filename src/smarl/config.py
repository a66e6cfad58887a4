"""Typed config schemas (Hydra structured configs).

The root schema :class:`Config` holds the runner settings; each plugin registers its own group
schema (``schema/algo/maddpg``, ``schema/env/market``, ...) via :mod:`smarl.registry`, and
``conf/<group>/<name>.yaml`` lists it first in its defaults. Hydra then rejects unknown keys and
wrong types when the config is composed, before any training starts.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig, OmegaConf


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


class Activation(str, Enum):
    """Hidden activation of actors and critics. Smooth ones make the critic's action-gradient
    smooth, which the policy gradient needs to land on an equilibrium exactly (docs/market.md)."""

    elu = "elu"
    relu = "relu"  # the thesis's
    silu = "silu"
    tanh = "tanh"


class CriticHead(str, Enum):
    """How a critic depends on the joint action (:mod:`smarl.nets`)."""

    mlp = "mlp"  # one MLP of (x, a) (MADDPG, thesis)
    quadratic = "quadratic"  # c(x) + g(x) . a + a^T H(x) a, c, g, H an MLP of x


class ActorHead(str, Enum):
    """How an actor depends on its leaders' actions (:class:`smarl.nets.Actor`)."""

    mlp = "mlp"  # one MLP of (o_i, a_L(i)) (MADDPG, thesis)
    affine = "affine"  # b(o_i) + W(o_i) a_L(i), b and W an MLP of o_i


class ActorSquash(str, Enum):
    """How an actor maps its last layer into the action box (:class:`smarl.nets.Actor`)."""

    tanh = "tanh"  # DDPG, the thesis
    clip = "clip"  # clamp(pre, -1, 1): the identity inside the box


@dataclass
class ModelConfig:
    """``algo.model``: the actor and critic networks (:mod:`smarl.nets`)."""

    actor_hidden: list[int] = field(default_factory=lambda: [64, 64])
    critic_hidden: list[int] = field(default_factory=lambda: [64, 64])
    activation: Activation = Activation.elu
    # The critics' hidden activation where it should differ from the actors'; null = activation.
    critic_activation: Activation | None = None
    # mlp: Q(x, a) one MLP; quadratic: second order in the joint action with coefficients an
    # MLP of the observations (QuadraticCriticEnsemble): exact for one-shot games quadratic
    # in the actions, such as the market.
    critic_head: CriticHead = CriticHead.mlp
    # mlp: an actor's pre-activation is one MLP of (o_i, a_L(i)); affine: b(o_i) + W(o_i) a_L(i)
    # with b, W an MLP of the observation (smarl.nets.AffineResponse): the class of a quadratic
    # critic's argmax, so a follower's response to its leaders is affine as the critic's is.
    actor_head: ActorHead = ActorHead.mlp
    # tanh: a = tanh(pre); clip: a = clamp(pre, -1, 1), so that an affine response needs no
    # bent pre-activation (smarl.nets.Actor).
    actor_squash: ActorSquash = ActorSquash.tanh
    # Output layer of the actors from U(-v, v) (DDPG's 3e-3: initial actions near 0);
    # null = PyTorch's default initialisation.
    actor_final_init: float | None = None


class CriticLoss(str, Enum):
    mse = "mse"  # thesis eq. 2.8
    huber = "huber"  # quadratic within huber_delta of the target, linear beyond


@dataclass
class CriticConfig:
    """``algo.critic``: how the centralized critics are trained (MADDPG's critic update)."""

    # Clipped double-Q (TD3, Fujimoto et al. 2018): two critics per role, trained on the same
    # target, the target bootstraps from the smaller; the actors follow the first critic.
    twin: bool = False
    # Target policy smoothing (TD3): the critic target's next actions get Gaussian noise of
    # this std, clipped to +-target_noise_clip, then clamped to [-1, 1], so that the actors
    # cannot exploit a narrow peak of critic error. 0 disables it (MADDPG, thesis).
    target_noise: float = 0.0
    target_noise_clip: float = 0.5
    # Delayed policy updates (TD3): actors and all targets move once every policy_delay
    # critic updates. 1 = every update.
    policy_delay: int = 1
    # Regression loss. With rare large rewards (a -250 crash among steps in [-1, 0]) the
    # squared errors of the few rare rows set the gradient's direction; Huber bounds each
    # row's pull by huber_delta.
    loss: CriticLoss = CriticLoss.mse
    huber_delta: float = 1.0
    # Clip the bootstrap value Q'(x', a') to the range a discounted return can have, from the
    # env's reward bounds (EnvSpec.reward_bounds): [min(r_lo, 0), max(r_hi, 0)] / (1 - gamma),
    # so a critic extrapolating on next states it never trains on cannot feed that back.
    bound_bootstrap: bool = False
    # L2 penalty on the critics' parameters, added to the critic loss as l2 / 2 * ||theta||^2
    # (Adam's coupled weight_decay); the thesis's critic_l2_reg 1e-2 (SPEC 6, author's code).
    # 0 = none.
    l2: float = 0.0
    # Standardise the critics' action inputs: each action dimension enters as (a - m) / s, m and
    # s^2 moving averages, at this rate per critic update, of the training batches' mean and
    # variance (smarl.normalization.ActionStandardizer). A firm near q = 0 explores 0.1 around
    # a = -0.9: raw, the critic fits its own action's effect last, and the firm's policy
    # follows that unfitted gradient. 0 = raw actions.
    action_norm_rate: float = 0.0


class PeerActions(str, Enum):
    """Where an actor update takes its peers' actions from (``algo.peer_actions``)."""

    buffer = "buffer"  # the stored, explored actions (MADDPG, Lowe et al. 2017, Alg. 1)
    policy = "policy"  # the peers' current policies at the stored observations and leaders


@dataclass
class AlgoConfig:
    """Fields shared by the actor-critic algorithms (SPEC 2, 6); the single source of their
    defaults (``conf/algo/*.yaml`` carry only what differs)."""

    name: str = MISSING
    model: ModelConfig = field(default_factory=ModelConfig)
    critic: CriticConfig = field(default_factory=CriticConfig)
    # The exploration strategy, a config group of its own (``algo/exploration=gaussian|ou|
    # param_noise``, :mod:`smarl.exploration`). null = Gaussian action noise with its defaults
    # (what a config built in Python without one gets; Hydra always fills the group).
    exploration: Any = None
    actor_lr: float = 1e-3
    critic_lr: float = 1e-3
    # Both learning rates decay linearly to lr_final times their start value over total_steps
    # (1 = constant): less SGD jitter at the end, so the final policies sit on the fixed point.
    lr_final: float = 1.0
    gamma: float = 0.95
    tau: float = 0.01  # Polyak rate: theta' <- tau * theta + (1 - tau) * theta'
    grad_clip: float = 0.5  # max L2 norm per agent's gradient; 0 disables clipping
    # Actor loss + actor_preact_reg * mean(pre-tanh activation^2), as in the MADDPG authors'
    # code: keeps policies out of tanh saturation, where the policy gradient vanishes and an
    # actor pushed to a bound (e.g. a firm at quantity 0) could not come back. 0 disables it.
    actor_preact_reg: float = 1e-3
    # Per action dimension factor on the action noise (gaussian, ou) and on the critic's
    # target smoothing noise and its clip (e.g. [1.0, 0.1]: a tenth on the highway's steering).
    # null = 1 everywhere.
    noise_scale: list[float] | None = None
    # The actions of a role's peers (the other roles on its level) in its actor update.
    # "buffer": what they executed; a best response to those is one to their exploration
    # noise, which a bound clips one-sidedly (a firm at q = 0 floods the data with
    # q > 0), and to their policies of the last few thousand steps (stale). "policy": their
    # current policies at the stored observations and leaders' actions, so that peers
    # best-respond to each other as the level's Nash game defines (docs/market-hierarchies.md
    # "Peers at their current policies"). The critic is still trained on what was executed.
    peer_actions: PeerActions = PeerActions.buffer
    # Running observation normalisation (SPEC 6, author's code; smarl.normalization)
    obs_norm: bool = False
    obs_norm_clip: float = 5.0  # normalised observations are clipped to [-clip, clip]


class WarmupActions(str, Enum):
    uniform = "uniform"  # uniform random actions in [-1, 1]
    # the (untrained) policies with their exploration noise: where uniform actions crash at
    # once, the buffer then holds the states the policies will see
    policy = "policy"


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
    warmup_actions: WarmupActions = WarmupActions.uniform
    updates_per_step: float = 0.25  # gradient updates per environment step (fractions carry over)
    eval_interval: int = 5_000  # env steps between deterministic evaluations; 0 = only at the end
    eval_episodes: int = 16
    log_interval: int = 1_000  # env steps between TensorBoard scalar writes
    checkpoint_interval: int = 0  # env steps between checkpoints; 0 = only at the end
    keep_checkpoints: int = 3
    progress: bool | None = None  # progress bar; None = only when stderr is a terminal
    torch_threads: int = 1  # one is fastest for these sizes on a small CPU; 0 = torch default
    # After training, improve the run's actors by rollouts distilled by DAgger (improve=rollout,
    # beyond the thesis; the keys of smarl.improve.ImproveConfig, checked before training);
    # null = none. Envs whose state can be copied only (the highway).
    improve: Any = None
    # A run folder to continue (smarl-run resume=<run folder>): its saved config and newest valid
    # checkpoint are used, in that folder; see docs/running.md "Resume". null = a new run.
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


# algo keys of smarl <= 0.1.0's flat AlgoConfig that now live in algo.model / critic /
# exploration: a saved config holding one is from before that split.
FLAT_ALGO_KEYS = (
    "actor_hidden",
    "critic_hidden",
    "activation",
    "actor_final_init",
    "twin_critics",
    "target_noise",
    "policy_delay",
    "critic_loss",
    "bound_bootstrap",
    "noise_std",
    "param_noise_std",
)
# Config keys that may differ between a run and its resumption without changing any result
# (checked by smarl.checkpoint.check_same_run; the only keys `smarl-run resume=` accepts).
RESUME_FREE_KEYS = ("resume", "progress")
# Keys that change nothing unless another key has a value: dotted key -> (that key, the value).
# Where such a key is inert, a run neither names a group by it (smarl.plot) nor refuses a resume
# over it (smarl.checkpoint): its default may change between runs, as the Newton guard's did.
INERT_UNLESS = {
    "algo.implicit_max_newton_step": ("algo.follower_response", "implicit"),
    "algo.implicit_max_slope": ("algo.follower_response", "implicit"),
}


def is_inert(config: dict[str, Any], key: str) -> bool:
    """``key`` (dotted) changes nothing in the nested ``config`` (:data:`INERT_UNLESS`)."""
    condition = INERT_UNLESS.get(key)
    return condition is not None and _dotted(config, condition[0]) != condition[1]


def drop_inert(config: dict[str, Any]) -> dict[str, Any]:
    """A copy of the nested ``config`` without the keys that are inert in it."""
    out = copy.deepcopy(config)
    for key in INERT_UNLESS:
        if is_inert(config, key):
            *parents, leaf = key.split(".")
            node = out
            for part in parents:
                node = node.get(part) if isinstance(node, dict) else None
            if isinstance(node, dict):
                node.pop(leaf, None)
    return out


def _dotted(config: dict[str, Any], key: str) -> Any:
    node: Any = config
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def register_schemas() -> None:
    """Store the root schema and every plugin's group schema in Hydra's ConfigStore."""
    from smarl.improve import improve_schema
    from smarl.registry import load_plugins

    store = ConfigStore.instance()
    store.store(name="smarl_schema", node=Config)
    store.store(group="schema/improve", name="rollout", node=improve_schema())
    load_plugins()


# ---------------------------------------------------------------------- run configs
def config_container(cfg: DictConfig) -> dict[str, Any]:
    """``cfg`` as plain data (enums as their names) for checkpoints and comparisons."""
    return OmegaConf.to_container(cfg, resolve=True, enum_to_str=True)  # type: ignore[return-value]


def typed_config(container: dict[str, Any] | DictConfig) -> DictConfig:
    """A run's saved config (``.hydra/config.yaml`` or a checkpoint's) as a typed config.

    The group schemas are looked up by the plugin names the config holds, so the result has
    the same types and validation as one composed by Hydra, without needing Hydra's global
    state (this runs inside a Hydra app on resume). Keys the schemas do not know are rejected.
    """
    from smarl.registry import ALGOS, ENVS, EXPLORATIONS, SCHEDULES

    saved = OmegaConf.create(container) if isinstance(container, dict) else container
    saved = OmegaConf.masked_copy(saved, [k for k in saved if k != "hydra"])
    flat = [key for key in FLAT_ALGO_KEYS if OmegaConf.select(saved, f"algo.{key}") is not None]
    if flat:
        raise ConfigError(
            f"the saved config is from smarl before algo.model/critic/exploration existed "
            f"(flat keys: algo.{', algo.'.join(flat)}); this smarl cannot continue or read it"
        )
    root = OmegaConf.structured(Config)
    groups = (("algo", ALGOS), ("env", ENVS), ("schedule", SCHEDULES))
    for group, registry in (*groups, ("algo.exploration", EXPLORATIONS)):  # parents first
        name = OmegaConf.select(saved, f"{group}.name")
        if name is None:
            if group == "algo.exploration":
                continue  # null: the Gaussian default (AlgoConfig.exploration)
            raise ConfigError(f"the saved config has no {group}.name")
        schema = registry.config(str(name))
        node = OmegaConf.structured(schema) if schema is not None else {}
        OmegaConf.update(root, group, node, merge=False)
    try:
        return OmegaConf.merge(root, saved)  # type: ignore[return-value]
    except Exception as err:  # omegaconf's validation errors: say which key, in one line
        message = str(err).split("\n")[0]
        raise ConfigError(f"the saved config does not fit the schemas: {message}") from None


def load_run_config(run_dir: str | Path) -> DictConfig:
    """The typed config saved with the run in ``run_dir`` (Hydra's ``.hydra/config.yaml``)."""
    path = Path(run_dir) / ".hydra" / "config.yaml"
    if not path.is_file():
        raise ConfigError(f"{run_dir} is not a run folder: {path} does not exist")
    return typed_config(OmegaConf.load(path))
