"""n-step replay rows (smarl.nstep): reward sums, discounts and bootstraps along one agent,
checked by hand and, on the highway with overtakes, crashes and time limits, against a brute
force that tracks each physical vehicle through the env's own role assignment."""

import pytest
import torch
from conftest import make_algo, make_spec, random_batch

from smarl.buffer import ReplayBuffer
from smarl.envs.highway import BicycleDynamics, HighwayConfig, HighwayEnv
from smarl.nstep import NStepWindow, StepRecord


def record(reward, ended, terminated=None, next_obs=None, next_role=None):
    """A one-copy, one-role step with observation t (for reading back which step it was)."""
    reward = torch.tensor([[float(reward)]])
    return StepRecord(
        obs=[torch.tensor([[float(reward)]])],
        act=[torch.zeros(1, 1)],
        reward=reward,
        next_obs=[torch.tensor([[float(next_obs or 0)]])],
        terminated=torch.tensor([[bool(terminated)]]),
        ended=torch.tensor([bool(ended)]),
        next_role=next_role,
    )


def test_rows_sum_n_rewards_and_stop_at_the_episode_end():
    window = NStepWindow(3, gamma=0.5)
    rows = [
        window.push(record(1, False, next_obs=10)),
        window.push(record(2, False, next_obs=20)),
        window.push(record(4, True, terminated=True, next_obs=30)),  # a crash ends the episode
        window.push(record(8, False, next_obs=40)),  # the next episode
        window.push(record(16, True, terminated=False, next_obs=50)),  # time limit
    ]
    assert rows[0] is None and rows[1] is None  # the window fills first
    first, second, third = rows[2], rows[3], rows[4]
    # from t=0: 1 + 0.5 * 2 + 0.25 * 4, then the crash: no bootstrap
    assert first.reward.item() == 3.0 and first.discount.item() == 0.125
    assert first.done.item() and first.next_obs[0].item() == 30.0
    # from t=1: 2 + 0.5 * 4 and the episode ended at t=2: m = 2, nothing of the next episode
    assert second.reward.item() == 4.0 and second.discount.item() == 0.25
    assert second.done.item() and second.next_obs[0].item() == 30.0
    # from t=2: the crash step alone
    assert third.reward.item() == 4.0 and third.discount.item() == 0.5 and third.done.item()
    # from t=3: 8 + 0.5 * 16, truncated at t=4: bootstraps from t=4's next_obs with gamma^2
    fourth = window.push(record(0, False, next_obs=60))
    assert fourth.reward.item() == 16.0 and fourth.discount.item() == 0.25
    assert not fourth.done.item() and fourth.next_obs[0].item() == 50.0
    assert fourth.obs[0].item() == 8.0  # the row's o_t is the step's own


def test_n_equal_1_rows_are_the_steps_themselves():
    window = NStepWindow(1, gamma=0.9)
    row = window.push(record(3, False, next_obs=7))
    assert row.reward.item() == 3.0 and row.discount.item() == pytest.approx(0.9)
    assert row.next_obs[0].item() == 7.0 and not row.done.item()


def highway_rollout(n_step, gamma, steps=60, copies=64):
    """Random driving on a short-episode highway; every step kept for the brute force."""
    # the bicycle variant: cars that leave the road end episodes (crashes) at random times
    bicycle = BicycleDynamics(agent_spawn_jitter=2.0)
    cfg = HighwayConfig(dynamics="bicycle", bicycle=bicycle, episode_length=9, n_obstacles=2)
    env = HighwayEnv(cfg, copies)
    env.reset(seed=3)
    g = torch.Generator().manual_seed(0)
    spec = env.spec
    buffer = ReplayBuffer(spec, steps * copies, store_discount=True)
    window = NStepWindow(n_step, gamma)
    history = []
    obs = env.observe()
    for _ in range(steps):
        roles_before = env.role_of_vehicle.clone()  # [B, A]: role of vehicle v at t
        act = [torch.rand(copies, 2, generator=g) * 2 - 1 for _ in range(spec.n_roles)]
        act[0][:, 1] *= 3  # hard steering (clipped by the env): some cars leave the road
        act = [a.clamp(-1, 1) for a in act]
        step = env.step(act)
        history.append((roles_before, obs, step))
        rec = StepRecord(
            obs,
            act,
            step.reward,
            step.next_obs,
            step.terminated_per_role(),
            step.done,
            step.next_role,
        )
        row = window.push(rec)
        if row is not None:
            buffer.add(
                row.obs, row.act, row.reward, row.next_obs, row.done, row.next_role, row.discount
            )
        obs = step.obs
    return env, history, buffer


