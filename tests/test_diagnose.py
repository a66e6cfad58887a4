"""smarl-diagnose on the checkpoint of a short highway run (position-based roles, n-step rows)
and of a market run: every figure is there and finite, and the TD target it reports is the
algorithm's own."""

import math

import pytest
import torch
from conftest import SHORT_RUN, make_algo, make_spec, random_batch

from smarl.diagnose import critic_diagnostics, main
from smarl.runner import train


@pytest.mark.parametrize(
    "overrides",
    [
        ["env=highway_easy", "algo=smarl", "n_step=3", "num_envs=16", "algo.critic.twin=true"],
        ["env=market", "algo=maddpg"],
    ],
    ids=["highway", "market"],
)
def test_diagnostics_of_a_short_run(compose, tmp_path, capsys, overrides):
    train(compose([*SHORT_RUN, *overrides]), tmp_path)
    figures = critic_diagnostics(tmp_path, rows=500)
    assert figures["rows"] == 500 and figures["env_steps"] == 1536
    roles = [k for k in figures if k not in ("rows", "env_steps")]
    assert len(roles) == 2
    expected = {"reward_mean", "no_bootstrap", "target_mean", "q_mean", "q_next_quantiles"}
    expected |= {"q_next_max"}
    if overrides[0] == "env=highway_easy":  # a position-based hierarchy: rows whose roles swap
        expected |= {"swapped_rows"}
    for name in roles:
        role = figures[name]
        assert expected <= set(role), (name, sorted(role))
        numbers = [v for k, v in role.items() if k != "q_next_quantiles"]
        numbers += list(role["q_next_quantiles"].values())
        assert all(math.isfinite(v) for v in numbers), (name, role)
        assert 0.0 <= role["no_bootstrap"] <= 1.0
        quantiles = list(role["q_next_quantiles"].values())
        assert quantiles == sorted(quantiles) and quantiles[-1] <= role["q_next_max"]
        assert ("swapped_rows" in role) == (overrides[0] == "env=highway_easy")
    main([str(tmp_path), "--rows", "100"])
    printed = capsys.readouterr().out
    assert "100 replay rows" in printed and all(name in printed for name in roles)


@pytest.mark.parametrize(
    ("name", "overrides"),
    [("m3ddpg", {"adv_eps": 0.2}), ("maddpg", {"critic": {"twin": True}}), ("smarl", {})],
)
def test_reported_bootstrap_values_are_the_targets_own(name, overrides):
    """q_next is what the TD target bootstraps from: M3DDPG's perturbed joint action (eq. 2.10)
    and the twin critics' minimum included (y = r + gamma (1 - done) q_next, exactly)."""
    spec = make_spec([0, 1])
    algo = make_algo(name, spec, **overrides)
    batch = random_batch(spec, 64)
    estimates = algo.critic_estimates(batch)
    implied = batch.reward + algo.cfg.gamma * (1.0 - batch.done) * estimates["q_next"].T
    torch.testing.assert_close(estimates["target"], implied)
    torch.testing.assert_close(estimates["target"], algo.critic_target(batch))
