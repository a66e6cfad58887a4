"""``smarl-improve``: rollout policy improvement over a trained run, distilled by DAgger.

    smarl-improve outputs/runs/<run>                    # one improvement step, 8 DAgger rounds
    smarl-improve outputs/runs/<run> steps=2 rounds=6   # two steps of policy iteration
    smarl-improve outputs/runs/<run> copies=64 out=improve_small
    smarl-improve outputs/runs/<run> steps=2 rounds=6,12 copies=128,512   # per step

Why (``docs/highway.md``, issue 33): on the highway every learner here (MADDPG, M3DDPG, SMARL)
climbs a one-step critic's slope in its own action, and one step of any action is worth less
(0.04) than the critic's errors in the actions (1 or more), so they settle behind the obstacles.
This stage improves the trained actors instead with an evaluation that sees several steps of
real return, for any algorithm's run on an env whose state can be copied and restored:

1. **Choices.** Every ``decision_interval`` (K) steps each role picks one of C choices: a
   constant action from the grid ``linspace(-1, 1, levels)`` per action dimension, held K steps,
   or the *base* policy's own (the run's greedy actors for the first step; the previous step's
   learner for the next).
2. **Rollout labels** (Bertsekas' rollout algorithm; its multiagent form, Bertsekas 2020, picks
   role by role). At a decision state the env's state is copied; for role k each choice is
   held K steps and then every role follows the base for ``horizon`` steps, from the same copy
   and the same branch random stream, while the other roles hold the decisions they take at
   this state for the first K steps (the learners' own in DAgger's rounds; in the rollout
   policy's round the roles pick one by one in hierarchy order, given the picks above and
   the base below). Role k's gain of a choice is its discounted
   return over that window minus that of the base branch (the base's gain is 0). Another
   role's crash does not end a branch: the crashed car stays as a ghost, so a role's own
   later crash counts (``other_crash``); a window that the time limit cuts short is completed
   at the role's last reward, as the learners bootstrap there (:meth:`RolloutLabeller.rollout`).
3. **The learner** per role: an MLP of the role's observation (``head=entities``: one encoder
   shared by the observation's entities first, :class:`EntityHead`) that regresses all C gains
   (clipped to +-``gain_clip``; cost-sensitive, so a crashing choice weighs more than a
   near-tie) and picks the best choice where it beats the base by ``margin``, else the base.
4. **DAgger** (Ross et al. 2011). Round 0 drives by the rollout labels; every later round drives
   by the learners alone, labels every decision state they visit, adds them to the data and
   refits. A learner fitted only on the rollout policy's states is no better than the base;
   fitted on its own states it keeps most of the rollout's gain.

The folder ``<run>/<out>/`` receives ``rounds.csv`` (one row per fit: labels, loss, regret,
the round's wall time and the learner's greedy evaluation per role), ``step_<s>.pt`` (the
learners of step s), ``labels_<s>.pt`` (step s's DAgger data: per role the observations and
the C gains, rounds in order, their counts in ``rounds.csv``), ``progress.pt`` (what a killed
run resumes from, after every round) and ``summary.json``.
This is beyond the thesis, which learns from one-step critics alone.
"""

from __future__ import annotations

import copy
import csv
import json
import math
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, fields, make_dataclass, replace
from pathlib import Path
from typing import Any, get_type_hints

import torch
from torch import Tensor, nn

from smarl.algos.base import Algorithm
from smarl.config import ConfigError
from smarl.envs.base import BatchedEnv, EnvSpec

USAGE = "usage: smarl-improve <run folder or checkpoint> [KEY=VALUE ...] (keys: ImproveConfig)"


