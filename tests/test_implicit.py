"""smarl.implicit: IFT response slopes against closed forms and a numerical argmax."""

from __future__ import annotations

import pytest
import torch

from smarl.implicit import implicit_slopes


@pytest.fixture(autouse=True)
def double_precision():
    """float64 in this module only (the IFT solves are compared at tight tolerances)."""
    before = torch.get_default_dtype()
    torch.set_default_dtype(torch.float64)
    yield
    torch.set_default_dtype(before)


def in_box(*shape: int, half_width: float = 0.3) -> torch.Tensor:
    """Joint actions well inside [-1, 1], so that the quadratic critics' argmaxes are too (a
    sample whose argmax leaves the box falls back)."""
    return half_width * (2.0 * torch.rand(*shape) - 1.0)


def test_one_follower_of_a_quadratic_critic_has_the_closed_form_slope() -> None:
    """Q_1 = -(a_1 - c - k a_0)^2 - 0.3 a_0^2: the best response a_1 = c + k a_0, slope k."""
    k, c = -0.5, 0.2

    def q(joint):
        a0, a1 = joint[:, 0], joint[:, 1]
        leader = -((a0 - 1.0) ** 2)
        return torch.stack([leader, -((a1 - c - k * a0) ** 2) - 0.3 * a0**2])

    joint = in_box(5, 2)
    slopes, ok = implicit_slopes(q, joint, [slice(0, 1), slice(1, 2)], 0, [[1]])
    assert ok.all()
    torch.testing.assert_close(slopes[1], torch.full((5, 1, 1), k))


def test_peers_on_one_level_solve_their_nash_system_jointly() -> None:
    """Followers 1, 2 with Q_j = -(a_j - k_j a_0 - m_j a_peer)^2: a = k a_0 + M a with
    M = [[0, m_1], [m_2, 0]], so da/da_0 = (I - M)^-1 k (asymmetric, so a transposed block
    system gives another answer)."""
    k = torch.tensor([0.7, -0.4])
    m1, m2 = 0.3, -0.6

    def q(joint):
        a0, a1, a2 = joint.unbind(1)
        return torch.stack(
            [-(a0**2), -((a1 - k[0] * a0 - m1 * a2) ** 2), -((a2 - k[1] * a0 - m2 * a1) ** 2)]
        )

    joint = in_box(4, 3)
    slopes, ok = implicit_slopes(q, joint, [slice(0, 1), slice(1, 2), slice(2, 3)], 0, [[1, 2]])
    expected = torch.linalg.solve(torch.tensor([[1.0, -m1], [-m2, 1.0]]), k)
    assert ok.all()
    torch.testing.assert_close(slopes[1][:, 0, 0], expected[0].expand(4))
    torch.testing.assert_close(slopes[2][:, 0, 0], expected[1].expand(4))


def test_deeper_levels_chain_through_the_levels_between() -> None:
    """a_1 = k1 a_0 (level 1), a_2 = k2 a_0 + m a_1 (level 2): da_2/da_0 = k2 + m k1; a
    two-dimensional leader action gives a [d_j, 2] slope."""
    k1, k2, m = 0.5, -0.25, 2.0

    def q(joint):
        a0, b0, a1, a2 = joint.unbind(1)
        return torch.stack(
            [
                -(a0**2),
                -((a1 - k1 * a0 - 0.1 * b0) ** 2),
                -((a2 - k2 * a0 - m * a1) ** 2),
            ]
        )

    joint = in_box(3, 4)
    slices = [slice(0, 2), slice(2, 3), slice(3, 4)]
    slopes, ok = implicit_slopes(q, joint, slices, 0, [[1], [2]])
    assert ok.all()
    torch.testing.assert_close(slopes[1], torch.tensor([[k1, 0.1]]).expand(3, 1, 2))
    torch.testing.assert_close(slopes[2], torch.tensor([[k2 + m * k1, m * 0.1]]).expand(3, 1, 2))


