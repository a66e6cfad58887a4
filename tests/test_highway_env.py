"""Highway env level (SPEC 1, 5.4): position-based roles, the step contract of base.py,
easy vs hard, episodes, configs, render and the benchmark reference."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from smarl.envs.highway import HighwayConfig, HighwayEnv, HighwayHardConfig, descending_ranks
from smarl.registry import BENCH_REFERENCES, ENVS

CONF = Path(__file__).resolve().parents[1] / "conf"
ACCEL_PER_STEP = 5.0 * 0.25  # m/s^2 gained in one step at action a0 = 1
OWN_ACCEL, OWN_PROGRESS, OWN_VX = 0, 2, 4  # own-feature columns of an observation
OTHERS_DX = 6  # relative x of the first other learning vehicle; the next one 4 columns later


def make_env(num_envs: int = 1, **overrides: object) -> HighwayEnv:
    """The bicycle variant's env (these tests predate the author dynamics, which
    tests/test_highway_author.py covers); ``dynamics=...`` overrides it."""
    return HighwayEnv(HighwayConfig(**{"dynamics": "bicycle", **overrides}), num_envs)


def test_spec_is_role_based_with_one_level_per_role() -> None:
    env = make_env(4, n_agents=3, n_obstacles=4, n_observed_obstacles=2)
    assert env.spec.role_based and env.spec.levels == (0, 1, 2)
    assert env.spec.names == ("leader", "follower_1", "follower_2")
    assert env.spec.obs_dims == (6 + 4 * 2 + 4 * 2,) * 3 and env.spec.act_dims == (2, 2, 2)
    obs = env.reset(seed=0)
    assert [o.shape for o in obs] == [(4, 22)] * 3
    assert env.spec.reward_bounds == (-250.0, 0.0)  # speed rewards in [-1, 0], crash -250
    assert make_env(crash_penalty=-10.0).spec.reward_bounds == (-10.0, 0.0)


def test_entity_block_names_the_seen_vehicles() -> None:
    """Others, then observed obstacles, 4 relative features each, from column OTHERS_DX."""
    env = make_env(4, n_agents=3, n_obstacles=4, n_observed_obstacles=2)
    assert env.spec.entity_block == (OTHERS_DX, 2 + 2, 4)
    with_heading = make_env(n_obstacles=1, n_observed_obstacles=1, observe_heading=True)
    assert with_heading.spec.entity_block == (7, 1 + 1, 4)
    assert make_env(n_agents=1, n_obstacles=0, n_observed_obstacles=0).spec.entity_block is None


def test_overtake_swaps_roles() -> None:
    """Vehicle 1 leads; vehicle 0, faster, overtakes it in another lane during the step."""
    env = make_env(n_obstacles=0, n_observed_obstacles=0)
    env.set_state(
        x=torch.tensor([[0.0, 3.0]]),
        y=torch.tensor([[1.25, 6.25]]),
        heading=0.0,
        speed=torch.tensor([[20.0, 5.0]]),
        acceleration=0.0,
        steering=0.0,
    )
    assert env.vehicle_of_role.tolist() == [[1, 0]]
    leader_action = torch.tensor([[1.0, 0.0]])  # role 0 (vehicle 1) speeds up
    follower_action = torch.tensor([[-1.0, 0.0]])  # role 1 (vehicle 0) brakes a little
    step = env.step([leader_action, follower_action])
    assert not step.done.any()
    assert env.vehicle_of_role.tolist() == [[0, 1]]  # vehicle 0 is ahead now
    assert step.next_role.tolist() == [[1, 0]]  # the old leader follows, the old follower leads
    # Actions went to the vehicles holding the roles at t ...
    assert env.state.acceleration[0].tolist() == pytest.approx([-ACCEL_PER_STEP, ACCEL_PER_STEP])
    # ... and reward / next_obs describe those same vehicles, in role order at t.
    assert step.next_obs[0][0, OWN_ACCEL].item() == pytest.approx(ACCEL_PER_STEP / 5.0)
    assert step.next_obs[1][0, OWN_ACCEL].item() == pytest.approx(-ACCEL_PER_STEP / 5.0)
    assert step.reward[0, 0].item() == pytest.approx(
        env.state.speed[0, 1].item() / 20.0 - 1.0, abs=1e-6
    )
    assert step.reward[0, 1].item() == pytest.approx(
        env.state.speed[0, 0].item() / 20.0 - 1.0, abs=1e-6
    )
    # obs is in role order at t+1: the new leader (vehicle 0) first.
    assert torch.equal(step.obs[0], step.next_obs[1]) and torch.equal(step.obs[1], step.next_obs[0])
    # The new leader sees the other learning vehicle behind it, the new follower ahead of it.
    assert step.obs[0][0, OTHERS_DX].item() < 0.0 < step.obs[1][0, OTHERS_DX].item()


@pytest.mark.parametrize("dynamics", ["bicycle", "author"])
@pytest.mark.parametrize("n_agents", [2, 3])
def test_step_contract_holds_in_random_rollouts(n_agents: int, dynamics: str) -> None:
    """For every step and copy: actions, reward, next_obs, next_role and obs all describe
    the physical vehicles base.py says they describe."""
    env = make_env(64, n_agents=n_agents, obstacle_offset=0.65, dynamics=dynamics)
    generator = torch.Generator().manual_seed(0)
    obs = env.reset(seed=1)
    swaps = resets = 0
    identity = torch.arange(n_agents).expand(64, n_agents)
    for _ in range(120):
        # Mostly straight driving with random throttle, so there are overtakes before crashes.
        actions = [
            torch.stack((torch.rand(64, generator=generator) * 2 - 1, torch.zeros(64)), dim=1)
            for _ in range(n_agents)
        ]
        step = env.step(actions)
        alive = ~step.done
        # The author's substeps stop at a crash, so there a crash cuts the rate short.
        full_step = alive | step.truncated if dynamics == "author" else slice(None)
        for k in range(n_agents):
            # The acceleration state of role k's vehicle moved by its own action only.
            expected = (obs[k][:, OWN_ACCEL] + actions[k][:, 0] * ACCEL_PER_STEP / 5.0).clamp(
                -1.0, 1.0
            )
            torch.testing.assert_close(step.next_obs[k][full_step, OWN_ACCEL], expected[full_step])
            speed_reward = step.next_obs[k][:, OWN_VX].clamp(0.0, 1.0) - 1.0
            crashed = step.info["crashed"][:, k]
            torch.testing.assert_close(
                step.reward[crashed, k], torch.full_like(step.reward[crashed, k], -250.0)
            )
            torch.testing.assert_close(step.reward[~crashed, k], speed_reward[~crashed])
        # next_role is a permutation; obs[next_role[k]] is next_obs[k] unless the copy reset.
        assert torch.equal(step.next_role.sort(dim=1).values, identity)
        for k in range(n_agents):
            rows = alive.nonzero().squeeze(1)
            reordered = torch.stack(step.obs, dim=1)[rows, step.next_role[rows, k]]
            assert torch.equal(reordered, step.next_obs[k][rows])
        # Role order at t+1 = order of positions; each obs lists the others in role order.
        progress = torch.stack([o[:, OWN_PROGRESS] for o in step.obs], dim=1)
        assert (progress[:, :-1] >= progress[:, 1:]).all()
        x = progress * (20.0 * 60.0)  # progress = x / (max_speed * episode seconds)
        for k, o in enumerate(step.obs):
            others = [j for j in range(n_agents) if j != k]
            expected_dx = ((x[:, others] - x[:, k : k + 1]) / 100.0).clamp(-1.0, 1.0)
            others_dx = o[:, OTHERS_DX : OTHERS_DX + 4 * (n_agents - 1) : 4]
            torch.testing.assert_close(others_dx, expected_dx, atol=1e-4, rtol=0.0)
        swaps += int((step.next_role != identity)[alive].any(dim=1).sum())
        resets += int(step.done.sum())
        obs = step.obs
    assert swaps > 20 and resets > 0


def test_episode_is_truncated_after_240_steps_and_reset() -> None:
    env = make_env(2, n_obstacles=0, n_observed_obstacles=0)
    env.set_state(
        x=torch.tensor([[0.0, 5.0]]),
        y=torch.tensor([[1.25, 6.25]]),
        heading=0.0,
        speed=10.0,
        acceleration=0.0,
        steering=0.0,
        t=0,
    )
    straight = [torch.zeros(2, 2)] * 2
    for _ in range(239):
        assert not env.step(straight).done.any()
    step = env.step(straight)
    assert step.truncated.all() and not step.terminated.any()
    assert step.next_obs[0][:, OWN_PROGRESS].mul(20.0 * 60.0).min().item() > 600.0
    assert torch.stack(step.obs)[..., OWN_PROGRESS].max().item() < 0.01  # fresh episode
    assert env.state.t.tolist() == [0, 0]


def lane_offsets(env: HighwayEnv) -> torch.Tensor:
    """Offsets of the obstacles on the road (author: the active slots) from a lane centre."""
    y = env.state.y[:, env.n_agents :][env.state.active]
    return (y / 2.5 - (y / 2.5).floor() - 0.5) * 2.5


def successor_offsets(env: HighwayEnv) -> torch.Tensor:
    """Offsets from a lane centre of the obstacles spawned as successors: both learners are
    moved 25-30 m past every obstacle (at rest, in lanes 0 and 2), so each stream's current
    obstacle is left behind and one step spawns its successor ahead of the leader."""
    n, s = env.n_agents, env.state
    x_before = s.x[:, n:].clone()
    far = x_before.masked_fill(~s.active, -1.0e6).amax(1)
    env.set_state(
        x=torch.stack([far + 30.0, far + 25.0], 1),
        y=torch.tensor([[1.25, 6.25]]),
        speed=0.0,
        acceleration=0.0,
    )
    env.step([torch.zeros(env.num_envs, 2)] * n)
    # a spawn is 60-90 m ahead of the leader; a step moves an obstacle well under 1 m
    spawned = s.active & (s.x[:, n:] > x_before + 20.0)
    assert spawned.sum(1).min().item() >= 3, "each stream of every copy spawns a successor"
    y = s.y[:, n:][spawned]
    return (y / 2.5 - (y / 2.5).floor() - 0.5) * 2.5


def test_easy_obstacles_are_centred_and_hard_ones_offset() -> None:
    easy = ENVS.build("highway_easy", HighwayConfig(name="highway_easy"), 256)
    hard = ENVS.build("highway_hard", HighwayHardConfig(), 256)
    for env in (easy, hard):
        env.reset(seed=0)
    offsets = {"easy": [lane_offsets(easy)], "hard": [lane_offsets(hard)]}
    # the successors spawned when the leader leaves the current obstacles behind, too
    offsets["easy"].append(successor_offsets(easy))
    offsets["hard"].append(successor_offsets(hard))
    for easy_offset, hard_offset in zip(offsets["easy"], offsets["hard"], strict=True):
        assert easy_offset.abs().max().item() < 1e-5
        assert hard_offset.abs().max().item() <= 0.625 + 1e-5
        assert hard_offset.abs().mean().item() > 0.2 and hard_offset.abs().max().item() > 0.55
    with pytest.raises(ValueError, match="obstacle_offset"):
        make_env(obstacle_offset=0.7)  # would push a 1.2 m obstacle out of its 2.5 m lane


def test_observe_heading_appends_the_scaled_heading_to_the_own_features() -> None:
    plain = make_env(2, n_obstacles=1, n_observed_obstacles=1)
    with_heading = make_env(2, n_obstacles=1, n_observed_obstacles=1, observe_heading=True)
    assert with_heading.spec.obs_dims == tuple(d + 1 for d in plain.spec.obs_dims)
    state = {
        "x": torch.tensor([[0.0, 10.0, 50.0], [5.0, 0.0, 60.0]]),
        "heading": torch.tensor([[0.1, -0.2, 0.0], [0.05, 0.3, 0.0]]),
        "speed": torch.tensor([[1.0, 8.0, 6.0], [12.0, 3.0, 6.0]]),
    }
    for env in (plain, with_heading):
        env.reset(seed=0)
        env.set_state(**state)
    seen, base = with_heading.observe(), plain.observe()
    for role in range(2):
        vehicle = with_heading.vehicle_of_role[:, role]
        expected = state["heading"].gather(1, vehicle[:, None]).squeeze(1) / 0.5
        torch.testing.assert_close(seen[role][:, 6], expected)
        # every SPEC feature is unchanged, the heading only shifts the relative ones by one
        torch.testing.assert_close(seen[role][:, :6], base[role][:, :6])
        torch.testing.assert_close(seen[role][:, 7:], base[role][:, 6:])


def test_reset_is_seeded_and_state_dict_restores_the_env() -> None:
    env = make_env(8, obstacle_offset=0.3)
    first = torch.stack(env.reset(seed=5))
    assert torch.equal(first, torch.stack(env.reset(seed=5)))
    assert not torch.equal(first, torch.stack(env.reset(seed=6)))
    saved = env.state_dict()
    actions = [torch.full((8, 2), 0.5)] * 2
    a = torch.stack(env.step(actions).obs)
    env.load_state_dict(saved)
    assert torch.equal(a, torch.stack(env.step(actions).obs))


@pytest.mark.parametrize(("name", "offset"), [("highway_easy", 0.0), ("highway_hard", 0.625)])
def test_yaml_configs_compose_against_the_schema(name: str, offset: float) -> None:
    with initialize_config_dir(config_dir=str(CONF), version_base=None):
        cfg = compose(overrides=[f"+env={name}"])
        with pytest.raises(Exception, match="lane_widht"):
            compose(overrides=[f"+env={name}", "env.lane_widht=3"])
    env_cfg = OmegaConf.to_object(cfg.env)
    assert isinstance(env_cfg, HighwayConfig) and env_cfg.obstacle_offset == offset
    env = ENVS.build(env_cfg.name, env_cfg, 2)
    assert isinstance(env, HighwayEnv) and env.spec.n_roles == 2


def test_render_draws_road_and_vehicles_by_role() -> None:
    env = make_env(n_obstacles=1, n_observed_obstacles=1)
    env.set_state(
        x=torch.tensor([[0.0, 10.0, 40.0]]), y=torch.tensor([[1.25, 3.75, 6.25]]), heading=0.0
    )
    image = env.render(0)
    assert image.dtype.name == "uint8" and image.ndim == 3 and image.shape[2] == 3
    leader = (image == (220, 40, 40)).all(axis=2)
    follower = (image == (40, 110, 240)).all(axis=2)
    obstacle = (image == (230, 200, 40)).all(axis=2)
    assert leader.any() and follower.any() and obstacle.any()
    columns = image.shape[1]
    # The leader (vehicle 1, 10 m ahead of vehicle 0) is drawn right of the follower.
    assert leader.nonzero()[1].mean() > follower.nonzero()[1].mean() + 0.05 * columns
    assert leader.nonzero()[0].mean() < follower.nonzero()[0].mean()  # higher lane: nearer top


def test_highway_env_reference_is_registered_and_runs() -> None:
    reference = BENCH_REFERENCES.get("highway-env")  # highway-env is a dev dependency: no skip
    assert reference("highway_easy", 1, 3, 0) > 0.0


def test_descending_ranks_match_a_stable_sort() -> None:
    values = torch.randint(0, 4, (5, 300)).float()  # many ties
    ranks = descending_ranks(values)
    order = torch.argsort(values, dim=0, descending=True, stable=True)
    assert torch.equal(
        ranks, torch.empty_like(order).scatter_(0, order, torch.arange(5)[:, None].expand(5, 300))
    )


def test_evaluation_info_counts_the_first_episode_of_each_copy() -> None:
    """Copy 0 leaves the road at once and restarts; copy 1 drives to the time limit. Only
    first episodes count, so the restarted copy's later episodes do not inflate the rate."""
    env = make_env(2, n_agents=1, n_obstacles=0, n_observed_obstacles=0, episode_length=20)
    env.reset(seed=0)
    env.set_state(
        y=torch.tensor([[0.7], [3.75]]),
        heading=torch.tensor([[-0.5], [0.0]]),
        speed=torch.tensor([[10.0], [10.0]]),
    )
    crash_then_restart = torch.tensor([[0.0, -1.0], [0.0, 0.0]])  # copy 0 keeps steering off
    for _ in range(20):
        env.step([crash_then_restart])
    info = env.evaluation_info()
    assert info["episodes"] == 2 and info["crash_rate"] == 0.5


def test_highway_hard_is_hard_outside_yaml_too() -> None:
    """The registered config of highway_hard has the hard obstacles (not only its YAML)."""
    from smarl.envs.pettingzoo_api import make_parallel_env

    assert ENVS.config("highway_hard") is HighwayHardConfig
    assert ENVS.config("highway_hard")().obstacle_offset == 0.625  # the author's +-20 px
    assert ENVS.config("highway_easy")().obstacle_offset == 0.0
    assert make_parallel_env("highway_hard").env.cfg.obstacle_offset == 0.625