@dataclass
class ImproveConfig:
    """Settings of :func:`improve` (``smarl-improve`` takes each as ``KEY=VALUE``)."""

    steps: int = 1  # steps of policy iteration, each improving on the last one's learner
    # DAgger rounds per step after round 0 (the rollout policy's own); a list: one per step
    rounds: int | list[int] = 8
    decision_interval: int = 8  # K: steps a choice is held
    # steps every role follows the base after the held choice; 16 teaches as well as 40 on
    # highway_easy (its rollout policy -61.0 against -64.3) at 40% of the cost (docs/highway.md)
    horizon: int = 16
    levels: int = 3  # constant actions per action dimension, linspace(-1, 1, levels)
    margin: float = 0.5  # a choice replaces the base only where it gains more than this
    gamma: float = 0.99  # discount of the branch returns
    # the learner's regression targets are clipped to +-this; 250 keeps a crash's full cost
    # (-250), which halves the follower's missed crashes against 50 at the same return
    gain_clip: float = 250.0
    # env copies per episode (labels per decision state and role; the fits' evaluations run
    # `eval_episodes` episodes of as many); a list: one per step. More copies a round is the
    # strongest lever measured on highway_easy: 512 at step 2 instead of 128 take MADDPG's
    # step-2 leader from -127 to -100 .. -112 over seeds 0-2 (docs/highway.md)
    copies: int | list[int] = 128
    fit_steps: int = 6000  # Adam steps per fit, on all labels so far
    batch_size: int = 512
    lr: float = 1e-3
    hidden: list[int] = field(default_factory=lambda: [256, 256])
    # The learner's network: "mlp" over the observation, or "entities": the env's entities
    # (EnvSpec.entity_block, the highway's seen vehicles) each pass one shared encoder first
    # (:class:`EntityHead`). On highway_easy's labels "entities" recovers 43% of the leader's
    # gain on unseen states where the MLP recovers 19%, and its step-1 learner drives -126.9
    # where the MLP's -159.4 (docs/highway.md). Envs without an entity block need "mlp".
    head: str = "entities"
    # Heads per role, each fitted on all labels with its own initialisation and batches, their
    # gains averaged (:class:`MeanHead`), at M times the fitting time; a list: one per step.
    # On highway_easy at 512 copies a round, 3 heads take MADDPG s1's step-2 leader from
    # -110.4 to -98.4 (the mean of fits 4-6) and its crash rate from 0.06 to 0.035
    # (docs/highway.md).
    ensemble: int | list[int] = 1
    branch_stream: int = 7  # the branches' random stream is seeded stream + decision index
    # Where another role's crash would end a branch: "ghost" (the env goes on, the crashed car
    # a standing ghost that collides with nothing, so the role's own later crash counts) or
    # "complete" (the window is completed at the role's last reward). With "complete", 11 of 12
    # crashes that a two-car rollout policy's chosen window did not foresee were windows that
    # the other car's crash had cut short (highway_easy, docs/highway.md).
    other_crash: str = "ghost"
    eval_episodes: int = 2  # evaluation episodes of `copies` copies, after every fit
    # Which fit a step keeps: "last" (its final round's) or "best" (the fit whose evaluation,
    # the mean over roles, is highest; DAgger's guarantee is for the best policy of its
    # sequence, chosen on validation: Ross et al. 2011). With "best" the evaluations after
    # each fit are the validation and the kept fit is evaluated again on other seeds (the
    # step's row with round "test"), which is what the summary reports.
    select: str = "last"
    seed: int = 0
    out: str = "improve"  # the output folder, inside the run folder

    def __post_init__(self) -> None:
        if self.steps < 1:
            raise ConfigError(f"steps must be >= 1, got {self.steps}")
        for name in PER_STEP:
            value = getattr(self, name)
            if isinstance(value, list) and len(value) != self.steps:
                raise ConfigError(f"{name}={value} needs one entry per step (steps={self.steps})")
        lowest = {name: min(self.at_step(name, s) for s in range(self.steps)) for name in PER_STEP}
        named = ("decision_interval", "levels", "fit_steps", "batch_size")
        positive = {name: getattr(self, name) for name in named}
        positive |= {name: lowest[name] for name in ("copies", "ensemble")}
        for name, value in positive.items():
            if value < 1:
                raise ConfigError(f"{name} must be >= 1, got {value}")
        if lowest["rounds"] < 0 or self.horizon < 0 or self.eval_episodes < 1:
            raise ConfigError("rounds and horizon must be >= 0, eval_episodes >= 1")
        if self.levels < 2:
            raise ConfigError(f"levels must be >= 2, got {self.levels}")
        if self.other_crash not in ("ghost", "complete"):
            raise ConfigError(f"other_crash must be ghost or complete, got {self.other_crash!r}")
        if self.head not in ("mlp", "entities"):
            raise ConfigError(f"head must be mlp or entities, got {self.head!r}")
        if self.select not in ("last", "best"):
            raise ConfigError(f"select must be last or best, got {self.select!r}")

    def at_step(self, name: str, step: int) -> int:
        """A key of :data:`PER_STEP` at step ``step`` (0-based): one value for every step, or
        the step's entry of a list."""
        value = getattr(self, name)
        return value[step] if isinstance(value, list) else value


PER_STEP = ("rounds", "copies", "ensemble")  # ImproveConfig's keys that take one value per step

BASE = -1  # a role's decision "follow the base policy" (choice index C - 1 in a learner's output)

Actor = Callable[[list[Tensor]], list[Tensor]]  # observations per role -> actions per role


def action_grid(act_dim: int, levels: int) -> Tensor:
    """``[levels**act_dim, act_dim]``: every constant action with each component in
    ``linspace(-1, 1, levels)`` (the first component varies slowest)."""
    axis = torch.linspace(-1.0, 1.0, levels)
    return torch.cartesian_prod(*([axis] * act_dim)).reshape(-1, act_dim)


def choice_head(
    obs_dim: int,
    n_choices: int,
    hidden: Sequence[int],
    entity_block: tuple[int, int, int] | None = None,
) -> nn.Module:
    """The learner of one role: an MLP from its observation to every choice's gain, or, given
    the observation's ``entity_block``, an :class:`EntityHead`."""
    if entity_block is not None:
        return EntityHead(obs_dim, n_choices, hidden, entity_block)
    layers, width = _relu_layers(obs_dim, hidden)
    return nn.Sequential(*layers, nn.Linear(width, n_choices))


def _relu_layers(width: int, hidden: Sequence[int]) -> tuple[list[nn.Module], int]:
    """Linear + ReLU layers from ``width`` through ``hidden``, and the last width."""
    layers: list[nn.Module] = []
    for h in hidden:
        layers += [nn.Linear(width, h), nn.ReLU()]
        width = h
    return layers, width


ENTITY_ENCODER = (64, 32)  # the shared encoder's layers; its last is each entity's code