def test_an_mlp_critic_gives_the_slope_of_its_numerical_argmax() -> None:
    """Q_1 = 3 MLP(2 a_0, 2 a_1) - 2 a_1^2 (concave enough in a_1 for an interior maximum): the IFT
    slope at the argmax equals the central difference of the argmax in a_0."""
    torch.manual_seed(0)
    net = torch.nn.Sequential(torch.nn.Linear(2, 32), torch.nn.Tanh(), torch.nn.Linear(32, 1))

    def q(joint):
        follower = 3.0 * net(2.0 * joint).squeeze(-1) - 2.0 * joint[:, 1] ** 2
        return torch.stack([-(joint[:, 0] ** 2), follower])

    def argmax(a0: torch.Tensor) -> torch.Tensor:
        a1 = torch.zeros_like(a0)
        for _ in range(50):  # Newton's method on dQ_1/da_1 = 0
            x = torch.stack([a0, a1], dim=1).requires_grad_(True)
            g = torch.autograd.grad(q(x)[1].sum(), x, create_graph=True)[0][:, 1]
            h = torch.autograd.grad(g.sum(), x)[0][:, 1]
            a1 = (a1 - g.detach() / h).detach()
        return a1

    a0 = torch.linspace(-0.8, 0.8, 7)
    a1 = argmax(a0)
    slopes, ok = implicit_slopes(q, torch.stack([a0, a1], 1), [slice(0, 1), slice(1, 2)], 0, [[1]])
    step = 1e-5
    numeric = (argmax(a0 + step) - argmax(a0 - step)) / (2 * step)
    assert ok.all()
    torch.testing.assert_close(slopes[1][:, 0, 0], numeric, atol=1e-6, rtol=1e-5)
    assert numeric.abs().max() > 0.05  # the response does move with the leader


def test_a_critic_without_a_maximum_in_the_followers_action_is_flagged() -> None:
    """Q_1 convex in a_1 for a_0 > 0 (a minimum there, no best response): those samples are
    not ok; the concave ones are."""

    def q(joint):
        a0, a1 = joint.unbind(1)
        curvature = torch.where(a0 < 0, -1.0, 1.0)  # constant in the actions
        return torch.stack([-(a0**2), curvature * a1**2 + a0 * a1])

    joint = torch.tensor([[-1.0, 0.0], [1.0, 0.0], [-0.5, 0.3]])
    _, ok = implicit_slopes(q, joint, [slice(0, 1), slice(1, 2)], 0, [[1]])
    assert ok.tolist() == [True, False, True]


def test_a_middle_follower_is_a_stackelberg_leader_of_the_level_below() -> None:
    """Q_1 = -a_1^2 + a_0 a_1 / 2 + a_1 a_2, Q_2 = -a_2^2 + a_0 a_2 + a_1 a_2 / 2. The bottom
    responds a_2 = (a_0 + a_1 / 2) / 2; follower 1 maximises Q_1(a_0, a_1, a_2(a_0, a_1)) =
    -3/4 a_1^2 + a_0 a_1, so a_1 = 2/3 a_0 and a_2 = 1/2 a_0 + 1/4 a_1 = 2/3 a_0. (Holding a_2
    fixed in follower 1's condition would give 1/4 and 9/16.)"""

    def q(joint):
        a0, a1, a2 = joint.unbind(1)
        return torch.stack(
            [-(a0**2), -(a1**2) + 0.5 * a0 * a1 + a1 * a2, -(a2**2) + a0 * a2 + 0.5 * a1 * a2]
        )

    a0 = torch.tensor([-0.4, 0.1, 0.6])
    joint = torch.stack([a0, 2 / 3 * a0, 2 / 3 * a0], dim=1)  # the Stackelberg point
    slices = [slice(0, 1), slice(1, 2), slice(2, 3)]
    slopes, ok = implicit_slopes(q, joint, slices, 0, [[1], [2]], max_newton_step=1e-9)
    assert ok.all()  # the point is stationary for both levels' conditions
    torch.testing.assert_close(slopes[1][:, 0, 0], torch.full((3,), 2 / 3))
    torch.testing.assert_close(slopes[2][:, 0, 0], torch.full((3,), 2 / 3))


