"""Training on the highway's position-based hierarchy (SPEC 1, 5.4; thesis 3.2.3).

Policies, critics and replay rows are indexed by role. A stored row for role k follows one
physical vehicle from o_t to o_t+1 even when an overtake swaps the roles at t+1, ``next_role``
records the swap, and the critic target evaluates the next actions and critics in the role order
of t+1 (src/smarl/algos/maddpg.py, ``critic_target``). These tests stage an overtake with the
real env, push it through the replay buffer the way the runner does, and check each link by hand;
then MADDPG and SMARL train end to end on highway_easy through the runner.
"""

from __future__ import annotations

import dataclasses
import math

import pytest
import torch
from conftest import make_algo
from torch import Tensor, nn

from smarl.buffer import ReplayBuffer
from smarl.envs.highway import HighwayConfig, HighwayEnv, HighwayState
from smarl.runner import Runner, validate

# Own-feature columns of a highway observation and their scales (highway.py module docstring).
OWN_ACCEL, OWN_PROGRESS, OWN_Y, OWN_VX = 0, 2, 3, 4
PROGRESS_SCALE = 20.0 * 60.0  # x / (max_speed * episode seconds)
HALF_ROAD = 3.75  # m: (y - road centre) / (road width / 2), 3 lanes of 2.5 m
ACCEL_PER_STEP = 5.0 * 0.25  # m/s^2 gained in one step at action a0 = 1 (rate 5, 9 / 36 s)

# Staged scenes per number of learning vehicles. Copy 0: vehicle 0, at 20 m/s, overtakes the
# others (in other lanes) during the first step; copy 1: the order stays. With 3 vehicles the
# roles at t are [2, 1, 0] (vehicle per role) and at t+1 [0, 2, 1], so next_role is the cycle
# [1, 2, 0], whose inverse differs: a target that permuted the wrong way round would fail.
SCENES = {
    2: {
        "x": [[0.0, 3.0], [20.0, 0.0]],
        "y": [[1.25, 6.25], [3.75, 6.25]],
        "speed": [[20.0, 5.0], [8.0, 8.0]],
    },
    3: {
        "x": [[0.0, 2.0, 3.5], [20.0, 10.0, 0.0]],
        "y": [[1.25, 3.75, 6.25], [3.75, 1.25, 6.25]],
        "speed": [[20.0, 4.0, 4.0], [8.0, 8.0, 8.0]],
    },
}
EXPECTED_NEXT_ROLE = {  # rows: step 0 copy 0, step 0 copy 1, step 1 copy 0, step 1 copy 1
    2: [[1, 0], [0, 1], [0, 1], [0, 1]],
    3: [[1, 2, 0], [0, 1, 2], [0, 1, 2], [0, 1, 2]],
}
THROTTLE = [[0.5, -0.5, 0.2], [0.25, 1.0, -0.3]]  # per step and role; steering 0 (straight)


def actions_at(t: int, n_agents: int) -> list[Tensor]:
    return [torch.tensor([[THROTTLE[t][k], 0.0]] * 2) for k in range(n_agents)]


def staged_env(n_agents: int) -> HighwayEnv:
    cfg = HighwayConfig(n_agents=n_agents, n_obstacles=0, n_observed_obstacles=0)
    env = HighwayEnv(cfg, num_envs=2)
    env.reset(seed=0)
    env.set_state(
        **{name: torch.tensor(value) for name, value in SCENES[n_agents].items()},
        heading=0.0,
        acceleration=0.0,
        steering=0.0,
        t=0,
    )
    return env


def collect(
    env: HighwayEnv, buffer: ReplayBuffer
) -> list[tuple[HighwayState, HighwayState, Tensor, Tensor]]:
    """Step ``env`` twice with :func:`actions_at`, storing every step as the runner does
    (``buffer.add(obs, actions, reward, next_obs, terminated, next_role)``); returns per step
    the physical state before and after and the vehicle holding each role before and after."""
    obs = env.observe()
    record = []
    for t in range(len(THROTTLE)):
        actions = actions_at(t, env.n_agents)
        before, vehicle_before = env.state.clone(), env.vehicle_of_role.clone()
        step = env.step(actions)
        assert not step.done.any()
        buffer.add(obs, actions, step.reward, step.next_obs, step.terminated, step.next_role)
        record.append((before, env.state.clone(), vehicle_before, env.vehicle_of_role.clone()))
        obs = step.obs
    return record


