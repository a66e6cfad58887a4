"""``predator_prey``: MPE simple_tag, batched, with the thesis's hierarchy (SPEC 5.2).

Roles: ``prey_0..prey_{P-1}`` first (level 0, the leaders, team 0), then
``predator_0..predator_{N-1}`` (level 1, the followers, team 1). Physics: simple_tag's (prey size
0.05, accel 4, max speed 1.3; predators 0.075, 3, 1.0; obstacles of size 0.2 that collide).

Thesis mode (default, SPEC 5.2):

* rewards are simple_tag's with its ``shape`` option on: a prey gets ``-10`` per predator
  touching it, ``+0.1 *`` the sum of its distances to the predators, minus the boundary penalty;
  the predators share ``+10`` per touching (prey, predator) pair minus ``0.1 *`` the sum over
  predators of the distance to the nearest prey (with one prey: the sum of the distances),
* every agent observes ``[own vel, own pos, obstacles' relative positions, every other agent's
  relative position (role order), every other agent's velocity (role order)]``, so all roles
  have size ``4 + 2 L + 4 (n - 1)`` (20 with the defaults).

Reference mode (``reference: true``) is mpe2's unmodified scenario, for the parity test:
unshaped rewards, and mpe2's observation ``[vel, pos, obstacles, others' positions, velocities of
the other prey only]`` with the others listed in mpe2's agent order (predators, then prey).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from smarl.config import ConfigError, EnvConfig
from smarl.envs.particle.core import (
    Geometry,
    ParticleEnv,
    boundary_penalty,
    make_spec,
    observation_group,
)
from smarl.registry import ENVS

PREY = {"size": 0.05, "accel": 4.0, "max_speed": 1.3}
PREDATOR = {"size": 0.075, "accel": 3.0, "max_speed": 1.0}
OBSTACLE_SIZE = 0.2
COLLISION_REWARD = 10.0
DISTANCE_SHAPING = 0.1
PREY_COLOR = (0.35, 0.85, 0.35)
PREDATOR_COLOR = (0.85, 0.35, 0.35)
OBSTACLE_COLOR = (0.25, 0.25, 0.25)


@dataclass
class PredatorPreyConfig(EnvConfig):
    name: str = "predator_prey"
    num_prey: int = 1  # leaders (level 0)
    num_predators: int = 3  # followers (level 1)
    num_obstacles: int = 2  # landmarks that block movement
    episode_length: int = 75  # steps, then truncation (SPEC 5.2)
    reference: bool = False  # mpe2's unmodified rewards and observations (parity test)
    dtype: str = "float32"  # float64 for exact comparisons


@ENVS.register("predator_prey", config=PredatorPreyConfig)
class PredatorPreyEnv(ParticleEnv):
    """``num_envs`` copies of predator-prey; see the module docstring."""

    metric_names = ("collisions_per_episode",)

    def __init__(
        self, cfg: PredatorPreyConfig, num_envs: int, device: str | torch.device = "cpu"
    ) -> None:
        if cfg.num_prey < 1 or cfg.num_predators < 1 or cfg.num_obstacles < 0:
            raise ConfigError(
                "predator_prey: need num_prey >= 1, num_predators >= 1, num_obstacles >= 0; got "
                f"{cfg.num_prey}, {cfg.num_predators}, {cfg.num_obstacles}"
            )
        self.cfg = cfg
        n_prey, n_pred = cfg.num_prey, cfg.num_predators
        kinds = [PREY] * n_prey + [PREDATOR] * n_pred
        super().__init__(
            num_envs,
            device,
            dtype=cfg.dtype,
            agent_sizes=[k["size"] for k in kinds],
            agent_accels=[k["accel"] for k in kinds],
            agent_max_speeds=[k["max_speed"] for k in kinds],
            landmark_sizes=[OBSTACLE_SIZE] * cfg.num_obstacles,
            landmarks_collide=True,
        )
        n = n_prey + n_pred
        prey, predators = range(n_prey), range(n_prey, n)
        n_obstacles = cfg.num_obstacles
        if cfg.reference:  # mpe2 lists adversaries (predators) first and shows prey velocities
            mpe2_order = [*predators, *prey]
            self.groups = [
                observation_group(prey, n_obstacles, mpe2_order, prey, True, self.device),
                observation_group(predators, n_obstacles, mpe2_order, prey, True, self.device),
            ]
        else:
            everyone = range(n)
            self.groups = [
                observation_group(everyone, n_obstacles, everyone, everyone, True, self.device)
            ]
        self._catch_distance = self._dist_min[:n_prey, n_prey:n]  # touching: closer than this
        self.spec = make_spec(
            obs_dims=[g.obs_dim for g in self.groups for _ in range(g.size)],
            levels=[0] * n_prey + [1] * n_pred,
            teams=[0] * n_prey + [1] * n_pred,
            names=[f"prey_{i}" for i in range(n_prey)] + [f"predator_{i}" for i in range(n_pred)],
            episode_length=cfg.episode_length,
        )
        self.reset()

    def sample_initial_state(self) -> dict[str, Tensor]:
        """Agents uniform in [-1, 1]^2 at rest, obstacles uniform in [-0.9, 0.9]^2."""
        like = {"dtype": self.dtype, "device": self.device, "generator": self.generator}
        agents = torch.rand(self.num_envs, self.n_agents, 2, **like) * 2.0 - 1.0
        obstacles = torch.rand(self.num_envs, self.n_landmarks, 2, **like) * 1.8 - 0.9
        return {"pos": torch.cat([agents, obstacles], dim=1), "vel": torch.zeros_like(self.vel)}

    def rewards(self, geom: Geometry) -> tuple[Tensor, Tensor]:
        """Rewards (module docstring) and this step's catches ``[B, 1]`` (the metric)."""
        n_prey, n = self.cfg.num_prey, self.n_agents
        dist = geom.dist[:, :n_prey, n_prey:n]  # [B, P, N] prey-predator distances
        touching = (dist < self._catch_distance).to(self.dtype)
        prey_pos = self.pos[:, :n_prey]
        prey = -COLLISION_REWARD * touching.sum(2) - boundary_penalty(prey_pos.abs()).sum(2)
        catches = touching.sum((1, 2))
        predators = COLLISION_REWARD * catches
        if not self.cfg.reference:
            prey = prey + DISTANCE_SHAPING * dist.sum(2)
            predators = predators - DISTANCE_SHAPING * dist.min(dim=1).values.sum(1)
        team = predators.unsqueeze(1).expand(-1, self.cfg.num_predators)
        return torch.cat([prey, team], dim=1), catches.unsqueeze(1)

    def observe(self, geom: Geometry) -> list[Tensor]:
        # one or two layouts (thesis / mpe2's): never a loop over copies or agent pairs
        return [o for group in self.groups for o in self.observe_group(group, geom).unbind(1)]

    def entity_colors(self, index: int) -> np.ndarray:
        colors = [PREY_COLOR] * self.cfg.num_prey + [PREDATOR_COLOR] * self.cfg.num_predators
        return np.array(colors + [OBSTACLE_COLOR] * self.n_landmarks, dtype=np.float64)