class EntityHead(nn.Module):
    """A learner whose observation holds ``count`` entities of ``width`` features from
    ``offset`` (``EnvSpec.entity_block``): one encoder, shared by all entities, maps each to a
    code, and an MLP maps the rest of the observation with the codes, in entity order, to the
    gains. What it learns of one entity (a gap, a closing speed) holds for the others; the
    codes stay in order, so which lane an obstacle is in still counts."""

    def __init__(
        self,
        obs_dim: int,
        n_choices: int,
        hidden: Sequence[int],
        entity_block: tuple[int, int, int],
    ) -> None:
        super().__init__()
        self.offset, self.count, self.width = entity_block
        layers, width = _relu_layers(self.width, ENTITY_ENCODER)
        self.encoder = nn.Sequential(*layers)
        rest = obs_dim - self.count * self.width
        self.mlp = choice_head(rest + self.count * width, n_choices, hidden)

    def forward(self, obs: Tensor) -> Tensor:
        end = self.offset + self.count * self.width
        entities = obs[:, self.offset : end].reshape(len(obs), self.count, self.width)
        codes = self.encoder(entities).flatten(1)
        return self.mlp(torch.cat([obs[:, : self.offset], codes, obs[:, end:]], dim=1))


class MeanHead(nn.Module):
    """Several learners of one role whose predicted gains are averaged: the mean of
    independent fits, whose errors partly cancel (:func:`fit_head` fits each member)."""

    def __init__(self, members: Sequence[nn.Module]) -> None:
        super().__init__()
        self.members = nn.ModuleList(members)

    def forward(self, obs: Tensor) -> Tensor:
        return torch.stack([member(obs) for member in self.members]).mean(0)


def pick(gains: Tensor, margin: float, base: Tensor | None = None) -> Tensor:
    """``[B]`` decisions from ``[B, C]`` gains (the last column is the base): the best constant
    action where it beats the base by ``margin``, else the base's decision ``base`` (BASE, the
    actor's, where not given)."""
    best_gain, best = gains[:, :-1].max(dim=1)
    keep = torch.full_like(best, BASE) if base is None else base
    return torch.where(best_gain > margin, best, keep)


class ChoicePolicy:
    """A stack of learners over an actor, deciding every ``interval`` steps: step s's learners
    decide first, and where one keeps the base the step below decides, down to the actor
    (:meth:`decide`, a constant-action index per role or BASE). :meth:`act` turns the decisions
    into actions, asking the actor only for the roles that follow it."""

    def __init__(
        self,
        actor: Actor,
        grids: list[Tensor],
        interval: int,
        margin: float,
        steps: list[list[nn.Module]] | None = None,
    ) -> None:
        self.actor, self.grids, self.interval, self.margin = actor, grids, interval, margin
        self.steps = [] if steps is None else steps

    @torch.no_grad()
    def decide(self, obs: list[Tensor], depth: int | None = None) -> list[Tensor]:
        """Decisions per role of the top ``depth`` steps (all by default; 0: the actor's)."""
        steps = self.steps if depth is None else self.steps[:depth]
        decisions = [torch.full((o.shape[0],), BASE, dtype=torch.long) for o in obs]
        for heads in reversed(steps):
            for k, head in enumerate(heads):
                keep = decisions[k] == BASE
                if keep.any():
                    decisions[k] = torch.where(keep, pick(head(obs[k]), self.margin), decisions[k])
        return decisions

    @torch.no_grad()
    def act(self, obs: list[Tensor], decisions: list[Tensor]) -> list[Tensor]:
        held = [d != BASE for d in decisions]
        base = self.actor(obs) if any(bool((~h).any()) for h in held) else None
        actions = []
        for k, (d, h) in enumerate(zip(decisions, held, strict=True)):
            constant = self.grids[k][d.clamp(min=0)]
            actions.append(constant if base is None else torch.where(h[:, None], constant, base[k]))
        return actions


def follow_vehicles(decisions: list[Tensor], next_role: Tensor | None) -> list[Tensor]:
    """The decisions per role at t+1: each vehicle keeps its own through a role swap (a
    position-based hierarchy's overtake; ``next_role`` None: fixed roles)."""
    if next_role is None:
        return decisions
    now = torch.stack(decisions, dim=1)  # [B, roles at t]
    return list(torch.empty_like(now).scatter_(1, next_role, now).unbind(1))


def _require_state_copy(env: BatchedEnv) -> None:
    copies = type(env).state_dict is not BatchedEnv.state_dict
    tiles = type(env).tile_state is not BatchedEnv.tile_state
    if not (copies and tiles and callable(getattr(env, "observe", None))):
        raise ConfigError(
            f"{type(env).__name__} cannot copy and restore its state, tile it and observe it "
            "again (state_dict / load_state_dict / tile_state / observe()); the highway envs can"
        )


