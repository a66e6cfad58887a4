"""Physics of the highway env's bicycle variant on hand-made states: motion, collisions,
respawn (the author dynamics: tests/test_highway_author.py)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from smarl.envs.highway import HighwayConfig, HighwayEnv, rectangles_overlap

STEP_SECONDS = 0.25  # 9 substeps of 1/36 s


def make_env(num_envs: int = 1, **overrides: object) -> HighwayEnv:
    defaults = {"dynamics": "bicycle", "n_agents": 1, "n_obstacles": 0, "n_observed_obstacles": 0}
    cfg = HighwayConfig(**{**defaults, **overrides})
    return HighwayEnv(cfg, num_envs)


def drive(env: HighwayEnv, steps: int, accel: float = 0.0, steer: float = 0.0) -> None:
    action = torch.tensor([[accel, steer]]).expand(env.num_envs, 2)
    for _ in range(steps):
        step = env.step([action] * env.n_agents)
        assert not step.done.any(), "the scene was meant to stay on the road without crashing"


def test_straight_driving_at_constant_speed() -> None:
    env = make_env()
    env.set_state(x=0.0, y=3.75, heading=0.0, speed=10.0, acceleration=0.0, steering=0.0)
    drive(env, 4)
    s = env.state
    assert s.x.item() == pytest.approx(10.0, abs=1e-4)  # 1 s at 10 m/s
    assert s.y.item() == pytest.approx(3.75, abs=1e-6)
    assert s.speed.item() == pytest.approx(10.0) and s.heading.item() == 0.0


def test_constant_acceleration_is_integrated_exactly() -> None:
    env = make_env()
    env.set_state(x=0.0, y=3.75, heading=0.0, speed=10.0, acceleration=2.0, steering=0.0)
    drive(env, 4)
    assert env.state.speed.item() == pytest.approx(12.0, abs=1e-4)
    assert env.state.x.item() == pytest.approx(10.0 + 0.5 * 2.0, abs=1e-4)  # v t + a t^2 / 2


def test_actions_are_rates_with_clipping() -> None:
    env = make_env()
    env.set_state(x=0.0, y=3.75, heading=0.0, speed=10.0, acceleration=0.0, steering=0.0)
    env.step([torch.tensor([[1.0, -1.0]])])
    assert env.state.acceleration.item() == pytest.approx(5.0 * STEP_SECONDS)  # 5 m/s^3
    assert env.state.steering.item() == pytest.approx(-math.radians(30.0 * STEP_SECONDS))
    env.set_state(acceleration=4.9, steering=math.radians(29.0), heading=0.0, y=3.75)
    env.step([torch.tensor([[1.0, 1.0]])])
    assert env.state.acceleration.item() == pytest.approx(5.0)
    assert env.state.steering.item() == pytest.approx(math.radians(30.0))


def test_direct_actions_set_acceleration_and_steering_for_the_whole_step() -> None:
    env = make_env(action_mode="direct")
    env.set_state(x=0.0, y=3.75, heading=0.0, speed=10.0, acceleration=-3.0, steering=0.1)
    env.step([torch.tensor([[0.4, 0.0]])])
    s = env.state
    # a = 0.4 * 5 m/s^2 from the first substep on, whatever the state held before
    assert s.acceleration.item() == pytest.approx(2.0) and s.steering.item() == 0.0
    assert s.speed.item() == pytest.approx(10.0 + 2.0 * STEP_SECONDS, abs=1e-5)
    assert s.x.item() == pytest.approx(10.0 * STEP_SECONDS + STEP_SECONDS**2, abs=1e-5)
    assert s.y.item() == pytest.approx(3.75, abs=1e-6)
    env.step([torch.tensor([[-1.0, -0.5]])])
    assert s.acceleration.item() == pytest.approx(-5.0)
    assert s.steering.item() == pytest.approx(-math.radians(15.0))


def test_direct_steering_follows_the_bicycle_models_circle() -> None:
    """Direct mode holds the steering angle a1 * 30 deg: the same closed-form circle."""
    delta, speed, steps, y0 = math.radians(0.5 * 30.0), 8.0, 6, 15.0
    env = make_env(n_lanes=12, action_mode="direct")
    env.set_state(x=0.0, y=y0, heading=0.0, speed=speed, acceleration=0.0, steering=0.0)
    drive(env, steps, steer=0.5)
    beta = math.atan(0.5 * math.tan(delta))  # l_r / wheelbase = 1/2
    omega, t = speed * math.sin(beta) / 2.0, steps * STEP_SECONDS
    assert env.state.heading.item() == pytest.approx(omega * t, abs=1e-5)
    assert env.state.x.item() == pytest.approx(
        speed / omega * (math.sin(omega * t + beta) - math.sin(beta)), abs=3e-5
    )
    assert env.state.y.item() == pytest.approx(
        y0 + speed / omega * (math.cos(beta) - math.cos(omega * t + beta)), abs=3e-5
    )


def test_unknown_action_mode_lists_the_valid_ones() -> None:
    with pytest.raises(ValueError, match="action_mode must be one of rate, direct, got 'torque'"):
        make_env(action_mode="torque")


@pytest.mark.parametrize(
    ("start_speed", "acceleration", "expected"), [(19.9, 5.0, 20.0), (0.1, -5.0, 0.0)]
)
def test_speed_is_clipped(start_speed: float, acceleration: float, expected: float) -> None:
    env = make_env()
    env.set_state(x=0.0, y=3.75, heading=0.0, speed=start_speed, acceleration=acceleration)
    env.step([torch.zeros(1, 2)])
    assert env.state.speed.item() == pytest.approx(expected)
    assert env.state.x.item() >= 0.0  # no reversing


@pytest.mark.parametrize("steering_deg", [10.0, -10.0, 25.0, 30.0])
def test_steering_follows_the_bicycle_models_circle(steering_deg: float) -> None:
    """Constant speed and steering: the centre of gravity runs on a circle of radius l_r / sin b."""
    env = make_env(n_lanes=12)  # a wide road so the arc stays on it
    y0, speed, steps = 15.0, 8.0, 8
    delta = math.radians(steering_deg)
    env.set_state(x=0.0, y=y0, heading=0.0, speed=speed, acceleration=0.0, steering=delta)
    drive(env, steps)
    rear_to_cg, wheelbase = 2.0, 4.0
    beta = math.atan(rear_to_cg / wheelbase * math.tan(delta))
    omega = speed * math.sin(beta) / rear_to_cg
    t = steps * STEP_SECONDS
    x_expected = speed / omega * (math.sin(omega * t + beta) - math.sin(beta))
    y_expected = y0 + speed / omega * (math.cos(beta) - math.cos(omega * t + beta))
    assert env.state.heading.item() == pytest.approx(omega * t, abs=1e-5)
    # Exact arc integration: only float32 rounding remains (~1e-5 m after 16 m).
    assert env.state.x.item() == pytest.approx(x_expected, abs=3e-5)
    assert env.state.y.item() == pytest.approx(y_expected, abs=3e-5)
    assert abs(env.state.y.item() - y0) > 1.0  # it really turned


# ----------------------------------------------------------------------------- collisions
def corners(x: float, y: float, heading: float, length: float = 4.5, width: float = 1.2):
    c, s = math.cos(heading), math.sin(heading)
    local = [(1, 1), (-1, 1), (-1, -1), (1, -1)]
    return [
        (x + c * u * length / 2 - s * v * width / 2, y + s * u * length / 2 + c * v * width / 2)
        for u, v in local
    ]


def polygons_intersect(p: list, q: list) -> bool:
    """Exact reference: convex polygons intersect iff an edge pair crosses or one contains
    a vertex of the other (independent of the separating axis theorem)."""

    def cross(o, a, b) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    def inside(point, poly) -> bool:
        signs = [cross(poly[i], poly[(i + 1) % 4], point) for i in range(4)]
        return all(s > 0 for s in signs) or all(s < 0 for s in signs)

    def segments_cross(a, b, c, d) -> bool:
        return cross(a, b, c) * cross(a, b, d) < 0 and cross(c, d, a) * cross(c, d, b) < 0

    edges_p = [(p[i], p[(i + 1) % 4]) for i in range(4)]
    edges_q = [(q[i], q[(i + 1) % 4]) for i in range(4)]
    return (
        any(segments_cross(*e, *f) for e in edges_p for f in edges_q)
        or any(inside(v, q) for v in p)
        or any(inside(v, p) for v in q)
    )


def sat(a: tuple[float, float, float], b: tuple[float, float, float]) -> bool:
    """``rectangles_overlap`` for two (x, y, heading) cars of 4.5 m x 1.2 m."""
    dx, dy, heading_a, heading_b = (torch.tensor(v) for v in (b[0] - a[0], b[1] - a[1], a[2], b[2]))
    return bool(rectangles_overlap(dx, dy, heading_a, heading_b, 2.25, 0.6))


def test_separating_axis_theorem_matches_exact_polygon_test() -> None:
    rng = np.random.default_rng(0)
    checked = hits = 0
    for _ in range(3000):
        a = (0.0, 0.0, rng.uniform(-math.pi, math.pi))
        b = (rng.uniform(-6, 6), rng.uniform(-4, 4), rng.uniform(-math.pi, math.pi))
        expected = polygons_intersect(corners(*a), corners(*b))
        assert sat(a, b) == expected, (a, b)
        checked += 1
        hits += expected
    assert 0.2 * checked < hits < 0.8 * checked  # both outcomes were exercised


def scene(**state: object) -> HighwayEnv:
    env = make_env(n_agents=1, n_obstacles=1, n_observed_obstacles=1)
    env.set_state(**{"heading": 0.0, "speed": 10.0, **state})
    return env


@pytest.mark.parametrize(("gap", "hit"), [(4.4, True), (4.6, False)])
def test_rear_end_and_near_miss(gap: float, hit: bool) -> None:
    env = scene(x=torch.tensor([[0.0, gap]]), y=1.25)  # 4.5 m long cars in the same lane
    assert env.crashed_vehicles().item() is hit


def test_side_swipe_of_a_turned_car() -> None:
    """Side by side in adjacent lanes; turned by 0.2 rad the car's corner reaches the other."""
    y = torch.tensor([[1.25, 2.85]])
    assert not scene(x=0.0, y=y).crashed_vehicles().item()
    turned = scene(x=0.0, y=y, heading=torch.tensor([[0.2, 0.0]]))
    assert turned.crashed_vehicles().item()


