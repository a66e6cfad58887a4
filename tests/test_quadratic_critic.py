"""The critic quadratic in the joint action (``algo.model.critic_head=quadratic``)."""

import pytest
import torch
from conftest import make_algo, make_spec, random_batch
from hydra.errors import ConfigCompositionException

from smarl.nets import CriticEnsemble, QuadraticCriticEnsemble


def test_the_value_is_the_second_order_form_of_its_coefficients() -> None:
    torch.manual_seed(0)
    obs_dim, act_dim = 2, 3
    critic = QuadraticCriticEnsemble(2, obs_dim, act_dim, [8], "silu")
    x = torch.randn(2, 5, obs_dim + act_dim)
    coef = critic.net(x[..., :obs_dim])  # [2, 5, 1 + 3 + 6]
    a = x[..., obs_dim:]
    expected = coef[..., 0] + (coef[..., 1:4] * a).sum(-1)
    column = 4
    for j in range(act_dim):  # the upper triangle, row by row
        for k in range(j, act_dim):
            expected = expected + coef[..., column] * a[..., j] * a[..., k]
            column += 1
    torch.testing.assert_close(critic(x), expected)
    with pytest.raises(ValueError, match=r"expects \[2, B, D\] inputs, got \(3, 5, 5\)"):
        critic(torch.randn(3, 5, 5))


def test_regressed_on_cournot_profits_its_action_gradient_is_exact() -> None:
    """Three firms, linear demand: the profit is quadratic in the actions, so the critic's
    function class holds it, and a short regression gets its action-gradient to 1e-3, where
    an MLP critic of the same width is still off by more than 1e-2."""
    torch.manual_seed(0)

    def profits(a: torch.Tensor) -> torch.Tensor:  # market units: q = (a + 1) / 2, A - c = 1
        q = (a + 1) / 2
        return q * (1 - q.sum(-1, keepdim=True)) * 8  # [.., 3]

    def fit(critic: torch.nn.Module) -> torch.nn.Module:
        opt = torch.optim.Adam(critic.parameters(), lr=3e-3)
        for _ in range(1500):
            a = -0.5 + 0.3 * torch.randn(256, 3)
            x = torch.cat([torch.ones(3, 256, 1), a.expand(3, -1, -1)], dim=2)
            loss = (critic(x) - profits(a).T).pow(2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
        return critic

    point = torch.tensor([[-0.6, -0.4, -0.5]], requires_grad=True)
    true_grad = torch.autograd.grad(profits(point).sum(0)[0], point)[0]  # firm 0's reward

    def firm0_grad(critic: torch.nn.Module) -> torch.Tensor:
        a = point.detach().clone().requires_grad_(True)
        x = torch.cat([torch.ones(3, 1, 1), a.expand(3, -1, -1)], dim=2)
        return torch.autograd.grad(critic(x)[0].sum(), a)[0]

    quadratic = fit(QuadraticCriticEnsemble(3, 1, 3, [16], "silu"))
    mlp = fit(CriticEnsemble(3, 4, [16], "silu"))
    assert (firm0_grad(quadratic) - true_grad).abs().max() < 1e-3
    assert (firm0_grad(mlp) - true_grad).abs().max() > 1e-2


def test_maddpg_trains_a_quadratic_critic_and_its_twin() -> None:
    spec = make_spec([0, 1], obs_dims=[2, 3], act_dims=[1, 2])
    algo = make_algo("maddpg", spec, model={"critic_head": "quadratic"}, critic={"twin": True})
    assert isinstance(algo.critic, QuadraticCriticEnsemble)
    assert isinstance(algo.target_critic, QuadraticCriticEnsemble)
    batch = random_batch(spec, size=16)
    q = algo.critic_heads(algo.critic, batch.obs, algo.joint_actions([batch.act] * 2))
    assert q.shape == (2, 2, 16)
    before = [p.clone() for p in algo.critic.parameters()]
    algo.update(batch)
    assert all(not torch.equal(p, b) for p, b in zip(algo.critic.parameters(), before, strict=True))


def test_an_unknown_head_is_refused_with_the_valid_ones(compose) -> None:
    with pytest.raises(ConfigCompositionException) as err:
        compose(["algo.model.critic_head=cubic"])  # an Enum: Hydra names the valid values
    assert "mlp, quadratic" in str(err.value.__cause__)
