"""The thesis author's highway dynamics (SPEC 5.4, ``dynamics=author``) on hand-made states:
lateral motion and its clamp, axis-aligned collisions, obstacles that never rear-end a
learner, the starting scene, obstacle streams (a successor 60-90 ahead, the old obstacle kept
until the last learner has passed it, slots), the per-lane obstacle observation, easy vs hard
offsets, rate actions, the early stop of a step's substeps, the first substep's collision
check, the observed lateral speed and the leader's controls in the followers' observations."""

from __future__ import annotations

import math
import re

import pytest
import torch

from smarl.config import ConfigError
from smarl.envs.highway import AuthorDynamics, HighwayConfig, HighwayEnv, HighwayHardConfig

DT = 1.0 / 36.0
STEP_SECONDS = 9 * DT
WHEELBASE = 4.0
LENGTH, WIDTH = 2.375, 1.1875  # the author's 76 x 38 px at 32 px per m
PROGRESS, OWN_Y = 2, 3  # own-feature columns: x / (20 m/s * 60 s), (y - 3.75) / 3.75


def make_env(num_envs: int = 1, **overrides: object) -> HighwayEnv:
    defaults = {"dynamics": "author", "n_agents": 1, "n_obstacles": 0, "n_observed_obstacles": 0}
    return HighwayEnv(HighwayConfig(**{**defaults, **overrides}), num_envs)


def hold(env: HighwayEnv, steps: int) -> list:
    """Zero actions (rates): acceleration and steering stay as they are."""
    zero = [torch.zeros(env.num_envs, 2)] * env.n_agents
    return [env.step(zero) for _ in range(steps)]


@pytest.mark.parametrize("steering_deg", [4.0, -4.0, 12.0])
def test_constant_speed_and_steering_move_sideways_at_the_formula_until_the_clamp(
    steering_deg: float,
) -> None:
    speed, y0, delta = 8.0, 3.75, math.radians(steering_deg)
    env = make_env()
    env.set_state(x=0.0, y=y0, speed=speed, acceleration=0.0, steering=delta)
    lateral = 2.0 * speed * math.tan(delta) / WHEELBASE  # m/s; positive = towards larger y
    clamp = 7.0 if delta > 0 else 1.0
    for k in range(1, 17):
        step = hold(env, 1)[0]
        assert not step.done.any()  # the road edge is no crash
        expected_y = y0 + lateral * k * STEP_SECONDS
        expected_y = min(expected_y, 7.0) if delta > 0 else max(expected_y, 1.0)
        assert env.state.y.item() == pytest.approx(expected_y, abs=1e-4)
        assert env.state.x.item() == pytest.approx(speed * k * STEP_SECONDS, abs=1e-4)
        assert env.state.heading.item() == 0.0  # the heading never changes
    if abs(lateral) * 16 * STEP_SECONDS > 3.25:
        assert env.state.y.item() == clamp


@pytest.mark.parametrize(("y", "steer"), [(1.0, -1.0), (7.0, 1.0)])
def test_driving_into_the_clamp_at_full_speed_never_crashes(y: float, steer: float) -> None:
    env = make_env()
    env.set_state(x=0.0, y=y, speed=20.0, acceleration=0.0, steering=0.0)
    for _ in range(40):  # full steering rate into the edge, then held at 30 degrees
        step = env.step([torch.tensor([[0.0, steer]])])
        assert not step.done.any() and step.reward.item() == 0.0
    assert env.state.y.item() == y
    assert env.state.steering.item() == pytest.approx(math.copysign(math.radians(30.0), steer))


def test_rate_actions_are_integrated_per_substep_and_clipped() -> None:
    env = make_env()
    env.set_state(x=0.0, y=3.75, speed=10.0, acceleration=0.0, steering=0.0)
    env.step([torch.tensor([[1.0, -1.0]])])
    s = env.state
    assert s.acceleration.item() == pytest.approx(5.0 * STEP_SECONDS)  # 5 m/s^3 for 0.25 s
    assert s.steering.item() == pytest.approx(-math.radians(30.0 * STEP_SECONDS))  # 30 deg/s
    # speed += acceleration dt after each substep's rate: sum_k (5 k dt) dt
    assert s.speed.item() == pytest.approx(10.0 + 5.0 * DT * DT * 45, abs=1e-5)
    env.set_state(acceleration=4.9, steering=math.radians(-29.5))
    env.step([torch.tensor([[1.0, -1.0]])])
    assert s.acceleration.item() == pytest.approx(5.0)
    assert s.steering.item() == pytest.approx(-math.radians(30.0))
    assert s.heading.item() == 0.0