@pytest.mark.parametrize("indefinite_level", [1, 2])
def test_an_indefinite_block_on_any_level_flags_the_sample(indefinite_level: int) -> None:
    """Three levels, the follower of ``indefinite_level`` with two action dimensions whose
    Hessian has eigenvalues -1 and +0.5 in sample 1 (a saddle: no best response) and -1, -0.5
    elsewhere; the other level is concave everywhere."""
    flip = torch.tensor([1.0, -1.0, 1.0])  # sample 1's second eigenvalue turns positive

    def saddle_or_max(u, v):  # (u, v) a 2-D action relative to its target
        return -0.5 * (u + v) ** 2 - 0.25 * flip * (u - v) ** 2

    def q(joint):
        a0, a1, b1, a2, b2 = joint.unbind(1)
        if indefinite_level == 1:
            q1, q2 = saddle_or_max(a1 - 0.5 * a0, b1), -((a2 - a1) ** 2) - (b2 - b1) ** 2
        else:
            q1, q2 = -((a1 - 0.5 * a0) ** 2) - b1**2, saddle_or_max(a2 - a1, b2)
        return torch.stack([-(a0**2), q1, q2])

    a0 = torch.tensor([0.2, 0.2, -0.4])
    zero = torch.zeros(3)
    joint = torch.stack([a0, 0.5 * a0, zero, 0.5 * a0, zero], dim=1)  # stationary everywhere
    slices = [slice(0, 1), slice(1, 3), slice(3, 5)]
    _, ok = implicit_slopes(q, joint, slices, 0, [[1], [2]])
    assert ok.tolist() == [True, False, True]


def test_a_follower_whose_argmax_leaves_the_action_box_falls_back() -> None:
    """Q_1 = -(a_1 - t)^2 with t = -1.05 + a_0 / 2, the follower at its bound -1: for a_0 = 0
    the argmax lies outside [-1, 1] (the constrained response does not move: its slope is 0,
    not 1/2), for a_0 = 0.5 inside."""

    def q(joint):
        a0, a1 = joint.unbind(1)
        return torch.stack([-(a0**2), -((a1 - (-1.05 + 0.5 * a0)) ** 2)])

    joint = torch.tensor([[0.0, -1.0], [0.5, -0.8]])
    _, ok = implicit_slopes(q, joint, [slice(0, 1), slice(1, 2)], 0, [[1]], max_newton_step=0.1)
    assert ok.tolist() == [False, True]


def test_a_curvature_below_the_solves_precision_is_no_maximum() -> None:
    """In float32 a curvature of -1e-9 beside a cross term of 1 (a slope of 1e9) is below the
    solve's precision: flagged. The test is relative to the system's size: -1e-3 beside 1 is a
    maximum of slope 500, and so is the same critic scaled by 1e-9."""

    def critic(curvature: float, size: float = 1.0):
        def q(joint):
            a0, a1 = joint.unbind(1)
            return torch.stack([-(a0**2), size * (curvature * a1**2 + a0 * a1)])

        return q

    joint = torch.zeros(1, 2, dtype=torch.float32)
    slices = [slice(0, 1), slice(1, 2)]
    _, flat = implicit_slopes(critic(-1e-9), joint, slices, 0, [[1]])
    assert flat.tolist() == [False]
    for size in (1.0, 1e-9):
        slopes, curved = implicit_slopes(critic(-1e-3, size), joint, slices, 0, [[1]])
        assert curved.tolist() == [True]
        torch.testing.assert_close(slopes[1], torch.full((1, 1, 1), 500.0, dtype=torch.float32))


