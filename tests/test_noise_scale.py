"""``algo.noise_scale``: a factor per action dimension on the action noise (gaussian, ou) and
on the target smoothing noise with its clip."""

import pytest
import torch
from conftest import make_algo, make_spec

from smarl.config import ConfigError


class Constant(torch.nn.Module):
    def forward(self, x):
        return torch.full((x.shape[0], 2), 0.2)


@pytest.mark.parametrize("exploration", ["gaussian", "ou"])
def test_action_noise_is_scaled_per_dimension(exploration):
    spec = make_spec([0, 0], act_dims=[2, 2])
    settings = {"std": 0.1, "std_final": 0.1}
    plain = make_algo("maddpg", spec, exploration=exploration, exploration_settings=settings)
    scaled = make_algo(
        "maddpg",
        spec,
        exploration=exploration,
        exploration_settings=settings,
        noise_scale=[0.5, 0.0],
    )
    x = torch.zeros(50_000, 3)
    a_plain = plain.exploration.action(0, Constant(), x) - 0.2
    a_scaled = scaled.exploration.action(0, Constant(), x) - 0.2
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
