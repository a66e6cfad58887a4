"""``algo.noise_scale``: a factor per action dimension on the action noise (gaussian, ou) and
on the target smoothing noise with its clip."""

import pytest
import torch
from conftest import make_algo, make_spec

from smarl.config import ConfigError


class Constant(torch.nn.Module):
    def forward(self, x):
        return torch.full((x.shape[0], 2), 0.2)


def noise_pair(exploration, std, actor, **varied):
    """The exploratory minus the greedy action of ``actor`` for 50k draws, by a plain strategy
    and by one with ``varied`` settings (``noise_scale`` or an exploration field), same seed."""
    spec = make_spec([0, 0], act_dims=[2, 2])
    settings = {"std": std, "std_final": std}
    noise_scale = varied.pop("noise_scale", None)
    plain = make_algo("maddpg", spec, exploration=exploration, exploration_settings=settings)
    other = make_algo(
        "maddpg",
        spec,
        exploration=exploration,
        exploration_settings={**settings, **varied},
        noise_scale=noise_scale,
    )
    x = torch.zeros(50_000, 3)
    greedy = actor(x[:1])
    return (
        plain.exploration.action(0, actor, x) - greedy,
        other.exploration.action(0, actor, x) - greedy,
    )


@pytest.mark.parametrize("exploration", ["gaussian", "ou"])
def test_action_noise_is_scaled_per_dimension(exploration):
    a_plain, a_scaled = noise_pair(exploration, 0.1, Constant(), noise_scale=[0.5, 0.0])
    # the same draws (same seed), times 0.5 on the first dimension and 0 on the second
    torch.testing.assert_close(a_scaled[:, 0], 0.5 * a_plain[:, 0], rtol=1e-5, atol=1e-6)
    assert torch.equal(a_scaled[:, 1], torch.zeros(50_000))
    assert a_plain[:, 1].std().item() == pytest.approx(0.1, rel=0.02)


def test_target_smoothing_noise_and_clip_are_scaled():
    spec = make_spec([0, 0], act_dims=[2, 2])
    algo = make_algo(
        "maddpg",
        spec,
        critic={"target_noise": 10.0, "target_noise_clip": 0.4},
        noise_scale=[0.25, 1.0],
    )
    step = algo.smooth_target_action(torch.zeros(2000, 2))
    # std 10: nearly every draw is clipped, at 0.4 * 0.25 on the first dimension, 0.4 on the other
    assert step[:, 0].abs().max().item() == pytest.approx(0.1)
    assert step[:, 1].abs().max().item() == pytest.approx(0.4)


@pytest.mark.parametrize(
    "scale, message",
    [
        ([1.0], "algo.noise_scale has 1 factors; it needs one per action dimension"),
        ([1.0, -0.1], "factors must be >= 0"),
    ],
)
def test_bad_noise_scale_is_refused(scale, message):
    with pytest.raises(ConfigError, match=message):
        make_algo("maddpg", make_spec([0, 0], act_dims=[2, 2]), noise_scale=scale)


class Leaning(torch.nn.Module):
    """Action 0 on the first dimension, -0.9 (near the lower bound) on the second."""

    def forward(self, x):
        return torch.tensor([[0.0, -0.9]]).expand(x.shape[0], 2)


@pytest.mark.parametrize("exploration", ["gaussian", "ou"])
def test_room_scales_noise_by_distance_to_the_bound(exploration):
    raw, a = noise_pair(exploration, 0.3, Leaning(), room_floor=0.0)
    # the middle keeps its noise; at -0.9 the same draws are scaled by 1 - 0.9 = 0.1, so the
    # action is clipped at -1 as rarely as the middle one is (3.3 sigma), not in 37% of draws
    torch.testing.assert_close(a[:, 0], raw[:, 0].clamp(-1.0, 1.0))
    unclipped = raw[:, 1] > -0.1  # plain draws not clipped at -1 (noise > -0.1)
    torch.testing.assert_close(a[unclipped, 1], 0.1 * raw[unclipped, 1], rtol=1e-4, atol=1e-6)
    assert (a[:, 1] <= -0.1 + 1e-6).float().mean() < 1e-3
    assert (raw[:, 1] <= -0.1 + 1e-6).float().mean() > 0.3


def test_room_floor_bounds_the_noise_near_a_bound():
    raw, a = noise_pair("gaussian", 0.3, Leaning(), room_floor=0.06)
    # std max(0.3 * 0.1, 0.06) = 0.06 at -0.9: the same draws times 0.2; the middle keeps 0.3
    torch.testing.assert_close(a[:, 0], raw[:, 0].clamp(-1.0, 1.0))
    unclipped = raw[:, 1] > -0.1
    kept = unclipped & (0.2 * raw[:, 1] > -0.1)
    torch.testing.assert_close(a[kept, 1], 0.2 * raw[kept, 1], rtol=1e-4, atol=1e-6)
    assert a[:, 1][a[:, 1] > -0.1 + 1e-6].std().item() > 0.03


def test_negative_room_floor_is_refused():
    with pytest.raises(ConfigError, match="room_floor must be >= 0 or null, got -0.1"):
        noise_pair("gaussian", 0.3, Leaning(), room_floor=-0.1)