def test_a_slope_steeper_than_the_bound_falls_back_on_any_level() -> None:
    """A three-level chain, Q_1 = c_1 a_1^2 + a_0 a_1 / 2 and Q_2 = c_2 a_2^2 + a_1 a_2 / 10:
    a_1 = a_0 / (4 |c_1|) and a_2 = a_1 / (20 |c_2|). A nearly flat middle (c_1 = -0.04, sample
    2) gives the slope 6.25 on the leader; a nearly flat bottom (c_2 = -0.05, sample 1) the
    slope 1 on the middle but 0.42 on the leader. Every block is negative definite, so only
    ``max_slope`` flags them, on each follower's slope on the leader it is asked for."""
    curvature_1 = torch.tensor([-0.6, -0.6, -0.04])  # sample 2: the middle nearly flat
    curvature_2 = torch.tensor([-0.6, -0.05, -0.6])  # sample 1: the bottom nearly flat

    def q(joint):
        a0, a1, a2 = joint.unbind(1)
        q1 = curvature_1 * a1**2 + 0.5 * a0 * a1
        q2 = curvature_2 * a2**2 + 0.1 * a1 * a2
        return torch.stack([-(a0**2), q1, q2])

    joint = torch.zeros(3, 3)  # stationary for every level at a_0 = 0
    slices = [slice(0, 1), slice(1, 2), slice(2, 3)]
    slopes, ok = implicit_slopes(q, joint, slices, 0, [[1], [2]])
    assert ok.all()  # every block is negative definite: without the bound nothing is flagged
    steepest = torch.maximum(slopes[1].abs(), slopes[2].abs()).flatten()
    assert steepest[0] < 1 and steepest[1] < 1 and steepest[2] > 5
    _, bounded = implicit_slopes(q, joint, slices, 0, [[1], [2]], max_slope=5.0)
    assert bounded.tolist() == [True, True, False]
    _, one_level = implicit_slopes(q, joint, slices, 1, [[2]], max_slope=0.5)
    assert one_level.tolist() == [True, False, True]  # the middle as a leader: 0.08, 1.0, 0.08


class KnownCritics(torch.nn.Module):
    """Two roles with 1-D actions after a 5-D state: Q_0 = -(a_0 - 0.3)^2 + 0.7 a_0 a_1 +
    0.2 a_1 and Q_1 = c (a_1 - k a_0 - 0.1 x_0)^2 + b a_0 a_1^2 (c: ``curvature``, b:
    ``bend``). Where d2Q_1/da_1^2 = 2 (c + b a_0) < 0 the IFT slope at (a_0, a_1) is
    (c k - b a_1) / (c + b a_0): k for b = 0, and with b != 0 it depends on the point, so it
    tells at which follower action the Hessian was taken. The follower's actor knows nothing
    of it."""

    def __init__(self, k: float, curvature: float, bend: float = 0.0) -> None:
        super().__init__()
        self.k, self.curvature, self.bend = k, curvature, bend

    def forward(self, inputs: torch.Tensor) -> torch.Tensor:
        x0, a0, a1 = inputs[..., 0], inputs[..., 5], inputs[..., 6]
        q0 = -((a0 - 0.3) ** 2) + 0.7 * a0 * a1 + 0.2 * a1
        q1 = self.curvature * (a1 - self.k * a0 - 0.1 * x0) ** 2 + self.bend * a0 * a1**2
        return torch.stack([q0[0], q1[1]])

    def slope(self, a0: torch.Tensor, a1: torch.Tensor) -> torch.Tensor:
        c, b = self.curvature, self.bend
        return (c * self.k - b * a1) / (c + b * a0)


def smarl_with_known_critics(response: str, curvature: float, k: float = -0.6, bend: float = 0.0):
    from conftest import make_algo, make_spec, random_batch

    torch.manual_seed(0)
    spec = make_spec([0, 1], obs_dims=[3, 2], act_dims=[1, 1])
    algo = make_algo(
        "smarl",
        spec,
        model={"actor_hidden": [5], "critic_hidden": [6]},
        follower_scale="alpha",
        follower_norm="none",
        primary_followers="response",
        actor_preact_reg=0.0,
        follower_response=response,
        implicit_max_newton_step=None,  # the actors stand away from the critics' argmax
    )
    algo.actors.double()
    algo.critic = KnownCritics(k, curvature, bend)
    return algo, random_batch(spec, size=9, seed=1, dtype=torch.float64)


