"""``warmup_actions``: what the runner plays before ``warmup_steps`` (no updates either way)."""

import pytest
import torch
from hydra.errors import ConfigCompositionException

from smarl.runner import Runner

FAST = [
    "env=highway_easy",
    "num_envs=8",
    "total_steps=160",
    "warmup_steps=160",
    "eval_interval=0",
    "eval_episodes=1",
    "log_interval=160",
    "progress=false",
    "algo.model.actor_hidden=[16]",
    "algo.model.critic_hidden=[16]",
    "algo.exploration.std=0.0",
    "algo.exploration.std_final=0.0",
]


def stored_vs_greedy(runner: Runner) -> tuple[torch.Tensor, torch.Tensor]:
    batch = runner.buffer.gather(torch.arange(len(runner.buffer)))
    greedy = runner.algo.act(runner.algo.normalise_obs(batch.obs), explore=False)
    return torch.cat(batch.act), torch.cat(greedy)


def test_policy_warmup_plays_the_untrained_policies(compose, tmp_path) -> None:
    runner = Runner(compose([*FAST, "warmup_actions=policy"]), tmp_path / "policy")
    summary = runner.train()
    assert summary["updates"] == 0
    stored, greedy = stored_vs_greedy(runner)  # noise 0: the stored actions are the policies'
    torch.testing.assert_close(stored, greedy)


def test_uniform_warmup_plays_uniform_random_actions(compose, tmp_path) -> None:
    runner = Runner(compose([*FAST, "warmup_actions=uniform"]), tmp_path / "uniform")
    runner.train()
    stored, greedy = stored_vs_greedy(runner)
    assert (stored - greedy).abs().mean() > 0.3  # uniform in [-1, 1], not the policies
    assert stored.min() < -0.9 and stored.max() > 0.9


@pytest.mark.parametrize(("total_steps", "windows"), [(160, 0), (192, 4)])
def test_a_feedback_schedule_sees_no_warm_up_episode(compose, tmp_path, total_steps, windows):
    """The market's episodes are one step long: 20 windows of 8 end during the 160 warm-up
    steps of 8 copies, none of which the adaptive schedule may see; 4 end after it."""
    overrides = ["env=market", "algo=smarl", "schedule=adaptive", "schedule.window=8"]
    cfg = compose([*overrides, *FAST[1:], f"total_steps={total_steps}", "batch_size=8"])
    runner = Runner(cfg, tmp_path / "run")
    seen = []
    runner.algo.schedule.observe = lambda returns: seen.extend(returns.tolist())
    runner.train()
    assert len(seen) == 8 * windows


def test_unknown_warmup_actions_are_refused(compose) -> None:
    with pytest.raises(ConfigCompositionException) as err:
        compose(["warmup_actions=expert"])  # an Enum: Hydra lists the valid values
    assert "uniform, policy" in str(err.value.__cause__)