@pytest.mark.parametrize(("corner_distance", "hit"), [(0.7, False), (0.5, True)])
def test_near_miss_where_only_a_rotated_axis_separates(corner_distance: float, hit: bool) -> None:
    """Bounding boxes overlap, but B's corner stays ``corner_distance`` from the centre line of
    a 45-degree car A whose side is 0.6 m from that line: only A's own axis separates them."""
    normal = corner_distance / math.sqrt(2.0)
    a = (0.0, 0.0, math.pi / 4)
    b = (0.5 + normal + 2.25, 0.5 - normal - 0.6, 0.0)  # B's upper-left corner at that distance
    assert polygons_intersect(corners(*a), corners(*b)) is hit
    env = scene(
        x=torch.tensor([[a[0], b[0]]]),
        y=torch.tensor([[a[1] + 4.0, b[1] + 4.0]]),
        heading=torch.tensor([[a[2], b[2]]]),
    )
    assert env.crashed_vehicles().item() is hit


@pytest.mark.parametrize(
    ("y", "heading", "off_road"),
    [
        (0.65, 0.0, False),
        (0.55, 0.0, True),
        (0.65, 0.1, True),
        (6.85, 0.0, False),
        (6.95, 0.0, True),
    ],
)
def test_leaving_the_road(y: float, heading: float, off_road: bool) -> None:
    env = make_env()  # 3 lanes of 2.5 m: the road spans y in [0, 7.5]; cars are 1.2 m wide
    env.set_state(x=0.0, y=y, heading=heading)
    assert env.crashed_vehicles().item() is off_road


