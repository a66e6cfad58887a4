"""The batched environment interface every smarl environment implements.

One environment object simulates ``B = num_envs`` independent copies of a task with torch
tensors. Everything an algorithm sees is indexed by **role** (SPEC 1):

* With a *fixed hierarchy* (market, predator_prey, keep_away) role ``k`` is simply agent ``k``.
* With a *position-based hierarchy* (highway) the env decides, every step and in every copy,
  which physical agent holds which role (role 0 = the leader). Policies, critics and replay
  storage are indexed by role, so ``|policies| = number of roles``.

The contract of :meth:`BatchedEnv.step`, for the transition ``(o_t, a_t, r_t, o_t+1)``:

* ``actions[k]`` is the action of the agent holding role ``k`` at time ``t``.
* ``reward[:, k]`` and ``next_obs[k]`` belong to **that same physical agent** (roles at ``t``),
  even if an overtake makes it hold another role at ``t+1``. ``next_obs`` is the observation
  *before* any auto-reset, i.e. the true ``o_t+1`` to store.
* ``next_role[:, k]`` is the role that this agent holds at ``t+1`` (``None`` for fixed
  hierarchies, meaning the identity). The critic target uses it to put ``o_t+1`` into role order
  at ``t+1`` before computing the next actions.
* ``obs[k]`` is what role ``k`` acts on next: equal to ``next_obs`` reordered by the roles at
  ``t+1``, except in copies that finished, which were reset automatically and show their first
  observation of the new episode.
* ``terminated`` means "no bootstrapping" (crash, one-shot game). It is either ``[B]`` (every
  role of the copy) or ``[B, n_roles]`` (per role, in the role order of ``t``: e.g. the vehicle
  that crashed, while the others' episode is merely cut short and still bootstraps).
  ``truncated`` ``[B]`` ends the copy at the time limit; the critic still bootstraps from
  ``next_obs``. A copy is reset when it is truncated or any of its roles terminated.

Levels: ``spec.levels[k]`` is the hierarchy level of role ``k`` (0 = top). Because roles carry
the levels, levels may change per step and per copy for the *agents* while the algorithms only
ever see a fixed role structure.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any

import torch
from torch import Tensor


@dataclass(frozen=True)
class EnvSpec:
    """Static description of a batched environment, in role order.

    Attributes:
        obs_dims: observation size per role.
        act_dims: action size per role; actions live in ``[-1, 1]^d``.
        levels: hierarchy level per role (0 = top); the algorithm decides whether to use it.
        episode_length: steps per episode (the time limit).
        teams: team id per role (M3DDPG's opponents vs teammates); default: every role alone.
        role_based: ``True`` if agents change roles during an episode (position-based hierarchy);
            then all roles must have equal observation and action sizes.
        names: readable name per role, used in logs (``leader``, ``follower_1``, ...).
        reward_bounds: ``(lowest, highest)`` reward any role can get in one step, if the env
            knows them (``algo.critic.bound_bootstrap`` derives value bounds from them);
            None = unknown.
        entity_block: ``(offset, count, width)`` if every role's observation holds ``count``
            entities of ``width`` features each from ``offset`` on, in the same layout (the
            highway's seen vehicles), so that a network may share one encoder across them
            (``smarl-improve head=entities``); None = no such block.
    """

    obs_dims: tuple[int, ...]
    act_dims: tuple[int, ...]
    levels: tuple[int, ...]
    episode_length: int
    teams: tuple[int, ...] = ()
    role_based: bool = False
    names: tuple[str, ...] = ()
    reward_bounds: tuple[float, float] | None = None
    entity_block: tuple[int, int, int] | None = None

    def __post_init__(self) -> None:
        n = len(self.obs_dims)
        if len(self.act_dims) != n or len(self.levels) != n:
            raise ValueError(
                f"EnvSpec: obs_dims ({len(self.obs_dims)}), act_dims ({len(self.act_dims)}) and "
                f"levels ({len(self.levels)}) must have one entry per role"
            )
        if not self.teams:
            object.__setattr__(self, "teams", tuple(range(n)))
        if not self.names:
            object.__setattr__(self, "names", tuple(f"agent_{k}" for k in range(n)))
        if len(self.teams) != n or len(self.names) != n:
            raise ValueError("EnvSpec: teams and names need one entry per role")
        if self.role_based and (len(set(self.obs_dims)) > 1 or len(set(self.act_dims)) > 1):
            raise ValueError("EnvSpec: a role-based env needs equal obs/act sizes for all roles")
        if self.entity_block is not None:
            offset, count, width = self.entity_block
            if offset < 0 or count < 1 or width < 1 or offset + count * width > min(self.obs_dims):
                raise ValueError(
                    f"EnvSpec: entity_block {self.entity_block} does not fit in every role's "
                    f"observation (obs_dims {self.obs_dims})"
                )

    @property
    def n_roles(self) -> int:
        return len(self.obs_dims)


@dataclass
class Step:
    """What :meth:`BatchedEnv.step` returns; see the module docstring for the contract.

    Shapes: ``obs[k]``/``next_obs[k]``: ``[B, obs_dims[k]]``; ``reward``: ``[B, n_roles]``;
    ``terminated``: ``[B]`` or ``[B, n_roles]`` bool; ``truncated``: ``[B]`` bool;
    ``next_role``: ``[B, n_roles]`` long or ``None``.
    """

    obs: list[Tensor]
    next_obs: list[Tensor]
    reward: Tensor
    terminated: Tensor
    truncated: Tensor
    next_role: Tensor | None = None
    info: dict[str, Any] = field(default_factory=dict)
    # [B] where the episode ended, given only where that differs from "a role terminated or
    # the time limit" (BatchedEnv.ghost_crashes: a role's crash ends no one else's episode)
    ended: Tensor | None = None

    @property
    def done(self) -> Tensor:
        """``[B]``: copies whose episode ended at this step (and were reset)."""
        if self.ended is not None:
            return self.ended
        terminated = self.terminated.any(dim=1) if self.terminated.dim() == 2 else self.terminated
        return terminated | self.truncated

    def terminated_per_role(self) -> Tensor:
        """``[B, n_roles]``: which roles do not bootstrap from ``next_obs``."""
        if self.terminated.dim() == 2:
            return self.terminated
        return self.terminated.unsqueeze(1).expand(-1, self.reward.shape[1])


class BatchedEnv(ABC):
    """``num_envs`` independent copies of one task, simulated together with torch tensors.

    Subclasses set :attr:`spec` in ``__init__`` and implement :meth:`reset` and :meth:`step`.
    Randomness comes only from :attr:`generator` (seeded by :meth:`reset`), so a seed fixes
    every episode. Finished copies reset themselves inside :meth:`step`.
    """

    spec: EnvSpec

    def __init__(self, num_envs: int, device: str | torch.device = "cpu") -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self.num_envs = num_envs
        self.device = torch.device(device)
        self.generator = torch.Generator(device=self.device)

    def seed(self, seed: int) -> None:
        self.generator.manual_seed(int(seed))

    @abstractmethod
    def reset(self, seed: int | None = None) -> list[Tensor]:
        """Reset every copy; returns the observation per role, each ``[B, obs_dims[k]]``."""

    @abstractmethod
    def step(self, actions: list[Tensor]) -> Step:
        """Advance every copy by one step; ``actions[k]`` is ``[B, act_dims[k]]`` in [-1, 1]."""

    def evaluation_info(self) -> dict[str, Any]:
        """What the env reports about the latest (greedy) episode, for ``summary.json``."""
        return {}

    def render(self, index: int = 0) -> Any:
        """An RGB array ``[H, W, 3]`` (uint8) of copy ``index``, where the env supports it."""
        raise NotImplementedError(f"{type(self).__name__} does not render")

    def check_actions(self, actions: list[Tensor]) -> None:
        """Raise a clear error if ``actions`` does not match :attr:`spec` (used by ``step``)."""
        if len(actions) != self.spec.n_roles:
            raise ValueError(
                f"{type(self).__name__}.step: expected {self.spec.n_roles} action tensors "
                f"(one per role), got {len(actions)}"
            )
        for k, (a, d) in enumerate(zip(actions, self.spec.act_dims, strict=True)):
            if a.shape != (self.num_envs, d):
                raise ValueError(
                    f"{type(self).__name__}.step: action of role {k} has shape "
                    f"{tuple(a.shape)}, expected ({self.num_envs}, {d})"
                )

    # state_dict / load_state_dict let checkpoints capture the env exactly (RNG + state).
    def state_dict(self) -> dict[str, Any]:
        return {"generator": self.generator.get_state()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.generator.set_state(state["generator"])

    # Branch rollouts (smarl.improve) run several continuations of one state side by side: an
    # env of tiles x B copies, tile-major (copy c * B + b is copy b's c-th continuation).
    random_tiles: int = 1
    """With ``random_tiles = C`` every random draw is made for ``num_envs // C`` copies and
    repeated C times, so at every draw the C continuations of a copy receive the same numbers
    (common random numbers). An env draws when any copy needs to (a spawn), so a tile's
    numbers equal those of an env of ``num_envs // C`` copies only while both draw at the same
    steps. Envs that support it implement :meth:`tile_state`."""

    supports_ghost_crashes: bool = False
    ghost_crashes: bool = False
    """Branch rollouts only (``smarl-improve``'s ``other_crash=ghost``): a crash ends no one's
    episode but the crashing vehicle's. Its role is ``terminated`` at that step; from then on
    the vehicle stands where it crashed as a ghost that collides with nothing (the others still
    see it), and the copy's episode ends once every learning vehicle has crashed (or at the
    time limit). So a role's return over a window counts its own later crash where another
    role crashed first. Envs that implement it set ``supports_ghost_crashes``; a
    :meth:`load_state_dict` clears the ghosts."""

    def tile_state(self, state: dict[str, Any], tiles: int) -> dict[str, Any]:
        """``state`` (a :meth:`state_dict` of B copies) repeated ``tiles`` times, tile-major,
        for an env of ``tiles * B`` copies with ``random_tiles = tiles``."""
        raise NotImplementedError(f"{type(self).__name__} cannot tile its state")