def test_vehicles_are_axis_aligned_rectangles() -> None:
    env = make_env(n_obstacles=1, n_observed_obstacles=1)
    for dx, dy, hit in [
        (2.3, 0.0, True),
        (2.4, 0.0, False),
        (0.0, 1.18, True),
        (0.0, 1.2, False),
        (2.3, 1.18, True),
        (-2.3, -1.18, True),
        (2.4, 1.18, False),
    ]:
        env.set_state(x=torch.tensor([[0.0, dx]]), y=torch.tensor([[3.75, 3.75 + dy]]))
        assert env.crashed_vehicles().item() is hit, (dx, dy)


def test_an_obstacle_behind_a_stopped_learner_stops_behind_it() -> None:
    """The obstacle in lane 0 closes on a learner that brakes to a stop: it drives at most at
    the learner's speed, so it never hits it; the obstacle in lane 1 keeps its speed."""
    env = make_env(n_obstacles=2, n_observed_obstacles=2)
    env.set_state(
        x=torch.tensor([[15.0, 10.0, 5.0]]),  # obstacles within 12.375 m behind: not respawned
        y=torch.tensor([[1.25, 1.25, 3.75]]),
        speed=torch.tensor([[6.0, 7.0, 7.0]]),
        cruise_speed=7.0,
        acceleration=-5.0,
        steering=0.0,
    )
    for _ in range(40):
        assert not hold(env, 1)[0].done.any()
    x, speed = env.state.x[0], env.state.speed[0]
    assert speed[0].item() == 0.0 and speed[1].item() == 0.0  # learner stopped, so did it
    assert 0.0 < x[0].item() - x[1].item() <= 5.0  # right behind it, never closer than at start
    assert speed[2].item() == 7.0  # another lane: its own speed
    assert x[2].item() == pytest.approx(5.0 + 7.0 * 40 * STEP_SECONDS, abs=1e-3)


def test_an_obstacle_drives_at_the_nearest_slower_learner_ahead_in_its_lane() -> None:
    env = make_env(n_agents=2, n_obstacles=1, n_observed_obstacles=1)
    env.set_state(
        x=torch.tensor([[60.0, 54.0, 50.0]]),
        y=torch.tensor([[1.25, 1.4, 1.25]]),  # both learners nearest to lane 0's centre
        speed=torch.tensor([[2.0, 6.5, 7.0]]),
        cruise_speed=7.0,
        acceleration=0.0,
        steering=0.0,
    )
    hold(env, 1)
    assert env.state.speed[0, 2].item() == pytest.approx(6.5)  # the nearer learner, not 2.0
    env.set_state(speed=torch.tensor([[2.0, 9.0, 7.0]]))
    hold(env, 1)
    assert env.state.speed[0, 2].item() == pytest.approx(7.0)  # faster learner: cruise speed


def test_a_crash_stops_the_steps_remaining_substeps() -> None:
    """Vehicle 0 rear-ends the obstacle in the first substep; vehicle 1, alone in lane 2,
    moves one substep only, and next_obs and the reward show that frozen scene."""
    env = make_env(n_agents=2, n_obstacles=1, n_observed_obstacles=1)
    env.set_state(
        x=torch.tensor([[0.0, -5.0, 2.4]]),
        y=torch.tensor([[1.25, 6.25, 1.25]]),
        speed=torch.tensor([[20.0, 10.0, 7.0]]),
        cruise_speed=7.0,
        acceleration=torch.tensor([[0.0, 4.0]]),
        steering=0.0,
    )
    step = env.step([torch.zeros(1, 2)] * 2)
    assert step.done.item() and step.terminated.tolist() == [[True, False]]
    follower_speed = 10.0 + 4.0 * DT  # one substep of 4 m/s^2
    follower_x = -5.0 + follower_speed * DT
    assert step.next_obs[1][0, PROGRESS].item() * 1200.0 == pytest.approx(follower_x, abs=1e-4)
    assert step.reward[0, 1].item() == pytest.approx(follower_speed / 20.0 - 1.0, abs=1e-6)
    assert step.reward[0, 0].item() == -250.0


