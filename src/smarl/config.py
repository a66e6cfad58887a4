"""Typed config schemas (Hydra structured configs).

The root schema :class:`Config` holds the runner settings; each plugin registers its own group
schema (``algo/maddpg_schema``, ``env/market_schema``, ...) via :mod:`smarl.registry`, and
``conf/<group>/<name>.yaml`` lists it first in its defaults. Hydra then rejects unknown keys and
wrong types when the config is composed, before any training starts.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING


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
    critic_hidden: list[int] = field(default_factory=lambda: [64, 64])
    activation: str = "relu"  # relu (thesis) | elu | silu | tanh, for actors and critics
    actor_lr: float = 1e-3
    critic_lr: float = 1e-3
    gamma: float = 0.95
    tau: float = 0.01  # Polyak rate: theta' <- tau * theta + (1 - tau) * theta'
    grad_clip: float = 0.5  # max L2 norm per agent's gradient; 0 disables clipping
    exploration: str = "gaussian"
    noise_std: float = 0.3  # Gaussian action noise at the start of training
    noise_std_final: float = 0.05  # ... annealed linearly to this value
    noise_anneal: float = 0.5  # ... over this fraction of total_steps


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
    warmup_steps: int = 1_000  # uniform random actions and no updates before this many steps
    updates_per_step: float = 0.25  # gradient updates per environment step (fractions carry over)
    eval_interval: int = 5_000  # env steps between deterministic evaluations; 0 = only at the end
    eval_episodes: int = 16
    log_interval: int = 1_000  # env steps between TensorBoard scalar writes
    checkpoint_interval: int = 0  # env steps between checkpoints; 0 = only at the end
    keep_checkpoints: int = 3
    progress: bool | None = None  # progress bar; None = only when stderr is a terminal
    torch_threads: int = 1  # one is fastest for these sizes on a small CPU; 0 = torch default


def register_root_schema() -> None:
    ConfigStore.instance().store(name="smarl_schema", node=Config)
