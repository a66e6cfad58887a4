"""What ``smarl-improve`` and ``improve=rollout`` are set by: :class:`ImproveConfig`, checked
from the command line, from Hydra (:func:`improve_config`, :func:`improve_schema`)."""

from __future__ import annotations

import copy
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field, fields, make_dataclass
from typing import Any, get_type_hints

from smarl.config import ConfigError


@dataclass
class ImproveConfig:
    """Settings of :func:`improve` (``smarl-improve`` takes each as ``KEY=VALUE``)."""

    steps: int = 1  # steps of policy iteration, each improving on the last one's learner
    # DAgger rounds per step after round 0 (the rollout policy's own); a list: one per step
    rounds: int | list[int] = 8
    decision_interval: int = 8  # K: steps a choice is held
    # steps every role follows the base after the held choice; 16 teaches as well as 40 on
    # highway_easy (its rollout policy -61.0 against -64.3) at 40% of the cost (docs/highway.md)
    horizon: int = 16
    levels: int = 3  # constant actions per action dimension, linspace(-1, 1, levels)
    margin: float = 0.5  # a choice replaces the base only where it gains more than this
    gamma: float = 0.99  # discount of the branch returns
    # the learner's regression targets are clipped to +-this; 250 keeps a crash's full cost
    # (-250), which halves the follower's missed crashes against 50 at the same return
    gain_clip: float = 250.0
    # env copies per episode (labels per decision state and role; the fits' evaluations run
    # `eval_episodes` episodes of as many); a list: one per step. More copies a round is the
    # strongest lever measured on highway_easy: 512 at step 2 instead of 128 take MADDPG's
    # step-2 leader from -127 to -100 .. -112 over seeds 0-2 (docs/highway.md)
    copies: int | list[int] = 128
    fit_steps: int = 6000  # Adam steps per fit, on all labels so far
    batch_size: int = 512
    lr: float = 1e-3
    hidden: list[int] = field(default_factory=lambda: [256, 256])
    # The learner's network: "mlp" over the observation, or "entities": the env's entities
    # (EnvSpec.entity_block, the highway's seen vehicles) each pass one shared encoder first
    # (:class:`EntityHead`). On highway_easy's labels "entities" recovers 43% of the leader's
    # gain on unseen states where the MLP recovers 19%, and its step-1 learner drives -126.9
    # where the MLP's -159.4 (docs/highway.md). Envs without an entity block need "mlp".
    head: str = "entities"
    # Heads per role, each fitted on all labels with its own initialisation and batches, their
    # gains averaged (:class:`MeanHead`), at M times the fitting time; a list: one per step.
    # On highway_easy at 512 copies a round, 3 heads take MADDPG s1's step-2 leader from
    # -110.4 to -98.4 (the mean of fits 4-6) and its crash rate from 0.06 to 0.035
    # (docs/highway.md).
    ensemble: int | list[int] = 1
    branch_stream: int = 7  # the branches' random stream is seeded stream + decision index
    # Where another role's crash would end a branch: "ghost" (the env goes on, the crashed car
    # a standing ghost that collides with nothing, so the role's own later crash counts) or
    # "complete" (the window is completed at the role's last reward). With "complete", 11 of 12
    # crashes that a two-car rollout policy's chosen window did not foresee were windows that
    # the other car's crash had cut short (highway_easy, docs/highway.md).
    other_crash: str = "ghost"
    eval_episodes: int = 2  # evaluation episodes of `copies` copies, after every fit
    # Which fit a step keeps: "last" (its final round's) or "best" (the fit whose evaluation,
    # the mean over roles, is highest; DAgger's guarantee is for the best policy of its
    # sequence, chosen on validation: Ross et al. 2011). With "best" the evaluations after
    # each fit are the validation and the kept fit is evaluated again on other seeds (the
    # step's row with round "test"), which is what the summary reports.
    select: str = "last"
    seed: int = 0
    out: str = "improve"  # the output folder, inside the run folder

    def __post_init__(self) -> None:
        if self.steps < 1:
            raise ConfigError(f"steps must be >= 1, got {self.steps}")
        for name in PER_STEP:
            value = getattr(self, name)
            if isinstance(value, list) and len(value) != self.steps:
                raise ConfigError(f"{name}={value} needs one entry per step (steps={self.steps})")
        lowest = {name: min(self.at_step(name, s) for s in range(self.steps)) for name in PER_STEP}
        named = ("decision_interval", "levels", "fit_steps", "batch_size")
        positive = {name: getattr(self, name) for name in named}
        positive |= {name: lowest[name] for name in ("copies", "ensemble")}
        for name, value in positive.items():
            if value < 1:
                raise ConfigError(f"{name} must be >= 1, got {value}")
        if lowest["rounds"] < 0 or self.horizon < 0 or self.eval_episodes < 1:
            raise ConfigError("rounds and horizon must be >= 0, eval_episodes >= 1")
        if self.levels < 2:
            raise ConfigError(f"levels must be >= 2, got {self.levels}")
        if self.other_crash not in ("ghost", "complete"):
            raise ConfigError(f"other_crash must be ghost or complete, got {self.other_crash!r}")
        if self.head not in ("mlp", "entities"):
            raise ConfigError(f"head must be mlp or entities, got {self.head!r}")
        if not self.lr > 0 or not self.gain_clip > 0 or self.margin < 0:
            raise ConfigError(
                f"lr and gain_clip must be > 0 and margin >= 0, got lr={self.lr}, "
                f"gain_clip={self.gain_clip}, margin={self.margin}"
            )
        if not 0.0 <= self.gamma <= 1.0:
            raise ConfigError(f"gamma must be in [0, 1], got {self.gamma}")
        if self.select not in ("last", "best"):
            raise ConfigError(f"select must be last or best, got {self.select!r}")

    def at_step(self, name: str, step: int) -> int:
        """A key of :data:`PER_STEP` at step ``step`` (0-based): one value for every step, or
        the step's entry of a list."""
        value = getattr(self, name)
        return value[step] if isinstance(value, list) else value


