"""Exploration for the deterministic actors (SPEC 2, 6).

Two strategies, selected by ``algo.exploration``:

* ``gaussian`` (:class:`GaussianActionNoise`): ``a + N(0, sigma_t^2)`` on the action, ``sigma_t``
  annealed linearly.
* ``param_noise`` (:class:`AdaptiveParameterNoise`): adaptive parameter-space noise (thesis
  sec. 5.2, "adaptive parameter noise (sigma 0.2)"; Plappert et al. 2018, "Parameter Space
  Noise for Exploration", sec. 3): the actor acts with perturbed weights ``theta + sigma xi``,
  ``xi ~ N(0, I)``, and ``sigma`` is adapted so that the action-space distance between the
  perturbed and the unperturbed policy tracks a target ``delta``.

Both implement :class:`Exploration`: ``begin_step()`` once per exploring rollout step (one step of
every env copy), then ``action(role, actor, policy_input)`` per role, level by level, so that the
perturbed actor of role ``i`` stands in for actor ``i`` inside :meth:`Hierarchy.cascade` (SMARL's
followers then see their leaders' *executed*, perturbed actions, SPEC 3.1).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import torch
from torch import Tensor, nn
from torch.func import functional_call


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
        self, std: float, std_final: float, anneal_steps: int, generator: torch.Generator
    ) -> None:
        self.std, self.std_final = float(std), float(std_final)
        self.anneal_steps = max(int(anneal_steps), 1)
        self.generator = generator
        self.env_steps = 0

    @property
    def sigma(self) -> float:
        frac = min(self.env_steps / self.anneal_steps, 1.0)
        return self.std + (self.std_final - self.std) * frac

    def __call__(self, action: Tensor) -> Tensor:
        noise = torch.randn(
            action.shape, device=action.device, dtype=action.dtype, generator=self.generator
        )
        return (action + self.sigma * noise).clamp(-1.0, 1.0)

    def action(self, role: int, actor: nn.Module, policy_input: Tensor) -> Tensor:
        return self(actor(policy_input))

    def state_dict(self) -> dict[str, Any]:
        return {"generator": self.generator.get_state(), "env_steps": self.env_steps}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.generator.set_state(state["generator"])
        self.env_steps = int(state["env_steps"])


def action_distance(perturbed: Tensor, clean: Tensor) -> Tensor:
    """Plappert et al. (2018), sec. 3 (DDPG): ``d = sqrt(mean_{s, k} (mu~(s)_k - mu(s)_k)^2)``,
    the RMS difference over the states of the batch and the action dimensions."""
    return (perturbed - clean).pow(2).mean().sqrt()


class AdaptiveParameterNoise(Exploration):
    """Adaptive parameter-space noise, one perturbation and one ``sigma`` per actor (role).

    * **Perturbation**: role ``i`` acts with ``theta_i + sigma_i xi_i``, ``xi_i ~ N(0, I)`` over
      every weight and bias of its actor (no layer norm here, so nothing is excluded). The
      offset is added to the actor's *current* weights at every step, so the exploring policy
      follows the learning one and the measured distance is due to the noise alone.
    * **Resampling**: a fresh ``xi`` every ``resample_interval`` exploring steps (the env's
      episode length by default: one perturbation per episode, as in Plappert et al.). One
      perturbation is shared by all ``B`` env copies, as in the paper's single environment.
    * **Adaptation** (Plappert et al., eq. in sec. 3): after every exploring step, with ``d`` the
      distance (:func:`action_distance`) between perturbed and unperturbed actions on the
      inputs just acted on, ``sigma <- sigma * alpha`` if ``d <= delta`` else ``sigma / alpha``.
      Multiplicative steps of ``alpha = 1.01`` keep ``d`` within about 1 % of ``delta`` once
      adapted; the distance is recorded per role in :attr:`last_distance`.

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
        self.actors = actors
        self.target_distance = float(target_distance)
        self.adaptation = float(adaptation)
        self.resample_interval = int(resample_interval)
        self.generator = generator
        device = next(actors.parameters()).device
        self.sigma = torch.full((len(actors),), float(initial_std), dtype=torch.float64)
        self.last_distance = torch.full((len(actors),), float("nan"), dtype=torch.float64)
        self.steps = 0  # exploring steps taken; a new xi is drawn when steps % interval == 0
        self.env_steps = 0
        self.xi: list[dict[str, Tensor]] = [
            {name: torch.zeros_like(p, device=device) for name, p in actor.named_parameters()}
            for actor in actors
        ]

    def resample(self) -> None:
        """Draw a fresh standard-normal direction ``xi_i`` for every actor."""
        for directions in self.xi:
            for name, xi in directions.items():
                directions[name] = torch.randn(
                    xi.shape, device=xi.device, dtype=xi.dtype, generator=self.generator
                )

    def begin_step(self) -> None:
        if self.steps % self.resample_interval == 0:
            self.resample()
        self.steps += 1

    def perturbed_parameters(self, role: int) -> dict[str, Tensor]:
        """``theta_i + sigma_i xi_i`` for the current weights of actor ``role``."""
        sigma = float(self.sigma[role])
        return {
            name: p.detach() + sigma * self.xi[role][name]
            for name, p in self.actors[role].named_parameters()
        }

    @torch.no_grad()
    def action(self, role: int, actor: nn.Module, policy_input: Tensor) -> Tensor:
        perturbed = functional_call(actor, self.perturbed_parameters(role), (policy_input,))
        distance = float(action_distance(perturbed, actor(policy_input)))
        self.adapt(role, distance)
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
            "xi": [{k: v.clone() for k, v in d.items()} for d in self.xi],
            "steps": self.steps,
            "env_steps": self.env_steps,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.generator.set_state(state["generator"])
        self.sigma = state["sigma"].clone()
        self.last_distance = state["last_distance"].clone()
        self.xi = [{k: v.clone() for k, v in d.items()} for d in state["xi"]]
        self.steps = int(state["steps"])
        self.env_steps = int(state["env_steps"])