@pytest.mark.parametrize("n_agents", [2, 3])
def test_stored_rows_follow_one_vehicle_through_the_overtake(n_agents: int) -> None:
    env = staged_env(n_agents)
    buffer = ReplayBuffer(env.spec, capacity=16)
    record = collect(env, buffer)
    rows = buffer.gather(torch.arange(len(buffer)))
    n_copies = env.num_envs
    for t, (before, after, vehicle_before, vehicle_after) in enumerate(record):
        for copy in range(n_copies):
            row = t * n_copies + copy
            for role in range(env.spec.n_roles):
                vehicle = int(vehicle_before[copy, role])
                o, o_next = rows.obs[role][row], rows.next_obs[role][row]
                # o_t and o_t+1 are the same physical vehicle's, before and after the step.
                for obs_row, state in ((o, before), (o_next, after)):
                    assert obs_row[OWN_PROGRESS] * PROGRESS_SCALE == pytest.approx(
                        state.x[copy, vehicle].item(), abs=1e-3
                    )
                    assert obs_row[OWN_Y] * HALF_ROAD + HALF_ROAD == pytest.approx(
                        state.y[copy, vehicle].item(), abs=1e-4
                    )
                    assert obs_row[OWN_VX] * 20.0 == pytest.approx(
                        state.speed[copy, vehicle].item(), abs=1e-4
                    )
                # a_t is the action that vehicle executed (its acceleration state moved by it).
                action = actions_at(t, n_agents)[role][copy]
                torch.testing.assert_close(rows.act[role][row], action)
                assert after.acceleration[copy, vehicle].item() == pytest.approx(
                    before.acceleration[copy, vehicle].item() + action[0].item() * ACCEL_PER_STEP
                )
                # r_t is that vehicle's speed reward, and next_role its role at t+1.
                assert rows.reward[row, role].item() == pytest.approx(
                    after.speed[copy, vehicle].item() / 20.0 - 1.0, abs=1e-6
                )
                role_next = (vehicle_after[copy] == vehicle).nonzero().item()
                assert rows.next_role[row, role].item() == role_next
    # The scene has the swap it is meant to have: only copy 0's first step changes roles ...
    assert rows.next_role.tolist() == EXPECTED_NEXT_ROLE[n_agents]
    assert record[0][2][0].tolist() == list(range(n_agents))[::-1]  # vehicle per role at t
    assert record[0][3][0].tolist() == ([0, 1] if n_agents == 2 else [0, 2, 1])  # ... at t+1
    # ... and a stored o_t+1 (row 0: copy 0, step 0) is the next row's o of role next_role[k],
    # not of role k: stored rows are not in the role order of t+1.
    for role, role_next in enumerate(EXPECTED_NEXT_ROLE[n_agents][0]):
        assert torch.equal(rows.next_obs[role][0], rows.obs[role_next][2])
        assert not torch.equal(rows.next_obs[role][0], rows.obs[role][2])
    assert rows.done.eq(0).all()


class RecordingActor(nn.Module):
    """Wraps a target actor and remembers every input it was evaluated on."""

    def __init__(self, actor: nn.Module) -> None:
        super().__init__()
        self.actor = actor
        self.inputs: list[Tensor] = []

    def forward(self, x: Tensor) -> Tensor:
        self.inputs.append(x)
        return self.actor(x)


