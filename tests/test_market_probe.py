"""scripts/market_probe.py's best-response diagnostics, on policies that respond exactly.

The probe's verdicts (docs/market-hierarchies.md section 11) rest on these functions: given the
closed-form responses as policies, every firm must already be its own best response, with the
closed-form slopes, and the level fixed point must be the closed form.
"""

import importlib.util
import sys
from pathlib import Path

import pytest
import torch

from smarl.envs.market import MarketConfig, MarketEnv
from smarl.hierarchy import Hierarchy

_spec = importlib.util.spec_from_file_location(
    "market_probe", Path(__file__).parents[1] / "scripts" / "market_probe.py"
)
market_probe = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(market_probe)


def exact_policies(levels: list[int], q_max: float, margin: float):
    """Each firm on level h plays ``R / (m_h + 1)`` of the residual ``R = margin - sum q_L``:
    the closed form's response to any leaders' quantities (SPEC 5.1), in actions."""
    h = Hierarchy(levels)

    def act(j: int, x: torch.Tensor) -> torch.Tensor:
        leaders_q = ((x[:, 1:] + 1) / 2 * q_max).sum(1, keepdim=True)
        q = (margin - leaders_q) / (len(h.peers[j]) + 2)
        return 2 * q / q_max - 1

    return h, act


@pytest.mark.parametrize(
    "levels,demand,cost",
    [([0, 1, 2, 3], 120.0, 12.0), ([0, 1, 1, 2], 60.0, 20.0), ([0, 0, 1], 1000.0, 100.0)],
)
def test_exact_policies_are_their_own_best_responses(levels, demand, cost) -> None:
    env = MarketEnv(MarketConfig(levels=levels, demand=demand, cost=cost), num_envs=1)
    h, act = exact_policies(levels, env.q_max, demand - cost)
    reward = lambda acts: env.profits(env.quantities(acts))  # noqa: E731
    with torch.no_grad():
        greedy = h.cascade(act, [torch.ones(1, 1)] * h.n)
    to_q = lambda a: (a + 1) / 2 * env.q_max  # noqa: E731
    found = market_probe.best_responses(h, act, reward, greedy, 0.15, to_q)
    for i in range(h.n):
        policy_q, br_q = found[str(i)]["q(policy,br)"]
        assert policy_q == pytest.approx(env.stackelberg[i], rel=1e-4)
        assert br_q == pytest.approx(env.stackelberg[i], rel=1e-3)
        for lead in h.leaders[i]:
            # partial response to one leader with the others held: -1/(m + 1) on the level
            expected = -1 / (len(h.peers[i]) + 2)
            for slope in found[str(i)][f"slope<-{lead}(policy,br,br_linear)"]:
                assert slope == pytest.approx(expected, abs=2e-3)
    assert found["q_levels_at_br"] == pytest.approx(env.stackelberg, rel=1e-3)


def test_best_response_sees_a_biased_follower() -> None:
    """A follower that overproduces by 2 units: the leader's best response to it moves by the
    closed form's amount (the follower's intercept enters the leader's residual at half weight:
    q_L = (R - c_F) / 2 for a follower q_F = (R - q_L) / 2 + c_F), and the follower's own best
    response is 2 below its policy."""
    env = MarketEnv(MarketConfig(levels=[0, 1]), num_envs=1)
    h, exact = exact_policies([0, 1], env.q_max, 108.0)
    bias = 2 * 2.0 / env.q_max  # +2 in quantity, in actions

    def act(j: int, x: torch.Tensor) -> torch.Tensor:
        return exact(j, x) + (bias if j == 1 else 0.0)

    reward = lambda acts: env.profits(env.quantities(acts))  # noqa: E731
    with torch.no_grad():
        greedy = h.cascade(act, [torch.ones(1, 1)] * 2)
    to_q = lambda a: (a + 1) / 2 * env.q_max  # noqa: E731
    found = market_probe.best_responses(h, act, reward, greedy, 0.15, to_q)
    assert found["0"]["q(policy,br)"][1] == pytest.approx((108 - 2 * 2.0) / 2, rel=1e-3)
    policy_q, br_q = found["1"]["q(policy,br)"]
    assert policy_q - br_q == pytest.approx(2.0, abs=1e-2)


