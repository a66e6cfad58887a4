"""Running observation normalisation (SPEC 6: "observations normalised (running mean/std,
clipped to +-5)" *(author's code)*), and the critics' action standardisation
(:class:`ActionStandardizer`, ``algo.critic.action_norm_rate``).

Every observation feature of every role has its own running mean and variance; a network sees
``clip((o - mean) / sqrt(var + eps), -clip, clip)``. The statistics are updated only from the
training rollout (``Algorithm.observe``), never while evaluating, and are part of the
algorithm's ``state_dict`` so that a checkpoint acts exactly as the run did.

Per-role, per-feature statistics are the same thing as per-feature statistics of all roles'
observations side by side, so one :class:`RunningMeanStd` over the concatenation serves all
roles with one vectorised update.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch
from torch import Tensor

VAR_EPS = 1e-8  # added to the variance before the square root: a constant feature maps to 0


class RunningMeanStd:
    """Mean and (population) variance of a stream of ``[B, dim]`` batches, per feature.

    The batch update is Chan, Golub and LeVeque's parallel algorithm (1979): with the running
    ``(n_a, mean_a, M2_a)`` and a batch's ``(n_b, mean_b, M2_b)``, ``delta = mean_b - mean_a``,

        n    = n_a + n_b
        mean = mean_a + delta * n_b / n
        M2   = M2_a + M2_b + delta^2 * n_a * n_b / n,      var = M2 / n

    which avoids the cancellation of the naive ``E[x^2] - E[x]^2``. Statistics are kept in
    float64 so that millions of updates do not drift.
    """

    def __init__(self, dim: int, device: str | torch.device = "cpu") -> None:
        self.dim = int(dim)
        self.count = 0
        self.mean = torch.zeros(self.dim, dtype=torch.float64, device=device)
        self.var = torch.ones(self.dim, dtype=torch.float64, device=device)  # unused until n > 0

    def update(self, x: Tensor) -> None:
        if x.dim() != 2 or x.shape[1] != self.dim:
            raise ValueError(
                f"RunningMeanStd expects [B, {self.dim}] batches, got {tuple(x.shape)}"
            )
        n_b = x.shape[0]
        if n_b == 0:
            return
        x = x.detach().to(torch.float64)
        mean_b = x.mean(dim=0)
        m2_b = (x - mean_b).pow(2).sum(dim=0)
        n_a = self.count
        n = n_a + n_b
        delta = mean_b - self.mean
        m2 = self.var * n_a + m2_b + delta.pow(2) * (n_a * n_b / n)
        self.mean = self.mean + delta * (n_b / n)
        self.var = m2 / n
        self.count = n

    @property
    def std(self) -> Tensor:
        return torch.sqrt(self.var + VAR_EPS)

    def state_dict(self) -> dict[str, Any]:
        return {"count": self.count, "mean": self.mean.clone(), "var": self.var.clone()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if state["mean"].shape != self.mean.shape:
            raise ValueError(
                f"RunningMeanStd: saved statistics have {state['mean'].shape[0]} features, "
                f"this one has {self.dim}"
            )
        self.count = int(state["count"])
        self.mean = state["mean"].to(self.mean)
        self.var = state["var"].to(self.var)


class ObservationNormalizer:
    """Per-role running normalisation of observation lists ``[B, obs_dims[k]]``, clipped.

    Before the first update it is the identity (nothing is known yet; the runner observes the
    first rollout observations before anything acts on them, so in a run this never shows).
    """

    def __init__(
        self, obs_dims: Sequence[int], clip: float = 5.0, device: str | torch.device = "cpu"
    ) -> None:
        if clip <= 0:
            raise ValueError(f"observation normalisation clip must be > 0, got {clip}")
        self.obs_dims = [int(d) for d in obs_dims]
        self.clip = float(clip)
        self.stats = RunningMeanStd(sum(self.obs_dims), device)

    def update(self, obs: Sequence[Tensor]) -> None:
        """Add one batch of observations (one tensor per role) to the statistics."""
        self.stats.update(torch.cat(list(obs), dim=1))

    def __call__(self, obs: Sequence[Tensor]) -> list[Tensor]:
        """``clip((o - mean) / std, -clip, clip)`` per role and feature; the statistics are
        constants here (no gradient, no update)."""
        if self.stats.count == 0:
            return list(obs)
        x = torch.cat(list(obs), dim=1)
        # In float64, like the statistics: a float32 mean of a large feature (1e4) has a
        # rounding error (1e-3) that a small std would blow up.
        normalised = ((x.to(torch.float64) - self.stats.mean) / self.stats.std).clamp(
            -self.clip, self.clip
        )
        return list(normalised.to(x.dtype).split(self.obs_dims, dim=1))

    def state_dict(self) -> dict[str, Any]:
        return {"stats": self.stats.state_dict(), "clip": self.clip}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.stats.load_state_dict(state["stats"])
        self.clip = float(state["clip"])


class ActionStandardizer:
    """The critics' view of a joint action: ``(a - m) / s`` per action dimension, where ``m``
    and ``s^2`` are exponential moving averages (weight ``rate`` per update) of the mean and
    variance of the training batches' stored actions, i.e. of the replay buffer's.

    Why: a follower near a bound explores a spread of 0.1 around a point far from 0, so raw,
    its own action is a small, off-centre input whose effect on its reward the critic's
    regression fits last; standardised, it is as large as any other input
    (docs/market-hierarchies.md "Standardised critic actions"). Moving averages of the
    buffer's statistics follow the data as slowly as the buffer turns over. The first update
    takes the batch's statistics as they are; before it, the map is the identity.
    """

    def __init__(self, dim: int, rate: float, device: str | torch.device = "cpu") -> None:
        if not 0.0 < rate <= 1.0:
            raise ValueError(f"action standardisation rate must be in (0, 1], got {rate}")
        self.rate = float(rate)
        self.count = 0
        self.mean = torch.zeros(int(dim), device=device)
        self.var = torch.ones(int(dim), device=device)

    @torch.no_grad()
    def update(self, actions: Tensor) -> None:
        """Fold one batch ``[B, dim]`` of stored joint actions into the statistics."""
        if actions.dim() != 2 or actions.shape[1] != self.mean.shape[0]:
            raise ValueError(
                f"ActionStandardizer expects [B, {self.mean.shape[0]}] batches, got "
                f"{tuple(actions.shape)}"
            )
        mean, var = actions.mean(dim=0), actions.var(dim=0, unbiased=False)
        w = 1.0 if self.count == 0 else self.rate
        self.mean.lerp_(mean, w)
        self.var.lerp_(var, w)
        self.count += 1

    def __call__(self, joint: Tensor) -> Tensor:
        """``(joint - m) / sqrt(s^2 + eps)`` over the last dimension; constants for autograd."""
        if self.count == 0:
            return joint
        return (joint - self.mean) / torch.sqrt(self.var + VAR_EPS)

    def state_dict(self) -> dict[str, Any]:
        return {"count": self.count, "mean": self.mean.clone(), "var": self.var.clone()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if state["mean"].shape != self.mean.shape:
            raise ValueError(
                f"ActionStandardizer: saved statistics have {state['mean'].shape[0]} "
                f"dimensions, this one has {self.mean.shape[0]}"
            )
        self.count = int(state["count"])
        self.mean = state["mean"].to(self.mean)
        self.var = state["var"].to(self.var)
