"""Exploration for the deterministic actors (SPEC 2, 6).

Three strategies, a config group of the algorithm (``algo/exploration=gaussian|ou|param_noise``;
each registered in :data:`smarl.registry.EXPLORATIONS` with its config dataclass, settings under
``algo.exploration.*``):

* ``gaussian`` (:class:`GaussianActionNoise`): ``a + N(0, sigma_t^2)`` on the action, ``sigma_t``
  annealed linearly.
* ``ou`` (:class:`OrnsteinUhlenbeckNoise`): temporally correlated action noise, same annealing;
* ``param_noise`` (:class:`AdaptiveParameterNoise`): adaptive parameter-space noise (thesis
  sec. 5.2, "adaptive parameter noise (sigma 0.2)"; Plappert et al. 2018, "Parameter Space
  Noise for Exploration", sec. 3): the actor acts with perturbed weights ``theta + sigma xi``,
  ``xi ~ N(0, I)``, and ``sigma`` is adapted so that the action-space distance between the
  perturbed and the unperturbed policy tracks a target ``delta``.

All three implement :class:`Exploration`: ``begin_step()`` once per exploring rollout step
(one step of every env copy), then ``action(role, actor, policy_input)`` per role, level by
level, so that the perturbed actor of role ``i`` stands in for actor ``i`` inside
:meth:`Hierarchy.cascade` (SMARL's followers then see their leaders' *executed*, perturbed
actions, SPEC 3.1).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import torch
from omegaconf import MISSING
from torch import Tensor, nn
from torch.func import functional_call, vmap

from smarl.config import ConfigError
from smarl.registry import EXPLORATIONS


@dataclass
class ExplorationConfig:
    """Fields every exploration strategy's config has."""

    name: str = MISSING


@dataclass
class GaussianConfig(ExplorationConfig):
    name: str = "gaussian"
    std: float = 0.3  # action noise std at the start of training ...
    std_final: float = 0.1  # ... annealed linearly to this ...
    anneal: float = 0.5  # ... over this fraction of total_steps
    # Room-scaled noise: std max(sigma_t (1 - |a|), room_floor) (none while sigma_t is 0), i.e.
    # the noise shrinks with the room left to the nearer bound, down to the floor; null =
    # sigma_t everywhere. Lets actions in the middle of the box explore widely while those
    # near a bound are not clipped more.
    # Without a floor an action that drifts to a bound stops exploring and stays there
    # (measured: a follower stuck at q = 1.2 of 10.8).
    # docs/market-hierarchies.md "Room-scaled exploration".
    room_floor: float | None = None


@dataclass
class OUConfig(GaussianConfig):
    name: str = "ou"
    theta: float = 0.15  # mean reversion per step: correlation over about 1 / theta steps


@dataclass
class ParamNoiseConfig(ExplorationConfig):
    """Adaptive parameter noise (thesis sec. 5.2; Plappert et al. 2018)."""

    name: str = "param_noise"
    std: float = 0.2  # initial sigma of the weight noise (the thesis's 0.2)
    target: float = 0.2  # target RMS action distance, perturbed vs unperturbed policy
    adapt: float = 1.01  # sigma is multiplied / divided by this after every exploring step
    interval: int = 0  # exploring steps between new perturbations; 0 = one per episode
    groups: int = 0  # independent perturbations over the env copies; 0 = one per copy


@dataclass
class ExplorationSetup:
    """What a strategy is built from besides its config (the algorithm provides it)."""

    actors: nn.ModuleList
    total_steps: int
    episode_length: int
    generator: torch.Generator
    noise_scale: Tensor | None  # algo.noise_scale, [act_dim] or None


def make_exploration(cfg: ExplorationConfig | None, setup: ExplorationSetup) -> Exploration:
    """The registered strategy ``cfg.name`` (Gaussian action noise with defaults if None);
    invalid settings are reported in one line as ``algo.exploration...`` errors."""
    cfg = GaussianConfig() if cfg is None else cfg
    try:
        return EXPLORATIONS.build(cfg.name, cfg, setup)
    except ValueError as err:
        raise ConfigError(f"algo.exploration ({cfg.name}): {err}") from None


class Exploration(ABC):
    """An exploration strategy driven by :meth:`smarl.algos.maddpg.MADDPG.act`."""

    env_steps: int = 0  # set by the algorithm's ``set_progress`` (annealing)

    def begin_step(self) -> None:
        """Called once before every exploring rollout step (all roles, all copies)."""
        return None

    @abstractmethod
    def action(self, role: int, actor: nn.Module, policy_input: Tensor) -> Tensor:
        """The exploratory action of ``role`` for ``policy_input`` ``[B, in]``, in [-1, 1]."""

    def diagnostics(self) -> dict[str, Tensor]:
        """Values to log with the update's metrics (per role where it applies)."""
        return {}

    @abstractmethod
    def state_dict(self) -> dict[str, Any]: ...

    @abstractmethod
    def load_state_dict(self, state: dict[str, Any]) -> None: ...


