"""smarl-improve (rollout policy improvement distilled by DAgger, :mod:`smarl.improve`): the
choices' gains against closed forms on a toy env, state restoring on the highway, the learner
recovering the rollout policy, and the CLI end to end with its resume."""

from __future__ import annotations

import csv
import json
from typing import Any

import pytest
import torch
from torch import Tensor, nn

from smarl.config import ConfigError
from smarl.envs.base import BatchedEnv, EnvSpec, Step
from smarl.improve import (
    BASE,
    ChoicePolicy,
    EntityHead,
    ImproveConfig,
    MeanHead,
    RolloutLabeller,
    action_grid,
    choice_head,
    fit_head,
    follow_vehicles,
    learner_heads,
    main,
    parse_args,
    pick,
    run_episode,
)

pytestmark = pytest.mark.usefixtures("one_thread")

GAMMA, K = 0.9, 3


class ChaseEnv(BatchedEnv):
    """Two roles, one action each. The leader earns its action a0 per step; the follower earns
    -(a1 - a0)^2, so its best response to a leader holding +1 is +1 too. The state is the step
    count and the last actions, observed by both."""

    def __init__(
        self,
        num_envs: int,
        episode_length: int = 12,
        leader_crash: bool = False,
        coupled: bool = False,
    ) -> None:
        super().__init__(num_envs)
        self.leader_crash = leader_crash  # a leader action of -1 crashes the leader
        self.coupled = coupled  # the leader earns a0 (1 - 2 a1^2): a follower at +-1 flips it
        self.spec = EnvSpec(
            obs_dims=(3, 3), act_dims=(1, 1), levels=(0, 1), episode_length=episode_length
        )
        self.t = torch.zeros(num_envs)
        self.last = torch.zeros(num_envs, 2)

    def observe(self) -> list[Tensor]:
        obs = torch.cat([self.t[:, None] / self.spec.episode_length, self.last], dim=1)
        return [obs, obs.clone()]

    def reset(self, seed: int | None = None) -> list[Tensor]:
        if seed is not None:
            self.seed(seed)
        self.t.zero_(), self.last.zero_()
        return self.observe()

    def step(self, actions: list[Tensor]) -> Step:
        self.check_actions(actions)
        obs = self.observe()
        a0, a1 = actions[0][:, 0], actions[1][:, 0]
        leader = a0 * (1 - 2 * a1**2) if self.coupled else a0
        reward = torch.stack([leader, -((a1 - a0) ** 2)], dim=1)
        self.t += 1
        self.last = torch.stack([a0, a1], dim=1)
        truncated = self.t >= self.spec.episode_length
        self.t[truncated] = 0
        self.last[truncated] = 0
        done = torch.zeros(self.num_envs, 2, dtype=torch.bool)
        if self.leader_crash:  # the leader alone terminates; the episode ends for both
            done[:, 0] = a0 <= -1.0
            self.t[done[:, 0]], self.last[done[:, 0]] = 0, 0
        return Step(obs, self.observe(), reward, done, truncated & ~done[:, 0])

    def state_dict(self) -> dict[str, Any]:
        return super().state_dict() | {"t": self.t.clone(), "last": self.last.clone()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        super().load_state_dict(state)
        self.t, self.last = state["t"].clone(), state["last"].clone()

    def tile_state(self, state: dict[str, Any], tiles: int) -> dict[str, Any]:
        return state | {"t": state["t"].repeat(tiles), "last": state["last"].repeat(tiles, 1)}


def still(obs: list[Tensor]) -> list[Tensor]:
    """The base actor: action 0 for every role."""
    return [torch.zeros(o.shape[0], 1) for o in obs]


def still_2d(obs: list[Tensor]) -> list[Tensor]:
    return [torch.zeros(o.shape[0], 2) for o in obs]


def chase_policy(env: ChaseEnv, margin: float = 0.1) -> ChoicePolicy:
    grids = [action_grid(1, 3), action_grid(1, 3)]  # -1, 0, +1
    return ChoicePolicy(still, grids, interval=K, margin=margin)


def config(**changes) -> ImproveConfig:
    """The toy envs end an episode at any crash (no ghosts): ``other_crash=complete``."""
    defaults = {
        "decision_interval": K,
        "horizon": 4,
        "gamma": GAMMA,
        "other_crash": "complete",
        "head": "mlp",  # the toy envs have no entity block
    }
    return ImproveConfig(**(defaults | changes))


def test_action_grid_lists_every_constant_action() -> None:
    grid = action_grid(2, 3)
    assert grid.shape == (9, 2)
    assert grid[0].tolist() == [-1.0, -1.0] and grid[4].tolist() == [0.0, 0.0]
    assert grid[8].tolist() == [1.0, 1.0]
    assert len({tuple(row) for row in grid.tolist()}) == 9


def test_pick_keeps_the_base_unless_a_choice_beats_it_by_the_margin() -> None:
    gains = torch.tensor([[0.2, 0.4, 0.0], [0.9, 0.6, 0.0], [-1.0, -2.0, 0.0]])
    assert pick(gains, 0.5).tolist() == [BASE, 0, BASE]
    assert pick(gains, 0.1).tolist() == [1, 0, BASE]


def test_gains_match_the_closed_form_role_by_role() -> None:
    """Held K steps, then the base (0) for H steps: the leader's gain of constant c is
    c * sum_{t<K} gamma^t; the follower's, with the leader holding +1, is
    (1 - (c - 1)^2) * sum_{t<K} gamma^t (against its base's -(0 - 1)^2 per step)."""
    env = ChaseEnv(2)
    env.reset(seed=0)
    env.step([torch.full((2, 1), 0.5), torch.zeros(2, 1)])  # a state that is not the start
    policy = chase_policy(env)
    labeller = RolloutLabeller(env, ChaseEnv, policy, depth=0, cfg=config())
    snapshot = env.state_dict()
    held = sum(GAMMA**t for t in range(K))
    base = labeller.base(env.observe())
    assert [d.tolist() for d in base] == [[BASE, BASE]] * 2
    leader = labeller.gains(snapshot, role=0, others=base, stream=0)
    expected = torch.tensor([-held, 0.0, held, 0.0]).expand(2, 4)
    torch.testing.assert_close(leader, expected)
    plus_one = torch.full((2,), 2)  # the leader's decision: grid index 2 = +1
    follower = labeller.gains(snapshot, role=1, others=[plus_one, base[1]], stream=0)
    expected = torch.tensor([1 - 4.0, 1 - 1.0, 1.0, 0.0]) * held
    torch.testing.assert_close(follower, expected.expand(2, 4))
    # ...and with the leader on its base (0), the follower's best is its base: no gain.
    follower_alone = labeller.gains(snapshot, role=1, others=base, stream=0)
    assert pick(follower_alone, 0.1).tolist() == [BASE, BASE]
    # the branches run in their own env: this one is left where it was
    assert torch.equal(env.t, snapshot["t"]) and torch.equal(env.last, snapshot["last"])


def test_labels_hold_the_other_roles_decisions() -> None:
    """Coupled ChaseEnv. The rollout policy's labels go role by role: with the follower on its
    base (0) the leader picks +1, and the follower answers +1 with +1. The learners' labels are
    given the others' decisions: with the follower at +1 the leader's +1 earns -1 a step, so
    -1 is its best, and the follower matches a leader at -1."""
    env = ChaseEnv(2, coupled=True)
    env.reset(seed=0)
    make = lambda n: ChaseEnv(n, coupled=True)  # noqa: E731
    labeller = RolloutLabeller(env, make, chase_policy(env), depth=0, cfg=config())
    obs, snapshot = env.observe(), env.state_dict()
    held = sum(GAMMA**t for t in range(K))
    leader, follower = labeller.label(snapshot, obs, stream=0, others=None)
    torch.testing.assert_close(leader, torch.tensor([-held, 0.0, held, 0.0]).expand(2, 4))
    assert pick(follower, 0.1).tolist() == [2, 2]  # +1, the answer to the leader's +1
    plus_one, minus_one = torch.full((2,), 2), torch.zeros(2, dtype=torch.long)
    leader, follower = labeller.label(snapshot, obs, stream=0, others=[minus_one, plus_one])
    torch.testing.assert_close(leader, torch.tensor([held, 0.0, -held, 0.0]).expand(2, 4))
    assert pick(leader, 0.1).tolist() == [0, 0]  # -1
    assert pick(follower, 0.1).tolist() == [0, 0]  # the follower matches the leader's -1


class Constant(torch.nn.Module):
    """A learner that always rates choice ``index`` best."""

    def __init__(self, index: int, n_choices: int = 4) -> None:
        super().__init__()
        self.gains = torch.zeros(n_choices)
        self.gains[index] = 1000.0  # above any margin

    def forward(self, obs: Tensor) -> Tensor:
        return self.gains.expand(obs.shape[0], -1)


def test_a_second_step_keeps_the_first_steps_decisions_where_its_labels_keep_the_base() -> None:
    """Step 2 over a step-1 learner that holds -1 (leader) and +1 (follower): where the
    rollout labels keep the base, the rollout policy executes the step-1 decisions (not the
    actor's 0), and the follower's labels are given the leader's resolved decision."""
    env = ChaseEnv(2)
    policy = chase_policy(env, margin=100.0)  # no choice beats the base by 100: labels keep it
    policy.steps.append([Constant(0), Constant(2)])  # step 1: leader -1, follower +1
    labeller = RolloutLabeller(env, ChaseEnv, policy, depth=1, cfg=config(margin=100.0))
    policy.steps.append([Constant(3), Constant(3)])  # step 2's untrained learners
    result = run_episode(env, policy, seed=0, labeller=labeller, follow_labels=True)
    assert result.returns == pytest.approx([-12.0, -48.0])  # -1 each step; (1 - -1)^2 = 4
    # the follower's label for +1 against its base (+1) given the leader at -1: 0
    assert torch.equal(result.gains[1][:, 2], torch.zeros(len(result.gains[1])))


def test_a_window_cut_short_by_another_roles_crash_is_completed() -> None:
    """The leader holding -1 crashes at the first step and ends the episode: its own window
    ends there (-1), the follower's is completed at its last reward. Its base (0) earns
    -(0 + 1)^2 = -1 a step, so its window is worth -sum_{t<K+H} gamma^t, not -1: ending the
    episode early is no gain. Near the time limit the same completion applies."""
    env = ChaseEnv(2, leader_crash=True)
    env.reset(seed=0)
    cfg = config()
    make = lambda n: ChaseEnv(n, leader_crash=True)  # noqa: E731
    labeller = RolloutLabeller(env, make, chase_policy(env), depth=0, cfg=cfg)
    window = sum(GAMMA**t for t in range(K + cfg.horizon))
    minus_one = torch.zeros(2, dtype=torch.long)  # grid index 0: -1
    branches = labeller.branch_env(1)
    branches.load_state_dict(env.tile_state(env.state_dict(), 1))
    follower = labeller.rollout(branches, [minus_one, torch.full((2,), BASE)], role=1)
    torch.testing.assert_close(follower, torch.full((2,), -window))
    branches.load_state_dict(env.tile_state(env.state_dict(), 1))
    leader = labeller.rollout(branches, [minus_one, torch.full((2,), BASE)], role=0)
    torch.testing.assert_close(leader, torch.full((2,), -1.0))
    # 2 steps before the time limit (12): the leader holding +1 earns 1, 1, then the window
    # is completed at 1: the rest of it counts as if the episode went on
    env.t[:] = 10
    plus_one = torch.full((2,), 2)
    branches.load_state_dict(env.tile_state(env.state_dict(), 1))
    leader = labeller.rollout(branches, [plus_one, torch.full((2,), BASE)], role=0)
    torch.testing.assert_close(leader, torch.full((2,), window))


class SwapEnv(ChaseEnv):
    """ChaseEnv's state, but each vehicle earns its own action and the two swap roles at every
    step (an overtake per step): ``next_role`` is (1, 0)."""

    def step(self, actions: list[Tensor]) -> Step:
        step = super().step(actions)
        step.reward = torch.cat([actions[0], actions[1]], dim=1)
        step.next_role = torch.tensor([[1, 0]]).expand(self.num_envs, 2)
        return step


def test_follow_vehicles_moves_each_decision_with_its_vehicle() -> None:
    a, b = torch.tensor([1, 2]), torch.tensor([3, BASE])
    swapped = follow_vehicles([a, b], torch.tensor([[1, 0], [0, 1]]))
    assert [d.tolist() for d in swapped] == [[3, 2], [1, BASE]]
    assert follow_vehicles([a, b], None) == [a, b]


def test_a_held_choice_and_its_return_follow_the_vehicle_through_overtakes() -> None:
    """The leader's vehicle holds +1 for K steps while the roles swap every step: it earns +1
    at every step of its hold, whichever role it holds (the follower's base earns 0)."""
    env = SwapEnv(2)
    env.reset(seed=0)
    labeller = RolloutLabeller(env, SwapEnv, chase_policy(env), depth=0, cfg=config())
    branches = labeller.branch_env(1)
    branches.load_state_dict(env.tile_state(env.state_dict(), 1))
    plus_one = torch.full((2,), 2)
    got = labeller.rollout(branches, [plus_one, torch.full((2,), BASE)], role=0)
    torch.testing.assert_close(got, torch.full((2,), sum(GAMMA**t for t in range(K))))


@pytest.mark.parametrize("other_crash", ["ghost", "complete"])
def test_branches_replay_the_highway_exactly(compose, other_crash: str) -> None:
    """The tiled branches (all choices side by side, common random numbers) return, per choice,
    what stepping an env of the same copies by hand from the same state and stream returns.
    (Exact here, obstacles spawning included, because the env draws at the same steps in every
    tile and by hand; in general a tile draws whenever any tile spawns.)"""
    from smarl.runner import make_env

    cfg_env = compose(["env=highway_easy"])
    env = make_env(cfg_env, 4)
    env.reset(seed=3)
    for _ in range(20):
        env.step([torch.ones(4, 2) * torch.tensor([1.0, 0.1])] * env.spec.n_roles)
    snapshot = env.state_dict()
    grids = [action_grid(2, 3)] * env.spec.n_roles
    policy = ChoicePolicy(still_2d, grids, interval=K, margin=0.5)
    cfg = config(horizon=60, other_crash=other_crash)  # long enough for obstacles to spawn
    labeller = RolloutLabeller(env, lambda n: make_env(cfg_env, n), policy, depth=0, cfg=cfg)
    gains = labeller.gains(snapshot, role=0, others=labeller.base(env.observe()), stream=5)
    assert gains.shape == (4, 10) and torch.equal(gains[:, -1], torch.zeros(4))

    seeded = torch.Generator().manual_seed(cfg.branch_stream + 5).get_state()
    drew = []

    def by_hand(lead_action: list[float]) -> Tensor:
        env.ghost_crashes = other_crash == "ghost"
        env.load_state_dict(snapshot)
        env.generator.manual_seed(cfg.branch_stream + 5)
        ret, alive = torch.zeros(4), torch.ones(4, dtype=torch.bool)
        mine = torch.zeros(4, dtype=torch.long)  # the role the first leader's car holds
        for t in range(K + cfg.horizon):
            lead = torch.tensor(lead_action if t < K else [0.0, 0.0]).expand(4, 2)
            acts = [torch.where((mine == k)[:, None], lead, 0.0) for k in range(2)]
            step = env.step(acts)
            reward = step.reward[torch.arange(4), mine]
            ret += alive * GAMMA**t * reward
            own_crash = step.terminated[torch.arange(4), mine]
            cut = alive & step.done & ~own_crash  # complete: the other crashed; or the time limit
            ret += cut * sum(GAMMA**u for u in range(t + 1, K + cfg.horizon)) * reward
            alive &= ~(step.done | own_crash)
            mine = step.next_role[torch.arange(4), mine]
        drew.append(not torch.equal(env.generator.get_state(), seeded))
        env.ghost_crashes = False
        return ret

    base = by_hand([0.0, 0.0])
    for index, action in ((1, [-1.0, 0.0]), (8, [1.0, 1.0]), (3, [0.0, -1.0])):
        torch.testing.assert_close(gains[:, index], by_hand(action) - base)
    assert (gains[:, :-1].std(dim=1) > 0.1).all()  # the choices do differ
    assert all(drew), "obstacles should spawn from the stream, or the tiles' draws go untested"
    assert labeller.branch_env(10).num_envs == 40


def test_dagger_recovers_the_rollout_policy_on_its_own_states() -> None:
    """Fitted on round 0's labels, the learners hold +1 (leader) and match it (follower): the
    returns become the episode length and 0, where the base earns 0 and -0."""
    env = ChaseEnv(8)
    policy = chase_policy(env)
    cfg = config(fit_steps=300, batch_size=64, hidden=[32])
    labeller = RolloutLabeller(env, ChaseEnv, policy, depth=0, cfg=cfg)
    base = run_episode(env, policy, seed=1)
    assert base.returns == [0.0, 0.0]
    rollout = run_episode(env, policy, seed=1, labeller=labeller, follow_labels=True)
    assert rollout.returns == pytest.approx([12.0, 0.0])
    assert len(rollout.obs[0]) == 8 * (12 // K)  # every copy, every decision
    heads = [choice_head(3, 4, cfg.hidden) for _ in range(2)]
    generator = torch.Generator().manual_seed(0)
    fits = [
        fit_head(h, rollout.obs[k], rollout.gains[k], cfg, generator) for k, h in enumerate(heads)
    ]
    assert all(f["agreement"] == 1.0 and f["regret"] == 0.0 for f in fits)
    policy.steps.append(heads)
    learned = run_episode(env, policy, seed=2)
    assert learned.returns == pytest.approx([12.0, 0.0], abs=1e-6)


def test_an_env_that_cannot_copy_its_state_is_refused(compose) -> None:
    from smarl.runner import make_env

    env = make_env(compose(["env=market"]), 2)
    grids = [action_grid(d, 3) for d in env.spec.act_dims]
    policy = ChoicePolicy(still, grids, interval=K, margin=0.5)
    with pytest.raises(ConfigError, match="cannot copy and restore its state"):
        RolloutLabeller(env, lambda n: make_env(compose(["env=market"]), n), policy, 0, config())


def test_bad_arguments_fail_in_one_line(capsys) -> None:
    with pytest.raises(ConfigError, match="unknown argument 'colour=red'; keys: steps"):
        parse_args(["run", "colour=red"])
    with pytest.raises(ConfigError, match=r"rounds takes an integer, or one per step \(6,12\)"):
        parse_args(["run", "rounds=many"])
    with pytest.raises(ConfigError, match="levels must be >= 2"):
        parse_args(["run", "levels=1"])
    with pytest.raises(ConfigError, match="gain_clip must be > 0"):
        parse_args(["run", "gain_clip=-1"])  # clamp(1, -1) would map every target to -1
    with pytest.raises(ConfigError, match=r"gamma must be in \[0, 1\], got 1.5"):
        parse_args(["run", "gamma=1.5"])
    with pytest.raises(SystemExit, match="smarl-improve: error: usage"):
        main([])
    run, cfg = parse_args(["some/run", "hidden=[64,64]", "margin=0.25"])
    assert run == "some/run" and cfg.hidden == [64, 64] and cfg.margin == 0.25
    # rounds and copies: one value for every step, or one per step
    _, cfg = parse_args(["run", "steps=2", "rounds=6,12", "copies=[128,512]", "ensemble=1"])
    assert (cfg.rounds, cfg.copies) == ([6, 12], [128, 512])
    assert [cfg.at_step("copies", s) for s in (0, 1)] == [128, 512]
    assert parse_args(["run", "steps=2", "copies=512"])[1].at_step("copies", 1) == 512
    assert parse_args(["run", "steps=2", "ensemble=1,3"])[1].at_step("ensemble", 1) == 3
    with pytest.raises(ConfigError, match="steps must be >= 1, got 0"):
        parse_args(["run", "steps=0"])
    with pytest.raises(ConfigError, match=r"rounds=\[6, 12\] needs one entry per step \(steps=3\)"):
        parse_args(["run", "steps=3", "rounds=6,12"])
    with pytest.raises(ConfigError, match="copies must be >= 1, got 0"):
        parse_args(["run", "steps=2", "copies=0,4"])
    with pytest.raises(ConfigError, match="select must be last or best, got 'first'"):
        parse_args(["run", "select=first"])
    with pytest.raises(ConfigError, match="copies takes integers"):
        parse_args(["run", "steps=2", "copies=4,many"])


def test_a_recipe_is_read_from_the_config_group_that_smarl_run_selects() -> None:
    """smarl-improve recipe=rollout takes conf/improve/rollout.yaml (improve=rollout's), and
    keys given beside it win, wherever they stand."""
    from omegaconf import OmegaConf

    from smarl.cli import CONF_DIR

    saved = OmegaConf.to_container(OmegaConf.load(CONF_DIR / "improve" / "rollout.yaml"))
    del saved["defaults"]
    _, cfg = parse_args(["run", "recipe=rollout"])
    assert {key: getattr(cfg, key) for key in saved} == saved
    _, cfg = parse_args(["run", "copies=64,256", "recipe=rollout"])
    assert cfg.copies == [64, 256] and cfg.rounds == saved["rounds"]
    with pytest.raises(
        ConfigError, match="recipe=fast: no conf/improve/fast.yaml; recipes: rollout"
    ):
        parse_args(["run", "recipe=fast"])


def test_cli_improves_a_trained_run_and_resumes(compose, tmp_path, monkeypatch) -> None:
    """End to end on a tiny highway run: the folder and its rows; a run stopped in round 1
    resumes to the same rows as one never stopped; other settings in the folder are refused."""
    from test_highway_training import FAST

    import smarl.improve.loop
    from smarl.runner import Runner

    run_dir = tmp_path / "run"
    Runner(compose(["algo=maddpg", *FAST, "env.episode_length=32"]), run_dir).train()
    args = [str(run_dir), "copies=4", "horizon=2", "decision_interval=16", "levels=2"]
    args += ["fit_steps=5", "batch_size=8", "hidden=[8]", "eval_episodes=1"]
    main([*args, "rounds=1", "steps=2", "out=whole"])
    whole = list(csv.DictReader((run_dir / "whole" / "rounds.csv").open()))
    assert [(r["step"], r["round"]) for r in whole] == [
        ("0", "-1"),
        ("1", "0"),
        ("1", "1"),
        ("2", "0"),
        ("2", "1"),
    ]
    assert int(whole[-1]["labels"]) > int(whole[-2]["labels"]) > 0
    columns = {"return_leader", "return_follower_1", "crash_rate", "regret_leader"}
    assert columns | {"drove_crash_rate"} <= set(whole[-1])
    summary = json.loads((run_dir / "whole" / "summary.json").read_text())
    assert summary["roles"] == ["leader", "follower_1"]
    assert (run_dir / "whole" / "step_2.pt").exists()
    labels = torch.load(run_dir / "whole" / "labels_2.pt")  # step 2's DAgger data, per role
    rows_2 = [int(r["labels"]) for r in whole if r["step"] == "2"]
    assert [len(o) for o in labels["obs"]] == [rows_2[-1]] * 2
    assert [g.shape[1] for g in labels["gains"]] == [2**2 + 1] * 2  # levels=2, and the base

    fits = {"n": 0}
    real_fit = smarl.improve.loop.fit_head

    def stop_in_step_2(*a, **kw):  # two roles: fits 5 and 6 are step 2's round 0
        fits["n"] += 1
        if fits["n"] == 5:
            raise KeyboardInterrupt
        return real_fit(*a, **kw)

    monkeypatch.setattr(smarl.improve.loop, "fit_head", stop_in_step_2)
    with pytest.raises(KeyboardInterrupt):
        main([*args, "rounds=1", "steps=2", "out=stopped"])
    monkeypatch.setattr(smarl.improve.loop, "fit_head", real_fit)
    main([*args, "rounds=1", "steps=2", "out=stopped"])
    untimed = lambda rows: [{k: v for k, v in r.items() if k != "seconds"} for r in rows]  # noqa: E731
    assert untimed(csv.DictReader((run_dir / "stopped" / "rounds.csv").open())) == untimed(whole)
    assert all(float(r["seconds"]) > 0 for r in whole[1:])  # each round's wall time
    with pytest.raises(SystemExit, match="holds a run with other settings"):
        main([*args, "rounds=2", "steps=2", "out=stopped"])
    # A run saved before a key existed resumes with that key at its default.
    progress = torch.load(run_dir / "stopped" / "progress.pt", weights_only=False)
    del progress["config"]["ensemble"]
    torch.save(progress, run_dir / "stopped" / "progress.pt")
    main([*args, "rounds=1", "steps=2", "out=stopped"])
    # select=best: a step keeps its best-evaluated fit and evaluates it again on test seeds.
    # The validation returns are shifted by scripted offsets, so that fit 1 of 0..3 is best.
    kept, real_episode = [], run_episode
    offsets = iter([0.0, 0.0, 50.0, 0.0, 0.0])  # the base, fits 0-3 (the test seeds: none)

    def record(head, *a, **kw):
        result = real_fit(head, *a, **kw)
        kept.append({name: value.clone() for name, value in head.state_dict().items()})
        return result

    def shifted(env, policy, seed, **kw):  # eval_episodes=1: one call per evaluation
        result = real_episode(env, policy, seed, **kw)
        if 10_000 <= seed < 20_000:
            shift = next(offsets)
            result.returns = [r + shift for r in result.returns]
        return result

    monkeypatch.setattr(smarl.improve.loop, "fit_head", record)
    monkeypatch.setattr(smarl.improve.loop, "run_episode", shifted)
    main([*args, "rounds=3", "steps=1", "select=best", "out=best"])
    monkeypatch.undo()
    rows = list(csv.DictReader((run_dir / "best" / "rounds.csv").open()))
    assert [r["round"] for r in rows] == ["-1", "0", "1", "2", "3", "test"]
    assert int(rows[-1]["selected_round"]) == 1
    saved = torch.load(run_dir / "best" / "step_1.pt")
    for k, state in enumerate(saved):  # two roles per fit, in role order; fit 1 is kept[2:4]
        assert all(torch.equal(state[n], kept[2 + k][n]) for n in state)
        assert not all(torch.equal(state[n], kept[6 + k][n]) for n in state)
    summary = json.loads((run_dir / "best" / "summary.json").read_text())
    assert summary["improved"]["returns"][0] == pytest.approx(float(rows[-1]["return_leader"]))
    # Per-step keys: step 2 runs 1 round on 8 copies (its fits evaluated on 8), with 2 heads.
    main([*args, "rounds=0,1", "steps=2", "copies=4,8", "ensemble=1,2", "out=per_step"])
    learners = [torch.load(run_dir / "per_step" / f"step_{s}.pt")[0] for s in (1, 2)]
    assert [
        len({key.split(".")[1] for key in s if key.startswith("members.")}) for s in learners
    ] == [0, 2]
    rows = list(csv.DictReader((run_dir / "per_step" / "rounds.csv").open()))
    assert [(r["step"], r["round"], float(r["episodes"])) for r in rows] == [
        ("0", "-1", 4.0),
        ("1", "0", 4.0),
        ("2", "0", 8.0),
        ("2", "1", 8.0),
    ]
    # ensemble=2: each role's learner is the mean of two heads, saved member by member.
    main([*args, "rounds=0", "steps=1", "ensemble=2", "out=mean2"])
    (saved,) = torch.load(run_dir / "mean2" / "step_1.pt")[:1]
    assert {key.split(".")[1] for key in saved} == {"0", "1"}
    # The default heads are entity heads on the highway's seen vehicles; head=mlp is plain.
    saved = torch.load(run_dir / "whole" / "step_1.pt")
    assert all(any(key.startswith("encoder.") for key in state) for state in saved)
    main([*args, "rounds=0", "steps=2", "head=mlp", "out=mlp"])
    saved = torch.load(run_dir / "mlp" / "step_1.pt")
    assert not any(key.startswith("encoder.") for state in saved for key in state)
    # smarl-eval drives a folder's learners over the run's actors: on a fit's own evaluation
    # seed and copies it returns that fit's row, for entity, MLP and mean heads alike; the
    # run folder itself is driven by its actors (the base row).
    from smarl.evaluate import evaluate_checkpoint

    summary_path = run_dir / "mlp" / "summary.json"
    old = json.loads(summary_path.read_text())
    del old["config"]["head"]  # saved before `head` was a setting: the state says which
    summary_path.write_text(json.dumps(old))
    rows_of = lambda out: list(csv.DictReader((run_dir / out / "rounds.csv").open()))  # noqa: E731
    cases = {run_dir: rows_of("whole")[0]}  # the base row: the run's greedy actors
    cases |= {run_dir / out: rows_of(out)[-1] for out in ("whole", "mlp", "mean2")}
    for folder, row in cases.items():
        result = evaluate_checkpoint(folder, episodes=4, seed=10_000)
        expected = [float(row["return_leader"]), float(row["return_follower_1"])]
        assert result["return_mean"] == pytest.approx(expected, abs=1e-4), folder
        assert ("improved" in result) == (folder != run_dir)
    result = evaluate_checkpoint(run_dir / "whole", episodes=2, gif=tmp_path / "drive.gif")
    assert result["gif_frames"] > 1 and (tmp_path / "drive.gif").stat().st_size > 0
    with pytest.raises(ConfigError, match="learners run on the CPU"):
        evaluate_checkpoint(run_dir / "whole", episodes=2, device="cuda")


TINY_IMPROVE = [  # improve=rollout at a size a test can afford
    "improve=rollout",
    "improve.steps=1",
    "improve.rounds=1",
    "improve.copies=4",
    "improve.ensemble=1",
    "improve.horizon=2",
    "improve.decision_interval=16",
    "improve.levels=2",
    "improve.fit_steps=5",
    "improve.batch_size=8",
    "improve.hidden=[8]",
    "improve.eval_episodes=1",
]


def test_smarl_run_improves_after_training_and_resumes(compose, tmp_path) -> None:
    """improve=rollout: training, then smarl-improve into <run>/improve/ (rows, TensorBoard,
    summary.json's `improved`); the run resumed re-reports both without new rows."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
    from test_highway_training import FAST

    from smarl.runner import train

    cfg = compose(["algo=maddpg", *FAST, "env.episode_length=32", *TINY_IMPROVE])
    run_dir = tmp_path / "run"
    summary = train(cfg, run_dir)
    rows = list(csv.DictReader((run_dir / "improve" / "rounds.csv").open()))
    assert [r["round"] for r in rows] == ["-1", "0", "1", "test"]  # select=best: a test row
    improved = summary["improved"]["improved"]["returns"]
    assert improved == pytest.approx([float(rows[-1][f"return_{n}"]) for n in summary["roles"]])
    assert json.loads((run_dir / "summary.json").read_text())["improved"] == summary["improved"]
    events = EventAccumulator(str(run_dir / "improve" / "tb"))
    events.Reload()
    logged = events.Scalars("improve/return_leader")
    assert [e.step for e in logged] == [0, 1, 2, 3]
    assert [e.value for e in logged] == pytest.approx([float(r["return_leader"]) for r in rows])
    again = train(cfg, run_dir, resume=True)
    assert again["improved"] == summary["improved"]
    assert list(csv.DictReader((run_dir / "improve" / "rounds.csv").open())) == rows


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("+improve.speed=1", "improve.speed is not a setting; keys: steps, rounds"),
        ("improve.rounds=many", "improve.rounds takes an integer, or a list of one per step"),
        ("improve.select=first", "select must be last or best, got 'first'"),
        ("env=keep_away", "cannot copy and restore its state"),
    ],
)
def test_bad_improve_settings_fail_before_training(compose, tmp_path, override, message) -> None:
    from test_highway_training import FAST

    from smarl.runner import Runner

    cfg = compose(["algo=maddpg", *FAST, *TINY_IMPROVE, override])
    with pytest.raises(ConfigError, match=message):
        Runner(cfg, tmp_path / "run")
    assert not (tmp_path / "run" / "checkpoints").exists()


@pytest.mark.parametrize("other_crash", ["ghost", "complete"])
def test_a_roles_own_crash_counts_after_another_roles_crash(compose, other_crash: str) -> None:
    """highway_easy, by hand: the follower rear-ends an obstacle at the first step, whatever it
    does; the leader, 15 m behind the obstacle of its own lane, hits it within the window at
    full throttle and not at its base (constant speed). With ``other_crash=ghost`` the branch
    goes on and full throttle's window counts the leader's crash; with ``complete`` the
    follower's crash ends it first, and the window is completed at the leader's last reward,
    which hides the crash (the label defect behind highway_easy's rollout crashes)."""
    from smarl.runner import make_env

    cfg_env = compose(["env=highway_easy"])
    env = make_env(cfg_env, 1)
    env.reset(seed=0)
    env.set_state(
        x=torch.tensor([[50.0, 30.0, 65.0, 33.0, 200.0]]),
        y=torch.tensor([[1.25, 3.75, 1.25, 3.75, 6.25]]),
        speed=torch.tensor([[10.0, 20.0, 5.0, 5.0, 5.0]]),
        cruise_speed=5.0,
        acceleration=0.0,
        steering=0.0,
    )
    grids = [action_grid(2, 3)] * 2
    policy = ChoicePolicy(still_2d, grids, interval=K, margin=0.5)
    cfg = config(other_crash=other_crash)
    labeller = RolloutLabeller(env, lambda n: make_env(cfg_env, n), policy, depth=0, cfg=cfg)
    base = [torch.full((1,), BASE)] * 2
    gains = labeller.gains(env.state_dict(), role=0, others=base, stream=0)[0]
    full_throttle = 7  # (+1, 0)
    if other_crash == "ghost":
        assert gains[full_throttle] < -100.0  # the crash penalty, discounted a few steps
    else:
        assert -2.0 < gains[full_throttle] < 2.0
    follower = labeller.gains(env.state_dict(), role=1, others=base, stream=0)[0]
    assert (follower[:-1] == 0).all()  # it crashes at the first step, whatever it holds


def test_ghost_crashes_need_an_env_that_goes_on() -> None:
    env = ChaseEnv(2, leader_crash=True)
    with pytest.raises(ConfigError, match="other_crash=complete"):
        RolloutLabeller(env, ChaseEnv, chase_policy(env), depth=0, cfg=config(other_crash="ghost"))
    with pytest.raises(ConfigError, match="other_crash must be"):
        config(other_crash="ignore")


def test_a_mean_head_averages_members_that_fit_head_fits_one_by_one() -> None:
    torch.manual_seed(0)
    obs = torch.randn(256, 3)
    gains = torch.stack([obs[:, 0], -obs[:, 1], obs.sum(1), torch.zeros(256)], dim=1)
    head = MeanHead([choice_head(3, 4, [16]) for _ in range(3)])
    with torch.no_grad():
        members = torch.stack([m(obs) for m in head.members])
        assert torch.allclose(head(obs), members.mean(0))
        before = [(m(obs) - gains).pow(2).mean() for m in head.members]
    cfg = config(fit_steps=300, batch_size=64, lr=1e-2)
    fit = fit_head(head, obs, gains, cfg, torch.Generator().manual_seed(0))
    with torch.no_grad():
        after = [(m(obs) - gains).pow(2).mean() for m in head.members]
        assert not torch.allclose(head.members[0](obs), head.members[1](obs))
    assert all(a < 0.1 * b for a, b in zip(after, before, strict=True))  # every member learnt
    assert fit["agreement"] > 0.9
    learners = learner_heads(ChaseEnv(1).spec, [4, 4], config(ensemble=3))
    assert all(isinstance(h, MeanHead) and len(h.members) == 3 for h in learners)
    # saved learners keep their own structure whatever the config says (a redone step's base)
    saved = [learners[0].state_dict(), choice_head(3, 4, [256, 256]).state_dict()]
    loaded = learner_heads(ChaseEnv(1).spec, [4, 4], config(), saved)
    assert len(loaded[0].members) == 3 and not isinstance(loaded[1], MeanHead)
    torch.testing.assert_close(loaded[0](obs), learners[0](obs))
    with pytest.raises(ConfigError, match="ensemble must be >= 1"):
        config(ensemble=0)


def test_entity_head_shares_one_encoder_across_the_entities() -> None:
    """Two entities of 2 features from column 1 of a 6-column observation: the head's input
    to its MLP is [column 0, code(entity 0), code(entity 1), column 5], one encoder for both."""
    torch.manual_seed(0)
    head = choice_head(6, 4, [8], entity_block=(1, 2, 2))
    assert isinstance(head, EntityHead)
    obs = torch.randn(5, 6)
    code = head.encoder
    expected = head.mlp(
        torch.cat([obs[:, :1], code(obs[:, 1:3]), code(obs[:, 3:5]), obs[:, 5:]], 1)
    )
    torch.testing.assert_close(head(obs), expected)
    assert head(obs).shape == (5, 4)
    swapped = obs[:, [0, 3, 4, 1, 2, 5]]  # the entities' order still counts
    assert not torch.allclose(head(swapped), head(obs))


def test_entity_heads_need_an_env_with_an_entity_block() -> None:
    spec = ChaseEnv(1).spec
    assert spec.entity_block is None
    assert all(isinstance(h, nn.Sequential) for h in learner_heads(spec, [4, 4], config()))
    with pytest.raises(ConfigError, match="head=entities needs an env whose observation"):
        learner_heads(spec, [4, 4], config(head="entities"))
    with pytest.raises(ConfigError, match="head must be mlp or entities"):
        config(head="cnn")
    with pytest.raises(ValueError, match="entity_block .* does not fit"):
        EnvSpec(
            obs_dims=(3, 3),
            act_dims=(1, 1),
            levels=(0, 1),
            episode_length=4,
            entity_block=(1, 2, 2),
        )
