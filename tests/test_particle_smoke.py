"""End to end: MADDPG and SMARL train a few hundred steps on both particle envs through the
runner (smarl.runner.train), checking that the run completes and reports sane numbers."""

from __future__ import annotations

import json
import math

import pytest

from smarl.runner import train

FAST = [
    "total_steps=320",  # 80 iterations of 4 copies: one full 75-step episode each, and more
    "num_envs=4",
    "warmup_steps=100",
    "batch_size=32",
    "buffer_size=1000",
    "updates_per_step=0.1",
    "eval_interval=0",
    "eval_episodes=2",
    "log_interval=200",
    "progress=false",
]


@pytest.mark.parametrize("env", ["predator_prey", "keep_away"])
@pytest.mark.parametrize("algo", ["maddpg", "smarl"])
def test_training_runs_end_to_end(compose, tmp_path, algo: str, env: str) -> None:
    summary = train(compose([f"algo={algo}", f"env={env}", *FAST]), tmp_path)
    assert summary["env_steps"] == 320 and summary["updates"] > 0
    assert summary["episodes"] >= 4  # every copy finished (truncated) at least one episode
    n_roles = 4 if env == "predator_prey" else 3
    assert len(summary["roles"]) == n_roles
    returns = summary["eval"]["return_mean"]
    assert len(returns) == n_roles and all(math.isfinite(r) for r in returns)
    metric = "collisions_per_episode" if env == "predator_prey" else "agent_target_distance"
    assert metric in summary["eval"]["info"]
    assert json.loads((tmp_path / "summary.json").read_text())["eval"] == summary["eval"]
