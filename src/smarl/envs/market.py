"""Stackelberg quantity competition (SPEC 5.1): the exact test bed.

``n`` firms choose quantities; firm k's action ``a in [-1, 1]`` maps to ``q = (a + 1) / 2 q_max``.
Price ``P = A - sum q`` (linear demand; *not* clipped at 0, so the game is exactly the textbook
one whose closed form we test against), profit ``(P - c) q``, reward ``profit / reward_scale``.
One-step episodes with a constant observation: the only thing to learn is the quantities.

By default the game is put in market units (issue 14, docs/market-hierarchies.md): ``q_max =
A - c`` (a firm producing more loses money whatever the others do, so the action box is the
rational range) and ``reward_scale = (A - c)^2 / 8`` (the duopoly leader's Stackelberg profit is
reward 1). Then actions and rewards are the same for every (A, c): only the level structure
changes what is learnt. A fixed ``q_max = 150`` at A = 60, c = 20 left the rational range a
seventh of the action box: uniform warm-up drove every firm into tanh saturation at q = 0.

Closed form for any level structure (SPEC 5.1): with ``R_0 = A - c``, each of the ``m_h`` firms
on level ``h`` produces ``R_h / (m_h + 1)`` and ``R_{h+1} = R_h / (m_h + 1)``. With all firms on
one level this is Cournot-Nash, ``(A - c) / (n + 1)`` each.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import torch
from torch import Tensor

from smarl.config import ConfigError, EnvConfig
from smarl.envs.base import BatchedEnv, EnvSpec, Step
from smarl.registry import ENVS


@dataclass
class MarketConfig(EnvConfig):
    name: str = "market"
    levels: list[int] = field(default_factory=lambda: [0, 1])  # a level per firm (0 = top)
    demand: float = 120.0  # A, the price at zero total quantity
    cost: float = 12.0  # c, cost per unit
    q_max: float | None = None  # quantity at action +1; None = demand - cost (market units)
    reward_scale: float | None = None  # reward = profit / reward_scale; None = (A - c)^2 / 8


def stackelberg_quantities(levels: Sequence[int], demand: float, cost: float) -> list[float]:
    """Equilibrium quantity per firm when each level plays Cournot on the residual demand."""
    residual = demand - cost
    per_level: dict[int, float] = {}
    for level in sorted(set(levels)):
        m = sum(1 for lv in levels if lv == level)
        per_level[level] = residual / (m + 1)
        residual = residual / (m + 1)
    return [per_level[lv] for lv in levels]


def cournot_quantities(n: int, demand: float, cost: float) -> list[float]:
    """Simultaneous-move (Nash) quantities: every firm on one level."""
    return stackelberg_quantities([0] * n, demand, cost)


def check_market(levels: Sequence[int], demand: float, cost: float) -> None:
    """Refuse, in one line (``smarl-run: error: ...``), a market the closed form (SPEC 5.1)
    does not describe."""
    if len(levels) < 2:
        raise ConfigError(f"market: needs at least two firms, got levels={list(levels)}")
    used = sorted(set(levels))
    if used != list(range(len(used))):
        # a level with no firm on it would be skipped by the cascade anyway; refusing keeps the
        # config's levels and the hierarchy the run reports the same
        raise ConfigError(f"market: levels must be 0, 1, 2, ... without gaps, got {list(levels)}")
    if demand <= cost:
        raise ConfigError(
            f"market: demand ({demand}) must exceed cost ({cost}): otherwise no firm produces"
        )


@ENVS.register("market", config=MarketConfig)
class MarketEnv(BatchedEnv):
    """``num_envs`` copies of the one-shot quantity game; every step is a whole episode."""

    def __init__(self, cfg: MarketConfig, num_envs: int, device: str | torch.device = "cpu"):
        super().__init__(num_envs, device)
        levels = tuple(int(lv) for lv in cfg.levels)
        check_market(levels, cfg.demand, cfg.cost)
        self.cfg = cfg
        margin = cfg.demand - cfg.cost
        self.q_max = float(margin if cfg.q_max is None else cfg.q_max)
        self.reward_scale = float(margin**2 / 8 if cfg.reward_scale is None else cfg.reward_scale)
        n = len(levels)
        self.stackelberg = stackelberg_quantities(levels, cfg.demand, cfg.cost)
        self.cournot_nash = cournot_quantities(n, cfg.demand, cfg.cost)
        if max(self.stackelberg + self.cournot_nash) > self.q_max:
            raise ConfigError(
                f"market: q_max={self.q_max} is below an equilibrium quantity "
                f"{max(self.stackelberg + self.cournot_nash):.1f}; raise env.q_max"
            )
        names = tuple(f"firm{k}_L{lv}" for k, lv in enumerate(levels))
        self.spec = EnvSpec(
            obs_dims=(1,) * n, act_dims=(1,) * n, levels=levels, episode_length=1, names=names
        )
        self._obs = torch.ones(num_envs, 1, device=self.device)
        self._last_quantities = torch.zeros(num_envs, n, device=self.device)

    def quantities(self, actions: list[Tensor]) -> Tensor:
        """Map actions in [-1, 1] to quantities ``[B, n]``."""
        a = torch.cat(actions, dim=1).clamp(-1.0, 1.0)
        return (a + 1.0) * 0.5 * self.q_max

    def profits(self, q: Tensor) -> Tensor:
        price = self.cfg.demand - q.sum(dim=1, keepdim=True)
        return (price - self.cfg.cost) * q

    def reset(self, seed: int | None = None) -> list[Tensor]:
        if seed is not None:
            self.seed(seed)
        return [self._obs.clone() for _ in range(self.spec.n_roles)]

    def step(self, actions: list[Tensor]) -> Step:
        self.check_actions(actions)
        q = self.quantities(actions)
        self._last_quantities = q
        reward = self.profits(q) / self.reward_scale
        obs = [self._obs.clone() for _ in range(self.spec.n_roles)]
        ones = torch.ones(self.num_envs, dtype=torch.bool, device=self.device)
        return Step(
            obs=obs,
            next_obs=obs,
            reward=reward,
            terminated=ones,  # one-shot game: no bootstrapping
            truncated=~ones,
            info={"quantities": q},
        )

    def evaluation_info(self) -> dict[str, Any]:
        q = self._last_quantities.mean(dim=0)
        price = self.cfg.demand - float(q.sum())
        return {
            "quantities": [round(float(x), 4) for x in q],
            "stackelberg": [round(x, 4) for x in self.stackelberg],
            "cournot_nash": [round(x, 4) for x in self.cournot_nash],
            "price": round(price, 4),
            "profits": [round(float(x) * (price - self.cfg.cost), 4) for x in q],
        }