def test_episodes_start_at_rest_in_the_authors_formation() -> None:
    env = make_env(256, n_agents=5, n_obstacles=3, n_observed_obstacles=3)
    env.reset(seed=0)
    s = env.state
    assert s.x[:, :5].unique(dim=0).tolist() == [[10.0, 10.0, 7.5, 5.0, 5.0]]
    assert s.y[:, :5].unique(dim=0).tolist() == [[1.25, 6.25, 3.75, 1.25, 6.25]]
    assert (s.speed[:, :5] == 0).all()
    # one current obstacle per stream k, in its first slot k, in lane k, 60-90 ahead of the
    # leader (x = 10, the author's uniform(70, 100) in a frame holding it at 10), 5-7 m/s
    assert env.n_slots == 3 * 4 and s.x.shape == (256, 5 + 12)
    assert s.current[:, :3].all() and s.active[:, :3].all() and not s.active[:, 3:].any()
    assert s.y[:, 5:8].unique(dim=0).tolist() == [[1.25, 3.75, 6.25]]
    assert ((s.x[:, 5:8] >= 70.0) & (s.x[:, 5:8] <= 100.0)).all()
    assert s.x[:, 5:8].min() < 72.0 and s.x[:, 5:8].max() > 98.0
    assert ((s.speed[:, 5:8] >= 5.0) & (s.speed[:, 5:8] <= 7.0)).all()
    assert torch.equal(s.cruise_speed[:, :3], s.speed[:, 5:8])
    assert (s.x[:, 8:] == -1.0e6).all() and (s.speed[:, 8:] == 0).all()  # inactive slots
    assert env.vehicle_of_role[:, 0].eq(0).all()  # tie at x = 10: the lower index leads


def scene(env: HighwayEnv, **values) -> None:
    """A hand-made state at rest unless given; obstacles given as (slot, x, y, speed, current)."""
    obstacles = values.pop("obstacles", [])
    n = env.n_agents
    state = {"speed": 0.0, "acceleration": 0.0, "steering": 0.0, **values}
    env.set_state(**state)
    s = env.state
    s.x[:, n:] = -1.0e6
    s.speed[:, n:] = 0.0
    s.cruise_speed[:] = 0.0
    s.active[:] = False
    s.current[:] = False
    for slot, x, y, speed, current in obstacles:
        s.x[:, n + slot], s.y[:, n + slot] = x, y
        s.speed[:, n + slot] = s.cruise_speed[:, slot] = speed
        s.active[:, slot], s.current[:, slot] = True, current
    env.set_state()


def test_a_current_obstacle_left_behind_gets_a_successor_and_stays_on_the_road() -> None:
    """Stream 0's current obstacle ends the step 13.5 m behind the leader (> 12.375): a new one is
    spawned 60-90 ahead of the leader in lane 0, in the stream's next slot (3); the old one
    stays on the road, as the follower has not passed it, slowed to min(its speed, the new
    one's). Stream 1's, 11 m behind, stays current."""
    env = make_env(64, n_agents=2, n_obstacles=3, n_observed_obstacles=3)
    scene(
        env,
        x=torch.tensor([[100.0, 50.0]]),
        y=torch.tensor([[3.75, 6.25]]),
        obstacles=[
            (0, 85.0, 1.25, 6.0, True),
            (1, 89.0, 3.75, 0.0, True),
            (2, 150.0, 6.25, 6.0, True),
        ],
    )
    hold(env, 1)
    s = env.state
    assert s.x[:, 2].tolist() == pytest.approx([85.0 + 6.0 * STEP_SECONDS] * 64)
    assert s.active[:, 0].all() and not s.current[:, 0].any()  # old: on the road
    assert s.active[:, 3].all() and s.current[:, 3].all()  # the new current one of stream 0
    assert ((s.x[:, 5] >= 160.0) & (s.x[:, 5] <= 190.0)).all() and (s.y[:, 5] == 1.25).all()
    new_speed = s.cruise_speed[:, 3]
    assert ((new_speed >= 5.0) & (new_speed <= 7.0)).all() and new_speed.std() > 0.2
    assert torch.equal(s.cruise_speed[:, 0], torch.minimum(new_speed, torch.tensor(6.0)))
    assert (s.x[:, 3] == 89.0).all() and s.current[:, 1].all()  # 11 m behind: kept
    assert not s.active[:, 4:].any() and env.dropped_obstacles == 0


