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


def test_one_follower_of_a_quadratic_critic_has_the_closed_form_slope() -> None:
    """Q_1 = -(a_1 - c - k a_0)^2 - 0.3 a_0^2: the best response a_1 = c + k a_0, slope k."""
    k, c = -0.5, 0.2

    def q(joint):
        a0, a1 = joint[:, 0], joint[:, 1]
        leader = -((a0 - 1.0) ** 2)
        return torch.stack([leader, -((a1 - c - k * a0) ** 2) - 0.3 * a0**2])

    joint = torch.randn(5, 2)
    slopes, ok = implicit_slopes(q, joint, [slice(0, 1), slice(1, 2)], 0, [[1]])
    assert ok.all()
    torch.testing.assert_close(slopes[1], torch.full((5, 1, 1), k))


def test_peers_on_one_level_solve_their_nash_system_jointly() -> None:
    """Followers 1, 2 with Q_j = -(a_j - k_j a_0 - m a_peer)^2: a = k a_0 + m P a, so
    da/da_0 = (I - m P)^-1 k (P swaps the two)."""
    k = torch.tensor([0.7, -0.4])
    m = 0.3

    def q(joint):
        a0, a1, a2 = joint.unbind(1)
        return torch.stack(
            [-(a0**2), -((a1 - k[0] * a0 - m * a2) ** 2), -((a2 - k[1] * a0 - m * a1) ** 2)]
        )

    joint = torch.randn(4, 3)
    slopes, ok = implicit_slopes(q, joint, [slice(0, 1), slice(1, 2), slice(2, 3)], 0, [[1, 2]])
    expected = torch.linalg.solve(torch.tensor([[1.0, -m], [-m, 1.0]]), k)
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

    joint = torch.randn(3, 4)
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


class KnownCritics(torch.nn.Module):
    """Two roles with 1-D actions after a 5-D state: Q_0 = -(a_0 - 0.3)^2 + 0.7 a_0 a_1 +
    0.2 a_1 and Q_1 = curvature (a_1 - k a_0 - 0.1 x_0)^2, a best response of slope k where
    curvature < 0 (the follower's actor knows nothing of it)."""

    def __init__(self, k: float, curvature: float) -> None:
        super().__init__()
        self.k, self.curvature = k, curvature

    def forward(self, inputs: torch.Tensor) -> torch.Tensor:
        x0, a0, a1 = inputs[..., 0], inputs[..., 5], inputs[..., 6]
        q0 = -((a0 - 0.3) ** 2) + 0.7 * a0 * a1 + 0.2 * a1
        q1 = self.curvature * (a1 - self.k * a0 - 0.1 * x0) ** 2
        return torch.stack([q0[0], q1[1]])


def smarl_with_known_critics(response: str, curvature: float, k: float = -0.6):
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
    algo.critic = KnownCritics(k, curvature)
    return algo, random_batch(spec, size=9, seed=1, dtype=torch.float64)


def test_smarls_leader_gradient_uses_the_critics_response_slope() -> None:
    """Exact settings (alpha 1, no scaling): the leader's gradient is the total derivative
    -mean[(dQ_0/da_0 + k dQ_0/da_1) da_0/dtheta] at (a_0, a_1 = the actor's response)."""
    k = -0.6
    algo, batch = smarl_with_known_critics("implicit", curvature=-1.0, k=k)
    grads, metrics = algo.actor_gradients(batch)
    assert metrics["ift_fallback"][0].item() == 0.0 and metrics["ift_fallback"][1].isnan()
    params = list(algo.actors[0].parameters())
    a0 = algo.actors[0](batch.obs[0])
    a1 = algo.actors[1](torch.cat([batch.obs[1], a0], 1)).detach()
    a0_value = a0.detach()
    weight = (-2 * (a0_value - 0.3) + 0.7 * a1) + k * (
        0.7 * a0_value + 0.2
    )  # dQ_0/da_0 + k dQ_0/da_1
    expected = torch.autograd.grad(-(weight * a0).mean(), params)
    for g, e in zip(grads[0], expected, strict=True):
        torch.testing.assert_close(g, e)
    policy_grads, _ = smarl_with_known_critics("policy", curvature=-1.0, k=k)[0].actor_gradients(
        batch
    )
    assert not torch.allclose(policy_grads[0][0], grads[0][0])  # the actor's slope is not k


def test_without_a_maximum_every_sample_falls_back_to_the_policy_path() -> None:
    algo, batch = smarl_with_known_critics("implicit", curvature=1.0)
    grads, metrics = algo.actor_gradients(batch)
    assert metrics["ift_fallback"][0].item() == 1.0
    policy_grads, _ = smarl_with_known_critics("policy", curvature=1.0)[0].actor_gradients(batch)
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
