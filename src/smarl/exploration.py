"""Exploration on actions: Gaussian noise with a linearly annealed standard deviation (SPEC 2)."""

from __future__ import annotations

from typing import Any

import torch
from torch import Tensor


class GaussianActionNoise:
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

    def state_dict(self) -> dict[str, Any]:
        return {"generator": self.generator.get_state(), "env_steps": self.env_steps}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.generator.set_state(state["generator"])
        self.env_steps = int(state["env_steps"])