@pytest.mark.parametrize(("gap", "removed"), [(14.3, False), (14.45, True)])
def test_an_old_obstacle_leaves_the_road_once_the_last_learner_is_14_375_past_it(
    gap: float, removed: bool
) -> None:
    env = make_env(n_agents=2, n_obstacles=1, n_observed_obstacles=1)
    scene(
        env,
        x=torch.tensor([[200.0, 100.0]]),
        y=torch.tensor([[3.75, 6.25]]),
        obstacles=[(0, 250.0, 1.25, 0.0, True), (1, 100.0 - gap, 1.25, 0.0, False)],
    )
    hold(env, 1)
    s = env.state
    assert s.active[0, 1].item() is not removed
    assert s.x[0, 3].item() == (-1.0e6 if removed else pytest.approx(100.0 - gap))
    assert s.current[0, 0] and s.x[0, 2].item() == 250.0  # the current one: untouched


def test_an_obstacle_due_and_already_passed_by_every_learner_leaves_at_once() -> None:
    """Both learners 15 m past stream 0's current obstacle: its successor takes its place at
    once, as the author removes it in the same frame."""
    env = make_env(n_agents=2, n_obstacles=1, n_observed_obstacles=1)
    scene(
        env,
        x=torch.tensor([[100.0, 100.0]]),
        y=torch.tensor([[3.75, 6.25]]),
        obstacles=[(0, 85.0, 1.25, 0.0, True)],
    )
    hold(env, 1)
    s = env.state
    assert s.active[0].tolist() == [True, False, False, False]  # the new one in the freed slot
    assert 160.0 <= s.x[0, 2].item() <= 190.0 and s.current[0, 0]


def test_a_full_stream_gives_up_the_old_obstacle_farthest_from_every_learner() -> None:
    """Two slots, both in use, and the current obstacle falls behind the leader: the old
    obstacle 30 m from the nearest learner gives its slot up, not the one next to the
    follower (counted in ``dropped_obstacles``)."""
    env = make_env(
        n_agents=2,
        n_obstacles=1,
        n_observed_obstacles=1,
        author=AuthorDynamics(slots_per_obstacle=2),
    )
    scene(
        env,
        x=torch.tensor([[100.0, 40.0]]),
        y=torch.tensor([[3.75, 6.25]]),
        obstacles=[(0, 87.0, 1.25, 0.0, True), (1, 70.0, 1.25, 0.0, False)],
    )
    hold(env, 1)
    s = env.state
    assert s.active[0].tolist() == [True, True] and s.current[0].tolist() == [False, True]
    assert s.x[0, 2].item() == 87.0 and 160.0 <= s.x[0, 3].item() <= 190.0
    assert env.dropped_obstacles == 1


def test_one_slot_per_obstacle_respawns_the_obstacle_itself() -> None:
    """``author.slots_per_obstacle=1`` with the 70-100 spawn: the env before issue 33."""
    before = AuthorDynamics(slots_per_obstacle=1, obstacle_spawn_min=70.0, obstacle_spawn_max=100.0)
    env = make_env(n_agents=2, n_obstacles=3, n_observed_obstacles=3, author=before)
    env.set_state(
        x=torch.tensor([[100.0, 50.0, 87.0, 89.0, 150.0]]),
        y=torch.tensor([[3.75, 6.25, 1.25, 3.75, 6.25]]),
        speed=torch.tensor([[0.0, 0.0, 0.0, 0.0, 6.0]]),
        cruise_speed=torch.tensor([[0.0, 0.0, 6.0]]),
        acceleration=0.0,
        steering=0.0,
    )
    hold(env, 1)
    x, y = env.state.x[0], env.state.y[0]
    assert 170.0 <= x[2].item() <= 200.0 and y[2].item() == 1.25  # 13 m behind: respawned
    assert x[3].item() == 89.0  # 11 m behind the leader: kept, though far behind no one else
    assert x[4].item() == pytest.approx(150.0 + 6.0 * STEP_SECONDS)
    assert env.state.active.all() and env.dropped_obstacles == 1


