"""Invalid highway settings fail in one line (issue 33): ``smarl.config.ConfigError`` from the
env, ``smarl-run: error: ...`` and exit code 2 from the command line."""

from __future__ import annotations

import subprocess
import sys

import pytest

from smarl.config import ConfigError
from smarl.envs.highway import AuthorDynamics, BicycleDynamics, HighwayConfig, HighwayEnv

BAD = [
    ({"n_agents": 0}, "need n_agents >= 1"),
    ({"n_obstacles": -1}, "n_obstacles >= 0"),
    ({"dynamics": "boat"}, "dynamics must be one of author, bicycle, got 'boat'"),
    ({"obstacle_offset": 0.9}, "obstacle_offset must lie in"),
    ({"action_mode": "torque"}, "action_mode must be one of rate, direct"),
    ({"obstacle_observation": "all"}, "obstacle_observation must be one of"),
    ({"dynamics": "bicycle", "obstacle_observation": "per_lane"}, "per_lane needs dynamics=author"),
    ({"n_lanes": 0}, "need n_lanes >= 1"),
    ({"substeps": 0}, "need substeps >= 1"),
    ({"max_steering": 90.0}, "max_steering must lie in (0, 90)"),
    ({"obstacle_speed_min": 8.0}, "obstacle_speed_min <= obstacle_speed_max"),
    ({"observation_range": 0.0}, "observation_range > 0"),
    ({"author": AuthorDynamics(slots_per_obstacle=0)}, "author.slots_per_obstacle must be >= 1"),
    ({"author": AuthorDynamics(start_x=[10.0])}, "need n_agents = 2 entries"),
    ({"author": AuthorDynamics(obstacle_spawn_min=95.0)}, "author.obstacle_spawn_min"),
    ({"author": AuthorDynamics(y_min=8.0)}, "author.y_min must be below author.y_max"),
    (
        {"dynamics": "bicycle", "bicycle": BicycleDynamics(agent_speed_min=20.0)},
        "bicycle.agent_speed_min must not exceed",
    ),
]


@pytest.mark.parametrize(("overrides", "message"), BAD, ids=[str(o) for o, _ in BAD])
def test_an_invalid_setting_is_a_one_line_config_error(overrides: dict, message: str) -> None:
    with pytest.raises(ConfigError) as raised:
        HighwayEnv(HighwayConfig(**overrides), 2)
    text = str(raised.value)
    assert message in text and "\n" not in text and text.startswith("highway_easy: ")


@pytest.mark.parametrize(
    "override", ["env.n_agents=0", "env.author.slots_per_obstacle=0", "env.obstacle_offset=0.7"]
)
def test_smarl_run_reports_a_bad_highway_setting_in_one_line(tmp_path, override: str) -> None:
    shown = subprocess.run(
        [
            sys.executable,
            "-m",
            "smarl.cli",
            "env=highway_hard",
            override,
            f"hydra.run.dir={tmp_path / 'run'}",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert shown.returncode == 2, shown.stderr
    lines = shown.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("smarl-run: error: highway_hard: "), lines
