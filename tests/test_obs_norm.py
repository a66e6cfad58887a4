"""Running observation normalisation (SPEC 6): statistics, clipping, checkpoints, evaluation."""

import io

import numpy as np
import pytest
import torch
from conftest import make_algo, make_spec, random_batch

from smarl.algos.maddpg import reorder_to_next_roles
from smarl.envs.base import EnvSpec
from smarl.normalization import VAR_EPS, ObservationNormalizer, RunningMeanStd
from smarl.runner import train

pytestmark = pytest.mark.usefixtures("one_thread")


def stream(seed: int = 0):
    """Batches of different sizes, features far from zero mean and unit scale."""
    g = torch.Generator().manual_seed(seed)
    scale = torch.tensor([1e-3, 1.0, 50.0])
    offset = torch.tensor([1e4, -3.0, 0.0])
    return [torch.randn(n, 3, generator=g) * scale + offset for n in (1, 7, 64, 3, 200, 1)]


def test_running_statistics_match_numpy():
    stats = RunningMeanStd(3)
    batches = stream()
    for k, batch in enumerate(batches):
        stats.update(batch)
        seen = np.concatenate([b.numpy().astype(np.float64) for b in batches[: k + 1]])
        np.testing.assert_allclose(stats.mean.numpy(), seen.mean(axis=0), rtol=1e-12)
        np.testing.assert_allclose(stats.var.numpy(), seen.var(axis=0), rtol=1e-9, atol=1e-18)
        assert stats.count == seen.shape[0]


def test_per_role_statistics_and_normalised_values():
    norm = ObservationNormalizer([1, 2], clip=5.0)
    batches = stream(1)
    for b in batches:
        norm.update([b[:, :1], b[:, 1:]])
    seen = torch.cat(batches).double()
    x = torch.cat(batches[:2])
    out = norm([x[:, :1], x[:, 1:]])
    assert [o.shape[1] for o in out] == [1, 2]
    expected = (x.double() - seen.mean(0)) / torch.sqrt(seen.var(0, unbiased=False) + VAR_EPS)
    torch.testing.assert_close(torch.cat(out, 1), expected.clamp(-5, 5).float())


def test_clipped_at_plus_minus_clip():
    norm = ObservationNormalizer([2], clip=5.0)
    norm.update([torch.tensor([[0.0, 0.0], [2.0, 2.0]])])  # mean 1, std 1 (up to VAR_EPS)
    out = norm([torch.tensor([[100.0, -100.0], [4.0, -2.0], [1.0, 6.0]])])[0]
    expected = torch.tensor([[5.0, -5.0], [3.0, -3.0], [0.0, 5.0]])
    torch.testing.assert_close(out, expected, rtol=0, atol=1e-6)
    norm.clip = 2.0
    assert norm([torch.tensor([[100.0, -100.0]])])[0].tolist() == [[2.0, -2.0]]


def test_bad_input_fails_clearly():
    with pytest.raises(ValueError, match=r"expects \[B, 3\] batches, got \(4, 2\)"):
        RunningMeanStd(3).update(torch.zeros(4, 2))
    with pytest.raises(ValueError, match="clip must be > 0"):
        ObservationNormalizer([2], clip=0.0)


def observed_algo(spec, name="maddpg", seed=0):
    torch.manual_seed(seed)
    algo = make_algo(name, spec, obs_norm=True)
    for k in range(3):
        batch = random_batch(spec, size=32, seed=10 + k)
        algo.observe([o * (1 + k) + 2.0 for o in batch.obs])
    return algo


def test_acting_uses_frozen_statistics_and_only_observe_updates_them():
    spec = make_spec([0, 1])
    algo = observed_algo(spec, "smarl")
    before = algo.obs_normalizer.stats.state_dict()
    obs = random_batch(spec, size=5, seed=99).obs
    greedy = algo.act(obs, explore=False)
    algo.act(obs, explore=True)
    after = algo.obs_normalizer.stats.state_dict()
    assert after["count"] == before["count"] == 96
    assert torch.equal(after["mean"], before["mean"]) and torch.equal(after["var"], before["var"])
    seen = algo.obs_normalizer(obs)  # the networks see normalised observations
    lead = algo.actors[0](seen[0])
    torch.testing.assert_close(greedy[0], lead)
    torch.testing.assert_close(greedy[1], algo.actors[1](torch.cat([seen[1], lead], 1)))
    algo.observe(obs)
    assert algo.obs_normalizer.stats.count == 101


def test_state_dict_round_trip_restores_the_statistics():
    spec = make_spec([0, 0])
    algo = observed_algo(spec)
    buffer = io.BytesIO()
    torch.save(algo.state_dict(), buffer)  # as a checkpoint does
    buffer.seek(0)
    fresh = make_algo("maddpg", spec, obs_norm=True)
    fresh.load_state_dict(torch.load(buffer, weights_only=True))
    for key, value in algo.obs_normalizer.stats.state_dict().items():
        assert np.array_equal(np.asarray(fresh.obs_normalizer.stats.state_dict()[key]), value)
    obs = random_batch(spec, seed=5).obs
    for a, b in zip(algo.act(obs, explore=False), fresh.act(obs, explore=False), strict=True):
        assert torch.equal(a, b)
    with pytest.raises(ValueError, match="no observation statistics"):
        fresh.load_state_dict(make_algo("maddpg", spec).state_dict())


def test_update_equals_an_update_on_normalised_observations():
    """Critic input, target and actor all see normalised observations: an update with
    ``obs_norm`` equals a plain update on the batch normalised beforehand; with a role-based
    spec, o_t+1 is normalised with the statistics of the role its agent holds at t+1."""
    spec = EnvSpec(obs_dims=(3, 3), act_dims=(2, 2), levels=(0, 0), episode_length=5,
                   role_based=True)  # fmt: skip
    normed = observed_algo(spec)
    torch.manual_seed(0)
    plain = make_algo("maddpg", spec)
    batch = random_batch(spec, size=16, seed=7)
    batch.next_role = torch.tensor([[0, 1], [1, 0]]).repeat(8, 1)
    norm = normed.obs_normalizer
    next_in_t1_order = norm(reorder_to_next_roles(batch.next_obs, batch.next_role))
    back = reorder_to_next_roles(next_in_t1_order, batch.next_role)  # swaps are involutions
    pre = type(batch)(norm(batch.obs), batch.act, batch.reward, back, batch.done, batch.next_role)
    normed.update(batch)
    plain.update(pre)
    for key in ("actors", "critic", "target_actors", "target_critic"):
        ours, theirs = normed.state_dict()[key], plain.state_dict()[key]
        for name in ours:
            assert torch.equal(ours[name], theirs[name]), (key, name)


def test_obs_norm_trains_end_to_end(compose, tmp_path):
    cfg = compose(
        [
            "env=keep_away",
            "algo.obs_norm=true",
            "total_steps=1200",
            "warmup_steps=600",
            "num_envs=8",
            "batch_size=64",
            "updates_per_step=0.05",
            "eval_interval=0",
            "eval_episodes=2",
            "progress=false",
        ]
    )
    summary = train(cfg, tmp_path)
    assert summary["updates"] > 0
    state = torch.load(next((tmp_path / "checkpoints").glob("*.pt")), weights_only=True)
    stats = state["algo"]["obs_norm"]["stats"]
    assert stats["count"] == 1200  # every training observation, none from evaluation
    assert (stats["var"] > 0).any()