def test_inactive_slots_wait_far_away_and_are_never_observed() -> None:
    """Each stream's current obstacle in lanes 0-2 and nothing else: the 9 inactive slots wait
    at x = -1e6 (so no learner is ever near one), and each lane shows its current obstacle,
    also to a learner far ahead of every obstacle (|dx| 1e6 of an inactive slot loses)."""
    env = make_env(n_agents=1, n_obstacles=3, n_observed_obstacles=3)
    for learner_x, expected in ((50.0, [30.0, 40.0, 20.0]), (5000.0, [-100.0] * 3)):
        scene(
            env,
            x=torch.tensor([[learner_x]]),
            y=torch.tensor([[3.75]]),
            obstacles=[
                (0, 80.0, 1.25, 0.0, True),
                (1, 90.0, 3.75, 0.0, True),
                (2, 70.0, 6.25, 0.0, True),
            ],
        )
        s = env.state
        assert (s.x[0, 4:] == -1.0e6).all() and not s.active[0, 3:].any()
        assert not env.crashed_vehicles().any()
        seen = env.observe()[0][0, 6 : 6 + 12].view(3, 4)
        assert (seen[:, 0] * 100.0).tolist() == pytest.approx(expected)  # clipped at 100 m
        assert (seen[:, 1] * 7.5).tolist() == pytest.approx([-2.5, 0.0, 2.5])  # lanes in order


@pytest.mark.parametrize("mode", ["per_lane", "nearest"])
def test_obstacles_are_observed_per_lane_by_abs_dx_or_nearest_first(mode: str) -> None:
    """Lane 0 holds its current obstacle 30 m ahead and an old one 8 m behind: per lane the
    old one is seen there (|dx| 8 < 30); lanes 1 and 2 in order. ``nearest`` (before issue 33):
    the three nearest by distance, nearest first."""
    env = make_env(n_agents=1, n_obstacles=3, n_observed_obstacles=3, obstacle_observation=mode)
    scene(
        env,
        x=torch.tensor([[50.0]]),
        y=torch.tensor([[3.75]]),
        obstacles=[
            (0, 80.0, 1.25, 0.0, True),
            (1, 62.0, 3.75, 0.0, True),
            (2, 55.0, 6.25, 0.0, True),
            (3, 42.0, 1.25, 0.0, False),
        ],
    )
    obs = env.observe()[0][0]
    seen = obs[6 : 6 + 12].view(3, 4)
    if mode == "per_lane":
        assert (seen[:, 0] * 100.0).tolist() == pytest.approx([-8.0, 12.0, 5.0])
        assert (seen[:, 1] * 7.5).tolist() == pytest.approx([-2.5, 0.0, 2.5])
    else:
        assert (seen[:, 0] * 100.0).tolist() == pytest.approx([5.0, -8.0, 12.0])


def test_obstacles_per_lane_need_the_author_dynamics() -> None:
    with pytest.raises(ConfigError, match="per_lane needs dynamics=author"):
        HighwayEnv(HighwayConfig(dynamics="bicycle", obstacle_observation="per_lane"), 1)


@pytest.mark.parametrize(("offset", "centred"), [(0.0, True), (0.625, False)])
def test_easy_obstacles_are_centred_and_hard_ones_offset(offset: float, centred: bool) -> None:
    env = make_env(512, n_obstacles=3, n_observed_obstacles=3, obstacle_offset=offset)
    env.reset(seed=0)
    lane_centres = torch.tensor([1.25, 3.75, 6.25])
    deviation = env.state.y[:, 1:4] - lane_centres  # the current obstacles
    if centred:
        assert (deviation == 0).all()
    else:
        assert deviation.abs().max().item() <= 0.625 and deviation.abs().max().item() > 0.6
        assert deviation.abs().mean().item() > 0.2
        # still inside the own lane: the 1.1875 m car stays within its 2.5 m lane
        assert (deviation.abs() + WIDTH / 2 <= 1.25 + 1e-6).all()
    assert HighwayHardConfig().obstacle_offset == 0.625  # the author's uniform(-20, 20) px


@pytest.mark.parametrize("check", [True, False])
@pytest.mark.parametrize("t", [0, 1])
def test_the_first_substep_after_a_reset_is_checked_unless_switched_off(check: bool, t: int):
    """The learner starts 1.9 m ahead of an obstacle in its lane (an overlap) and leaves it
    within the first substep of 20 m/s: only that substep's check can see the overlap. The
    author's code checks it (his lock is released before the check); the switch skips it
    in a copy's first step after a reset (t = 0)."""
    env = make_env(
        n_obstacles=1, n_observed_obstacles=1, author=AuthorDynamics(check_first_substep=check)
    )
    scene(
        env,
        x=torch.tensor([[101.9]]),
        y=torch.tensor([[1.25]]),
        speed=20.0,
        obstacles=[(0, 100.0, 1.25, 5.0, True)],
        t=t,
    )
    step = env.step([torch.zeros(1, 2)])
    assert step.terminated.item() is (check or t > 0)


