"""scripts/curvature_probe.py: a follower's curvature and the middle firm's response slope."""

import importlib.util
from pathlib import Path

import pytest
import torch

_spec = importlib.util.spec_from_file_location(
    "curvature_probe", Path(__file__).parents[1] / "scripts" / "curvature_probe.py"
)
probe = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(probe)


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_linear_followers_give_the_closed_form_slope_whatever_their_number(n):
    assert probe.middle_slope(0.0) == -0.5
    assert probe.best_response_slope(probe.linear_follower(n), n) == pytest.approx(-0.5, abs=1e-4)


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_the_curvature_formula_matches_the_grid_argmax(n):
    """``s = -(1 + c) / (2 + c)`` against the middle firm's argmax through tanh followers."""
    follower = probe.tanh_follower(n, probe.X_LEADER, probe.X_MIDDLE)
    grid = probe.best_response_slope(follower, n)
    assert grid == pytest.approx(probe.middle_slope(probe.tanh_curvature(n)), abs=5e-3)
    assert grid < -0.6  # steeper than -1/2 by a fifth or more from n = 1 on


def test_the_tanh_follower_has_the_exact_value_and_slope_at_the_point():
    n, u0, h = 3, probe.X_LEADER + probe.X_MIDDLE, 1e-5
    follower = probe.tanh_follower(n, probe.X_LEADER, probe.X_MIDDLE)
    u = torch.tensor([u0 - h, u0, u0 + h], dtype=torch.float64)
    down, mid, up = follower(u).tolist()
    assert mid == pytest.approx(probe.bottom_share(n, u0), abs=1e-12)
    assert (up - down) / (2 * h) == pytest.approx(-1 / (n + 1), rel=1e-6)
    curvature = probe.tanh_curvature(n) / ((n + 1) * probe.X_MIDDLE * n)
    assert (up + down - 2 * mid) / h**2 == pytest.approx(curvature, rel=1e-3)


def test_an_actor_on_the_exact_reward_learns_to_straighten_tanh_and_the_penalty_stops_it():
    """The smallest case (docs 14.2): one bottom firm's actor, exact reward."""
    uncompensated = probe.tanh_curvature(3) / ((3 + 1) * probe.X_MIDDLE * 3)
    curvature = {}
    for reg in (0.0, 1e-3):
        actor = probe.train_actor(3, seed=0, reg=reg, steps=4000)
        share, slope, curvature[reg] = probe.along_middle(probe.actor_response(actor))
        assert share == pytest.approx(1 / 16, rel=0.05)
        assert slope == pytest.approx(-0.25, rel=0.05)
    assert abs(curvature[0.0]) < 0.2 * uncompensated
    assert curvature[1e-3] > curvature[0.0]


@pytest.mark.slow
def test_the_learner_pair_straightens_at_the_closed_form():
    """Actor and critic together on their own replay, leaders fixed at the closed form (docs
    14.2): by 20k rows the policy's curvature is a small fraction of tanh's bend."""
    uncompensated = probe.tanh_curvature(3) / ((3 + 1) * probe.X_MIDDLE * 3)
    reports = probe.learner(3, 0, probe.X_LEADER, probe.X_MIDDLE, rows=20_096, report_every=20_096)
    ((rows, share, _, policy, _),) = reports
    assert rows == 20_096
    assert share == pytest.approx(1 / 16, rel=0.1)
    assert abs(policy) < 0.2 * uncompensated


def test_the_tanh_floor_changes_the_backward_pass_only():
    pre = torch.tensor([-3.0, -1.0, 0.0, 2.5], requires_grad=True)
    torch.testing.assert_close(probe.squash(pre), torch.tanh(pre), rtol=0, atol=0)
    out = probe.squash(pre, tanh_floor=0.25)
    torch.testing.assert_close(out, torch.tanh(pre.detach()), rtol=0, atol=0)
    out.sum().backward()
    expected = (1 - torch.tanh(pre.detach()) ** 2).clamp_min(0.25)
    torch.testing.assert_close(pre.grad, expected)
    assert pre.grad[0] == 0.25 and pre.grad[2] == 1.0


def test_probe_actor_variants() -> None:
    """``learner --affine``: the pre-activation is affine in the leaders' actions (zero second
    difference, the MLP's would not be); ``--squash clip`` clamps into the box."""
    torch.manual_seed(0)
    x = torch.cat([torch.ones(8, 1), torch.randn(8, 2)], 1)
    step = torch.tensor([[0.0, 0.3, -0.2]])
    for affine, flat in ((True, True), (False, False)):
        actor = probe.learner_actor("clip", affine)
        second = actor.net(x + step) + actor.net(x - step) - 2 * actor.net(x)
        assert bool(second.abs().max() < 1e-5) is flat
        assert actor(10 * x).abs().max() <= 1.0
    assert isinstance(probe.learner_actor("tanh", False), probe.Actor)