class RolloutLabeller:
    """The gains of every choice per role at a decision state (module doc, point 2).

    All C choices of a role run side by side in one branch env of C x B copies (tile c holds
    choice c, the last tile the base), from ``env``'s state tiled, with common random numbers
    across the tiles (``random_tiles``): one batched rollout instead of C."""

    def __init__(
        self,
        env: BatchedEnv,
        make_env: Callable[[int], BatchedEnv],
        policy: ChoicePolicy,
        depth: int,
        cfg: ImproveConfig,
    ) -> None:
        _require_state_copy(env)
        ghost = cfg.other_crash == "ghost" and env.spec.n_roles > 1
        if ghost and not env.supports_ghost_crashes:
            raise ConfigError(
                f"{type(env).__name__} cannot go on after one role's crash (other_crash=ghost); "
                "use other_crash=complete"
            )
        self.ghost = ghost
        self.env, self.make_env, self.policy, self.depth, self.cfg = (
            env,
            make_env,
            policy,
            depth,
            cfg,
        )
        self._branch_envs: dict[int, BatchedEnv] = {}

    def branch_env(self, tiles: int) -> BatchedEnv:
        if tiles not in self._branch_envs:
            env = self.make_env(tiles * self.env.num_envs)
            env.random_tiles = tiles
            env.ghost_crashes = self.ghost
            self._branch_envs[tiles] = env
        return self._branch_envs[tiles]

    def rollout(self, env: BatchedEnv, held: list[Tensor], role: int) -> Tensor:
        """``[copies]``: role ``role``'s discounted return over the window of K + H steps of
        ``env`` from its current state, ``held`` (decisions per role) held for K steps, then
        the base. The return and the held decisions follow the vehicles, not the role slots,
        through overtakes (``next_role``): a choice is scored by what it earns its own vehicle.

        The window ends early only at the role's own termination (a crash: no future). With
        ``other_crash=ghost`` another role's crash does not end the branch (the env's
        ``ghost_crashes``). Where the episode ends otherwise (the time limit; with
        ``complete``, another role's crash) the rest of the window is completed at the role's
        last reward, as the learners bootstrap there: cutting the episode short must not pay
        (every reward <= 0 on the highway, so a follower whose leader crashes would otherwise
        gain by the crash)."""
        cfg, gamma = self.cfg, self.cfg.gamma
        window = cfg.decision_interval + cfg.horizon
        obs = env.observe()
        ret = torch.zeros(env.num_envs)
        alive = torch.ones(env.num_envs, dtype=torch.bool)
        vehicle = torch.full((env.num_envs, 1), role)  # the role the deciding vehicle holds
        decisions = held
        for t in range(window):
            if t >= cfg.decision_interval and t % cfg.decision_interval == 0:
                decisions = self.policy.decide(obs, self.depth)
            step = env.step(self.policy.act(obs, decisions))
            reward = step.reward.gather(1, vehicle)[:, 0]
            ret += alive * gamma**t * reward
            crashed = step.terminated_per_role().gather(1, vehicle)[:, 0]
            cut = alive & step.done & ~crashed
            if cut.any():  # sum_{u=t+1}^{window-1} gamma^u, the rest of the window
                rest = sum(gamma**u for u in range(t + 1, window))
                ret += cut * rest * reward
            alive &= ~(step.done | crashed)  # a ghost's rewards are not the role's
            if step.next_role is not None:
                vehicle = step.next_role.gather(1, vehicle)
            decisions = follow_vehicles(decisions, step.next_role)
            obs = step.obs
        return ret

    @torch.no_grad()
    def base(self, obs: list[Tensor]) -> list[Tensor]:
        """The base policy's decisions per role (the steps below the one being learned)."""
        return self.policy.decide(obs, self.depth)

    @torch.no_grad()
    def gains(
        self, snapshot: dict[str, Any], role: int, others: list[Tensor], stream: int
    ) -> Tensor:
        """``[B, C]``: role ``role``'s gain of each choice over its base (the last column, 0)
        from ``snapshot`` (a state of ``env``), the other roles holding their decisions
        ``others[j]`` (``others[role]`` is ignored) for the first K steps; the branches'
        random stream is seeded ``branch_stream + stream``."""
        n_copies, n_choices = self.env.num_envs, self.policy.grids[role].shape[0] + 1
        branches = self.branch_env(n_choices)
        branches.load_state_dict(self.env.tile_state(snapshot, n_choices))
        branches.generator.manual_seed(self.cfg.branch_stream + stream)
        own_base = self.base(branches.observe())[role]
        held = [d.repeat(n_choices) for d in others]
        tile = torch.arange(n_choices).repeat_interleave(n_copies)
        held[role] = torch.where(tile < n_choices - 1, tile, own_base)
        returns = self.rollout(branches, held, role).view(n_choices, n_copies).T
        return returns - returns[:, -1:]

    def label(
        self, snapshot: dict[str, Any], obs: list[Tensor], stream: int, others: list[Tensor] | None
    ) -> list[Tensor]:
        """Every role's gains at a decision state, each given the others' decisions ``others``
        (those of the policy that drives, so that a role's gains hold when the others do what
        they do: on highway_easy a leader's base continuation steers by where its follower is,
        and a leader labelled with its follower on the base chose windows that crash 10x more
        often, 3.4% against 0.3%, once the follower takes its own choice; ``docs/highway.md``).
        ``others=None`` gives the rollout policy's labels: the roles pick one by one in
        hierarchy order, each given the picks above it and the base below it (Bertsekas'
        multiagent rollout)."""
        if others is not None:
            return [self.gains(snapshot, k, others, stream) for k in range(len(obs))]
        base = self.base(obs)
        others, labels = list(base), []
        for k in range(len(obs)):
            labels.append(self.gains(snapshot, k, others, stream))
            others[k] = pick(labels[k], self.policy.margin, base[k])
        return labels