def test_collision_ends_the_episode_with_the_penalty() -> None:
    env = make_env(n_agents=2, n_obstacles=1, n_observed_obstacles=1)
    # vehicle 0 rear-ends the obstacle (vehicle 2); vehicle 1 drives alone in lane 2.
    env.set_state(
        x=torch.tensor([[0.0, -20.0, 6.0]]),
        y=torch.tensor([[1.25, 6.25, 1.25]]),
        heading=0.0,
        speed=torch.tensor([[20.0, 10.0, 5.0]]),
        acceleration=0.0,
        steering=0.0,
    )
    step = env.step([torch.zeros(1, 2)] * 2)
    # only the vehicle that crashed stops bootstrapping; the copy ends for both
    assert step.terminated.tolist() == [[True, False]] and not step.truncated.item()
    assert step.done.item()
    leader_progress = step.next_obs[0][0, 2].item() * 20.0 * 60.0
    assert leader_progress > 4.0  # next_obs shows the crash scene, before the reset
    assert step.reward[0, 0].item() == -250.0  # role 0 = vehicle 0, the one that crashed
    assert step.reward[0, 1].item() == pytest.approx(10.0 / 20.0 - 1.0)
    assert step.info["crashed"].tolist() == [[True, False]]
    assert env.state.t.item() == 0 and env.state.x[0, :2].max().item() < 10.0  # reset


def test_side_swipe_between_learning_vehicles_punishes_both() -> None:
    env = make_env(n_agents=2)
    env.set_state(
        x=torch.tensor([[0.0, 0.5]]),
        y=torch.tensor([[1.25, 3.75]]),
        heading=0.0,
        speed=10.0,
        acceleration=0.0,
        steering=0.0,
    )
    steer_left = torch.tensor([[0.0, 1.0]])  # the follower (vehicle 0) steers into the leader
    for _ in range(12):
        step = env.step([torch.zeros(1, 2), steer_left])
        if step.done.item():
            break
    assert step.terminated.tolist() == [[True, True]]
    assert step.reward.tolist() == [[-250.0, -250.0]]


