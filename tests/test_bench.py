"""``smarl-bench throughput``: the thesis's Table 5.2 (steps/s of three variants per env)."""

from smarl.bench import THROUGHPUT_VARIANTS, bench_throughput, throughput_table


def test_throughput_runs_every_variant_on_every_env_and_tabulates_them():
    result = bench_throughput(["market"], 256, ["num_envs=32", "batch_size=32"])
    rows = result["rows"]
    assert [row["variant"] for row in rows] == list(THROUGHPUT_VARIANTS)
    assert [row["algo"] for row in rows] == ["maddpg", "smarl", "smarl"]
    assert all(row["env_steps"] == 256 and row["updates"] > 0 for row in rows)
    table = throughput_table(result).splitlines()
    assert table[0] == "| env | MADDPG | SMARL static | SMARL linear |"
    assert table[2].startswith("| market | ") and table[2].count("|") == 5
