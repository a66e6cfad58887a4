"""The actors' dependence on their leaders' actions (``algo.model.actor_head``, smarl.nets)."""

import pytest
import torch
from conftest import make_algo, make_spec, random_batch
from hydra.errors import ConfigCompositionException

from smarl.nets import Actor, AffineResponse


def test_the_affine_head_is_affine_in_the_leaders_and_not_in_the_observation() -> None:
    torch.manual_seed(0)
    actor = Actor(5, 2, [16, 16], "elu", squash="clip", head="affine", leader_dim=3)
    assert isinstance(actor.net, AffineResponse)
    obs, leaders = torch.randn(32, 2), torch.randn(32, 3)
    step = torch.randn(32, 3)

    def pre(o: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        return actor.net(torch.cat([o, a], dim=-1))

    # zero second difference along any direction of the leaders' actions
    second = pre(obs, leaders + step) + pre(obs, leaders - step) - 2 * pre(obs, leaders)
    torch.testing.assert_close(second, torch.zeros_like(second), atol=1e-5, rtol=0)
    # the slope W(o) is the same at every leader action, and depends on the observation
    x = torch.cat([obs, leaders], dim=-1).requires_grad_(True)
    jac = torch.func.vmap(torch.func.jacrev(actor.net))(x)  # [B, act, obs + leaders]
    x_far = torch.cat([obs, 3 * leaders], dim=-1)
    jac_far = torch.func.vmap(torch.func.jacrev(actor.net))(x_far)
    torch.testing.assert_close(jac[..., 2:], jac_far[..., 2:])
    assert jac[..., 2:].std(dim=0).max() > 1e-3
    obs_curvature = pre(obs + 0.5, leaders) + pre(obs - 0.5, leaders) - 2 * pre(obs, leaders)
    assert obs_curvature.abs().max() > 1e-3


def test_the_frozen_affine_policy_is_the_same_policy_without_parameter_gradients() -> None:
    torch.manual_seed(1)
    actor = Actor(3, 1, [8], "elu", squash="clip", head="affine", leader_dim=2)
    x = torch.randn(16, 3, requires_grad=True)
    out = actor.frozen(x)
    torch.testing.assert_close(out, actor(x))
    out.sum().backward()
    assert x.grad is not None and x.grad.abs().sum() > 0
    assert all(p.grad is None for p in actor.parameters())


def test_a_leader_with_the_affine_head_is_an_mlp_of_its_observation() -> None:
    torch.manual_seed(2)
    actor = Actor(4, 2, [8], "elu", head="affine", leader_dim=0)
    obs = torch.randn(8, 4)
    torch.testing.assert_close(actor.net(obs), actor.net.coef(obs))


def test_smarl_builds_affine_actors_with_each_roles_leader_width() -> None:
    spec = make_spec([0, 1, 2], obs_dims=[2, 3, 1], act_dims=[1, 2, 1])
    algo = make_algo("smarl", spec, model={"actor_head": "affine", "actor_squash": "clip"})
    assert [actor.net.leader_dim for actor in algo.actors] == [0, 1, 3]
    assert [actor.net.obs_dim for actor in algo.actors] == [2, 3, 1]
    batch = random_batch(spec, size=16)
    live, preact = algo.live_actions(batch)
    assert [tuple(a.shape) for a in live] == [(16, 1), (16, 2), (16, 1)]
    assert preact.shape == (3,)
    algo.update(batch)  # the exact gradient differentiates the affine followers


def test_an_unknown_head_is_refused_with_the_valid_ones(compose) -> None:
    with pytest.raises(ConfigCompositionException) as err:
        compose(["algo.model.actor_head=linear"])
    assert "mlp, affine" in str(err.value.__cause__)
    with pytest.raises(ValueError, match="unknown actor head 'linear'; valid: mlp, affine"):
        Actor(3, 1, [8], head="linear")
    with pytest.raises(ValueError, match=r"leader_dim must be in \[0, in_dim = 3\), got 3"):
        Actor(3, 1, [8], head="affine", leader_dim=3)