def test_smarls_leader_gradient_uses_the_critics_response_slope() -> None:
    """Exact settings (alpha 1, no scaling): the leader's gradient is the total derivative
    -mean[(dQ_0/da_0 + s dQ_0/da_1) da_0/dtheta], with s the critic's slope at (a_0, a_1 = the
    actor's response): not at the buffer's a_1."""
    algo, batch = smarl_with_known_critics("implicit", curvature=-1.0, bend=0.3)
    grads, metrics = algo.actor_gradients(batch)
    assert metrics["ift_fallback"][0].item() == 0.0 and metrics["ift_fallback"][1].isnan()
    params = list(algo.actors[0].parameters())
    a0 = algo.actors[0](batch.obs[0])
    a1 = algo.actors[1](torch.cat([batch.obs[1], a0], 1)).detach()
    a0_value = a0.detach()
    slope = algo.critic.slope(a0_value, a1)
    assert (slope - algo.critic.slope(a0_value, batch.act[1])).abs().max() > 0.01
    weight = (-2 * (a0_value - 0.3) + 0.7 * a1) + slope * (0.7 * a0_value + 0.2)
    expected = torch.autograd.grad(-(weight * a0).mean(), params)
    for g, e in zip(grads[0], expected, strict=True):
        torch.testing.assert_close(g, e)
    policy = smarl_with_known_critics("policy", curvature=-1.0, bend=0.3)[0]
    assert not torch.allclose(policy.actor_gradients(batch)[0][0][0], grads[0][0])


class ChainCritics(torch.nn.Module):
    """Three levels, 1-D actions after a 6-D state (obs 2 + 2 + 2): Q_0 = -(a_0 - 0.3)^2 +
    0.5 a_0 a_2 (the leader cares about the bottom's action only), Q_1 = -(a_1 - k_1 a_0)^2,
    Q_2 = -(a_2 - k_2 a_1)^2: da_1/da_0 = k_1 and da_2/da_0 = k_2 k_1."""

    k1, k2 = 0.8, -0.5

    def forward(self, inputs: torch.Tensor) -> torch.Tensor:
        a0, a1, a2 = inputs[..., 6], inputs[..., 7], inputs[..., 8]
        q0 = -((a0 - 0.3) ** 2) + 0.5 * a0 * a2
        q1 = -((a1 - self.k1 * a0) ** 2)
        q2 = -((a2 - self.k2 * a1) ** 2)
        return torch.stack([q0[0], q1[1], q2[2]])


def test_a_three_level_leader_differentiates_through_both_follower_levels() -> None:
    """The leader's exact gradient is -mean[(dQ_0/da_0 + k_1 k_2 dQ_0/da_2) da_0/dtheta] at
    the actors' responses: the bottom's slope chained through the middle level's."""
    from conftest import make_algo, make_spec, random_batch

    torch.manual_seed(0)
    spec = make_spec([0, 1, 2], obs_dims=[2, 2, 2], act_dims=[1, 1, 1])
    algo = make_algo(
        "smarl",
        spec,
        model={"actor_hidden": [5], "critic_hidden": [6], "activation": "silu"},
        follower_scale="alpha",
        follower_norm="none",
        primary_followers="response",
        actor_preact_reg=0.0,
        follower_response="implicit",
        implicit_max_newton_step=None,
    )
    algo.actors.double()
    for actor in algo.actors:  # small actions, so that the argmaxes stay inside the box
        torch.nn.init.normal_(actor.net[-1].weight, std=0.05)
    algo.critic = critics = ChainCritics()
    batch = random_batch(spec, size=7, seed=2, dtype=torch.float64)
    grads, metrics = algo.actor_gradients(batch)
    assert metrics["ift_fallback"][:2].tolist() == [0.0, 0.0]
    a0 = algo.actors[0](batch.obs[0])
    a0_value = a0.detach()
    a1 = algo.actors[1](torch.cat([batch.obs[1], a0_value], 1)).detach()
    a2 = algo.actors[2](torch.cat([batch.obs[2], a0_value, a1], 1)).detach()
    weight = -2 * (a0_value - 0.3) + 0.5 * a2 + critics.k1 * critics.k2 * 0.5 * a0_value
    expected = torch.autograd.grad(-(weight * a0).mean(), list(algo.actors[0].parameters()))
    for g, e in zip(grads[0], expected, strict=True):
        torch.testing.assert_close(g, e)


