"""The hand-written highway drivers (smarl.envs.highway_drivers): the env rewards good driving.

If the physics, the collision checks or the reward were wrong (a steering sign, a crash not
detected, speed not rewarded), lane keeping would leave the road, braking would not save the
car, or overtaking would not pay; these orderings would then fail.
"""

import pytest
import torch

from smarl.envs.highway import HighwayConfig, HighwayEnv, HighwayHardConfig
from smarl.envs.highway_drivers import DRIVERS, evaluate, lane_lines


@pytest.fixture(
    scope="module", params=[("author", "rate"), ("bicycle", "rate"), ("bicycle", "direct")]
)
def easy_figures(request):
    torch.set_num_threads(1)
    dynamics, action_mode = request.param
    env = HighwayEnv(HighwayConfig(dynamics=dynamics, action_mode=action_mode), num_envs=64)
    figures = {driver: evaluate(env, driver) for driver in DRIVERS}
    return {"dynamics": dynamics, **figures}


def test_following_never_crashes_and_beats_driving_blind(easy_figures):
    zero, follow = easy_figures["zero"], easy_figures["follow"]
    assert follow["crash_rate"] == 0.0
    if easy_figures["dynamics"] == "author":
        # the author's cars start at rest: zero actions stand still, the -240 trap, and
        # obstacles never rear-end a learner, so standing still is safe (SPEC 5.4)
        assert zero["crash_rate"] == 0.0 and zero["return/leader"] == pytest.approx(-240.0)
    else:
        assert zero["crash_rate"] > 0.5  # a constant speed runs into the first slower obstacle
    assert follow["return/leader"] > zero["return/leader"] + 50


def test_overtaking_is_faster_and_scores_best(easy_figures):
    follow, overtake = easy_figures["follow"], easy_figures["overtake"]
    assert overtake["mean_forward_speed"] > follow["mean_forward_speed"] + 3.0
    assert overtake["return/leader"] > follow["return/leader"] + 50
    assert overtake["crash_rate"] < 0.25


@pytest.mark.parametrize("easy_figures", [("author", "rate")], indirect=True)
def test_the_lane_line_driver_passes_everything_on_the_easy_road(easy_figures):
    """Full throttle on the lane lines (issue 33): the near-optimal, almost constant policy of
    highway_easy in the author's dynamics, the thesis's (6 cm to either side between centred
    obstacles); the bicycle model's figures for it are not pinned."""
    lane_line, overtake = easy_figures["lane_line"], easy_figures["overtake"]
    assert easy_figures["dynamics"] == "author"
    assert lane_line["crash_rate"] == 0.0 and lane_line["mean_forward_speed"] > 18.5
    assert min(lane_line["return/leader"], lane_line["return/follower_1"]) > -15.0
    assert lane_line["return/leader"] > overtake["return/leader"] + 30


def test_the_lane_line_corridor_is_closed_on_the_hard_road():
    torch.set_num_threads(1)
    figures = evaluate(HighwayEnv(HighwayHardConfig(), num_envs=64), "lane_line")
    assert figures["crash_rate"] > 0.8


def test_each_learner_holds_the_lane_line_nearest_to_its_start():
    """The author's start: lanes 0 and 2 at x = 10 -> y = 2.5 and 5.0; the third (lane 1,
    midway) -> the lower line, 2.5 m behind the first; x = 5 in lanes 0 and 2 -> 2.5, 5.0."""
    env = HighwayEnv(HighwayConfig(n_agents=5), num_envs=2)
    env.reset(seed=0)
    assert lane_lines(env).tolist() == [[2.5, 5.0, 2.5, 2.5, 5.0]] * 2
    figures = evaluate(env, "lane_line")
    assert figures["crash_rate"] == 0.0 and figures["mean_forward_speed"] > 18.5


def test_unknown_driver_lists_the_valid_ones():
    env = HighwayEnv(HighwayConfig(), num_envs=2)
    with pytest.raises(ValueError, match="valid: zero, follow, overtake, lane_line"):
        evaluate(env, "reckless")


def test_evaluation_reports_the_mean_episode_length():
    """The runner's evaluation counts each copy's steps up to its episode's end: a policy that
    drives straight off the road ends at once, one that keeps its lane runs the time limit."""
    from conftest import make_algo

    from smarl.runner import evaluate

    cfg = HighwayConfig(
        dynamics="bicycle", n_obstacles=0, n_observed_obstacles=0, episode_length=30
    )
    env = HighwayEnv(cfg, num_envs=8)
    algo = make_algo("maddpg", env.spec)

    def constant(steering: float):
        return lambda obs, explore: [torch.tensor([[0.0, steering]]).expand(8, 2)] * 2

    algo.act = constant(0.0)  # straight ahead, never leaves the road in 30 steps
    assert evaluate(algo, env, seed=0)["episode_length_mean"] == 30.0
    algo.act = constant(1.0)  # full steering rate: off the road within a few seconds
    short = evaluate(algo, env, seed=0)["episode_length_mean"]
    assert 1.0 <= short < 30.0