@pytest.mark.parametrize(
    ("algo_name", "n_agents", "obs_norm"),
    [("maddpg", 2, False), ("smarl", 2, False), ("maddpg", 3, False), ("smarl", 3, True)],
)
def test_critic_target_uses_the_roles_at_t_plus_1(
    algo_name: str, n_agents: int, obs_norm: bool
) -> None:
    """``y[b, k] = r[b, k] + gamma Q'_j(x', a')`` with ``x'``, ``a'`` in role order at t+1, target
    actor j evaluated on the vehicle holding role j at t+1 (SMARL: after its leaders' target
    actions), and j = the role that role k's vehicle holds at t+1; built by hand per sample.
    With ``obs_norm`` the statistics of role j apply to the observation of role j at t+1."""
    env = staged_env(n_agents)
    buffer = ReplayBuffer(env.spec, 16, generator=torch.Generator().manual_seed(0))
    collect(env, buffer)
    torch.manual_seed(0)  # the networks' initialisation
    algo = make_algo(
        algo_name,
        env.spec,
        model={"actor_hidden": [16], "critic_hidden": [16]},
        gamma=0.9,
        obs_norm=obs_norm,
    )
    if obs_norm:  # role statistics that differ between the roles (leader vs follower views)
        algo.observe(buffer.gather(torch.arange(len(buffer))).obs)
    batch = buffer.sample(32)
    swapped = (batch.next_role != torch.arange(n_agents)).any(dim=1)
    assert swapped.any() and not swapped.all()
    actors = list(algo.target_actors)
    algo.target_actors = nn.ModuleList(RecordingActor(actor) for actor in actors)
    y = algo.critic_target(batch)

    sees_leader = algo_name == "smarl"  # MADDPG: nobody sees another's action
    n = env.spec.n_roles
    for b in range(batch.size):
        holder = {int(batch.next_role[b, k]): k for k in range(n)}  # role at t+1 -> role at t
        o_next = [batch.next_obs[holder[j]][b : b + 1] for j in range(n)]  # role order t+1
        o_next = algo.normalise_obs(o_next)  # the identity unless obs_norm
        inputs, a_next = [], []
        for j in range(n):
            x = torch.cat([o_next[j], *a_next], dim=1) if sees_leader and j else o_next[j]
            inputs.append(x)
            a_next.append(actors[j](x))
        for j in range(n):
            torch.testing.assert_close(algo.target_actors[j].inputs[0][b : b + 1], inputs[j])
        joint = torch.cat([*o_next, *a_next], dim=1).expand(n, 1, -1)
        q_next = algo.target_critic(joint)[:, 0]  # [n]: every target critic at (x', a')
        for k in range(n):
            j = int(batch.next_role[b, k])
            expected = batch.reward[b, k] + 0.9 * (1 - batch.done[b, k]) * q_next[j]
            torch.testing.assert_close(y[b, k], expected)
    # A target that ignored the swap (roles of t kept) differs exactly on the swapped samples.
    algo.target_actors = nn.ModuleList(actors)
    ignoring = algo.critic_target(dataclasses.replace(batch, next_role=None))
    assert torch.equal(ignoring[~swapped], y[~swapped])
    assert (ignoring[swapped] - y[swapped]).abs().min() > 1e-4


FAST = [
    "env=highway_easy",
    "schedule=linear",
    "total_steps=384",  # 48 iterations of 8 copies, the last 28 acting with the algorithm
    "num_envs=8",
    "warmup_steps=160",
    "batch_size=32",
    "buffer_size=1000",
    "updates_per_step=0.25",
    "eval_interval=0",
    "eval_episodes=2",
    "log_interval=128",
    "progress=false",
    "algo.model.actor_hidden=[32,32]",
    "algo.model.critic_hidden=[32,32]",
]


@pytest.mark.parametrize("algo_name", ["maddpg", "smarl"])
def test_training_runs_end_to_end_on_highway_easy(compose, tmp_path, algo_name: str) -> None:
    runner = Runner(compose([f"algo={algo_name}", *FAST]), tmp_path)
    summary = runner.train()
    assert summary["env_steps"] == 384 and summary["updates"] == (384 - 160) // 4
    assert summary["roles"] == ["leader", "follower_1"]
    assert all(math.isfinite(r) for r in summary["eval"]["return_mean"])
    assert {"crash_rate", "mean_forward_speed"} <= set(summary["eval"]["info"])
    # The runner's rows (iteration-major, copy-minor; 48 < 240 steps, so no truncation):
    # where the copy went on, o_t+1 of role k's vehicle is o_t+1 of role next_role[k].
    buf, n_iter, copies = runner.buffer, 48, 8
    assert len(buf) == n_iter * copies
    obs = buf.obs[: len(buf)].view(n_iter, copies, 2, -1)
    next_obs = buf.next_obs[: len(buf)].view(n_iter, copies, 2, -1)
    next_role = buf.next_role[: len(buf)].view(n_iter, copies, 2)
    went_on = buf.done[: len(buf)].amax(dim=1).view(n_iter, copies)[:-1] == 0
    index = next_role[:-1, :, :, None].expand_as(next_obs[:-1])
    assert torch.equal(obs[1:].gather(2, index)[went_on], next_obs[:-1][went_on])
    swaps = (next_role[:-1, :, 0] == 1)[went_on]
    assert swaps.any(), "the run should contain overtakes for this check to mean anything"
    # the env's evaluation figures reach TensorBoard beside the returns
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    events = EventAccumulator(str(tmp_path / "tb"))
    events.Reload()
    info = summary["eval"]["info"]
    for key in ("crash_rate", "mean_forward_speed"):
        logged = events.Scalars(f"eval/{key}")[-1]
        assert logged.step == 384 and logged.value == pytest.approx(info[key], abs=1e-4)