class GaussianActionNoise(Exploration):
    """``a + N(0, sigma_t^2)`` clipped to [-1, 1]; ``sigma_t`` goes linearly from ``std`` to
    ``std_final`` over ``anneal_steps`` environment steps, then stays there."""

    def __init__(
        self,
        std: float,
        std_final: float,
        anneal_steps: int,
        generator: torch.Generator,
        scale: Tensor | None = None,
        room_floor: float | None = None,
    ) -> None:
        self.std, self.std_final = float(std), float(std_final)
        if room_floor is not None and room_floor < 0:
            raise ValueError(f"room_floor must be >= 0 or null, got {room_floor}")
        self.room_floor = room_floor
        self.anneal_steps = max(int(anneal_steps), 1)
        self.generator = generator
        self.scale = scale  # [act_dim] factor per action dimension (algo.noise_scale) or None
        self.env_steps = 0

    @property
    def sigma(self) -> float:
        frac = min(self.env_steps / self.anneal_steps, 1.0)
        return self.std + (self.std_final - self.std) * frac

    def noise(self, like: Tensor) -> Tensor:
        """``sigma_t N(0, I)`` shaped like ``like``, times the per-dimension ``scale``."""
        noise = torch.randn(
            like.shape, device=like.device, dtype=like.dtype, generator=self.generator
        ).mul_(self.sigma)
        return noise if self.scale is None else noise.mul_(self.scale)

    def perturb(self, action: Tensor, noise: Tensor) -> Tensor:
        """``a + noise``, clipped to [-1, 1]; with ``room_floor`` the noise (drawn with std
        ``sigma_t``) is scaled to std ``max(sigma_t (1 - |a|), room_floor)``; zero noise stays
        zero."""
        if self.room_floor is not None and self.sigma > 0:
            room = (1.0 - action.abs()).clamp_min(self.room_floor / self.sigma)
            noise = noise * room
        return (action + noise).clamp(-1.0, 1.0)

    def __call__(self, action: Tensor) -> Tensor:
        return self.perturb(action, self.noise(action))

    def action(self, role: int, actor: nn.Module, policy_input: Tensor) -> Tensor:
        return self(actor(policy_input))

    def state_dict(self) -> dict[str, Any]:
        return {"generator": self.generator.get_state(), "env_steps": self.env_steps}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.generator.set_state(state["generator"])
        self.env_steps = int(state["env_steps"])


