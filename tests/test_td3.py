"""TD3's target policy smoothing and delayed policy updates (``algo.critic.target_noise``,
``algo.critic.policy_delay``), checked by hand on linear networks."""

import pytest
import torch
from conftest import make_algo, make_spec, random_batch

from smarl.config import ConfigError


def linear(name, spec, **kw):
    """Actors a = tanh(W o + b) and critics Q = w . [x, a] + c (no hidden layers)."""
    model = {"actor_hidden": [], "critic_hidden": []}
    return make_algo(name, spec, model=model, actor_preact_reg=0.0, **kw)


def replay_noise(algo, shapes):
    """The smoothing noise the algorithm will draw next, for actions of the given shapes."""
    g = torch.Generator().manual_seed(0)
    g.set_state(algo.target_noise_rng.get_state())
    return [torch.randn(shape, generator=g) * algo.cfg.critic.target_noise for shape in shapes]


def test_smoothing_noise_is_clipped_then_the_action_clamped():
    algo = linear(
        "maddpg", make_spec([0, 0]), critic={"target_noise": 10.0, "target_noise_clip": 0.3}
    )
    action = torch.tensor([[0.0, 0.9], [-0.95, 0.5]]).repeat(500, 1)
    smoothed = algo.smooth_target_action(action.clone())
    step = smoothed - action
    assert step.abs().max() <= 0.3 + 1e-6
    assert smoothed.abs().max() <= 1.0
    # with std 10 almost every draw is clipped: both ends of +-0.3 occur for the centred action
    assert step[:, 0].max() == pytest.approx(0.3) and step[:, 0].min() == pytest.approx(-0.3)
    assert smoothed[:, 1].max() == 1.0  # 0.9 + 0.3 clamped to the action bound


def test_smoothing_noise_has_the_configured_std():
    algo = linear(
        "maddpg", make_spec([0, 0]), critic={"target_noise": 0.1, "target_noise_clip": 10.0}
    )
    noise = algo.smooth_target_action(torch.zeros(200_000, 1))
    assert noise.mean().item() == pytest.approx(0.0, abs=1e-3)
    assert noise.std().item() == pytest.approx(0.1, rel=0.01)


def test_critic_target_with_smoothing_by_hand():
    spec = make_spec([0, 0], obs_dims=[2, 3], act_dims=[1, 2])
    algo = linear(
        "maddpg", spec, gamma=0.9, critic={"target_noise": 0.4, "target_noise_clip": 0.25}
    )
    batch = random_batch(spec, size=64)
    noise = replay_noise(algo, [(64, 1), (64, 2)])  # the flat cascade draws role 0 first
    y = algo.critic_target(batch)
    a_next = [
        (torch.tanh(algo.target_actors[k].net(o)) + noise[k].clamp(-0.25, 0.25)).clamp(-1, 1)
        for k, o in enumerate(batch.next_obs)
    ]
    inp = torch.cat([*batch.next_obs, *a_next], 1)
    layer = algo.target_critic.net[0]
    for i in range(2):
        q_next = (inp @ layer.weight[i] + layer.bias[i]).squeeze(1)
        expected = batch.reward[:, i] + 0.9 * (1 - batch.done[:, i]) * q_next
        torch.testing.assert_close(y[:, i], expected)
    # and without smoothing the target differs (the noise is not a no-op)
    plain = algo.cfg.critic.target_noise
    algo.cfg.critic.target_noise = 0.0
    assert not torch.allclose(algo.critic_target(batch), y)
    algo.cfg.critic.target_noise = plain


def test_smarl_followers_respond_to_the_smoothed_leader_action():
    """SMARL's target cascade: the follower's target policy sees the leader's target action
    after smoothing, as followers see the leader's executed (noisy) action when acting."""
    spec = make_spec([0, 1], obs_dims=[2, 2], act_dims=[1, 1])
    algo = linear("smarl", spec, critic={"target_noise": 0.3, "target_noise_clip": 0.5})
    next_obs = [torch.randn(32, 2), torch.randn(32, 2)]
    noise = replay_noise(algo, [(32, 1), (32, 1)])
    leader, follower = algo.target_actions(next_obs)
    leader_by_hand = (
        torch.tanh(algo.target_actors[0].net(next_obs[0])) + noise[0].clamp(-0.5, 0.5)
    ).clamp(-1, 1)
    follower_input = torch.cat([next_obs[1], leader_by_hand], 1)
    follower_by_hand = (
        torch.tanh(algo.target_actors[1].net(follower_input)) + noise[1].clamp(-0.5, 0.5)
    ).clamp(-1, 1)
    torch.testing.assert_close(leader, leader_by_hand)
    torch.testing.assert_close(follower, follower_by_hand)


def test_policy_delay_moves_actors_and_targets_every_second_update():
    spec = make_spec([0, 0])
    algo = make_algo("maddpg", spec, critic={"policy_delay": 2}, tau=0.5)

    def snapshot():
        return [
            torch.cat([p.detach().flatten().clone() for p in m.parameters()])
            for m in (algo.actors, algo.critic, algo.target_actors, algo.target_critic)
        ]

    for update in range(4):
        before = snapshot()
        metrics = algo.update(random_batch(spec, seed=update))
        moved = [not torch.equal(b, a) for b, a in zip(before, snapshot(), strict=True)]
        policy_step = update % 2 == 0
        assert moved == [policy_step, True, policy_step, policy_step], update
        assert ("actor_loss" in metrics) == policy_step


def test_smoothing_noise_stream_is_in_the_checkpoint():
    spec = make_spec([0, 0])
    algo = make_algo("maddpg", spec, critic={"target_noise": 0.2})
    batch = random_batch(spec)
    algo.critic_target(batch)  # advance the stream
    state = algo.state_dict()
    expected = algo.critic_target(batch)
    restored = make_algo("maddpg", spec, critic={"target_noise": 0.2})
    restored.load_state_dict(state)
    torch.testing.assert_close(restored.critic_target(batch), expected)


@pytest.mark.parametrize(
    "overrides, message",
    [
        ({"target_noise": -0.1}, "algo.critic.target_noise"),
        ({"target_noise_clip": -1.0}, "algo.critic.target_noise"),
        ({"policy_delay": 0}, "algo.critic.policy_delay must be >= 1"),
    ],
)
def test_invalid_td3_settings_are_refused(overrides, message):
    with pytest.raises(ConfigError, match=message):
        make_algo("maddpg", make_spec([0, 0]), critic=overrides)
