"""Ornstein-Uhlenbeck action noise (algo/exploration=ou): the process's stationary std and
autocorrelation, clipping, annealing, per-role state and the checkpoint round trip."""

import math

import pytest
import torch
from conftest import make_algo, make_spec

from smarl.config import ConfigError
from smarl.exploration import OrnsteinUhlenbeckNoise


class Zero(torch.nn.Module):
    def forward(self, x):
        return torch.zeros(x.shape[0], 2)


def noise_series(theta=0.2, sigma=0.1, steps=4000, copies=64):
    ou = OrnsteinUhlenbeckNoise(sigma, sigma, 1, theta, torch.Generator().manual_seed(0))
    x = torch.zeros(copies, 3)
    return torch.stack([ou.action(0, Zero(), x) for _ in range(steps)])  # [T, B, 2]


def test_stationary_std_and_autocorrelation_match_the_process():
    theta, sigma = 0.2, 0.1
    series = noise_series(theta, sigma)[500:]  # past the start from x = 0
    expected_std = sigma / math.sqrt(2 * theta - theta**2)
    assert series.std().item() == pytest.approx(expected_std, rel=0.03)
    lag1 = (series[1:] * series[:-1]).mean() / series.pow(2).mean()
    assert lag1.item() == pytest.approx(1 - theta, abs=0.02)


def test_actions_are_clipped_and_roles_have_their_own_state():
    ou = OrnsteinUhlenbeckNoise(5.0, 5.0, 1, 0.15, torch.Generator().manual_seed(1))
    x = torch.zeros(128, 3)
    a0 = ou.action(0, Zero(), x)
    ou.action(1, Zero(), x)
    assert a0.abs().max() <= 1.0 and (a0.abs() == 1.0).any()
    assert not torch.equal(ou.states[0], ou.states[1])


def test_sigma_anneals_and_the_state_survives_a_checkpoint():
    spec = make_spec([0, 0])
    settings = {"std": 0.4, "std_final": 0.1}
    algo = make_algo("maddpg", spec, exploration="ou", exploration_settings=settings)
    obs = [torch.randn(8, 3), torch.randn(8, 3)]
    algo.act(obs, explore=True)
    algo.set_progress(250)  # half way through the anneal (total 1000, anneal 0.5)
    assert algo.exploration.sigma == pytest.approx(0.25)
    state = algo.state_dict()
    expected = algo.act(obs, explore=True)
    restored = make_algo("maddpg", spec, exploration="ou", exploration_settings=settings)
    restored.load_state_dict(state)
    for a, b in zip(restored.act(obs, explore=True), expected, strict=True):
        torch.testing.assert_close(a, b)


def test_invalid_theta_is_refused():
    with pytest.raises(ConfigError, match=r"algo.exploration \(ou\): theta must be in"):
        make_algo("maddpg", make_spec([0, 0]), exploration="ou", exploration_settings={"theta": 0})