@pytest.mark.parametrize("peak", [-0.73141, 0.0123, 0.51234])
def test_refined_argmax_is_exact_on_a_parabola_between_grid_points(peak: float) -> None:
    grid = torch.linspace(-1.0, 1.0, 41, dtype=torch.float64)  # spacing 0.05: peaks in between
    values = 3.0 - 2.0 * (grid - peak) ** 2
    assert market_probe.refined_argmax(grid, values) == pytest.approx(peak, abs=1e-9)
    assert abs(float(grid[values.argmax()]) - peak) > 1e-3  # the refinement is doing the work


def test_a_critic_response_on_the_exact_reward_is_the_exact_response() -> None:
    """scripts/chain_probe.py: the argmax of a 'critic' that is the chain's exact reward is the
    bottom firm's exact response, so firm 2's best response through it is the closed form."""
    sys.path.insert(0, str(Path(__file__).parents[1] / "scripts"))  # chain_probe's own import
    try:
        chain_spec = importlib.util.spec_from_file_location(
            "chain_probe", Path(__file__).parents[1] / "scripts" / "chain_probe.py"
        )
        chain_probe = importlib.util.module_from_spec(chain_spec)
        chain_spec.loader.exec_module(chain_probe)
    finally:
        sys.path.pop(0)

    class ExactReward(torch.nn.Module):
        def forward(self, obs_joint: torch.Tensor) -> torch.Tensor:
            return chain_probe.rewards(obs_joint[:, 1:])

    bottom = chain_probe.CriticResponse(ExactReward(), head=3)
    above = torch.tensor([[0.2, -0.6, -0.7], [0.0, -0.5, -0.75]])
    exact = chain_probe.chain_response(above)
    assert bottom(chain_probe.with_obs(above)) == pytest.approx(exact, abs=1e-4)
    centre = chain_probe.EQUILIBRIUM[:2]
    assert chain_probe.firm2_best_response(bottom, centre) == pytest.approx(-0.75, abs=1e-3)
    shifted = chain_probe.firm2_best_response(bottom, centre + torch.tensor([0.1, 0.0]))
    assert (shifted + 0.75) / 0.1 == pytest.approx(-0.5, abs=0.01)


def test_refined_argmax_stays_on_the_grid_at_its_ends() -> None:
    grid = torch.linspace(-1.0, 0.0, 101, dtype=torch.float64)
    rising = 1e-3 * grid + 1e-9 * grid**2  # the maximum is the right end, nearly linear
    assert float(market_probe.refined_argmax(grid, rising)) == 0.0
    assert float(market_probe.refined_argmax(grid, -rising)) == -1.0


def test_bottom_curvatures_of_exact_and_of_uncompensated_tanh_followers() -> None:
    """Exact (linear) responses are straight by policy and by the reward's argmax; a tanh
    follower with a linear pre-activation bends by the closed form ``-2 t s^2 / (1 - t^2)``."""
    levels = [0, 1, 2, 2]
    env = MarketEnv(MarketConfig(levels=levels, demand=120.0, cost=12.0), num_envs=1)
    h, exact = exact_policies(levels, env.q_max, 120.0 - 12.0)
    reward = lambda acts: env.profits(env.quantities(acts)).T  # noqa: E731  [N, B]
    with torch.no_grad():
        greedy = h.cascade(exact, [torch.ones(1, 1)] * h.n)
    found = market_probe.bottom_curvatures(h, exact, reward, greedy)
    assert set(found) == {"2<-0", "2<-1", "3<-0", "3<-1"}
    for policy, argmax, uncompensated in found.values():
        assert abs(policy) < 1e-3
        assert abs(argmax) < 0.03  # float32 argmax, second difference over +-0.1: ~0.015 noise
        assert uncompensated > 0.5  # the bottom firms sit at a = -0.833, where tanh bends

    x0 = [h.policy_input(j, torch.ones(1, 1), greedy) for j in range(h.n)]

    def tanh_linear(j: int, x: torch.Tensor) -> torch.Tensor:
        """The exact value and slopes at the greedy point, through tanh of a linear function."""
        if not h.leaders[j]:
            return exact(j, x)
        t0 = exact(j, x0[j])
        slope = -(2 / (len(h.peers[j]) + 2)) * 0.5  # d a_j / d a_l, a leader's quantity share
        pre = torch.atanh(t0) + slope / (1 - t0**2) * (x - x0[j])[:, 1:].sum(1, keepdim=True)
        return torch.tanh(pre)

    bent = market_probe.bottom_curvatures(h, tanh_linear, reward, greedy)
    for policy, _, uncompensated in bent.values():
        assert policy == pytest.approx(uncompensated, rel=0.02)