def test_highway_preset(compose) -> None:
    """The highway envs bring the measured CPU-sized settings (conf/preset/highway.yaml,
    docs/highway.md): the author dynamics, the thesis's cadence (0.025 updates per env step, 64
    copies) at batch 512, thesis rates, 2 x 128 nets, gamma 0.99, direct actions, and none of the
    bicycle variant's stabilisers; command-line keys win over the preset."""
    cfg = compose(["algo=smarl", "env=highway_hard", "schedule=linear"])  # the design card
    assert (cfg.algo.name, cfg.env.name, cfg.schedule.name) == ("smarl", "highway_hard", "linear")
    assert cfg.env.obstacle_offset == 0.625  # hard obstacles (the author's +-20 px)
    assert cfg.env.dynamics == "author" and cfg.env.action_mode == "direct"
    model = cfg.algo.model
    assert list(model.actor_hidden) == [128] * 2 and list(model.critic_hidden) == [128] * 2
    assert (model.activation, cfg.algo.gamma, cfg.algo.tau) == ("relu", 0.99, 0.01)
    assert (cfg.algo.actor_lr, cfg.algo.critic_lr, cfg.algo.lr_final) == (1e-4, 1e-3, 1.0)
    noise = cfg.algo.exploration
    assert (noise.name, noise.std, noise.std_final) == ("gaussian", 0.15, 0.02)
    assert (cfg.updates_per_step, cfg.batch_size, cfg.num_envs) == (0.025, 512, 64)
    # the bicycle's stabilisers left the preset (no measurable effect in author dynamics)
    assert (cfg.n_step, cfg.algo.critic.target_noise, cfg.algo.critic.twin) == (1, 0.0, False)
    assert not cfg.algo.critic.bound_bootstrap and not cfg.env.observe_heading
    assert cfg.warmup_actions == "uniform" and cfg.algo.noise_scale is None
    assert cfg.total_steps == 200_000 and cfg.buffer_size >= cfg.total_steps
    validate(cfg)
    cfg = compose(["env=highway_hard", "algo.gamma=0.9", "total_steps=123"])
    assert (cfg.algo.gamma, cfg.total_steps, cfg.batch_size) == (0.9, 123, 512)
    assert cfg.algo.name == "maddpg" and list(cfg.algo.model.actor_hidden) == [128] * 2


def test_bicycle_variant_config(compose) -> None:
    """+experiment=highway_bicycle: the harder bicycle variant with its measured stabilisers
    (docs/highway-bicycle.md)."""
    cfg = compose(["+experiment=highway_bicycle", "algo=smarl"])
    assert (cfg.env.name, cfg.env.dynamics, cfg.schedule.name) == (
        "highway_easy",
        "bicycle",
        "linear",
    )
    assert (cfg.n_step, cfg.algo.critic.target_noise) == (
        5,
        0.2,
    ) and cfg.algo.critic.bound_bootstrap
    assert (cfg.warmup_actions, list(cfg.algo.noise_scale)) == ("policy", [1.0, 0.1])
    validate(cfg)


@pytest.mark.parametrize("env", ["highway_easy", "highway_hard"])
@pytest.mark.parametrize("algo", ["maddpg", "smarl", "m3ddpg"])
def test_thesis_settings_config(compose, env: str, algo: str) -> None:
    """+experiment=highway_thesis: the thesis's own settings (issue 33 item 5) over the preset,
    for every algorithm and highway env, the command line still winning."""
    cfg = compose(["+experiment=highway_thesis", f"algo={algo}", f"env={env}"])
    assert (cfg.total_steps, cfg.batch_size, cfg.updates_per_step) == (1_000_000, 1440, 0.025)
    assert list(cfg.algo.model.actor_hidden) == list(cfg.algo.model.critic_hidden) == [256] * 4
    assert cfg.algo.obs_norm and cfg.algo.critic.l2 == 0.01
    assert (cfg.algo.exploration.name, cfg.algo.exploration.std) == ("param_noise", 0.2)
    assert cfg.env.action_mode == "direct"  # the preset's, kept
    validate(cfg)
    cfg = compose(["+experiment=highway_thesis", f"env={env}", "batch_size=64"])
    assert cfg.batch_size == 64
