"""The critics' action standardisation (``algo.critic.action_norm_rate``)."""

import pytest
import torch
from conftest import make_algo, make_spec, random_batch

from smarl.config import ConfigError
from smarl.normalization import ActionStandardizer


def test_moving_averages_of_the_batch_statistics() -> None:
    norm = ActionStandardizer(2, rate=0.25)
    joint = torch.tensor([[0.5, -1.0], [0.0, 3.0]])
    assert torch.equal(norm(joint), joint)  # identity before the first update
    first = torch.tensor([[0.0, 1.0], [1.0, 3.0], [2.0, 5.0]])
    norm.update(first)  # taken as it is
    torch.testing.assert_close(norm.mean, torch.tensor([1.0, 3.0]))
    torch.testing.assert_close(norm.var, torch.tensor([2 / 3, 8 / 3]))
    second = torch.tensor([[4.0, 3.0], [6.0, 3.0]])  # mean (5, 3), variance (1, 0)
    norm.update(second)
    mean = 0.75 * torch.tensor([1.0, 3.0]) + 0.25 * torch.tensor([5.0, 3.0])
    var = 0.75 * torch.tensor([2 / 3, 8 / 3]) + 0.25 * torch.tensor([1.0, 0.0])
    torch.testing.assert_close(norm.mean, mean)
    torch.testing.assert_close(norm.var, var)
    torch.testing.assert_close(norm(joint), (joint - mean) / torch.sqrt(var + 1e-8))
    # a [N, B, D] ensemble input is standardised over its last dimension
    stacked = torch.stack([joint, 2 * joint])
    torch.testing.assert_close(norm(stacked)[1], norm(2 * joint))


def test_state_dict_round_trip_and_bad_input() -> None:
    norm = ActionStandardizer(3, rate=0.1)
    norm.update(torch.randn(8, 3))
    norm.update(torch.randn(8, 3))
    other = ActionStandardizer(3, rate=0.1)
    other.load_state_dict(norm.state_dict())
    x = torch.randn(4, 3)
    assert torch.equal(other(x), norm(x)) and other.count == 2
    with pytest.raises(ValueError, match=r"expects \[B, 3\] batches, got \(4, 2\)"):
        norm.update(torch.randn(4, 2))
    with pytest.raises(ValueError, match="saved statistics have 3 dimensions, this one has 2"):
        ActionStandardizer(2, rate=0.1).load_state_dict(norm.state_dict())
    with pytest.raises(ValueError, match=r"rate must be in \(0, 1\], got 1.5"):
        ActionStandardizer(2, rate=1.5)


def linear_critic_maddpg(rate: float):
    spec = make_spec([0, 0], obs_dims=[2, 3], act_dims=[1, 2])
    algo = make_algo(
        "maddpg",
        spec,
        model={"actor_hidden": [], "critic_hidden": []},
        critic={"action_norm_rate": rate},
    )
    return algo, spec


def test_the_critics_see_standardised_actions() -> None:
    algo, spec = linear_critic_maddpg(0.5)
    batch = random_batch(spec, size=16)
    batch.act[1].mul_(3).add_(2)  # far from mean 0, std 1: standardising changes the inputs
    algo.critic_update(batch)  # the first update sets the statistics to the batch's
    joint = torch.cat(batch.act, 1)
    torch.testing.assert_close(algo.action_norm.mean, joint.mean(0))
    scaled = (joint - joint.mean(0)) / torch.sqrt(joint.var(0, unbiased=False) + 1e-8)
    layer = algo.critic.net[0]
    x = torch.cat(batch.obs, 1)
    expected = torch.stack(
        [(torch.cat([x, scaled], 1) @ layer.weight[i] + layer.bias[i]).squeeze(1) for i in range(2)]
    )
    got = algo.critic_values(algo.critic, batch.obs, algo.joint_actions([batch.act] * 2))
    torch.testing.assert_close(got, expected)
    raw = torch.stack(
        [(torch.cat([x, joint], 1) @ layer.weight[i] + layer.bias[i]).squeeze(1) for i in range(2)]
    )
    assert (got - raw).abs().max() > 1e-3  # the check can fail: raw actions differ


def test_checkpoints_carry_the_statistics() -> None:
    algo, spec = linear_critic_maddpg(0.1)
    batch = random_batch(spec, size=16)
    for _ in range(3):
        algo.critic_update(batch)
    restored, _ = linear_critic_maddpg(0.1)
    restored.load_state_dict(algo.state_dict())
    assert restored.action_norm.count == 3
    joint = algo.joint_actions([batch.act] * 2)
    torch.testing.assert_close(
        restored.critic_values(restored.critic, batch.obs, joint),
        algo.critic_values(algo.critic, batch.obs, joint),
    )
    raw, _ = linear_critic_maddpg(0.0)
    assert raw.action_norm is None and raw.state_dict()["action_norm"] is None
    with pytest.raises(ValueError, match="no action statistics"):
        restored.load_state_dict(raw.state_dict())
    with pytest.raises(ConfigError, match=r"action_norm_rate must be in \[0, 1\], got -0.1"):
        linear_critic_maddpg(-0.1)
