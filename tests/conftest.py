"""Shared test helpers: tiny specs, algorithms built outside any env, config composition."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import pytest
import torch

from smarl.algos.base import TrainContext
from smarl.buffer import Batch
from smarl.config import CriticConfig, ModelConfig, ScheduleConfig
from smarl.envs.base import EnvSpec
from smarl.registry import ALGOS, EXPLORATIONS, load_plugins
from smarl.schedules import StaticConfig, make_schedule

load_plugins()

# Overrides for a seconds-long training run (smoke tests): 24 rollout steps of 64 copies.
SHORT_RUN = [
    "total_steps=1536",
    "warmup_steps=512",
    "batch_size=64",
    "updates_per_step=0.05",
    "eval_interval=0",
    "progress=false",
]


def make_spec(
    levels: Sequence[int],
    obs_dims: Sequence[int] | None = None,
    act_dims: Sequence[int] | None = None,
) -> EnvSpec:
    n = len(levels)
    return EnvSpec(
        obs_dims=tuple(obs_dims or [3] * n),
        act_dims=tuple(act_dims or [2] * n),
        levels=tuple(levels),
        episode_length=10,
    )


def make_algo(name: str, spec: EnvSpec, schedule: ScheduleConfig | None = None, **overrides):
    """An algorithm with its default config (plus ``overrides``) for ``spec``. ``model`` and
    ``critic`` may be given as dicts of their fields, ``exploration`` as a strategy name with
    its fields in ``exploration_settings``."""
    for key, schema in (("model", ModelConfig), ("critic", CriticConfig)):
        if isinstance(overrides.get(key), dict):
            overrides[key] = schema(**overrides[key])
    settings = overrides.pop("exploration_settings", {})
    if isinstance(overrides.get("exploration"), str) or settings:
        strategy = overrides.get("exploration") or "gaussian"
        overrides["exploration"] = EXPLORATIONS.config(strategy)(**settings)
    cfg = ALGOS.config(name)(**overrides)
    sched = make_schedule(schedule or StaticConfig(alpha=1.0), total_steps=1000)
    ctx = TrainContext(spec=spec, total_steps=1000, device=torch.device("cpu"), schedule=sched)
    return ALGOS.build(name, cfg, ctx)


def random_batch(spec: EnvSpec, size: int = 8, seed: int = 0, dtype=torch.float32) -> Batch:
    g = torch.Generator().manual_seed(seed)

    def rand(*shape):
        return torch.randn(*shape, generator=g, dtype=dtype)

    return Batch(
        obs=[rand(size, d) for d in spec.obs_dims],
        act=[rand(size, d).clamp(-1, 1) for d in spec.act_dims],
        reward=rand(size, spec.n_roles),
        next_obs=[rand(size, d) for d in spec.obs_dims],
        done=(torch.rand(size, generator=g) < 0.3).to(dtype).unsqueeze(1).repeat(1, spec.n_roles),
    )


@pytest.fixture
def compose():
    from smarl.cli import compose as _compose

    return _compose


@pytest.fixture
def one_thread():
    """Run a test on one torch thread (restored after): for these tiny networks extra threads
    only contend, up to 100x slower on a loaded 2-core machine. Use it with
    ``pytestmark = pytest.mark.usefixtures("one_thread")``."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def stable(summary: dict) -> dict:
    """A summary without its clock and process fields."""
    from smarl.runner import VOLATILE_SUMMARY_KEYS

    return {k: v for k, v in summary.items() if k not in VOLATILE_SUMMARY_KEYS}


def learning_curves(run_dir: Path) -> dict:
    """Every TensorBoard scalar but the throughput ones, as (steps, values) lists."""
    from smarl.plot import read_scalars

    return {
        tag: (curve.steps.tolist(), curve.values.tolist())
        for tag, curve in read_scalars(run_dir / "tb").items()
        if not tag.startswith("perf/")
    }
