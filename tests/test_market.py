import pytest
import torch

from smarl.config import ConfigError
from smarl.envs.market import MarketConfig, MarketEnv, cournot_quantities, stackelberg_quantities


@pytest.mark.parametrize(
    ("levels", "expected"),
    [
        ([0, 1], [54, 27]),  # thesis sec. 2.3
        ([0, 0], [36, 36]),
        ([0, 1, 2], [54, 27, 13.5]),
        ([0, 1, 1], [54, 18, 18]),
        ([0, 0, 1], [36, 36, 18]),
        ([1, 0], [27, 54]),
    ],
)
def test_closed_form(levels, expected):
    assert stackelberg_quantities(levels, 120, 12) == pytest.approx(expected)


def test_closed_form_is_a_best_response_cascade():
    """Brute force: with A=100, c=10, levels [0,1], the follower's best response to q0 is
    (90 - q0)/2 and the leader's best q0 on a fine grid is 45."""
    q0 = torch.linspace(0, 90, 9001, dtype=torch.float64)
    q1 = (90 - q0) / 2
    profit0 = (100 - q0 - q1 - 10) * q0
    assert float(q0[profit0.argmax()]) == pytest.approx(45, abs=0.02)
    assert stackelberg_quantities([0, 1], 100, 10) == pytest.approx([45, 22.5])
    assert cournot_quantities(3, 100, 10) == pytest.approx([22.5] * 3)


def test_step_rewards_and_info():
    cfg = MarketConfig(levels=[0, 1], demand=120, cost=12, q_max=150, reward_scale=10)
    env = MarketEnv(cfg, num_envs=3)
    obs = env.reset(seed=0)
    assert [o.shape for o in obs] == [(3, 1), (3, 1)]
    # a = 2 q / q_max - 1
    a0 = torch.full((3, 1), 2 * 54 / 150 - 1)
    a1 = torch.full((3, 1), 2 * 27 / 150 - 1)
    step = env.step([a0, a1])
    torch.testing.assert_close(step.reward[:, 0], torch.full((3,), (120 - 81 - 12) * 54 / 10))
    torch.testing.assert_close(step.reward[:, 1], torch.full((3,), (120 - 81 - 12) * 27 / 10))
    assert step.terminated.all() and not step.truncated.any()
    info = env.evaluation_info()
    assert info["quantities"] == pytest.approx([54, 27], abs=1e-3)
    assert info["stackelberg"] == [54, 27] and info["cournot_nash"] == [36, 36]
    assert info["profits"] == pytest.approx([1458, 729], abs=0.1)


def test_wrong_action_shape_is_reported():
    env = MarketEnv(MarketConfig(), num_envs=2)
    with pytest.raises(ValueError, match=r"role 1 has shape \(3, 1\), expected \(2, 1\)"):
        env.step([torch.zeros(2, 1), torch.zeros(3, 1)])
    with pytest.raises(ValueError, match="expected 2 action tensors"):
        env.step([torch.zeros(2, 1)])


def test_q_max_below_equilibrium_is_refused():
    with pytest.raises(ValueError, match="q_max"):
        MarketEnv(MarketConfig(q_max=40), num_envs=1)


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"levels": [0, 2]}, "without gaps"),
        ({"levels": [1, 2]}, "without gaps"),
        ({"levels": [0]}, "at least two firms"),
        ({"demand": 5.0, "cost": 10.0}, "must exceed cost"),
        ({"demand": 10.0, "cost": 10.0}, "must exceed cost"),
    ],
)
def test_bad_markets_are_refused_in_one_line(overrides, message):
    with pytest.raises(ConfigError, match=message) as err:
        MarketEnv(MarketConfig(**overrides), num_envs=1)
    assert "\n" not in str(err.value)


def test_market_units_make_every_price_the_same_game():
    """Defaults q_max = A - c, reward_scale = (A - c)^2 / 8: the same actions give the same
    rewards at any (A, c), and the duopoly leader's Stackelberg profit is reward 1."""
    actions = [torch.tensor([[0.0]]), torch.tensor([[-0.5]])]  # q = (A - c) (1/2, 1/4)
    for demand, cost in [(120.0, 12.0), (60.0, 20.0), (1000.0, 1.0)]:
        env = MarketEnv(MarketConfig(demand=demand, cost=cost), num_envs=1)
        assert env.q_max == demand - cost
        reward = env.step(actions).reward
        torch.testing.assert_close(reward, torch.tensor([[1.0, 0.5]]))
        assert env.evaluation_info()["quantities"] == pytest.approx(env.stackelberg, rel=1e-5)


@pytest.mark.parametrize(
    "overrides", [["env.levels=[0,2]"], ["env.levels=[0]"], ["env.demand=5", "env.cost=10"]]
)
def test_smarl_run_refuses_bad_markets_in_one_line(compose, tmp_path, capsys, overrides):
    from smarl.cli import run

    with pytest.raises(SystemExit) as exit_info:
        run(compose(["algo=smarl", "progress=false", *overrides]), tmp_path)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("smarl-run: error: market:") and "\n" not in err, err


@pytest.mark.parametrize(
    ("overrides", "steps"),
    [
        (["env.levels=[0,1]"], 20_000),
        (["env.levels=[0,1,1]"], 25_000),
        (["env.levels=[0,1,2,3]"], 30_000),
        (["env.levels=[0,1,1,1,1]"], 35_000),
        (["env=keep_away"], 20_000),  # no env.levels: counted as two
        (["env.levels=[0,1,1]", "total_steps=1234"], 1234),  # an explicit value wins
    ],
)
def test_stackelberg_exact_step_rule(compose, overrides, steps):
    cfg = compose(["+experiment=stackelberg_exact", *overrides])
    assert cfg.total_steps == steps


@pytest.mark.parametrize("schedule", ["static", "linear", "sigmoid"])
def test_stackelberg_exact_takes_any_alpha_schedule(compose, schedule):
    """The experiment's alpha = 1 is the static schedule's default, so swapping the schedule
    composes (it used to fail on the experiment's ``schedule.alpha``)."""
    cfg = compose(["+experiment=stackelberg_exact", f"schedule={schedule}"])
    assert cfg.schedule.name == schedule
    assert cfg.schedule.alpha_max == 1.0
    if schedule == "static":
        assert cfg.schedule.alpha == 1.0


def test_stackelberg_exact_settings(compose):
    """Peers at their policies, standardised critic actions, quadratic critics and a tenth of
    the pre-activation penalty, clipped actor outputs, actors affine in their leaders' actions
    (docs/market-hierarchies.md "Why"); all off outside the experiment."""
    cfg = compose(["+experiment=stackelberg_exact"])
    assert cfg.algo.peer_actions == "policy"
    assert cfg.algo.critic.action_norm_rate == 0.01
    assert cfg.algo.model.critic_head == "quadratic"
    assert cfg.algo.actor_preact_reg == 1e-4
    assert cfg.algo.model.actor_squash == "clip"
    assert cfg.algo.model.actor_head == "affine"
    plain = compose(["algo=smarl"])
    assert plain.algo.peer_actions == "buffer"
    assert plain.algo.critic.action_norm_rate == 0.0
    assert plain.algo.model.critic_head == "mlp"
    assert plain.algo.actor_preact_reg == 1e-3
    assert plain.algo.model.actor_squash == "tanh"
    assert plain.algo.model.actor_head == "mlp"