def test_without_a_maximum_every_sample_falls_back_to_the_policy_path() -> None:
    algo, batch = smarl_with_known_critics("implicit", curvature=1.0)
    grads, metrics = algo.actor_gradients(batch)
    assert metrics["ift_fallback"][0].item() == 1.0
    policy_grads, _ = smarl_with_known_critics("policy", curvature=1.0)[0].actor_gradients(batch)
    for g, e in zip(grads[0], policy_grads[0], strict=True):
        torch.testing.assert_close(g, e)


def test_smarls_slope_bound_sends_steeper_samples_to_the_policy_path() -> None:
    """The known critics' slope is k = -0.6 in every sample: a bound of 0.5 sends the whole
    batch to the policy path (its gradient then is the policy path's), 0.7 none of it."""
    algo, batch = smarl_with_known_critics("implicit", curvature=-1.0)
    policy_grads, _ = smarl_with_known_critics("policy", curvature=-1.0)[0].actor_gradients(batch)
    algo.cfg.implicit_max_slope = 0.7
    assert algo.actor_gradients(batch)[1]["ift_fallback"][0].item() == 0.0
    algo.cfg.implicit_max_slope = 0.5
    grads, metrics = algo.actor_gradients(batch)
    assert metrics["ift_fallback"][0].item() == 1.0
    for g, e in zip(grads[0], policy_grads[0], strict=True):
        torch.testing.assert_close(g, e)


def test_followers_far_from_their_critics_argmax_are_flagged_with_a_newton_bound() -> None:
    """Q_1 = -(a_1 - c - k a_0)^2: at a_1 = c + k a_0 the Newton step is 0; 0.5 away it is
    0.5, beyond a bound of 0.1 (the slope is still computed, but not to be used)."""
    k, c = 0.4, 0.1

    def q(joint):
        a0, a1 = joint.unbind(1)
        return torch.stack([-(a0**2), -((a1 - c - k * a0) ** 2)])

    a0 = torch.tensor([0.2, 0.2, -0.3])
    a1 = c + k * a0 + torch.tensor([0.0, 0.5, 0.05])
    slices = [slice(0, 1), slice(1, 2)]
    _, ok = implicit_slopes(q, torch.stack([a0, a1], 1), slices, 0, [[1]], max_newton_step=0.1)
    assert ok.tolist() == [True, False, True]
    _, unbounded = implicit_slopes(q, torch.stack([a0, a1], 1), slices, 0, [[1]])
    assert unbounded.all()


def test_implicit_with_relu_critics_is_refused_in_one_line() -> None:
    """A ReLU MLP critic has no curvature in the actions: every sample would fall back."""
    from conftest import make_algo, make_spec

    from smarl.config import ConfigError

    spec = make_spec([0, 1], obs_dims=[3, 2], act_dims=[1, 1])
    with pytest.raises(ConfigError, match="critics' activation is relu"):
        make_algo("smarl", spec, model={"activation": "relu"}, follower_response="implicit")
    make_algo(  # ReLU actors with smooth critics are fine
        "smarl",
        spec,
        model={"activation": "relu", "critic_activation": "silu"},
        follower_response="implicit",
    )


def test_the_newton_guard_is_on_by_default_and_must_be_positive() -> None:
    from conftest import make_algo, make_spec

    from smarl.config import ConfigError

    spec = make_spec([0, 1], obs_dims=[3, 2], act_dims=[1, 1])
    smooth = {"activation": "silu"}
    algo = make_algo("smarl", spec, model=smooth, follower_response="implicit")
    assert algo.cfg.implicit_max_newton_step == 0.1
    with pytest.raises(ConfigError, match="implicit_max_newton_step must be > 0"):
        make_algo(
            "smarl", spec, model=smooth, follower_response="implicit", implicit_max_newton_step=0.0
        )
    assert algo.cfg.implicit_max_slope is None
    with pytest.raises(ConfigError, match="implicit_max_slope must be > 0"):
        make_algo("smarl", spec, model=smooth, follower_response="implicit", implicit_max_slope=-1)
