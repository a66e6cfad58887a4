"""``keep_away``: MPE simple_push, batched, with the thesis's hierarchy (SPEC 5.3).

Roles: ``agent`` first (the lone agent: level 0, the leader, team 0), then
``adversary_0..adversary_{A-1}`` (level 1, the followers, team 1). Physics: simple_push's
(every agent size 0.05 and accel 5, no speed cap, agents collide with each other; landmarks
do not collide). Each episode one landmark, drawn uniformly, is the target.

Rewards (both modes; they are simple_push's): the agent gets ``-dist(agent, target)``; each
adversary ``dist(agent, target) - dist(self, target)`` (not shared).

Thesis mode observations (default, SPEC 5.3), the same kind for all roles:
``[own vel, own pos, landmarks' relative positions with the target first (the others in index
order), other agents' relative positions (role order)]``, size ``4 + 2 L + 2 (n - 1)``.

Reference mode (``reference: true``) uses mpe2's observations, for the parity test: the agent
sees ``[vel, target rel. pos, own colour (3), landmarks' rel. pos, landmark colours (3 each),
others' rel. pos]``, an adversary ``[vel, landmarks' rel. pos, others' rel. pos]`` (it is not told
the target), with the others in mpe2's order (adversaries, then the agent). mpe2's colours
encode the target, so reference mode needs exactly mpe2's two landmarks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from smarl.config import ConfigError, EnvConfig
from smarl.envs.particle.core import Geometry, ParticleEnv, make_spec, observation_group
from smarl.registry import ENVS

AGENT_SIZE = 0.05
ACCEL = 5.0  # mpe2's default sensitivity (simple_push leaves accel unset)
LANDMARK_SIZE = 0.05
REFERENCE_LANDMARKS = 2
AGENT_COLOR = (0.35, 0.35, 0.85)
ADVERSARY_COLOR = (0.85, 0.35, 0.35)
TARGET_COLOR = (0.15, 0.65, 0.15)
LANDMARK_COLOR = (0.25, 0.25, 0.25)


@dataclass
class KeepAwayConfig(EnvConfig):
    name: str = "keep_away"
    num_adversaries: int = 2  # followers (level 1)
    num_landmarks: int = 2  # one of them is the target each episode
    episode_length: int = 75  # steps, then truncation (SPEC 5.3)
    reference: bool = False  # mpe2's unmodified observations (parity test)
    dtype: str = "float32"  # float64 for exact comparisons


def mpe2_colors(n_landmarks: int) -> tuple[Tensor, Tensor]:
    """simple_push's colours: per landmark ``[L, 3]`` and the agent's per target ``[L, 3]``."""
    landmark = torch.full((n_landmarks, 3), 0.1)
    agent = torch.full((n_landmarks, 3), 0.25)
    for i in range(n_landmarks):
        landmark[i, i + 1] += 0.8
        agent[i, i + 1] += 0.5
    return landmark, agent


@ENVS.register("keep_away", config=KeepAwayConfig)
class KeepAwayEnv(ParticleEnv):
    """``num_envs`` copies of keep-away; see the module docstring."""

    metric_names = ("agent_target_distance",)  # mean over the episode's steps
    task_state_names = ("goal",)

    def __init__(
        self, cfg: KeepAwayConfig, num_envs: int, device: str | torch.device = "cpu"
    ) -> None:
        if cfg.num_adversaries < 1 or cfg.num_landmarks < 1:
            raise ConfigError(
                "keep_away: need num_adversaries >= 1 and num_landmarks >= 1; got "
                f"{cfg.num_adversaries}, {cfg.num_landmarks}"
            )
        if cfg.reference and cfg.num_landmarks != REFERENCE_LANDMARKS:
            raise ConfigError(
                f"keep_away: reference mode reproduces mpe2's simple_push, which has exactly "
                f"{REFERENCE_LANDMARKS} landmarks; got num_landmarks={cfg.num_landmarks}"
            )
        self.cfg = cfg
        n = 1 + cfg.num_adversaries
        super().__init__(
            num_envs,
            device,
            dtype=cfg.dtype,
            agent_sizes=[AGENT_SIZE] * n,
            agent_accels=[ACCEL] * n,
            agent_max_speeds=[None] * n,
            landmark_sizes=[LANDMARK_SIZE] * cfg.num_landmarks,
            landmarks_collide=False,
        )
        n_lm = cfg.num_landmarks
        self.goal = torch.zeros(num_envs, dtype=torch.long, device=self.device)
        # row g: landmark indices with the target g first, then the others in index order
        self._target_first = torch.tensor(
            [[g, *(j for j in range(n_lm) if j != g)] for g in range(n_lm)], device=self.device
        )
        if cfg.reference:
            mpe2_order = [*range(1, n), 0]
            self.groups = [
                observation_group(range(1), mpe2_order, [], self.device),
                observation_group(range(1, n), mpe2_order, [], self.device),
            ]
            landmark_colors, agent_colors = mpe2_colors(n_lm)
            self._landmark_colors = landmark_colors.to(self.dtype).to(self.device).view(1, -1)
            self._agent_colors = agent_colors.to(self.dtype).to(self.device)
            obs_dims = [4 + 3 + 5 * n_lm + 2 * (n - 1)] + [2 + 2 * n_lm + 2 * (n - 1)] * (n - 1)
        else:
            self.groups = [observation_group(range(n), range(n), [], self.device)]
            obs_dims = [4 + 2 * n_lm + 2 * (n - 1)] * n
        self.spec = make_spec(
            obs_dims=obs_dims,
            levels=[0] + [1] * cfg.num_adversaries,
            teams=[0] + [1] * cfg.num_adversaries,
            names=["agent"] + [f"adversary_{i}" for i in range(cfg.num_adversaries)],
            episode_length=cfg.episode_length,
        )
        self.reset()

    def sample_initial_state(self) -> dict[str, Tensor]:
        """A uniform target; agents and landmarks uniform in [-1, 1]^2, agents at rest."""
        like = {"dtype": self.dtype, "device": self.device, "generator": self.generator}
        n_entities = self.n_agents + self.n_landmarks
        goal = torch.randint(
            self.n_landmarks, (self.num_envs,), device=self.device, generator=self.generator
        )
        pos = torch.rand(self.num_envs, n_entities, 2, **like) * 2.0 - 1.0
        return {"pos": pos, "vel": torch.zeros_like(self.vel), "goal": goal}

    def target_distances(self, geom: Geometry) -> Tensor:
        """Distance of every agent to its copy's target ``[B, n_agents]``."""
        target = (self.n_agents + self.goal).view(-1, 1, 1).expand(-1, self.n_agents, 1)
        return geom.dist.gather(2, target).squeeze(2)

    def rewards(self, geom: Geometry) -> Tensor:
        dist = self.target_distances(geom)
        return torch.cat([-dist[:, :1], dist[:, :1] - dist[:, 1:]], dim=1)

    def metrics(self, geom: Geometry) -> Tensor:
        return self.target_distances(geom)[:, :1] / self.spec.episode_length

    def observe(self, geom: Geometry) -> list[Tensor]:
        n = self.n_agents
        landmarks = geom.delta[:, :, n:].neg()  # [B, n, L, 2]
        if self.cfg.reference:
            return self._observe_mpe2(geom, landmarks)
        (group,) = self.groups
        order = self._target_first[self.goal]  # [B, L]
        ordered = landmarks.gather(2, order.view(-1, 1, self.n_landmarks, 1).expand_as(landmarks))
        others = geom.delta[:, group.rows, group.others].neg()
        parts = [self.vel, self.pos[:, :n], ordered.flatten(2), others.flatten(2)]
        return list(torch.cat(parts, dim=2).unbind(1))

    def _observe_mpe2(self, geom: Geometry, landmarks: Tensor) -> list[Tensor]:
        """simple_push's observation layouts (reference mode)."""
        agent_group, adversary_group = self.groups
        batch = self.num_envs
        target_rel = landmarks[:, 0].gather(1, self.goal.view(-1, 1, 1).expand(-1, 1, 2))
        agent_others = geom.delta[:, agent_group.rows, agent_group.others].neg()
        agent = torch.cat(
            [
                self.vel[:, 0],
                target_rel.squeeze(1),
                self._agent_colors[self.goal],
                landmarks[:, 0].flatten(1),
                self._landmark_colors.expand(batch, -1),
                agent_others.flatten(1),
            ],
            dim=1,
        )
        m = adversary_group.members
        adversary_others = geom.delta[:, m][:, adversary_group.rows, adversary_group.others]
        adversaries = torch.cat(
            [self.vel[:, m], landmarks[:, m].flatten(2), adversary_others.neg().flatten(2)], dim=2
        )
        return [agent, *adversaries.unbind(1)]

    def entity_colors(self, index: int) -> np.ndarray:
        landmarks = [LANDMARK_COLOR] * self.n_landmarks
        landmarks[int(self.goal[index])] = TARGET_COLOR
        agents = [AGENT_COLOR] + [ADVERSARY_COLOR] * self.cfg.num_adversaries
        return np.array(agents + landmarks, dtype=np.float64)