def test_observed_lateral_speed_is_the_authors_half_of_the_one_that_moves_the_car() -> None:
    """The author observes vy = -w in his frame, w = v tan(d) / L, while the car moves at 2 w
    in the same direction; ours, in the mirrored frame: +w towards larger y (the direction it
    moves). ``observe_full_lateral_speed`` shows 2 w (before issue 33)."""
    delta = math.radians(10.0)
    w = 8.0 * math.tan(delta) / WHEELBASE
    for full, seen in ((False, w), (True, 2.0 * w)):
        env = make_env(
            n_agents=2,
            n_obstacles=1,
            n_observed_obstacles=1,
            author=AuthorDynamics(observe_full_lateral_speed=full),
        )
        scene(
            env,
            x=torch.tensor([[10.0, 0.0]]),
            y=torch.tensor([[3.75, 1.25]]),
            speed=8.0,
            steering=torch.tensor([[delta, 0.0]]),
            obstacles=[(0, 60.0, 6.25, 5.0, True)],
        )
        leader, follower = env.observe()
        assert leader[0, 5].item() == pytest.approx(seen / 20.0)  # own vy / max_speed
        assert follower[0, 6 + 3].item() == pytest.approx(seen / 20.0)  # relative vy of it
        assert leader[0, 6 + 4 + 3].item() == pytest.approx(-seen / 20.0)  # obstacle vy 0
        y_before = env.state.y[0, 0].item()
        hold(env, 1)
        assert env.state.y[0, 0].item() - y_before == pytest.approx(2 * w * STEP_SECONDS, abs=1e-5)


def test_followers_observe_the_leaders_acceleration_and_steering() -> None:
    env = make_env(n_agents=3, n_obstacles=1, n_observed_obstacles=1)
    assert env.spec.obs_dims == (6 + 4 * 2 + 4 + 2,) * 3
    env.set_state(
        x=torch.tensor([[30.0, 20.0, 10.0, 200.0]]),
        y=torch.tensor([[1.25, 3.75, 6.25, 1.25]]),
        speed=5.0,
        acceleration=torch.tensor([[2.5, -1.0, 3.0]]),
        steering=torch.tensor([[math.radians(-15.0), 0.1, 0.2]]),
    )
    obs = env.observe()  # role order: vehicles 0 (leader), 1, 2
    assert obs[0][0, -2:].tolist() == [0.0, 0.0]
    for follower in obs[1:]:
        assert follower[0, -2:].tolist() == pytest.approx([0.5, -0.5])
    bicycle = HighwayEnv(HighwayConfig(dynamics="bicycle", n_agents=3), 1)
    assert bicycle.spec.obs_dims == (6 + 4 * 2 + 4 * 3,) * 3  # today's observation
    on = HighwayEnv(HighwayConfig(dynamics="bicycle", observe_leader_controls=True), 1)
    assert on.spec.obs_dims == (6 + 4 + 12 + 2,) * 2


def test_unknown_dynamics_lists_the_valid_ones() -> None:
    with pytest.raises(ValueError, match="dynamics must be one of author, bicycle, got 'boat'"):
        make_env(dynamics="boat")


def test_more_streams_than_lanes_share_the_lanes_in_the_per_lane_observation() -> None:
    """4 streams on 3 lanes: stream 3 drives in lane 0 beside stream 0; lane 0 shows the one
    nearer the learner by |dx|, whichever stream or slot holds it."""
    env = make_env(n_agents=1, n_obstacles=4, n_observed_obstacles=4)
    assert env.n_observed_obstacles == 3 and env.spec.obs_dims == (6 + 12 + 2,)
    for stream_3_x, seen_lane_0 in ((60.0, 10.0), (95.0, 30.0)):
        scene(
            env,
            x=torch.tensor([[50.0]]),
            y=torch.tensor([[3.75]]),
            obstacles=[
                (0, 80.0, 1.25, 0.0, True),
                (1, 90.0, 3.75, 0.0, True),
                (2, 70.0, 6.25, 0.0, True),
                (3, stream_3_x, 1.25, 0.0, True),
                (4, 10.0, 1.25, 0.0, False),  # an old one of stream 0, 40 m behind
            ],
        )
        relative_x = env.observe()[0][0, 6 : 6 + 12 : 4] * 100.0
        assert relative_x.tolist() == pytest.approx([seen_lane_0, 40.0, 20.0])