@dataclass
class EpisodeResult:
    returns: list[float]  # mean undiscounted return per role
    terminated: float  # share of copies whose episode ended before its time limit (a crash)
    info: dict[str, Any]  # the env's evaluation info (crash rate, speed on the highway)
    return_std: list[float] = field(default_factory=list)  # per role, over the copies
    length: float = 0.0  # mean steps of the copies' episodes
    obs: list[Tensor] = field(default_factory=list)  # per role: the labelled decision states
    gains: list[Tensor] = field(default_factory=list)  # per role: their gains [N, C]


def run_episode(
    env: BatchedEnv,
    policy: ChoicePolicy,
    seed: int,
    labeller: RolloutLabeller | None = None,
    follow_labels: bool = False,
    frames: list | None = None,
) -> EpisodeResult:
    """One episode in every copy. Every K steps each role decides by ``policy``, or, with
    ``follow_labels``, by the rollout labels (the rollout policy). With ``labeller`` the decision
    states of copies still in their first episode are labelled (:meth:`RolloutLabeller.label`:
    each role given the others' decisions, those of ``policy`` or of the rollout policy).
    With ``frames`` given, ``env.render(0)`` of copy 0 is appended at the start and after every
    step while its episode runs (as :func:`smarl.runner.evaluate` does)."""
    n_roles, k_steps = env.spec.n_roles, policy.interval
    obs = env.reset(seed=seed)
    returns = torch.zeros(env.num_envs, n_roles)
    alive = torch.ones(env.num_envs, dtype=torch.bool)
    terminated = torch.zeros(env.num_envs, dtype=torch.bool)
    length = torch.zeros(env.num_envs)
    if frames is not None:
        frames.append(env.render(0))
    data_obs: list[list[Tensor]] = [[] for _ in range(n_roles)]
    data_gains: list[list[Tensor]] = [[] for _ in range(n_roles)]
    for t0 in range(0, env.spec.episode_length, k_steps):
        decisions = policy.decide(obs)
        if labeller is not None:
            labels = labeller.label(env.state_dict(), obs, t0, None if follow_labels else decisions)
            for k, gains in enumerate(labels):
                data_obs[k].append(obs[k][alive])
                data_gains[k].append(gains[alive])
            if follow_labels:  # where a label keeps the base, the step below decides
                base = labeller.base(obs)
                decisions = [pick(g, policy.margin, b) for g, b in zip(labels, base, strict=True)]
        for _ in range(k_steps):
            step = env.step(policy.act(obs, decisions))
            decisions = follow_vehicles(decisions, step.next_role)
            returns += step.reward * alive[:, None]
            length += alive
            terminated |= alive & step.done & ~step.truncated
            alive &= ~step.done
            obs = step.obs
            if frames is not None and bool(alive[0]):
                frames.append(env.render(0))
        if not alive.any():
            break
    info = env.evaluation_info()
    std = returns.std(0) if env.num_envs > 1 else torch.zeros(n_roles)
    result = EpisodeResult(
        [float(x) for x in returns.mean(0)],
        float(terminated.float().mean()),
        info,
        return_std=[float(x) for x in std],
        length=float(length.mean()),
    )
    if labeller is not None:
        result.obs = [torch.cat(o) for o in data_obs]
        result.gains = [torch.cat(g) for g in data_gains]
    return result


