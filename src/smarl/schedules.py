"""Alpha schedules for SMARL's follower gradient (SPEC 3.4; thesis sec. 4.3, Fig. 4.1).

``p = t / T`` with ``t`` the environment steps so far and ``T`` the horizon (default: the run's
total steps). Every schedule maps ``p`` to a value in [0, 1] (``log`` stops at about 0.777),
multiplied by ``alpha_max``. Each is a registered plugin with a config file in ``conf/schedule``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from smarl.config import ConfigError, ScheduleConfig
from smarl.registry import SCHEDULES


class AlphaSchedule:
    """``alpha(t) = alpha_max * shape(t / T)``; subclasses define :meth:`shape`."""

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


def make_schedule(cfg: ScheduleConfig, total_steps: int) -> AlphaSchedule:
    """Build the registered schedule ``cfg.name`` (unknown names list the valid ones)."""
    return SCHEDULES.build(cfg.name, cfg, total_steps)