PER_STEP = ("rounds", "copies", "ensemble")  # ImproveConfig's keys that take one value per step


def improve_config(values: Mapping[str, Any]) -> ImproveConfig:
    """:class:`ImproveConfig` from a config node (``smarl-run ... improve=rollout``, whose keys
    ``improve.KEY=VALUE`` change): an unknown key or a value of the wrong type fails in one
    line that names it."""
    types = {f.name: str(f.type) for f in fields(ImproveConfig)}
    integer = lambda v: isinstance(v, int) and not isinstance(v, bool)  # noqa: E731
    checks: dict[str, tuple[Callable[[Any], bool], str]] = {
        "int": (integer, "an integer"),
        "float": (lambda v: integer(v) or isinstance(v, float), "a number"),
        "str": (lambda v: isinstance(v, str), "a string"),
        "list[int]": (lambda v: isinstance(v, list) and all(map(integer, v)), "a list of integers"),
        "int | list[int]": (
            lambda v: integer(v) or (isinstance(v, list) and all(map(integer, v))),
            "an integer, or a list of one per step",
        ),
    }
    for key, value in values.items():
        if key not in types:
            raise ConfigError(f"improve.{key} is not a setting; keys: {', '.join(types)}")
        valid, what = checks[types[key]]
        if not valid(value):
            raise ConfigError(f"improve.{key} takes {what}, got {value!r}")
    return ImproveConfig(**values)


def improve_schema() -> type:
    """:class:`ImproveConfig` as the Hydra schema of ``conf/improve/`` (a misspelt key or a
    wrong type fails at composition): its fields, with the per-step keys (one value or a
    list, which OmegaConf cannot type) as ``Any``, checked by :func:`improve_config`."""
    hints = get_type_hints(ImproveConfig)
    defaults = asdict(ImproveConfig())
    return make_dataclass(
        "ImproveSchema",
        [
            (
                name,
                Any if name in PER_STEP else hints[name],
                field(default_factory=lambda v=defaults[name]: copy.deepcopy(v)),
            )
            for name in defaults
        ],
    )