def fit_head(
    head: nn.Module, obs: Tensor, gains: Tensor, cfg: ImproveConfig, generator: torch.Generator
) -> dict[str, float]:
    """Regress all C gains (clipped) by MSE, each member of a :class:`MeanHead` on its own
    batches; returns the final batch loss (members' mean), the agreement with the labels' own
    picks and the regret (label gain of the label's pick minus of the fit's)."""
    target = gains.clamp(-cfg.gain_clip, cfg.gain_clip)
    members = head.members if isinstance(head, MeanHead) else [head]
    losses = []
    for member in members:
        opt = torch.optim.Adam(member.parameters(), lr=cfg.lr)
        loss = torch.zeros(())
        for _ in range(cfg.fit_steps):
            idx = torch.randint(len(obs), (cfg.batch_size,), generator=generator)
            loss = (member(obs[idx]) - target[idx]).pow(2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
        losses.append(loss.detach())
    loss = torch.stack(losses).mean()
    with torch.no_grad():
        labels, mine = pick(gains, cfg.margin), pick(head(obs), cfg.margin)
        column = lambda d: (d % gains.shape[1])[:, None]  # noqa: E731 (BASE -> the last column)
        regret = gains.gather(1, column(labels)) - gains.gather(1, column(mine))
    return {
        "loss": loss.item(),
        "agreement": float((labels == mine).float().mean()),
        "regret": float(regret.mean()),
    }


def load_run(
    path: str | Path, copies: int, env_overrides: Sequence[str] = ()
) -> tuple[Any, BatchedEnv, Algorithm, Path]:
    """A run's saved config (with ``env.KEY=VALUE`` overrides), an env of ``copies`` copies,
    its algorithm loaded, the run folder."""
    from smarl.config import typed_config
    from smarl.evaluate import find_checkpoint, load_policies, with_env_overrides
    from smarl.runner import make_algo, make_env

    checkpoint, state = find_checkpoint(path)
    cfg = typed_config(with_env_overrides(state["config"], env_overrides))
    env = make_env(cfg, copies)
    algo = make_algo(cfg, env)
    load_policies(algo, state["algo"], env_overrides)
    run_dir = checkpoint.parent.parent if checkpoint.is_file() else checkpoint
    return cfg, env, algo, run_dir


def greedy_choice_policy(
    algo: Algorithm, spec: EnvSpec, cfg: ImproveConfig
) -> tuple[ChoicePolicy, list[int]]:
    """A :class:`ChoicePolicy` without learners over ``algo``'s greedy actors, and the number
    of choices per role (the constant actions of ``cfg.levels`` and the base)."""
    grids = [action_grid(d, cfg.levels) for d in spec.act_dims]
    actor = lambda obs: algo.act(obs, explore=False)  # noqa: E731
    policy = ChoicePolicy(actor, grids, cfg.decision_interval, cfg.margin)
    return policy, [g.shape[0] + 1 for g in grids]


def is_improved(path: str | Path) -> bool:
    """Whether ``path`` is a folder that ``smarl-improve`` wrote (``<run>/<out>``) with at
    least one finished step."""
    path = Path(path)
    return (path / "step_1.pt").is_file() and (path / "rounds.csv").is_file()


def load_improved(
    folder: str | Path, copies: int, env_overrides: Sequence[str] = ()
) -> tuple[Any, BatchedEnv, ChoicePolicy, ImproveConfig]:
    """The improved policy in ``folder`` (``<run>/<out>``, written by :func:`improve`): the
    learners of every finished step (``step_<s>.pt``) stacked over the run's greedy actors,
    deciding as in the fits' evaluations. Returns the run's config, an env of ``copies``
    copies, the policy and the improvement's settings."""
    folder = Path(folder)
    if not is_improved(folder):
        raise ConfigError(f"{folder} holds no finished step of smarl-improve (step_1.pt)")
    summary = folder / "summary.json"
    saved = (
        json.loads(summary.read_text())["config"]
        if summary.is_file()
        else torch.load(folder / "progress.pt", weights_only=False)["config"]
    )
    known = {f.name for f in fields(ImproveConfig)}
    cfg = ImproveConfig(**{k: v for k, v in saved.items() if k in known})
    run_cfg, env, algo, _ = load_run(folder.parent, copies, env_overrides)
    policy, n_choices = greedy_choice_policy(algo, env.spec, cfg)
    step = 1
    while (folder / f"step_{step}.pt").is_file():
        states = torch.load(folder / f"step_{step}.pt", weights_only=False)
        # runs saved before `head` was a setting hold MLP heads: the state's keys say which
        head = "entities" if any("encoder." in key for key in states[0]) else "mlp"
        heads = learner_heads(env.spec, n_choices, replace(cfg, head=head), states)
        policy.steps.append(heads)
        step += 1
    return run_cfg, env, policy, cfg


def improve(run: str | Path, cfg: ImproveConfig, log: Callable[[str], None] = print) -> dict:
    """Run :class:`ImproveConfig`'s policy iteration over ``run``'s actors (module doc);
    resumes from ``<run>/<out>/progress.pt``. Returns the summary written to summary.json."""
    torch.manual_seed(cfg.seed)
    from smarl.runner import make_env

    run_cfg, env, algo, run_dir = load_run(run, cfg.at_step("copies", 0))
    _require_state_copy(env)
    spec = env.spec
    out = run_dir / cfg.out
    out.mkdir(parents=True, exist_ok=True)
    policy, n_choices = greedy_choice_policy(algo, spec, cfg)
    learner_heads(spec, n_choices, cfg)  # a head this env cannot take fails here, not later
    generator = torch.Generator().manual_seed(cfg.seed)
    progress_path = out / "progress.pt"
    progress: dict[str, Any] = {"config": asdict(cfg), "done_steps": [], "step": 0, "round": -1}
    if progress_path.exists():
        progress = torch.load(progress_path, weights_only=False)
        # a key added to ImproveConfig after the run was saved resumes at its default
        if asdict(ImproveConfig()) | progress["config"] != asdict(cfg):
            raise ConfigError(f"{out} holds a run with other settings; use out=...")
        progress["config"] = asdict(cfg)
        generator.set_state(progress["generator"])
        log(f"resuming {out}: step {progress['step']}, after round {progress['round']}")
    rows_log = RoundsLog(out, len(progress.get("rows", [])))
    for saved in progress["done_steps"]:
        policy.steps.append(learner_heads(spec, n_choices, cfg, saved))

    def evaluate(tag: str, env: BatchedEnv, first_seed: int = 10_000) -> dict[str, Any]:
        results = [run_episode(env, policy, first_seed + e) for e in range(cfg.eval_episodes)]
        returns = [sum(r.returns[k] for r in results) / len(results) for k in range(spec.n_roles)]
        info = {"terminated": sum(r.terminated for r in results) / len(results)}
        info |= {
            key: sum(float(r.info[key]) for r in results) / len(results)
            for key in results[0].info
            if isinstance(results[0].info[key], int | float)
        }
        text = ", ".join(f"{n}={x:.1f}" for n, x in zip(spec.names, returns, strict=True))
        log(f"{tag}: {text} {json.dumps(info)}")
        return {"returns": returns, "info": info}

    if progress["step"] == 0 and progress["round"] == -1 and not progress["done_steps"]:
        base = evaluate("base (the run's greedy actors)", env)
        progress["base"] = base
        progress["rows"] = [_row(spec.names, {"step": 0, "round": -1, "labels": 0}, base)]
        rows_log.write(progress["rows"])
    for step in range(len(progress["done_steps"]), cfg.steps):
        if env.num_envs != cfg.at_step("copies", step):
            env = make_env(run_cfg, cfg.at_step("copies", step))
        depth = len(policy.steps)
        labeller = RolloutLabeller(env, lambda n: make_env(run_cfg, n), policy, depth, cfg)
        heads = learner_heads(spec, n_choices, cfg, progress.get("heads"), step)
        policy.steps.append(heads)
        data = progress.get("data") or {
            "obs": [None] * spec.n_roles,
            "gains": [None] * spec.n_roles,
        }
        for rnd in range(progress["round"] + 1, cfg.at_step("rounds", step) + 1):
            # round 0: the rollout policy drives (its states); later: the learners alone.
            started = time.perf_counter()
            episode = run_episode(
                env,
                policy,
                seed=cfg.seed * 1000 + 100 * step + rnd,
                labeller=labeller,
                follow_labels=rnd == 0,
            )
            for k in range(spec.n_roles):
                for key, new in (("obs", episode.obs[k]), ("gains", episode.gains[k])):
                    old = data[key][k]
                    data[key][k] = new if old is None else torch.cat([old, new])
            drove = ", ".join(
                f"{n}={x:.1f}" for n, x in zip(spec.names, episode.returns, strict=True)
            )
            who = "the rollout labels" if rnd == 0 else "the learners"
            log(
                f"step {step + 1} round {rnd}, {who} drove: {drove}, "
                f"terminated {episode.terminated:.2f}"
            )
            fits = [
                fit_head(heads[k], data["obs"][k], data["gains"][k], cfg, generator)
                for k in range(spec.n_roles)
            ]
            result = evaluate(f"step {step + 1} fit {rnd}", env)
            row = {"step": step + 1, "round": rnd, "labels": len(data["obs"][0])}
            row["seconds"] = round(time.perf_counter() - started, 1)  # labels, fits, evaluation
            row.update({f"drove_{n}": x for n, x in zip(spec.names, episode.returns, strict=True)})
            row["drove_terminated"] = episode.terminated
            row.update({f"drove_{key}": value for key, value in episode.info.items()})
            for name, fit in zip(spec.names, fits, strict=True):
                row.update({f"{key}_{name}": value for key, value in fit.items()})
            progress["rows"].append(_row(spec.names, row, result))
            rows_log.write(progress["rows"])
            score = sum(result["returns"]) / spec.n_roles
            if cfg.select == "best" and score > progress.get("best", {}).get("score", -math.inf):
                states = [{k: v.clone() for k, v in h.state_dict().items()} for h in heads]
                progress["best"] = {"score": score, "round": rnd, "heads": states}
            progress.update(
                step=step,
                round=rnd,
                data=data,
                heads=[h.state_dict() for h in heads],
                last=result,
                generator=generator.get_state(),
            )
            torch.save(progress, progress_path)
        if cfg.select == "best":
            best = progress.pop("best")
            for head, state in zip(heads, best["heads"], strict=True):
                head.load_state_dict(state)
            test = evaluate(
                f"step {step + 1} fit {best['round']}, the best, on test seeds", env, 20_000
            )
            row = {"step": step + 1, "round": "test", "labels": len(data["obs"][0])}
            row["selected_round"] = best["round"]
            progress["rows"].append(_row(spec.names, row, test))
            rows_log.write(progress["rows"])
            progress["last"] = test
        torch.save([h.state_dict() for h in heads], out / f"step_{step + 1}.pt")
        torch.save(data, out / f"labels_{step + 1}.pt")  # for offline probes of the fits
        progress["done_steps"].append([h.state_dict() for h in heads])
        progress.update(
            step=step + 1, round=-1, data=None, heads=None, generator=generator.get_state()
        )
        torch.save(progress, progress_path)
    summary = {
        "config": asdict(cfg),
        "roles": list(spec.names),
        "base": progress.get("base"),
        "improved": progress.get("last"),
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    rows_log.close()
    return summary


def learner_heads(
    spec: EnvSpec, n_choices: Sequence[int], cfg: ImproveConfig, saved: Any = None, step: int = 0
) -> list[nn.Module]:
    """One learner per role (``cfg.head``, ``cfg.hidden``; a :class:`MeanHead` of step
    ``step``'s ``cfg.ensemble`` of them if more than one), or loaded from ``saved``, each state
    with its own number of members (a step fitted with other settings, e.g. a redone step's)."""
    if cfg.head == "entities" and spec.entity_block is None:
        raise ConfigError(
            "head=entities needs an env whose observation has an entity block "
            "(EnvSpec.entity_block, e.g. the highway's); this env's has none: use head=mlp"
        )
    block = spec.entity_block if cfg.head == "entities" else None
    members = [cfg.at_step("ensemble", step)] * spec.n_roles
    if saved is not None:
        members = [_members(state) for state in saved]
    heads = []
    for o, c, m in zip(spec.obs_dims, n_choices, members, strict=True):
        learners = [choice_head(o, c, cfg.hidden, block) for _ in range(m)]
        heads.append(learners[0] if m == 1 else MeanHead(learners))
    for head, state in zip(heads, saved or [], strict=False):  # saved: None or one per role
        head.load_state_dict(state)
    return heads


def _members(state: dict[str, Tensor]) -> int:
    """How many heads a saved learner's state holds (a :class:`MeanHead`'s ``members.<i>.``)."""
    indices = {int(key.split(".")[1]) for key in state if key.startswith("members.")}
    return len(indices) or 1


def _row(names: Sequence[str], row: dict, result: dict) -> dict:
    row = dict(row)
    row.update({f"return_{n}": x for n, x in zip(names, result["returns"], strict=True)})
    row.update(result["info"])
    return row


class RoundsLog:
    """``rounds.csv`` (all rows so far; the base row lacks the fits' columns, left empty) and
    TensorBoard scalars in ``<out>/tb``: each row's numbers as ``improve/<column>`` against the
    row's index (0: the base, then one per fit). A resumed run drops the events that a killed
    process wrote after its last saved row."""

    def __init__(self, out: Path, saved_rows: int) -> None:
        from torch.utils.tensorboard import SummaryWriter

        self.path, self.logged = out / "rounds.csv", saved_rows
        self.writer = SummaryWriter(log_dir=str(out / "tb"), purge_step=saved_rows)

    def write(self, rows: list[dict]) -> None:
        columns = list(dict.fromkeys(key for row in rows for key in row))
        with self.path.open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=columns)
            writer.writeheader()
            writer.writerows(rows)
        for index in range(self.logged, len(rows)):
            for key, value in rows[index].items():
                number = isinstance(value, int | float) and not isinstance(value, bool)
                if number and key not in ("step", "round", "selected_round"):
                    self.writer.add_scalar(f"improve/{key}", value, index)
        self.logged = len(rows)
        self.writer.flush()

    def close(self) -> None:
        self.writer.close()


def improve_config(values: Mapping[str, Any]) -> ImproveConfig:
    """:class:`ImproveConfig` from a config node (``smarl-run ... improve=rollout``, whose keys
    ``improve.KEY=VALUE`` change): an unknown key or a value of the wrong type fails in one
    line that names it."""
    types = {f.name: str(f.type) for f in fields(ImproveConfig)}
    integer = lambda v: isinstance(v, int) and not isinstance(v, bool)  # noqa: E731
    checks: dict[str, tuple[Callable[[Any], bool], str]] = {
        "int": (integer, "an integer"),
        "float": (lambda v: integer(v) or isinstance(v, float), "a number"),
        "str": (lambda v: isinstance(v, str), "a string"),
        "list[int]": (lambda v: isinstance(v, list) and all(map(integer, v)), "a list of integers"),
        "int | list[int]": (
            lambda v: integer(v) or (isinstance(v, list) and all(map(integer, v))),
            "an integer, or a list of one per step",
        ),
    }
    for key, value in values.items():
        if key not in types:
            raise ConfigError(f"improve.{key} is not a setting; keys: {', '.join(types)}")
        valid, what = checks[types[key]]
        if not valid(value):
            raise ConfigError(f"improve.{key} takes {what}, got {value!r}")
    return ImproveConfig(**values)


def improve_schema() -> type:
    """:class:`ImproveConfig` as the Hydra schema of ``conf/improve/`` (a misspelt key or a
    wrong type fails at composition): its fields, with the per-step keys (one value or a
    list, which OmegaConf cannot type) as ``Any``, checked by :func:`improve_config`."""
    hints = get_type_hints(ImproveConfig)
    defaults = asdict(ImproveConfig())
    return make_dataclass(
        "ImproveSchema",
        [
            (
                name,
                Any if name in PER_STEP else hints[name],
                field(default_factory=lambda v=defaults[name]: copy.deepcopy(v)),
            )
            for name in defaults
        ],
    )


def check_improvable(values: Mapping[str, Any], env: BatchedEnv) -> ImproveConfig:
    """What a run with ``improve=`` checks before it trains: the settings, and that its env
    can copy its state (and, for ``head=entities``, has an entity block)."""
    cfg = improve_config(values)
    _require_state_copy(env)
    learner_heads(env.spec, [cfg.levels**d + 1 for d in env.spec.act_dims], cfg)
    return cfg


def parse_args(argv: Sequence[str]) -> tuple[str, ImproveConfig]:
    if not argv or argv[0].startswith("-") or "=" in argv[0]:
        raise ConfigError(USAGE)
    types = {f.name: f for f in fields(ImproveConfig)}
    values: dict[str, Any] = {}
    for arg in argv[1:]:
        key, sep, value = arg.partition("=")
        if not sep or key not in types:
            raise ConfigError(f"unknown argument {arg!r}; keys: {', '.join(types)}")
        kind = types[key].type
        if key == "hidden" or (key in PER_STEP and ("," in value or "[" in value)):
            try:
                values[key] = [int(v) for v in value.strip("[]").split(",") if v]
            except ValueError:
                raise ConfigError(f"{key} takes integers, got {value!r}") from None
        else:
            cast, what = {
                "int": (int, "an integer"),
                "int | list[int]": (int, "an integer, or one per step (6,12)"),
                "float": (float, "a number"),
                "str": (str, "a string"),
            }[str(kind)]
            try:
                values[key] = cast(value)
            except ValueError:
                raise ConfigError(f"{key} takes {what}, got {value!r}") from None
    return argv[0], ImproveConfig(**values)


def main(argv: Sequence[str] | None = None) -> None:
    try:
        run, cfg = parse_args(sys.argv[1:] if argv is None else list(argv))
        improve(run, cfg, log=lambda line: print(line, flush=True))
    except ConfigError as error:
        raise SystemExit(f"smarl-improve: error: {error}") from None