def test_highway_rows_follow_one_vehicle_through_overtakes_crashes_and_time_limits():
    n, gamma, copies = 4, 0.9, 64
    env, history, buffer = highway_rollout(n, gamma, copies=copies)
    rows = buffer.gather(torch.arange(len(buffer)))
    n_roles = env.spec.n_roles
    swaps = crashes = truncations = 0
    for t in range(len(history) - n + 1):
        for b in range(copies):
            for k in range(n_roles):
                roles_t = history[t][0][b]  # role of each vehicle at t
                vehicle = int((roles_t == k).nonzero())
                reward, weight = 0.0, 1.0
                for j in range(n):
                    roles_j, _, step = history[t + j]
                    role_j = int(roles_j[b, vehicle])  # the env's own assignment at t + j
                    swaps += int(j > 0 and role_j != k)
                    reward += weight * float(step.reward[b, role_j])
                    weight *= gamma
                    if bool(step.done[b]) or j == n - 1:
                        break
                row = t * copies + b
                crashes += int(step.terminated_per_role()[b].any())
                truncations += int(step.truncated[b] and not step.terminated_per_role()[b].any())
                assert rows.reward[row, k].item() == pytest.approx(reward, abs=1e-4)
                assert rows.discount[row].item() == pytest.approx(weight)
                assert rows.done[row, k].item() == float(step.terminated_per_role()[b, role_j])
                assert torch.equal(rows.next_obs[k][row], step.next_obs[role_j][b])
                assert rows.next_role[row, k].item() == step.next_role[b, role_j].item()
                assert torch.equal(rows.obs[k][row], history[t][1][k][b])
    # the rollout did exercise every case
    assert swaps > 0 and crashes > 0 and truncations > 0, (swaps, crashes, truncations)


def test_critic_target_uses_the_rows_discount():
    spec = make_spec([0, 0], obs_dims=[2, 3], act_dims=[1, 2])
    algo = make_algo("maddpg", spec, gamma=0.9)
    batch = random_batch(spec, size=6)
    one_step = algo.critic_target(batch)
    batch.discount = torch.full((6,), 0.9)
    torch.testing.assert_close(algo.critic_target(batch), one_step)  # gamma^1 == gamma
    batch.discount = torch.tensor([0.0, 0.81, 0.9, 0.5, 0.0, 1.0])
    bootstrap = (one_step - batch.reward) / 0.9  # (1 - done) Q'
    expected = batch.reward + batch.discount[:, None] * bootstrap
    torch.testing.assert_close(algo.critic_target(batch), expected)


def test_state_dict_round_trip_continues_the_window():
    _, history, _ = highway_rollout(3, 0.9, steps=5, copies=4)
    records = [
        StepRecord(
            obs,
            [torch.zeros(4, 2)] * 2,
            s.reward,
            s.next_obs,
            s.terminated_per_role(),
            s.done,
            s.next_role,
        )
        for _, obs, s in history
    ]
    window = NStepWindow(3, 0.9)
    for rec in records[:3]:
        window.push(rec)
    restored = NStepWindow(3, 0.9)
    restored.load_state_dict(window.state_dict())
    for rec in records[3:]:
        a, b = window.push(rec), restored.push(rec)
        torch.testing.assert_close(a.reward, b.reward)
        torch.testing.assert_close(a.discount, b.discount)
