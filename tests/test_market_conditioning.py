"""scripts/market_conditioning.py: the learned-policy fixed point against closed forms."""

import importlib.util
from pathlib import Path

import pytest
import torch

from smarl.envs.market import stackelberg_quantities

_spec = importlib.util.spec_from_file_location(
    "market_conditioning", Path(__file__).parents[1] / "scripts" / "market_conditioning.py"
)
conditioning = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(conditioning)


@pytest.mark.parametrize("levels", [[0, 1], [0, 0, 1], [0, 1, 2, 2, 2], [0, 1, 1, 2, 3], [0, 0, 0]])
def test_exact_policies_give_the_closed_form(levels):
    sizes = conditioning.level_sizes(levels)
    zeros = [0.0] * len(sizes)
    q = conditioning.learned_equilibrium(sizes, zeros, zeros)
    per_level = sorted(set(stackelberg_quantities(levels, 120.0, 12.0)), reverse=True)
    torch.testing.assert_close(q * 108.0, torch.tensor(per_level, dtype=torch.float64))


def test_duopoly_slope_error_by_hand():
    """Follower slope -(1 + e) / 2, level at its best response: the leader maximises
    q0 (1 - q0 - c - s q0) with c = (1 - q0) / 2 - s q0, so q0 = 1 / (2 - e) and
    q1 = (1 - q0) / 2: relative errors +e/2 and -e/2 to first order, kappa_slope = 1/2."""
    e = 0.03
    q = conditioning.learned_equilibrium([1, 1], [0.0, e], [0.0, 0.0])
    q0 = 1.0 / (2.0 - e)
    torch.testing.assert_close(q, torch.tensor([q0, (1 - q0) / 2], dtype=torch.float64))
    k = conditioning.sensitivities([1, 1])
    assert k["kappa_slope"] == pytest.approx(0.5, rel=1e-6)


def test_duopoly_level_error_by_hand():
    """The follower at (1 + d) x its best response (slope -1/2): c = (1 + d)(1 - q0)/2 + q0/2 and
    the leader's q0 = 1 - c, so q0 = (1 - d) / (2 - d), q1 = (1 + d) / (2 (2 - d)): relative
    errors -d/2 and +3d/2. The leader (1 + d) x its best response: +d and -d. The follower's
    worst case, 3/2 + 1, is kappa_level."""
    d = 0.02
    q = conditioning.learned_equilibrium([1, 1], [0.0, 0.0], [0.0, d])
    expected = torch.tensor([(1 - d) / (2 - d), (1 + d) / (2 * (2 - d))], dtype=torch.float64)
    torch.testing.assert_close(q, expected)
    assert conditioning.sensitivities([1, 1])["kappa_level"] == pytest.approx(2.5, rel=1e-6)


def test_rank_correlation_with_ties():
    """Spearman's rho with mean ranks for ties: x ranks (1, 2.5, 2.5, 4) against y's (1..4)."""
    rho = conditioning.rank_correlation([1.0, 2.0, 2.0, 3.0], [10.0, 20.0, 30.0, 40.0])
    assert rho == pytest.approx(4.5 / (5.0**0.5 * 4.5**0.5))
    assert conditioning.rank_correlation([3.0, 2.0, 1.0], [1.0, 2.0, 3.0]) == pytest.approx(-1.0)
