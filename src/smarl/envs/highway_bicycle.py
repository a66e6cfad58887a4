"""The highway's kinematic bicycle variant (``dynamics=bicycle``; our harder option, the env
before SPEC 5.4 was corrected, reproduced exactly: ``tests/test_highway_physics.py``'s golden
rollouts).

The kinematic bicycle model with the reference point at the centre of gravity, half-way between
the axles (``l_r = wheelbase / 2``)::

    beta = atan(l_r / wheelbase * tan(steering))        slip angle
    x' = v cos(heading + beta),  y' = v sin(heading + beta),  heading' = v sin(beta) / l_r

Each substep is integrated exactly for constant speed and steering (the path is a circular arc;
we move along its chord), with the substep's mean speed (exact for constant acceleration), so
constant-speed circles and constant-acceleration straight lines have no integration error.
Collisions: oriented rectangles with the separating axis theorem, vectorised over
``[n_agents, n_vehicles, B]`` pairs, and each learning vehicle against both road edges (leaving
the road is a crash). Every substep of a step runs, also after a crash. Learning vehicles start
at random speeds in random lanes; obstacles drive straight on at a constant speed and are
respawned ahead of the leader in a random lane once ``obstacle_respawn_behind`` behind the
rearmost learning vehicle. Vehicles are ``4.5 x 1.2``.

Vehicle size: the thesis says easy obstacles, centred in their lanes, let agents "travel between
the lanes" and hard ones (random lateral offset) do not. With 2.5 m lanes that needs vehicles
narrower than half a lane pair's gap, so this variant uses 4.5 m x 1.2 m vehicles (our choice
before the author's 2.375 x 1.1875 were read).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import torch
from torch import Tensor

from smarl.envs.highway_motion import MotionModel

if TYPE_CHECKING:
    from smarl.envs.highway import HighwayConfig, HighwayEnv


@dataclass
class BicycleDynamics:
    """Constants of the kinematic bicycle variant that only it uses (our harder option)."""

    vehicle_length: float = 4.5  # m (our choice, see the module docstring)
    vehicle_width: float = 1.2  # m
    agent_speed_min: float = 5.0  # m/s, learning vehicles' initial speed range
    agent_speed_max: float = 10.0
    agent_spawn_jitter: float = 10.0  # m; learning vehicles start at x in [0, jitter) ...
    # ... one per lane in random lanes; more than n_lanes fill rows further back, each row
    # (agent_spawn_jitter + 2 vehicle_length) behind the previous one, so none overlap.
    obstacle_spawn_min: float = 70.0  # m ahead of the leading learning vehicle
    obstacle_spawn_max: float = 100.0
    obstacle_respawn_behind: float = 20.0  # m behind the rearmost learning vehicle -> respawn


def rectangles_overlap(
    dx: Tensor,
    dy: Tensor,
    heading_a: Tensor,
    heading_b: Tensor,
    half_length: float,
    half_width: float,
) -> Tensor:
    """Whether rectangle B overlaps rectangle A (separating axis theorem), elementwise.

    Both rectangles are ``2 half_length x 2 half_width``; A is centred at the origin with
    heading ``heading_a`` [rad], B at ``(dx, dy)`` with ``heading_b``; all tensors broadcast
    together. Two convex rectangles are disjoint iff their projections onto one of the 4 edge
    normals are disjoint; touching counts as no overlap.
    """
    relative = heading_b - heading_a
    cos_rel, sin_rel = torch.cos(relative).abs_(), torch.sin(relative).abs_()
    # Half-extent of both rectangles together on either's length and width axes.
    extent_long = (cos_rel * half_length).add_(sin_rel, alpha=half_width).add_(half_length)
    extent_lat = cos_rel.mul_(half_width).add_(sin_rel, alpha=half_length).add_(half_width)
    overlap = None
    for heading in (heading_a, heading_b):
        cos, sin = torch.cos(heading), torch.sin(heading)
        along = torch.addcmul(dx * cos, dy, sin).abs_().lt_(extent_long)
        across = torch.addcmul(dy * cos, dx, sin, value=-1.0).abs_().lt_(extent_lat)
        both = along.logical_and_(across)
        overlap = both if overlap is None else overlap.logical_and_(both)
    return overlap


class BicycleModel(MotionModel):
    """``dynamics=bicycle``: see the module docstring."""

    name = "bicycle"
    stops_at_done = False  # all substeps run, as before SPEC 5.4 was corrected
    observe_leader_controls = False  # the observation as it was
    obstacle_observation = "nearest"

    def __init__(self, env: HighwayEnv) -> None:
        super().__init__(env)
        self.half_length = 0.5 * self.vehicle_length
        self.half_width = 0.5 * self.vehicle_width
        self.rear_to_cg = 0.5 * env.cfg.wheelbase  # l_r

    @staticmethod
    def constants(cfg: HighwayConfig) -> BicycleDynamics:
        return cfg.bicycle

    @staticmethod
    def obstacle_slots(cfg: HighwayConfig) -> int:
        return cfg.n_obstacles  # every obstacle is always on the road

    @staticmethod
    def problems(cfg: HighwayConfig) -> list[str]:
        bicycle = cfg.bicycle
        problems = []
        if bicycle.obstacle_spawn_min > bicycle.obstacle_spawn_max:
            problems.append("bicycle.obstacle_spawn_min must not exceed bicycle.obstacle_spawn_max")
        if bicycle.agent_speed_min > bicycle.agent_speed_max:
            problems.append("bicycle.agent_speed_min must not exceed bicycle.agent_speed_max")
        if bicycle.agent_spawn_jitter < 0 or bicycle.vehicle_length <= 0:
            problems.append("need bicycle.agent_spawn_jitter >= 0 and bicycle.vehicle_length > 0")
        return problems

    # ----------------------------------------------------------------------- episodes
    def start_positions(self) -> dict[str, Tensor]:
        """Random lanes (one learner per lane, rows further back for more), random x and
        speeds."""
        env, cfg, bicycle = self.env, self.cfg, self.cfg.bicycle
        n_agents = env.n_agents
        rows = -(-n_agents // cfg.n_lanes)  # ceil: rows of n_lanes slots
        slot = env._random_permutation(rows * cfg.n_lanes)[:n_agents]
        row_gap = bicycle.agent_spawn_jitter + 2.0 * bicycle.vehicle_length
        row_offset = (slot // cfg.n_lanes).to(torch.float32).mul_(row_gap)
        return {
            "x": env._uniform(n_agents, 0.0, bicycle.agent_spawn_jitter).sub_(row_offset),
            "y": env._lane_centre(slot % cfg.n_lanes),
            "speed": env._uniform(n_agents, bicycle.agent_speed_min, bicycle.agent_speed_max),
        }

    def spawn_obstacles(self, copies: Tensor) -> None:
        """Distinct lanes at the start (as far as lanes go)."""
        n = self.env.n_obstacles
        if n:
            width = max(n, self.cfg.n_lanes)
            lanes = self.env._random_permutation(width)[:n] % self.cfg.n_lanes
            self._place(copies.expand(n, -1), lanes)

    def update_obstacles(self) -> None:
        """Obstacles ``obstacle_respawn_behind`` behind the last learner: respawned ahead of
        the leader in a random lane."""
        env = self.env
        if not env.n_obstacles:
            return
        x = env._sim.x
        last = x[: env.n_agents].amin(dim=0) - self.cfg.bicycle.obstacle_respawn_behind
        left_behind = x[env.n_agents :] < last
        if bool(left_behind.any()):
            self._place(left_behind)

    def _place(self, which: Tensor, lanes: Tensor | None = None) -> None:
        """(Re)spawn the obstacles where ``which`` [O, B] is True ahead of the leader, in
        ``lanes`` (random where None)."""
        env, cfg, s, n = self.env, self.cfg, self.env._sim, self.env.n_obstacles
        if lanes is None:
            lanes = env._random_lanes(n)
        leader_x = s.x[: env.n_agents].amax(dim=0)
        y = env._lane_centre(lanes)
        if cfg.obstacle_offset > 0:
            y.add_(env._uniform(n, -cfg.obstacle_offset, cfg.obstacle_offset))
        bicycle = cfg.bicycle
        spawn = env._uniform(n, bicycle.obstacle_spawn_min, bicycle.obstacle_spawn_max)
        obstacles = {
            "x": spawn.add_(leader_x),
            "y": y,
            "speed": env._uniform(n, cfg.obstacle_speed_min, cfg.obstacle_speed_max),
        }
        for name, value in obstacles.items():
            target = getattr(s, name)[env.n_agents :]
            target.copy_(torch.where(which, value, target))
        s.cruise_speed.copy_(torch.where(which, obstacles["speed"], s.cruise_speed))
        s.heading[env.n_agents :].masked_fill_(which, 0.0)

    # ------------------------------------------------------------------------ physics
    def advance(
        self,
        acceleration_step: Tensor | None,
        steering_step: Tensor | None,
        live: Tensor | None,
    ) -> None:
        """Action rates (none in direct mode), the bicycle model, obstacles straight on;
        ``live`` is ignored (every substep runs)."""
        env, cfg, s = self.env, self.cfg, self.env._sim
        dt, n_agents = env.dt, env.n_agents
        if acceleration_step is not None and steering_step is not None:
            s.acceleration.add_(acceleration_step)
            s.acceleration.clamp_(-cfg.max_acceleration, cfg.max_acceleration)
            s.steering.add_(steering_step).clamp_(-env.max_steering, env.max_steering)
        speed = s.speed[:n_agents]
        new_speed = torch.add(speed, s.acceleration, alpha=dt).clamp_(0.0, cfg.max_speed)
        distance = (speed + new_speed).mul_(0.5 * dt)  # exact for constant acceleration
        speed.copy_(new_speed)
        slip = torch.tan(s.steering).mul_(self.rear_to_cg / cfg.wheelbase).atan_()
        heading = s.heading[:n_agents]
        turn = torch.sin(slip).mul_(distance).div_(self.rear_to_cg)  # heading change
        chord_direction = (heading + slip).add_(turn, alpha=0.5)
        chord = distance.mul_(torch.sinc(turn / (2.0 * math.pi)))  # arc -> chord length
        s.x[:n_agents].addcmul_(chord, torch.cos(chord_direction))
        s.y[:n_agents].addcmul_(chord, chord_direction.sin_())
        heading.add_(turn)
        if env.n_obstacles:
            s.x[n_agents:].add_(s.speed[n_agents:], alpha=dt)

    def crashed(self, substep: int = 1) -> Tensor:
        """Oriented rectangles overlapping (SAT) or a learner's corner off the road."""
        env, s, n_agents = self.env, self.env._sim, self.env.n_agents
        heading_a, y_a = s.heading[:n_agents], s.y[:n_agents]
        overlap = rectangles_overlap(
            s.x[None] - s.x[:n_agents, None],
            s.y[None] - y_a[:, None],
            heading_a[:, None],
            s.heading[None],
            self.half_length,
            self.half_width,
        )
        hit = overlap.logical_and_(env.collision_pairs()).any(dim=1)
        lateral_extent = torch.sin(heading_a).abs_().mul_(self.half_length)
        lateral_extent.add_(torch.cos(heading_a).abs_(), alpha=self.half_width)
        off_road = (y_a < lateral_extent).logical_or_(y_a > env.road_width - lateral_extent)
        return hit.logical_or_(off_road)

    # -------------------------------------------------------------------- observation
    def velocities(self) -> tuple[Tensor, Tensor]:
        s = self.env._sim
        return s.speed * torch.cos(s.heading), s.speed * torch.sin(s.heading)
