"""``smarl-bench throughput``: the thesis's Table 5.2 (steps/s of three variants per env)."""

import math

import pytest

from smarl.bench import THROUGHPUT_VARIANTS, bench_throughput, throughput_table


def test_throughput_runs_every_variant_on_every_env_and_tabulates_them():
    result = bench_throughput(["market"], 256, ["num_envs=32", "batch_size=32"])
    rows = result["rows"]
    assert [row["variant"] for row in rows] == list(THROUGHPUT_VARIANTS)
    assert [row["algo"] for row in rows] == ["maddpg", "smarl", "smarl"]
    assert [row["schedule"] for row in rows[1:]] == ["static", "linear"]
    assert all(row["env_steps"] == 256 and row["updates"] > 0 for row in rows)
    for row in rows:
        assert 0 < row["env_steps_per_s"] < math.inf and 0 < row["updates_per_s"] < math.inf
        # the rates are the counts over the run's wall time (rounded to ms)
        assert row["env_steps_per_s"] == pytest.approx(row["env_steps"] / row["wall_s"], rel=1e-2)
        assert row["updates_per_s"] == pytest.approx(row["updates"] / row["wall_s"], rel=1e-2)
        assert 0 < row["update_s"] < row["wall_s"]
    table = throughput_table(result).splitlines()
    assert table[0] == "| env | MADDPG | SMARL static | SMARL linear |"
    cells = [f"{r['env_steps_per_s']:.0f} ({r['updates_per_s']:.1f})" for r in rows]
    assert table[2] == "| market | " + " | ".join(cells) + " |"
