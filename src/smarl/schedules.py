"""Alpha schedules for SMARL's follower gradient (SPEC 3.4; thesis sec. 4.3, Fig. 4.1).

``p = t / T`` with ``t`` the environment steps so far and ``T`` the horizon (default: the run's
total steps). Every schedule maps ``p`` to a value in [0, 1] (``log`` stops at about 0.777),
multiplied by ``alpha_max``. Each is a registered plugin with a config file in ``conf/schedule``.

``adaptive`` (beyond the thesis; its sec. 6.2: "alpha can be dynamically updated during
training, by taking into account the leader's policy performance") is not a function of
``p``: it moves alpha by the leaders' training returns, which SMARL passes to
:meth:`AlphaSchedule.observe` as episodes end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from torch import Tensor

from smarl.config import ConfigError, ScheduleConfig
from smarl.registry import SCHEDULES


class AlphaSchedule:
    """``alpha(t) = alpha_max * shape(t / T)``; subclasses define :meth:`shape`."""

    feedback = False  # True: alpha depends on the returns observed, not on t alone

    def __init__(self, cfg: ScheduleConfig, total_steps: int) -> None:
        if not 0.0 <= cfg.alpha_max <= 1.0:
            raise ConfigError(f"schedule.alpha_max must be in [0, 1], got {cfg.alpha_max}")
        horizon = total_steps if cfg.horizon is None else cfg.horizon
        if horizon <= 0:
            raise ConfigError(f"schedule.horizon must be positive, got {horizon}")
        self.cfg = cfg
        self.alpha_max = float(cfg.alpha_max)
        self.horizon = int(horizon)

    def shape(self, p: float) -> float:
        raise NotImplementedError

    def __call__(self, env_steps: int) -> float:
        return self.alpha_max * self.shape(env_steps / self.horizon)

    def observe(self, leader_returns: Tensor) -> None:
        """The leaders' training returns ``[k]`` of the ``k`` episodes that just ended (the mean
        over the top level's roles); only feedback schedules use them."""
        return None

    def state_dict(self) -> dict[str, Any]:
        """What a resumed run needs to continue the schedule exactly (nothing for ``alpha(p)``)."""
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        return None


@dataclass
class StaticConfig(ScheduleConfig):
    name: str = "static"
    alpha: float = 1.0


@SCHEDULES.register("static", config=StaticConfig)
class Static(AlphaSchedule):
    """A constant ``alpha`` (times ``alpha_max``)."""

    def __init__(self, cfg: StaticConfig, total_steps: int) -> None:
        super().__init__(cfg, total_steps)
        if not 0.0 <= cfg.alpha <= 1.0:
            raise ConfigError(f"schedule.alpha must be in [0, 1], got {cfg.alpha}")
        self.alpha = float(cfg.alpha)

    def shape(self, p: float) -> float:
        return self.alpha


# The shape-only schedules have no settings of their own beyond ScheduleConfig's.
@SCHEDULES.register("linear", config=ScheduleConfig)
class Linear(AlphaSchedule):
    """``min(p, 1)``."""

    def shape(self, p: float) -> float:
        return min(p, 1.0)


@SCHEDULES.register("exp", config=ScheduleConfig)
class Exp(AlphaSchedule):
    """``min(exp(1 - 1 / max(p^2, 1e-4)), 1)``."""

    def shape(self, p: float) -> float:
        return min(math.exp(1.0 - 1.0 / max(p * p, 1e-4)), 1.0)


@SCHEDULES.register("log", config=ScheduleConfig)
class Log(AlphaSchedule):
    """``1 - exp(-1.5 p)``, not clipped (about 0.777 at p = 1)."""

    def shape(self, p: float) -> float:
        return 1.0 - math.exp(-1.5 * p)


@SCHEDULES.register("step", config=ScheduleConfig)
class Step(AlphaSchedule):
    """``0, .25, .5, .75, 1`` over five equal fifths of the horizon, then 1."""

    def shape(self, p: float) -> float:
        return min(math.floor(p * 5.0), 4) / 4.0 if p < 1.0 else 1.0


@SCHEDULES.register("sigmoid", config=ScheduleConfig)
class Sigmoid(AlphaSchedule):
    """``1 / (1 + exp(-15 (p - 0.5)))``."""

    def shape(self, p: float) -> float:
        return 1.0 / (1.0 + math.exp(-15.0 * (p - 0.5)))


@dataclass
class AdaptiveConfig(ScheduleConfig):
    name: str = "adaptive"
    alpha_start: float = 0.0  # alpha before the first comparison
    window: int = 64  # leader episodes per window (64 = one per copy of a 64-copy env)
    raise_by: float = 0.05  # added to alpha after a window whose mean beat the previous one
    lower_by: float = 0.05  # taken off after a window whose mean fell short of it; 0 = hold


@SCHEDULES.register("adaptive", config=AdaptiveConfig)
class Adaptive(AlphaSchedule):
    """Alpha moved by the leader's training return, window by window.

    After every ``window`` finished episodes, ``m`` = the window's mean leader return; against
    the previous window's ``m_prev``: ``m > m_prev`` raises alpha by ``raise_by``, ``m < m_prev``
    lowers it by ``lower_by``; alpha stays in [0, 1] and the first window only sets ``m_prev``.
    The value is ``alpha_max * alpha``; ``horizon`` is unused.
    """

    feedback = True

    def __init__(self, cfg: AdaptiveConfig, total_steps: int) -> None:
        super().__init__(cfg, total_steps)
        for key in ("alpha_start", "raise_by", "lower_by"):
            if not 0.0 <= getattr(cfg, key) <= 1.0:
                raise ConfigError(f"schedule.{key} must be in [0, 1], got {getattr(cfg, key)}")
        if cfg.window < 1:
            raise ConfigError(f"schedule.window must be >= 1, got {cfg.window}")
        self.window = int(cfg.window)
        self.raise_by, self.lower_by = float(cfg.raise_by), float(cfg.lower_by)
        self.alpha = float(cfg.alpha_start)
        self.previous: float | None = None  # the last full window's mean
        self.pending: list[float] = []  # returns of the window being filled

    def __call__(self, env_steps: int) -> float:
        return self.alpha_max * self.alpha

    def observe(self, leader_returns: Tensor) -> None:
        for value in leader_returns.tolist():
            self.pending.append(float(value))
            if len(self.pending) == self.window:
                mean = sum(self.pending) / self.window
                if self.previous is not None and mean > self.previous:
                    self.alpha = min(self.alpha + self.raise_by, 1.0)
                elif self.previous is not None and mean < self.previous:
                    self.alpha = max(self.alpha - self.lower_by, 0.0)
                self.previous, self.pending = mean, []

    def state_dict(self) -> dict[str, Any]:
        return {"alpha": self.alpha, "previous": self.previous, "pending": list(self.pending)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.alpha, self.previous = state["alpha"], state["previous"]
        self.pending = list(state["pending"])


def make_schedule(cfg: ScheduleConfig, total_steps: int) -> AlphaSchedule:
    """Build the registered schedule ``cfg.name`` (unknown names list the valid ones)."""
    return SCHEDULES.build(cfg.name, cfg, total_steps)