def test_obstacles_left_behind_are_respawned_ahead() -> None:
    env = make_env(n_agents=1, n_obstacles=2, n_observed_obstacles=2)
    env.set_state(
        x=torch.tensor([[100.0, 75.0, 85.0]]),
        y=torch.tensor([[3.75, 1.25, 6.25]]),
        heading=0.0,
        speed=torch.tensor([[10.0, 6.0, 6.0]]),
        acceleration=0.0,
        steering=0.0,
    )
    env.step([torch.zeros(1, 2)])
    leader_x = 102.5
    x, y, speed = env.state.x[0], env.state.y[0], env.state.speed[0]
    assert leader_x + 70.0 <= x[1].item() <= leader_x + 100.0  # was 26.5 m behind: respawned
    assert 5.0 <= speed[1].item() <= 7.0
    assert (y[1].item() / 2.5) % 1.0 == pytest.approx(0.5)  # easy: centred in a lane
    assert x[2].item() == pytest.approx(85.0 + 6.0 * STEP_SECONDS)  # 16.5 m behind: kept


# ------------------------------------------------------------- the env before dynamics=author
GOLDEN = Path(__file__).parent / "data" / "highway_bicycle_golden.json"


def golden_rollout(overrides: dict, steer: float, steps: int = 300, copies: int = 16) -> dict:
    """Per-step sums of what ``step`` returns over a seeded random rollout, and the final state.

    ``tests/data/highway_bicycle_golden.json`` holds this function's output for the env as it
    was before ``dynamics`` existed (commit 9a16a40, ``HighwayConfig(**overrides)``); random
    actions with the steering scaled by ``steer`` (0.15: most episodes end in crashes, on and
    off the road; 0: straight on, rear-end crashes only).
    """
    seed = 3
    env = HighwayEnv(HighwayConfig(**{"dynamics": "bicycle", **overrides}), copies)
    obs = env.reset(seed=seed)
    generator = torch.Generator().manual_seed(seed)
    record: dict = {key: [] for key in ("reward", "obs", "next_obs", "terminated", "next_role")}
    record["obs0"] = [float(o.double().sum()) for o in obs]
    for _ in range(steps):
        actions = [torch.rand(copies, 2, generator=generator) * 2 - 1 for _ in obs]
        step = env.step([a * torch.tensor([1.0, steer]) for a in actions])
        record["reward"].append(float(step.reward.double().sum()))
        record["obs"].append(sum(float(o.double().abs().sum()) for o in step.obs))
        record["next_obs"].append(sum(float(o.double().abs().sum()) for o in step.next_obs))
        record["terminated"].append(int(step.terminated.sum()))
        roles = step.next_role * torch.arange(1, step.next_role.shape[1] + 1)
        record["next_role"].append(int(roles.sum()))
        obs = step.obs
    record["final_state"] = {k: v.double().tolist() for k, v in vars(env.state).items()}
    return record


@pytest.mark.parametrize(
    "case", ["easy_rate", "hard_rate_3agents", "easy_direct_heading", "easy_straight"]
)
def test_bicycle_dynamics_reproduce_the_env_before_the_author_dynamics(case: str) -> None:
    """A drift pin, not a correctness check: the golden file is the env's own output at
    9a16a40, so it carries forward whatever that commit computed; the closed-form physics
    tests above check what is right. The same arithmetic, to float32 rounding: torch picks
    its vector kernels (sin, cos, reductions) by the CPU's capability, and on an AVX2
    machine the golden file (recorded on another) is off by at most 1.4e-8 relative in the
    per-step sums and 7.5e-9 in a final heading, one float32 ulp or less; every termination
    and role change is the same. A change of the dynamics moves them by more than the
    tolerance: steering 0.01% harder moves the per-step observation sums by up to 8.7e-6
    relative."""
    expected = json.loads(GOLDEN.read_text())[case]
    got = golden_rollout(expected["overrides"], expected["steer"])
    for key in ("obs0", "reward", "obs", "next_obs"):
        np.testing.assert_allclose(got[key], expected[key], rtol=1e-6, atol=1e-6, err_msg=key)
    for key in ("terminated", "next_role"):
        assert got[key] == expected[key], key
    for name, value in expected["final_state"].items():
        np.testing.assert_allclose(
            got["final_state"][name], value, rtol=1e-6, atol=1e-6, err_msg=name
        )
