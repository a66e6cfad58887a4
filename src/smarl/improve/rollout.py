"""Rollout labels and episodes: every choice's gain by branches of the env's copied state
(:class:`RolloutLabeller`), and episodes driven by a choice policy (:func:`run_episode`)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import torch
from torch import Tensor

from smarl.config import ConfigError
from smarl.envs.base import BatchedEnv
from smarl.improve.config import ImproveConfig
from smarl.improve.policy import ChoicePolicy, follow_vehicles, pick


def require_state_copy(env: BatchedEnv) -> None:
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
        require_state_copy(env)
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