@pytest.mark.parametrize(("n_lanes", "y_max"), [(3, 7.0), (2, 4.5), (4, 9.5)])
def test_the_lateral_clamp_follows_the_roads_width(n_lanes: int, y_max: float) -> None:
    """The author's [1, 7] on his three lanes; on another road the upper end is its width less
    0.5 m, so that a car cannot drive beside a two-lane road into an empty third lane."""
    env = make_env(n_lanes=n_lanes)
    env.set_state(x=0.0, y=1.25, speed=20.0, acceleration=0.0, steering=math.radians(30.0))
    hold(env, 40)
    assert env.state.y.item() == pytest.approx(y_max)


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"n_lanes": 2, "author": AuthorDynamics(y_max=7.0)}, "must lie on the road, [0, n_lanes"),
        ({"n_lanes": 2, "n_agents": 2}, "author.start_lane [2] of the first n_agents = 2"),
    ],
)
def test_a_clamp_or_start_lane_off_the_road_is_a_config_error(
    overrides: dict, message: str
) -> None:
    with pytest.raises(ConfigError, match=re.escape(message)):
        make_env(**overrides)


def test_ghost_crashes_let_the_others_drive_on_until_every_learner_has_crashed() -> None:
    """Branch rollouts (smarl-improve, other_crash=ghost): vehicle 0 rear-ends the obstacle and
    becomes a ghost standing where it crashed; the copy goes on, vehicle 1 runs every substep,
    drives through the ghost unharmed, and the episode ends when it too hits the obstacle."""
    env = make_env(n_agents=2, n_obstacles=1, n_observed_obstacles=1)
    env.ghost_crashes = True
    scene = {
        "x": torch.tensor([[0.0, -5.0, 2.4]]),
        "y": torch.tensor([[1.25, 6.25, 1.25]]),
        "speed": torch.tensor([[20.0, 10.0, 7.0]]),
        "cruise_speed": 7.0,
        "acceleration": torch.tensor([[0.0, 4.0]]),
        "steering": 0.0,
    }
    env.set_state(**scene)
    step = env.step([torch.zeros(1, 2)] * 2)
    assert not step.done.item() and step.terminated.tolist() == [[True, False]]
    assert step.reward[0, 0].item() == -250.0
    follower_x = -5.0 + sum((10.0 + 4.0 * DT * (k + 1)) * DT for k in range(9))  # 9 substeps
    assert env.state.x[0, 1].item() == pytest.approx(follower_x, abs=1e-4)
    ghost_x = env.state.x[0, 0].item()
    step = env.step([torch.ones(1, 2)] * 2)  # the ghost ignores its actions and stands
    assert not step.done.item() and not step.terminated.any()
    assert env.state.x[0, 0].item() == ghost_x and env.state.speed[0, 0].item() == 0.0
    on_the_ghost = {"x": torch.tensor([[ghost_x, ghost_x + 0.5]]), "y": 1.25}
    env.set_state(**on_the_ghost, speed=torch.tensor([[0.0, 0.0]]), acceleration=0.0)
    step = env.step([torch.zeros(1, 2)] * 2)  # vehicle 1 on top of the ghost: no crash
    assert not step.done.item() and not step.terminated.any()
    obstacle_x = env.state.x[0, 2].item()
    env.set_state(x=torch.tensor([[ghost_x + 50.0, obstacle_x - 1.0]]))
    step = env.step([torch.zeros(1, 2)] * 2)  # vehicle 1 into the obstacle: the last learner
    assert step.done.item() and step.terminated.sum().item() == 1
    assert not step.truncated.item() and not env._ghost.any()  # the reset cleared the ghost
    env.set_state(**scene)  # a restored state clears the ghosts too
    env.step([torch.zeros(1, 2)] * 2)
    assert env._ghost.any()  # the scene's crash made one
    env.load_state_dict(env.state_dict())
    assert not env._ghost.any()
    env.ghost_crashes = False  # the env's own rule: any crash ends the copy's episode
    env.set_state(**scene)
    assert env.step([torch.zeros(1, 2)] * 2).done.item()
