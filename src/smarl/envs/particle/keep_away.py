"""``keep_away``: MPE simple_push, batched, with the thesis's hierarchy (SPEC 5.3).

Roles: ``agent`` first (the lone agent: level 0, the leader, team 0), then
``adversary_0..adversary_{A-1}`` (level 1, the followers, team 1). Physics: simple_push's
(every agent size 0.05 and accel 5, no speed cap, agents collide with each other; landmarks
do not collide). Each episode one landmark is the target: drawn uniformly in reference mode
(as mpe2), always landmark 0 in thesis mode (the landmarks are i.i.d., so the distribution is
the same, and "target first" is the index order).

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
from smarl.envs.particle.core import (
    Geometry,
    ObservationGroup,
    ParticleEnv,
    make_spec,
    observation_group,
)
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
        if cfg.reference:
            mpe2_order = [*range(1, n), 0]  # adversaries first, as mpe2's world.agents
            self.groups = [
                observation_group(range(1), n_lm, mpe2_order, [], False, self.device),
                observation_group(range(1, n), n_lm, mpe2_order, [], False, self.device),
            ]
            landmark_colors, agent_colors = mpe2_colors(n_lm)
            self._landmark_colors = landmark_colors.to(self.dtype).to(self.device).view(1, 1, -1)
            self._agent_colors = agent_colors.to(self.dtype).to(self.device).unsqueeze(1)
            obs_dims = [self.groups[0].obs_dim + 2 + 3 + 3 * n_lm]
            obs_dims += [self.groups[1].obs_dim] * (n - 1)
        else:
            self.groups = [observation_group(range(n), n_lm, range(n), [], True, self.device)]
            obs_dims = [self.groups[0].obs_dim] * n
        self.spec = make_spec(
            obs_dims=obs_dims,
            levels=[0] + [1] * cfg.num_adversaries,
            teams=[0] + [1] * cfg.num_adversaries,
            names=["agent"] + [f"adversary_{i}" for i in range(cfg.num_adversaries)],
            episode_length=cfg.episode_length,
        )
        self.reset()

    def sample_initial_state(self) -> dict[str, Tensor]:
        """Agents and landmarks uniform in [-1, 1]^2, agents at rest; the target landmark.

        Reference mode draws the target uniformly, as mpe2. Thesis mode always makes landmark 0
        the target: the landmarks are i.i.d., so this is the same distribution, and the
        observation's "target first" order (SPEC 5.3) is then simply the index order.
        """
        like = {"dtype": self.dtype, "device": self.device, "generator": self.generator}
        n_entities = self.n_agents + self.n_landmarks
        pos = torch.rand(self.num_envs, n_entities, 2, **like) * 2.0 - 1.0
        goal = torch.zeros_like(self.goal)
        if self.cfg.reference:
            goal = torch.randint(
                self.n_landmarks, (self.num_envs,), device=self.device, generator=self.generator
            )
        return {"pos": pos, "vel": torch.zeros_like(self.vel), "goal": goal}

    def set_state(
        self,
        agent_pos: Tensor,
        landmark_pos: Tensor,
        agent_vel: Tensor | None = None,
        **task_state: Tensor,
    ) -> list[Tensor]:
        """As :meth:`ParticleEnv.set_state`; in thesis mode the target must be landmark 0."""
        goal = task_state.get("goal")
        if not self.cfg.reference and goal is not None and bool((goal != 0).any()):
            raise ValueError("keep_away (thesis mode): the target is landmark 0; list it first")
        return super().set_state(agent_pos, landmark_pos, agent_vel, **task_state)

    def target_distances(self, geom: Geometry) -> Tensor:
        """Distance of every agent to its copy's target ``[B, n_agents]``."""
        target = (self.n_agents + self.goal).view(-1, 1, 1).expand(-1, self.n_agents, 1)
        return geom.dist.gather(2, target).squeeze(2)

    def rewards(self, geom: Geometry) -> tuple[Tensor, Tensor]:
        """Rewards (module docstring) and the agent's distance to the target divided by the
        episode length (the metric: summed over an episode, its mean distance)."""
        dist = self.target_distances(geom)
        reward = torch.cat([-dist[:, :1], dist[:, :1] - dist[:, 1:]], dim=1)
        return reward, dist[:, :1] / self.spec.episode_length

    def observe(self, geom: Geometry) -> list[Tensor]:
        if not self.cfg.reference:
            return list(self.observe_group(self.groups[0], geom).unbind(1))
        agent_group, adversary_group = self.groups
        return [self._observe_mpe2_agent(agent_group, geom)] + list(
            self.observe_group(adversary_group, geom).unbind(1)
        )

    def _observe_mpe2_agent(self, group: ObservationGroup, geom: Geometry) -> Tensor:
        """simple_push's good-agent observation ``[vel, target, colour, landmarks, landmark
        colours, others]``, built around the group layout ``[vel, landmarks, others]``."""
        batch, n_lm = self.num_envs, self.n_landmarks
        base = self.observe_group(group, geom)  # [B, 1, 2 + 2 L + 2 (n - 1)]
        target = (self.n_agents + self.goal).view(-1, 1, 1, 1).expand(-1, 1, 1, 2)
        target_offset = geom.offset[:, :1].gather(2, target).squeeze(2)  # [B, 1, 2]
        parts = [
            base[..., :2],
            target_offset,
            self._agent_colors[self.goal],
            base[..., 2 : 2 + 2 * n_lm],
            self._landmark_colors.expand(batch, 1, -1),
            base[..., 2 + 2 * n_lm :],
        ]
        return torch.cat(parts, dim=2).squeeze(1)

    def entity_colors(self, index: int) -> np.ndarray:
        landmarks = [LANDMARK_COLOR] * self.n_landmarks
        landmarks[int(self.goal[index])] = TARGET_COLOR
        agents = [AGENT_COLOR] + [ADVERSARY_COLOR] * self.cfg.num_adversaries
        return np.array(agents + landmarks, dtype=np.float64)
