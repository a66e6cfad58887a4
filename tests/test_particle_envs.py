"""Unit tests of the particle envs on hand-placed states: the thesis's changes (rewards and
observation layout, SPEC 5.2, 5.3), physics details, episode bookkeeping and configuration."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hydra.errors import ConfigCompositionException

from smarl.config import ConfigError
from smarl.envs.particle import KeepAwayConfig, KeepAwayEnv, PredatorPreyConfig, PredatorPreyEnv
from smarl.envs.particle.core import boundary_penalty

F64 = {"dtype": torch.float64}


def t(values) -> torch.Tensor:
    return torch.tensor(values, **F64).unsqueeze(0)


def predator_prey(**settings) -> PredatorPreyEnv:
    return PredatorPreyEnv(PredatorPreyConfig(dtype="float64", **settings), num_envs=1)


def keep_away(**settings) -> KeepAwayEnv:
    return KeepAwayEnv(KeepAwayConfig(dtype="float64", **settings), num_envs=1)


# prey at the edge (|x| = 0.95: boundary penalty 0.5), predator_0 touching it (0.1 < 0.125)
PREY_POS = [[0.95, 0.0]]
PREDATOR_POS = [[0.95, 0.1], [0.95, -0.5], [0.35, 0.0]]  # distances 0.1, 0.5, 0.6
OBSTACLES = [[-0.5, -0.5], [-0.5, 0.5]]
VELOCITIES = [[0.1, 0.2], [0.3, 0.4], [0.5, 0.6], [0.7, 0.8]]


def placed_predator_prey(**settings) -> tuple[PredatorPreyEnv, list[torch.Tensor]]:
    env = predator_prey(**settings)
    obs = env.set_state(t(PREY_POS + PREDATOR_POS), t(OBSTACLES), t(VELOCITIES))
    return env, obs


def test_boundary_penalty_matches_simple_tag() -> None:
    x = torch.tensor([0.0, 0.89, 0.95, 0.999, 1.0, 1.2, 3.0], **F64)
    expected = [0.0, 0.0, 0.5, 0.99, 1.0, math.exp(0.4), 10.0]
    assert torch.allclose(boundary_penalty(x), torch.tensor(expected, **F64), atol=1e-9)


def test_predator_prey_thesis_rewards() -> None:
    env, _ = placed_predator_prey()
    reward = env.rewards(env.geometry())[0]
    distances = 0.1 + 0.5 + 0.6
    prey = -10.0 + 0.1 * distances - 0.5  # one catch, shaped, boundary penalty
    predators = 10.0 - 0.1 * distances  # shared
    assert torch.allclose(reward, torch.tensor([prey] + [predators] * 3, **F64), atol=1e-9)


def test_predator_prey_reference_rewards_are_unshaped() -> None:
    env, _ = placed_predator_prey(reference=True)
    reward = env.rewards(env.geometry())[0]
    assert torch.allclose(reward, torch.tensor([-10.5, 10.0, 10.0, 10.0], **F64), atol=1e-9)


def test_predator_prey_two_prey_predators_measure_to_the_nearest_prey() -> None:
    env = predator_prey(num_prey=2, num_predators=2, num_obstacles=0)
    env.set_state(t([[0.0, 0.0], [0.5, 0.0], [0.0, 0.3], [0.45, 0.0]]), t([]).view(1, 0, 2))
    reward = env.rewards(env.geometry())[0]
    # predator_0 is nearest to prey_0 (0.3), predator_1 touches prey_1 (0.05 < 0.125)
    predators = 10.0 - 0.1 * (0.3 + 0.05)
    prey_0 = 0.1 * (0.3 + 0.45)
    prey_1 = -10.0 + 0.1 * (math.hypot(0.5, 0.3) + 0.05)
    expected = torch.tensor([prey_0, prey_1, predators, predators], **F64)
    assert torch.allclose(reward, expected, atol=1e-9)


def test_predator_prey_thesis_observation_layout() -> None:
    env, obs = placed_predator_prey()
    assert env.spec.obs_dims == (20,) * 4
    pos, vel = np.array(PREY_POS + PREDATOR_POS), np.array(VELOCITIES)
    me = 2  # predator_1
    others = [0, 1, 3]  # role order, without itself
    expected = np.concatenate(
        [
            vel[me],
            pos[me],
            (np.array(OBSTACLES) - pos[me]).ravel(),
            (pos[others] - pos[me]).ravel(),
            vel[others].ravel(),  # every other agent's velocity (thesis), not only the prey's
        ]
    )
    np.testing.assert_allclose(obs[me][0].numpy(), expected, atol=1e-12)


def test_predator_prey_reference_observation_layout_is_mpe2s() -> None:
    env, obs = placed_predator_prey(reference=True)
    assert env.spec.obs_dims == (14, 16, 16, 16)  # as mpe2's simple_tag
    pos, vel = np.array(PREY_POS + PREDATOR_POS), np.array(VELOCITIES)
    me = 2  # predator_1; mpe2 lists predators first, then prey, and only prey velocities
    expected = np.concatenate(
        [vel[me], pos[me], (np.array(OBSTACLES) - pos[me]).ravel()]
        + [(pos[[1, 3, 0]] - pos[me]).ravel(), vel[0]]
    )
    np.testing.assert_allclose(obs[me][0].numpy(), expected, atol=1e-12)


def test_predator_prey_spec_follows_the_counts() -> None:
    env = PredatorPreyEnv(PredatorPreyConfig(num_prey=2, num_predators=4, num_obstacles=3), 5)
    spec = env.spec
    assert spec.names == ("prey_0", "prey_1") + tuple(f"predator_{i}" for i in range(4))
    assert spec.levels == (0, 0, 1, 1, 1, 1)
    assert spec.teams == (0, 0, 1, 1, 1, 1)
    assert spec.obs_dims == (4 + 2 * 3 + 4 * 5,) * 6 and spec.act_dims == (2,) * 6
    assert spec.episode_length == 75
    obs = env.reset(seed=0)
    assert [o.shape for o in obs] == [(5, 30)] * 6
    step = env.step([torch.zeros(5, 2)] * 6)
    assert step.reward.shape == (5, 6) and step.reward.dtype == torch.float32


KEEP_AWAY_POS = [[0.0, 0.0], [0.3, 0.0], [-0.2, 0.1]]  # agent, adversary_0, adversary_1
TARGET, OTHER_LANDMARK = [-0.5, 0.0], [0.5, 0.5]


def placed_keep_away(**settings) -> tuple[KeepAwayEnv, list[torch.Tensor]]:
    """Thesis mode: the target is landmark 0. Reference mode: landmark 1 (mpe2 draws it)."""
    env = keep_away(**settings)
    agents = t(KEEP_AWAY_POS[: env.n_agents])
    goal = 1 if env.cfg.reference else 0
    landmarks = [OTHER_LANDMARK, TARGET] if goal else [TARGET, OTHER_LANDMARK]
    obs = env.set_state(agents, t(landmarks), goal=torch.tensor([goal]))
    return env, obs


def test_keep_away_rewards() -> None:
    env, _ = placed_keep_away()
    reward = env.rewards(env.geometry())[0]
    agent = 0.5  # distance of the agent to the target (-0.5, 0)
    expected = [-agent, agent - 0.8, agent - math.hypot(0.3, 0.1)]  # not shared
    assert torch.allclose(reward, torch.tensor(expected, **F64), atol=1e-9)


def test_keep_away_thesis_observation_lists_the_target_first() -> None:
    env, obs = placed_keep_away()
    assert env.spec.obs_dims == (12, 12, 12)  # 4 + 2 L + 2 (n - 1)
    assert env.spec.levels == (0, 1, 1) and env.spec.names == (
        "agent",
        "adversary_0",
        "adversary_1",
    )
    pos = np.array(KEEP_AWAY_POS)
    me = 1  # adversary_0 at (0.3, 0); target is landmark 1
    expected = np.concatenate(
        [[0.0, 0.0], pos[me], [-0.8, 0.0], [0.2, 0.5], (pos[[0, 2]] - pos[me]).ravel()]
    )
    np.testing.assert_allclose(obs[me][0].numpy(), expected, atol=1e-12)


def test_keep_away_reference_observations_are_mpe2s() -> None:
    env, obs = placed_keep_away(reference=True, num_adversaries=1)
    assert env.spec.obs_dims == (19, 8)  # as mpe2's simple_push
    agent = np.concatenate(
        [[0, 0], [-0.5, 0.0], [0.25, 0.25, 0.75], [0.5, 0.5, -0.5, 0.0]]
        + [[0.1, 0.9, 0.1, 0.1, 0.1, 0.9], [0.3, 0.0]]
    )
    adversary = np.array([0, 0, 0.2, 0.5, -0.8, 0.0, -0.3, 0.0])
    np.testing.assert_allclose(obs[0][0].numpy(), agent, atol=1e-12)
    np.testing.assert_allclose(obs[1][0].numpy(), adversary, atol=1e-12)


def test_keep_away_thesis_mode_keeps_the_target_at_landmark_0() -> None:
    env = KeepAwayEnv(KeepAwayConfig(), num_envs=64)
    env.reset(seed=0)
    assert (env.goal == 0).all()
    with pytest.raises(ValueError, match="landmark 0"):
        env.set_state(env.pos[:, :3], env.pos[:, 3:], goal=torch.ones(64, dtype=torch.long))
    reference = KeepAwayEnv(KeepAwayConfig(reference=True), num_envs=64)
    reference.reset(seed=0)
    assert set(reference.goal.tolist()) == {0, 1}  # mpe2 draws the target


def test_keep_away_reference_needs_two_landmarks() -> None:
    with pytest.raises(ConfigError, match="2 landmarks"):
        keep_away(reference=True, num_landmarks=3)


def test_action_force_and_integration_order() -> None:
    env = predator_prey(num_obstacles=0)
    far = [[0.0, 0.0], [5.0, 5.0], [-5.0, 5.0], [5.0, -5.0]]
    env.set_state(t(far), t([]).view(1, 0, 2))
    action = [torch.tensor([[1.0, -0.5]])] + [torch.zeros(1, 2)] * 3
    env.step(action)  # p += v dt (v = 0), then v = 0.75 v + a * accel * dt
    assert torch.allclose(env.pos[0, 0], torch.zeros(2, **F64))
    assert torch.allclose(env.vel[0, 0], torch.tensor([0.4, -0.2], **F64))
    env.step(action)
    assert torch.allclose(env.pos[0, 0], torch.tensor([0.04, -0.02], **F64))
    assert torch.allclose(env.vel[0, 0], torch.tensor([0.7, -0.35], **F64))


def test_overlapping_bodies_push_apart_and_landmarks_stay() -> None:
    env = predator_prey()
    pos = t([[0.0, 0.0], [0.1, 0.0], [3.0, 3.0], [0.6, 0.5]])  # prey/predator_0 overlap
    obstacles = t([[-3.0, -3.0], [0.6, 0.3]])  # predator_2 overlaps obstacle 1
    env.set_state(pos, obstacles)
    env.step([torch.zeros(1, 2)] * 4)
    assert env.vel[0, 0, 0] < -0.1 and env.vel[0, 1, 0] > 0.1  # pushed apart along x
    assert env.vel[0, 3, 1] > 0.1  # pushed up, away from the obstacle
    assert torch.equal(env.pos[0, 4:], obstacles[0])


def test_speed_caps() -> None:
    env = predator_prey(num_obstacles=0)
    env.set_state(t([[-50.0, 0.0], [0.0, 20.0], [0.0, 40.0], [0.0, 60.0]]), t([]).view(1, 0, 2))
    for _ in range(30):
        env.step([torch.tensor([[1.0, 0.0]])] * 4)
    speed = env.vel[0].norm(dim=-1)
    assert torch.allclose(speed, torch.tensor([1.3, 1.0, 1.0, 1.0], **F64))
    push = keep_away()  # simple_push has no cap: terminal speed 5 * 0.1 / 0.25 = 2
    push.set_state(t([[-50.0, 0.0], [0.0, 20.0], [0.0, 40.0]]), t([TARGET, OTHER_LANDMARK]))
    for _ in range(30):
        push.step([torch.tensor([[1.0, 0.0]])] * 3)
    assert (push.vel[0].norm(dim=-1) > 1.9).all()


def test_actions_are_clipped_to_the_unit_box() -> None:
    env = predator_prey(num_obstacles=0)
    far = t([[0.0, 0.0], [5.0, 5.0], [-5.0, 5.0], [5.0, -5.0]])
    env.set_state(far, t([]).view(1, 0, 2))
    env.step([torch.tensor([[7.0, -7.0]])] + [torch.zeros(1, 2)] * 3)
    assert torch.allclose(env.vel[0, 0], torch.tensor([0.4, -0.4], **F64))


@pytest.mark.parametrize("make", [predator_prey, keep_away])
def test_truncation_at_75_steps_and_auto_reset(make) -> None:
    env = make()
    env.reset(seed=3)
    n = env.spec.n_roles
    for step_index in range(1, 76):
        step = env.step([torch.rand(1, 2, **F64) * 2 - 1 for _ in range(n)])
        assert bool(step.truncated[0]) == (step_index == 75)
        assert not step.terminated.any()
    # the finished copy restarted: obs is the new episode's first observation, not next_obs
    assert int(env.t[0]) == 0
    assert not torch.allclose(step.obs[0], step.next_obs[0])
    assert torch.allclose(step.obs[0], env.observe(env.geometry())[0])
    assert (env.vel == 0).all()
    assert set(env.evaluation_info()) == set(env.metric_names)


def test_batched_copies_reset_independently() -> None:
    env = PredatorPreyEnv(PredatorPreyConfig(episode_length=5), num_envs=3)
    env.reset(seed=0)
    env.t[1] = 3  # copy 1 is two steps from its time limit
    actions = [torch.zeros(3, 2)] * 4
    env.step(actions)
    step = env.step(actions)
    assert step.truncated.tolist() == [False, True, False]
    assert env.t.tolist() == [2, 0, 2]
    assert torch.equal(step.obs[0][0], step.next_obs[0][0])
    assert not torch.equal(step.obs[0][1], step.next_obs[0][1])


def rollout(env, seed: int, steps: int = 80) -> torch.Tensor:
    env.reset(seed=seed)
    actions = torch.Generator().manual_seed(123)
    rewards = []
    for _ in range(steps):
        act = [torch.rand(env.num_envs, 2, generator=actions) * 2 - 1 for _ in env.spec.names]
        rewards.append(env.step(act).reward)
    return torch.stack(rewards)


@pytest.mark.parametrize(
    "cls,cfg", [(PredatorPreyEnv, PredatorPreyConfig), (KeepAwayEnv, KeepAwayConfig)]
)
def test_seed_fixes_every_episode_and_only_the_env_generator_matters(cls, cfg) -> None:
    torch.manual_seed(0)
    first = rollout(cls(cfg(), 4), seed=7)
    torch.manual_seed(999)  # the global RNG must not matter
    assert torch.equal(first, rollout(cls(cfg(), 4), seed=7))
    assert not torch.equal(first, rollout(cls(cfg(), 4), seed=8))


def test_state_dict_round_trip() -> None:
    env = KeepAwayEnv(KeepAwayConfig(), 3)
    env.reset(seed=1)
    env.step([torch.rand(3, 2)] * 3)
    saved = env.state_dict()
    actions = [torch.rand(3, 2) for _ in range(3)]
    first = env.step(actions)
    env.load_state_dict(saved)
    again = env.step(actions)
    assert torch.equal(first.reward, again.reward)
    assert all(torch.equal(a, b) for a, b in zip(first.obs, again.obs, strict=True))


def test_render_draws_the_entities() -> None:
    env, _ = placed_predator_prey()
    image = env.render(0, size=200)
    assert image.shape == (200, 200, 3) and image.dtype == np.uint8
    colours = {tuple(c) for c in image.reshape(-1, 3)}
    assert (89, 216, 89) in colours  # prey green
    assert (216, 89, 89) in colours  # predator red
    assert (63, 63, 63) in colours  # obstacle grey
    # the prey sits right of the centre (x = 0.95): its pixels are in the right half
    green = np.argwhere((image == (89, 216, 89)).all(-1))
    assert green[:, 1].min() > 100


def test_keep_away_render_draws_the_entities() -> None:
    """The agent (blue), its two adversaries (red), the target (green) and the other landmark
    (grey), each where it stands: x to the right, y up."""
    env, _ = placed_keep_away()
    image = env.render(0, size=200)
    assert image.shape == (200, 200, 3) and image.dtype == np.uint8

    def pixels(colour: tuple[int, int, int]) -> np.ndarray:  # [k, (row, column)]
        found = np.argwhere((image == colour).all(-1))
        assert len(found), colour
        return found

    agent, adversary, target, landmark = (
        pixels(c) for c in ((89, 89, 216), (216, 89, 89), (38, 165, 38), (63, 63, 63))
    )
    # the view spans +-1.1 (200 px): x = 0 is column 100, y = 0.5 is row 100 - 45
    assert abs(agent[:, 1].mean() - 100) < 3 and abs(agent[:, 0].mean() - 100) < 3
    assert adversary[:, 1].min() < 100 < adversary[:, 1].max()  # one left (-0.2), one right (0.3)
    assert target[:, 1].max() < 60  # x = -0.5
    assert landmark[:, 1].min() > 140 and landmark[:, 0].max() < 60  # (0.5, 0.5): right, up


@pytest.mark.parametrize(
    ("positions", "touching_pairs"),
    [
        ([[0.0, 0.0], [0.01, 0.0], [3.0, 3.0], [-3.0, 3.0]], 1.0),  # one predator on the prey
        ([[0.0, 0.0], [0.01, 0.0], [0.0, 0.01], [-3.0, 3.0]], 2.0),  # two: each pair counts
        ([[0.0, 0.0], [1.0, 0.0], [3.0, 3.0], [-3.0, 3.0]], 0.0),  # none within reach
    ],
)
def test_evaluation_info_counts_collisions_per_episode(positions, touching_pairs) -> None:
    """A one-step episode: the metric is the number of touching (prey, predator) pairs after
    the step (contact pushes apart, but not out of reach in one step)."""
    env = PredatorPreyEnv(PredatorPreyConfig(episode_length=1, num_obstacles=0), num_envs=2)
    env.reset(seed=0)
    assert env.evaluation_info() == {}
    env.set_state(t(positions).expand(2, -1, -1), torch.zeros(2, 0, 2))
    env.step([torch.zeros(2, 2)] * 4)
    assert env.evaluation_info()["collisions_per_episode"] == touching_pairs


@pytest.mark.parametrize("name", ["predator_prey", "keep_away"])
def test_conf_files_compose_and_reject_unknown_keys(compose, name) -> None:
    cfg = compose([f"env={name}", "env.episode_length=10"])
    assert cfg.env.name == name and cfg.env.episode_length == 10
    with pytest.raises(ConfigCompositionException):
        compose([f"env={name}", "env.num_predatorz=2"])


def test_bad_settings_are_config_errors() -> None:
    with pytest.raises(ConfigError, match="dtype"):
        PredatorPreyEnv(PredatorPreyConfig(dtype="float16"), 1)
    with pytest.raises(ConfigError, match="num_predators"):
        PredatorPreyEnv(PredatorPreyConfig(num_predators=0), 1)