class OrnsteinUhlenbeckNoise(GaussianActionNoise):
    """Temporally correlated action noise (the original DDPG's, Lillicrap et al. 2016):
    ``x <- (1 - theta) x + sigma_t N(0, I)`` per role and env copy, ``a + x`` clipped to [-1, 1].

    Where actions are rates (the highway's acceleration and steering, SPEC 5.4), independent
    per-step noise averages out before it moves the integrated state; a correlated excursion
    lasts about ``1 / theta`` steps (stationary std ``sigma / sqrt(2 theta - theta^2)``), long
    enough to, e.g., take a car that brakes fully back to a positive acceleration.
    ``sigma_t`` is annealed as in :class:`GaussianActionNoise`. The state is kept per role
    slot and env copy and is not reset when an episode ends: a new episode starts with the
    last one's excursion, which decays within about ``1 / theta`` steps; where roles follow
    positions (the highway), the car that takes a role also takes its noise.
    """

    def __init__(
        self,
        std: float,
        std_final: float,
        anneal_steps: int,
        theta: float,
        generator: torch.Generator,
        scale: Tensor | None = None,
        room_floor: float | None = None,
    ) -> None:
        super().__init__(std, std_final, anneal_steps, generator, scale, room_floor)
        if not 0.0 < theta <= 1.0:
            raise ValueError(f"theta must be in (0, 1], got {theta}")
        self.theta = float(theta)
        self.states: dict[int, Tensor] = {}  # role -> [B, act_dim], created on first use

    def action(self, role: int, actor: nn.Module, policy_input: Tensor) -> Tensor:
        action = actor(policy_input)
        state = self.states.get(role)
        if state is None or state.shape != action.shape:
            state = torch.zeros_like(action)
        # a resumed run's states come from a CPU checkpoint (a no-op on the run's own device)
        state = state.to(action.device).mul(1.0 - self.theta).add_(self.noise(action))
        self.states[role] = state
        return self.perturb(action, state)

    def state_dict(self) -> dict[str, Any]:
        return {**super().state_dict(), "states": dict(self.states)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        super().load_state_dict(state)
        self.states = {int(k): v for k, v in state.get("states", {}).items()}


def action_distance(perturbed: Tensor, clean: Tensor) -> Tensor:
    """Plappert et al. (2018), sec. 3 (DDPG): ``d = sqrt(mean_{s, k} (mu~(s)_k - mu(s)_k)^2)``,
    the RMS difference over the states of the batch and the action dimensions."""
    return (perturbed - clean).pow(2).mean().sqrt()


class AdaptiveParameterNoise(Exploration):
    """Adaptive parameter-space noise: ``sigma`` per actor (role), a perturbation per env copy.

    * **Perturbation**: in group ``g`` of env copies, role ``i`` acts with
      ``theta_i + sigma_i xi_ig``, ``xi_ig ~ N(0, I)`` over every weight and bias of its actor (no
      layer norm here, so nothing is excluded). The offset is added to the actor's *current*
      weights at every step, so the exploring policy follows the learning one and the measured
      distance is due to the noise alone.
    * **Groups**: ``groups`` independent perturbations, the ``B`` copies split into that many
      contiguous blocks (0 = one per copy, the default). Plappert et al. perturb once per
      rollout worker; a batched env's copies are such workers. One perturbation shared by all
      copies would make every copy play the same action, so a step of ``B`` copies would add
      ``B`` identical transitions (on the one-step market: a few hundred distinct actions in a
      whole run). ``groups`` must divide ``B``; a few groups bound the memory (``groups`` copies
      of the actor's weights) for large networks and many copies.
    * **Resampling**: fresh ``xi`` every ``resample_interval`` exploring steps (the env's episode
      length by default, Plappert et al.'s one perturbation per episode). The periods count
      exploring steps only, so they line up with episodes only where every episode runs its
      full length and the uniform warm-up steps fill whole episodes; elsewhere (the highway's
      crashes, a warm-up of a fraction of an episode) a perturbation spans parts of two.
    * **Adaptation** (Plappert et al., sec. 3): after every exploring step, with ``d`` the
      distance (:func:`action_distance`) between perturbed and unperturbed actions on the inputs
      just acted on (all copies), ``sigma <- sigma * alpha`` if ``d <= delta`` else
      ``sigma / alpha``. The distance is recorded per role in :attr:`last_distance`.

    All randomness comes from ``generator`` (seeded from the run seed by the algorithm).
    """

    def __init__(
        self,
        actors: nn.ModuleList,
        initial_std: float,
        target_distance: float,
        adaptation: float,
        resample_interval: int,
        generator: torch.Generator,
        groups: int = 0,
    ) -> None:
        if initial_std <= 0 or target_distance <= 0:
            raise ValueError(
                f"parameter noise needs initial_std > 0 and target_distance > 0, got "
                f"{initial_std} and {target_distance}"
            )
        if adaptation <= 1.0:
            raise ValueError(f"parameter noise adaptation factor must be > 1, got {adaptation}")
        if resample_interval < 1:
            raise ValueError(
                f"parameter noise resample interval must be >= 1, got {resample_interval}"
            )
        if groups < 0:
            raise ValueError(
                f"parameter noise groups must be >= 0 (0 = one per copy), got {groups}"
            )
        self.actors = actors
        self.target_distance = float(target_distance)
        self.adaptation = float(adaptation)
        self.resample_interval = int(resample_interval)
        self.groups = int(groups)
        self.generator = generator
        self.sigma = torch.full((len(actors),), float(initial_std), dtype=torch.float64)
        self.last_distance = torch.full((len(actors),), float("nan"), dtype=torch.float64)
        self.steps = 0  # exploring steps taken
        self.env_steps = 0
        # xi[i][name]: [G, *param.shape]; drawn lazily (G follows the batch) and per period.
        self.xi: list[dict[str, Tensor] | None] = [None] * len(actors)
        self.xi_period = [-1] * len(actors)  # the resampling period each xi was drawn in

    @property
    def period(self) -> int:
        """The current resampling period (the last exploring step's)."""
        return (self.steps - 1) // self.resample_interval

    def begin_step(self) -> None:
        self.steps += 1

    def n_groups(self, batch: int) -> int:
        groups = self.groups or batch
        if batch % groups:
            raise ValueError(
                f"parameter noise: {groups} groups do not divide a batch of {batch} env copies"
            )
        return groups

    def directions(self, role: int, groups: int) -> dict[str, Tensor]:
        """``xi_i`` ``[G, *shape]`` per parameter, redrawn when a new period starts."""
        current = self.xi[role]
        first = None if current is None else next(iter(current.values()))
        if first is None or first.shape[0] != groups or self.xi_period[role] != self.period:
            current = {
                name: torch.randn(
                    (groups, *p.shape), device=p.device, dtype=p.dtype, generator=self.generator
                )
                for name, p in self.actors[role].named_parameters()
            }
            self.xi[role], self.xi_period[role] = current, self.period
        return current

    def perturbed_parameters(self, role: int, groups: int) -> dict[str, Tensor]:
        """``theta_i + sigma_i xi_ig`` for the current weights of actor ``role``: ``[G, ...]``."""
        sigma = float(self.sigma[role])
        xi = self.directions(role, groups)
        return {
            name: p.detach().unsqueeze(0) + sigma * xi[name]
            for name, p in self.actors[role].named_parameters()
        }

    @torch.no_grad()
    def action(self, role: int, actor: nn.Module, policy_input: Tensor) -> Tensor:
        batch = policy_input.shape[0]
        groups = self.n_groups(batch)
        params = self.perturbed_parameters(role, groups)
        blocks = policy_input.reshape(groups, batch // groups, *policy_input.shape[1:])
        perturbed = vmap(lambda prm, x: functional_call(actor, prm, (x,)))(params, blocks)
        perturbed = perturbed.reshape(batch, *perturbed.shape[2:])
        self.adapt(role, float(action_distance(perturbed, actor(policy_input))))
        return perturbed

    def adapt(self, role: int, distance: float) -> None:
        """Plappert et al.'s rule: grow ``sigma`` while the policies are closer than the target."""
        self.last_distance[role] = distance
        if distance <= self.target_distance:
            self.sigma[role] *= self.adaptation
        else:
            self.sigma[role] /= self.adaptation

    def diagnostics(self) -> dict[str, Tensor]:
        return {
            "param_noise_sigma": self.sigma.float(),
            "param_noise_distance": self.last_distance.float(),
        }

    def state_dict(self) -> dict[str, Any]:
        return {
            "generator": self.generator.get_state(),
            "sigma": self.sigma.clone(),
            "last_distance": self.last_distance.clone(),
            "xi": [None if d is None else {k: v.clone() for k, v in d.items()} for d in self.xi],
            "xi_period": list(self.xi_period),
            "steps": self.steps,
            "env_steps": self.env_steps,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.generator.set_state(state["generator"])
        self.sigma = state["sigma"].clone()
        self.last_distance = state["last_distance"].clone()
        # the checkpoint is read onto the CPU: the directions go back beside their actor's weights
        self.xi = [
            None if d is None else {k: v.to(next(actor.parameters()).device) for k, v in d.items()}
            for actor, d in zip(self.actors, state["xi"], strict=True)
        ]
        self.xi_period = [int(k) for k in state["xi_period"]]
        self.steps = int(state["steps"])
        self.env_steps = int(state["env_steps"])


# ---------------------------------------------------------------------- the registered strategies
def anneal_steps(cfg: GaussianConfig, setup: ExplorationSetup) -> int:
    return int(cfg.anneal * setup.total_steps)


@EXPLORATIONS.register("gaussian", config=GaussianConfig)
def gaussian(cfg: GaussianConfig, setup: ExplorationSetup) -> GaussianActionNoise:
    return GaussianActionNoise(
        cfg.std,
        cfg.std_final,
        anneal_steps(cfg, setup),
        setup.generator,
        setup.noise_scale,
        cfg.room_floor,
    )


@EXPLORATIONS.register("ou", config=OUConfig)
def ornstein_uhlenbeck(cfg: OUConfig, setup: ExplorationSetup) -> OrnsteinUhlenbeckNoise:
    return OrnsteinUhlenbeckNoise(
        cfg.std,
        cfg.std_final,
        anneal_steps(cfg, setup),
        cfg.theta,
        setup.generator,
        setup.noise_scale,
        cfg.room_floor,
    )


@EXPLORATIONS.register("param_noise", config=ParamNoiseConfig)
def parameter_noise(cfg: ParamNoiseConfig, setup: ExplorationSetup) -> AdaptiveParameterNoise:
    return AdaptiveParameterNoise(
        setup.actors,
        cfg.std,
        cfg.target,
        cfg.adapt,
        cfg.interval or setup.episode_length,
        setup.generator,
        cfg.groups,
    )
