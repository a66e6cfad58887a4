"""Highway driving with a position-based hierarchy (SPEC 5.4, thesis sec. 5.1.2 and 3.2.3).

``B`` copies of a straight road with ``n_lanes`` lanes are simulated together with torch
tensors. ``n_agents`` learning vehicles (2 by default) drive among obstacle vehicles that are
not trained and are spawned ahead of the leading learning vehicle once they are left behind.

Coordinates and units (every constant is a :class:`HighwayConfig` field):

* ``x`` [m] along the road (unbounded), ``y`` [m] across it, from the right road edge ``y = 0``
  to the left edge ``y = n_lanes * lane_width``; lane ``l`` is centred at ``(l + 0.5) lane_width``.
* ``heading`` [rad], 0 = along the road; ``speed`` [m/s] in ``[0, max_speed]``.
* A vehicle is a ``vehicle_length x vehicle_width`` rectangle centred on ``(x, y)``.

Physics runs at 36 Hz, 9 substeps of ``dt = 1/36 s`` per action (4 actions per second; 240 steps
= 60 s per episode). Actions are rates *(author's code, SPEC 5.4)* by default
(``action_mode = "rate"``): every substep ``acceleration += a0 * acceleration_rate * dt``
clipped to ``+-max_acceleration`` and ``steering += a1 * steering_rate * dt`` clipped to
``+-max_steering``. ``action_mode = "direct"`` (our option) sets them instead, as highway-env's
``ContinuousAction`` does: ``acceleration = a0 * max_acceleration`` and
``steering = a1 * max_steering`` for the whole step.

Two vehicle models, ``dynamics``, each a :class:`smarl.envs.highway_motion.MotionModel` in its
own module (docs/highway.md compares them): how vehicles move, when a learner crashes, where an
episode starts, how obstacles come and go.

* ``"author"`` (default): the thesis author's simulator, :mod:`smarl.envs.highway_author`
  (heading fixed, steering moves sideways, lateral clamp instead of road edges, axis-aligned
  2.375 x 1.1875 cars starting at rest, one obstacle stream per lane whose old obstacles stay
  on the road until the last learner has passed them, obstacles that never rear-end a learner).
* ``"bicycle"`` (our harder variant; the env before SPEC 5.4 was corrected, exactly):
  :mod:`smarl.envs.highway_bicycle` (kinematic bicycle, off-road crashes, 4.5 x 1.2 cars).

In both, obstacles do not interact with each other (they may overlap, which changes nothing for
the learners) and a collision ends the copy's episode: ``terminated`` per role marks the vehicles
that crashed (no bootstrap), the others bootstrap from their last state; at the time limit the
copy is ``truncated``. ``obstacle_offset`` is the largest lateral offset of an obstacle from its
lane centre (easy 0; hard 0.625, the author's +-20 px).

Reward per learning vehicle and step (thesis 5.1.2): ``clip(v cos(heading) / max_speed, 0, 1) - 1``
in ``[-1, 0]`` (forward speed only, at the end of the step). A vehicle that crashed during the
step gets ``crash_penalty`` instead (-250 *(author's code)*; unscaled, so crashing is worse than
standing still for a whole episode, -240). Vehicles not involved keep their speed reward.

Position-based hierarchy (SPEC 1, thesis 3.2.3): every step and in every copy the learning
vehicle furthest ahead (largest ``x``; ties to the lower vehicle index) holds role 0 (leader), the
next role 1, and so on. ``step`` follows :mod:`smarl.envs.base` exactly: actions in role order at
``t``; ``reward``/``next_obs`` for the same physical vehicles; ``next_role`` the role each of them
holds at ``t+1``; ``obs`` in role order at ``t+1`` after auto-reset.

Observation of a learning vehicle (SPEC 5.4), each value divided by a documented scale so that it
lies in about ``[-1, 1]``:

* own (6): acceleration / max_acceleration, steering / max_steering,
  x / (max_speed * episode_seconds) (progress, ~[0, 1]), (y - road centre) / (road width / 2),
  vx / max_speed, vy / max_speed (author: the author's observed ``vy``, half the lateral speed
  that moves the car, see :mod:`smarl.envs.highway_author`); with ``observe_heading`` (off by
  default) also heading / heading_scale;
* every other learning vehicle, in role order (4 each): relative x / observation_range (clipped to
  [-1, 1]), relative y / road width, relative vx and vy / max_speed;
* obstacles, the same 4 relative values each, ``obstacle_observation``:
  ``"per_lane"`` (author's default, his ``scenario_sorted.py``): in each of the first
  ``min(n_observed_obstacles, n_obstacles, n_lanes)`` lanes, in lane order, the obstacle of that
  lane nearest by ``|dx|`` (inactive slots never); ``"nearest"`` (bicycle's default, our
  observation before issue 33): the ``min(n_observed_obstacles, n_obstacles)`` nearest by
  Euclidean distance, nearest first;
* with ``observe_leader_controls`` (on in author dynamics, SPEC 5.4; off in bicycle, today's
  observation): the leader's acceleration / max_acceleration and steering / max_steering,
  zeros in the leader's own observation. (The author's ``scenario_sorted.py`` shows every
  vehicle the controls of all vehicles ahead of it; with 2 learners that is the leader.)

Scaling: the author's ``highway_env.py`` clips each raw value to fixed bounds and maps them
onto [0, 1] (min-max over fixed bounds: relative x +-60 m, relative y +-8 m, speeds +-20 m/s,
controls +-5 m/s^2 and +-30 deg, own x [0, 1200], own y [0, 8]); we keep the scales above
(about [-1, 1], relative x clipped at +-100 m), an affine change of the same information except
for obstacles 60-100 m away, which his clip hides and ours shows.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
import torch
from torch import Tensor

from smarl.config import ConfigError, EnvConfig
from smarl.envs.base import BatchedEnv, EnvSpec, Step
from smarl.envs.highway_author import AuthorDynamics, AuthorModel
from smarl.envs.highway_bicycle import BicycleDynamics, BicycleModel, rectangles_overlap
from smarl.envs.highway_motion import MotionModel, descending_ranks
from smarl.registry import ENVS

__all__ = [
    "AuthorDynamics",
    "BicycleDynamics",
    "HighwayConfig",
    "HighwayEnv",
    "HighwayHardConfig",
    "HighwayState",
    "descending_ranks",
    "rectangles_overlap",
]

ACTION_MODES = ("rate", "direct")
MODELS: dict[str, type[MotionModel]] = {"author": AuthorModel, "bicycle": BicycleModel}
DYNAMICS = tuple(MODELS)
OBSTACLE_OBSERVATIONS = ("per_lane", "nearest")


@dataclass
class HighwayConfig(EnvConfig):
    """Highway settings (SPEC 5.4); lengths in m, speeds in m/s, angles in degrees."""

    name: str = "highway_easy"
    # Vehicle model: "author" (the thesis author's simulator, SPEC 5.4) or "bicycle" (kinematic
    # bicycle with off-road crashes, our harder variant); see the module docstring.
    dynamics: str = "author"
    author: AuthorDynamics = field(default_factory=AuthorDynamics)
    bicycle: BicycleDynamics = field(default_factory=BicycleDynamics)
    n_agents: int = 2  # learning vehicles; roles 0 (leader) .. n_agents - 1
    # Obstacle vehicles (not trained); author: obstacle streams, k in lane k mod n_lanes.
    n_obstacles: int = 3
    n_observed_obstacles: int = 3  # obstacles per observation (see obstacle_observation)
    # "per_lane" (the nearest obstacle of each lane by |dx|, in lane order; the author's) or
    # "nearest" (the nearest ones by distance, nearest first); null = per_lane in author
    # dynamics, nearest in bicycle (its observation as it was).
    obstacle_observation: str | None = None
    n_lanes: int = 3
    lane_width: float = 2.5  # m (the author's 80 px)
    wheelbase: float = 4.0  # m (the author's Car.length); bicycle: cg half-way between axles
    max_speed: float = 20.0  # m/s; speeds are clipped to [0, max_speed]
    max_acceleration: float = 5.0  # m/s^2; acceleration state clipped to +-this
    acceleration_rate: float = 5.0  # m/s^3 at action a0 = 1: acceleration += a0 * rate * dt
    max_steering: float = 30.0  # degrees; steering state clipped to +-this
    steering_rate: float = 30.0  # degrees/s at action a1 = 1: steering += a1 * rate * dt
    # "rate": actions change acceleration and steering at the rates above (author's code);
    # "direct": actions set them, a0 * max_acceleration and a1 * max_steering (highway-env's
    # ContinuousAction; our option, see docs/highway-bicycle.md).
    action_mode: str = "rate"
    physics_hz: float = 36.0  # physics substeps per second (dt = 1 / physics_hz)
    substeps: int = 9  # physics substeps per action: 36 Hz / 9 = 4 actions per second
    episode_length: int = 240  # actions per episode: 240 / 4 Hz = 60 s
    # (where obstacles are spawned: author.obstacle_spawn_min/max, bicycle.obstacle_spawn_min/max)
    obstacle_speed_min: float = 5.0  # m/s, (cruise) speed drawn per obstacle
    obstacle_speed_max: float = 7.0
    obstacle_offset: float = 0.0  # m; max lateral offset from the lane centre (easy 0, hard > 0)
    crash_penalty: float = -250.0  # reward of a vehicle that collided (or, bicycle, left the road)
    observation_range: float = 100.0  # m; relative x is divided by this and clipped to [-1, 1]
    # Also observe the own heading (our option for the bicycle; SPEC 5.4 lists velocity, which
    # shows the heading only through vy = v sin(heading): nearly nothing at low speed).
    # Appended to the own features as heading / heading_scale (always 0 in author dynamics).
    observe_heading: bool = False
    heading_scale: float = 0.5  # rad
    # Followers also observe the leader's (acceleration, steering) (SPEC 5.4; the author's
    # scenario_sorted.py). null = on in author dynamics, off in bicycle (today's observation).
    observe_leader_controls: bool | None = None
    # render(): 100 m of road at 10 px/m, a 1000 x 115 frame in which a car is 24 x 12 px, with
    # room behind the leader for its followers and ahead for the obstacles it closes on
    render_pixels_per_metre: float = 10.0
    render_view_behind: float = 40.0  # m behind the leader shown by render()
    render_view_ahead: float = 60.0  # m ahead of the leader shown by render()


@dataclass
class HighwayHardConfig(HighwayConfig):
    """highway_hard: obstacles at a random lateral offset inside their lane (SPEC 5.4), so that
    driving on a lane line between obstacles no longer works: the author's ``uniform(-20, 20)``
    px = +-0.625 m (before issue 33: 0.65, the most that keeps the bicycle's 1.2 m car in its
    lane; ``env.obstacle_offset=0.65``)."""

    name: str = "highway_hard"
    obstacle_offset: float = 0.625


@dataclass
class HighwayState:
    """The simulation state of all copies; vehicles are learning vehicles first, then the
    obstacle slots.

    Shapes: ``[B, V]`` with ``V = n_agents + O`` for ``x``, ``y`` [m], ``heading`` [rad],
    ``speed`` [m/s]; ``[B, n_agents]`` for ``acceleration`` [m/s^2] and ``steering`` [rad]
    (obstacles have neither); ``[B, O]`` for ``cruise_speed`` [m/s] (the speed an obstacle
    drives at when no learning vehicle ahead of it in its lane is slower; author dynamics only),
    ``active`` (the slot holds an obstacle on the road) and ``current`` (author: the slot holds
    its stream's current obstacle); ``t`` [B] long: steps since the copy's reset. ``O`` is
    ``n_obstacles`` (bicycle: every slot always active) or ``n_obstacles *
    author.slots_per_obstacle`` (author: slot ``j * n_obstacles + k`` belongs to stream ``k``).

    :class:`HighwayEnv` simulates on the transposed, vehicle-major layout ``[V, B]`` (batch
    innermost, so that the ``[A, V, B]`` pair broadcasts vectorise: about 20x faster on CPU
    than broadcasting ``[B, A, 1]`` against ``[B, 1, V]``) and exposes ``env.state`` as
    ``[B, V]`` views of the same storage, so writing into ``env.state`` changes the simulation.
    """

    x: Tensor
    y: Tensor
    heading: Tensor
    speed: Tensor
    acceleration: Tensor
    steering: Tensor
    cruise_speed: Tensor
    active: Tensor
    current: Tensor
    t: Tensor

    def clone(self) -> HighwayState:
        return HighwayState(**{f.name: getattr(self, f.name).clone() for f in fields(self)})

    def transposed(self) -> HighwayState:
        """The same storage seen the other way round (``[V, B]`` <-> ``[B, V]``), as views."""
        return HighwayState(
            **{f.name: getattr(self, f.name).transpose(0, -1) for f in fields(self)}
        )


def lane_runs(lanes: list[int], n_lanes: int) -> list[tuple[int, int, int]]:
    """Runs of consecutive obstacle slots in consecutive lanes below ``n_lanes``, as
    ``(first slot, first lane, count)``: slot ``first slot + i`` is in lane ``first lane + i``.
    ``[0, 1, 2, 0, 1, 2]`` with 3 lanes gives ``[(0, 0, 3), (3, 0, 3)]``."""
    runs: list[tuple[int, int, int]] = []
    for slot, lane in enumerate(lanes):
        if lane >= n_lanes:
            continue
        if runs and runs[-1][0] + runs[-1][2] == slot and runs[-1][1] + runs[-1][2] == lane:
            runs[-1] = (runs[-1][0], runs[-1][1], runs[-1][2] + 1)
        else:
            runs.append((slot, lane, 1))
    return runs


# One implementation, two registered tasks: their configs differ in obstacle_offset only.


@ENVS.register("highway_easy", config=HighwayConfig)
@ENVS.register("highway_hard", config=HighwayHardConfig)
class HighwayEnv(BatchedEnv):
    """``num_envs`` copies of the highway task; see the module docstring for the model.

    Internally every tensor is vehicle-major (``[V, B]``, ``[A, B]``, ``[A, V, B]`` for pairs;
    see :class:`HighwayState`); what :meth:`step` returns is batch-major as base.py specifies.
    """

    OWN_FEATURES = 6
    RELATIVE_FEATURES = 4
    LEADER_FEATURES = 2  # the leader's acceleration and steering (observe_leader_controls)

    def __init__(self, cfg: HighwayConfig, num_envs: int, device: str | torch.device = "cpu"):
        super().__init__(num_envs, device)
        self.cfg = cfg
        self._validate(cfg)
        model_class = MODELS[cfg.dynamics]
        n_agents, n_obstacles = cfg.n_agents, cfg.n_obstacles
        self.n_agents, self.n_obstacles = n_agents, n_obstacles
        self.n_slots = model_class.obstacle_slots(cfg)
        self.n_vehicles = n_agents + self.n_slots
        self.dt = 1.0 / cfg.physics_hz
        self.road_width = cfg.n_lanes * cfg.lane_width
        self.max_steering = math.radians(cfg.max_steering)
        self.steering_rate = math.radians(cfg.steering_rate)
        self.episode_seconds = cfg.episode_length * cfg.substeps * self.dt
        b, dev = num_envs, self.device
        self._sim = HighwayState(  # vehicle-major: what the simulation computes on
            x=torch.zeros(self.n_vehicles, b, device=dev),
            y=torch.zeros(self.n_vehicles, b, device=dev),
            heading=torch.zeros(self.n_vehicles, b, device=dev),
            speed=torch.zeros(self.n_vehicles, b, device=dev),
            acceleration=torch.zeros(n_agents, b, device=dev),
            steering=torch.zeros(n_agents, b, device=dev),
            cruise_speed=torch.zeros(self.n_slots, b, device=dev),
            active=torch.ones(self.n_slots, b, dtype=torch.bool, device=dev),
            current=torch.ones(self.n_slots, b, dtype=torch.bool, device=dev),
            t=torch.zeros(b, dtype=torch.long, device=dev),
        )
        self.state = self._sim.transposed()  # [B, V] views of the same storage
        agent_index = torch.arange(n_agents, device=dev)
        self._agent_index = agent_index[:, None].expand(n_agents, b)
        # [A, V, 1]: pairs to test for collisions (every learning vehicle vs every other one).
        self._not_self = (agent_index[:, None] != torch.arange(self.n_vehicles, device=dev))[
            ..., None
        ]
        self._ghost = torch.zeros(n_agents, b, dtype=torch.bool, device=dev)  # ghost_crashes
        self.model: MotionModel = model_class(self)
        self.vehicle_length, self.vehicle_width = (
            self.model.vehicle_length,
            self.model.vehicle_width,
        )
        self.half_length, self.half_width = 0.5 * self.vehicle_length, 0.5 * self.vehicle_width
        self.observe_leader_controls = (
            self.model.observe_leader_controls
            if cfg.observe_leader_controls is None
            else cfg.observe_leader_controls
        )
        self.obstacle_observation = cfg.obstacle_observation or self.model.obstacle_observation
        seen_max = (
            n_obstacles if self.obstacle_observation == "nearest" else min(n_obstacles, cfg.n_lanes)
        )
        self.n_observed_obstacles = min(cfg.n_observed_obstacles, seen_max)
        if self.obstacle_observation == "per_lane":  # lanes 0 .. n_observed_obstacles - 1
            self._lane_runs = lane_runs(self.model.obstacle_lanes(), self.n_observed_obstacles)
            self._slot_index = (torch.arange(self.n_slots, device=dev) + n_agents)[:, None]
        self.own_features = self.OWN_FEATURES + int(cfg.observe_heading)
        seen = n_agents - 1 + self.n_observed_obstacles
        obs_dim = self.own_features + self.RELATIVE_FEATURES * seen
        obs_dim += self.LEADER_FEATURES * int(self.observe_leader_controls)
        self.spec = EnvSpec(
            obs_dims=(obs_dim,) * n_agents,
            act_dims=(2,) * n_agents,
            levels=tuple(range(n_agents)),
            episode_length=cfg.episode_length,
            role_based=True,
            names=("leader",) + tuple(f"follower_{k}" for k in range(1, n_agents)),
            # speed rewards in [-1, 0], a crash gives crash_penalty instead
            reward_bounds=(min(-1.0, cfg.crash_penalty), max(0.0, cfg.crash_penalty)),
            # the seen vehicles (other learners, then observed obstacles), 4 relative features each
            entity_block=(self.own_features, seen, self.RELATIVE_FEATURES) if seen else None,
        )
        # The k-th other learning vehicle of p in role order holds role k + (k >= p's role).
        self._other_slot = torch.arange(n_agents - 1, device=dev)[None, :, None]
        self._vehicle_of_role = self._agent_index.clone()  # [A, B]: vehicle holding role k
        self._role_of_vehicle = self._agent_index.clone()  # [A, B]: role held by vehicle p
        self._reset_counters()
        self._spawn(torch.ones(b, dtype=torch.bool, device=dev))
        self._update_roles()

    @staticmethod
    def _validate(cfg: HighwayConfig) -> None:
        """Every invalid setting, in one :class:`smarl.config.ConfigError` (one line)."""
        if cfg.dynamics not in MODELS:
            raise ConfigError(
                f"{cfg.name}: dynamics must be one of {', '.join(DYNAMICS)}, got {cfg.dynamics!r}"
            )
        problems = []
        if cfg.n_agents < 1 or cfg.n_obstacles < 0 or cfg.n_observed_obstacles < 0:
            problems.append("need n_agents >= 1, n_obstacles >= 0 and n_observed_obstacles >= 0")
        if cfg.n_lanes < 1 or cfg.lane_width <= 0:
            problems.append("need n_lanes >= 1 and lane_width > 0")
        model = MODELS[cfg.dynamics].constants(cfg)
        if model.vehicle_length <= 0 or model.vehicle_width <= 0:
            problems.append(f"{cfg.dynamics}.vehicle_length and vehicle_width must be > 0")
        if model.vehicle_width >= cfg.lane_width:
            problems.append(f"{cfg.dynamics}.vehicle_width must be below lane_width")
        max_offset = 0.5 * (cfg.lane_width - model.vehicle_width)
        if not 0.0 <= cfg.obstacle_offset <= max_offset + 1e-9:
            problems.append(f"obstacle_offset must lie in [0, {max_offset:g}] to stay in the lane")
        if cfg.substeps < 1 or cfg.physics_hz <= 0 or cfg.episode_length < 1:
            problems.append("need substeps >= 1, physics_hz > 0, episode_length >= 1")
        if cfg.action_mode not in ACTION_MODES:
            problems.append(
                f"action_mode must be one of {', '.join(ACTION_MODES)}, got {cfg.action_mode!r}"
            )
        if cfg.wheelbase <= 0 or cfg.max_speed <= 0:
            problems.append("need wheelbase > 0 and max_speed > 0")
        if min(cfg.max_acceleration, cfg.acceleration_rate, cfg.steering_rate) < 0:
            problems.append("need max_acceleration, acceleration_rate, steering_rate >= 0")
        if not 0 < cfg.max_steering < 90:
            problems.append("max_steering must lie in (0, 90) degrees")
        if not 0 <= cfg.obstacle_speed_min <= cfg.obstacle_speed_max:
            problems.append("need 0 <= obstacle_speed_min <= obstacle_speed_max")
        if cfg.observation_range <= 0 or cfg.heading_scale <= 0:
            problems.append("need observation_range > 0 and heading_scale > 0")
        if cfg.render_pixels_per_metre <= 0:
            problems.append("render_pixels_per_metre must be > 0")
        if cfg.obstacle_observation is not None:
            if cfg.obstacle_observation not in OBSTACLE_OBSERVATIONS:
                problems.append(
                    f"obstacle_observation must be one of {', '.join(OBSTACLE_OBSERVATIONS)} "
                    f"or null, got {cfg.obstacle_observation!r}"
                )
            elif cfg.obstacle_observation == "per_lane" and cfg.dynamics != "author":
                problems.append("obstacle_observation=per_lane needs dynamics=author")
        problems += MODELS[cfg.dynamics].problems(cfg)
        if problems:
            raise ConfigError(f"{cfg.name}: " + "; ".join(problems))

    @property
    def vehicle_of_role(self) -> Tensor:
        """``[B, n_agents]``: the learning vehicle holding role k (0 = leader) in each copy."""
        return self._vehicle_of_role.T

    @property
    def role_of_vehicle(self) -> Tensor:
        """``[B, n_agents]``: the role held by learning vehicle p in each copy."""
        return self._role_of_vehicle.T

    @property
    def dropped_obstacles(self) -> int:
        """Old obstacles that gave their slot up to a new one (author, all slots in use) since
        the env was built; the author's simulator would have kept them on the road."""
        return int(self.model.dropped)

    # ----------------------------------------------------------------------------- spawning
    def _tiled(self, draw: Callable[..., Tensor], rows: int, *args: Any) -> Tensor:
        """``draw(*args, (rows, B / tiles))`` repeated across the tiles (``random_tiles``)."""
        size = (rows, self.num_envs // self.random_tiles)
        u = draw(*args, size, generator=self.generator, device=self.device)
        return u if self.random_tiles == 1 else u.repeat(1, self.random_tiles)

    def _rand(self, rows: int) -> Tensor:
        """``[rows, B]`` uniform in [0, 1)."""
        return self._tiled(torch.rand, rows)

    def _uniform(self, rows: int, low: float, high: float) -> Tensor:
        return self._rand(rows).mul_(high - low).add_(low)

    def _random_permutation(self, size: int) -> Tensor:
        """A uniformly random permutation of ``0..size-1`` per copy, ``[size, B]``."""
        return descending_ranks(self._rand(size))

    def _random_lanes(self, rows: int) -> Tensor:
        """``[rows, B]`` uniformly random lane indices."""
        return self._tiled(torch.randint, rows, self.cfg.n_lanes)

    def _lane_centre(self, lane: Tensor) -> Tensor:
        return (lane.to(torch.float32) + 0.5) * self.cfg.lane_width

    def _spawn(self, copies: Tensor) -> None:
        """Start a new episode in the copies where ``copies`` [B] is True (roles not updated)."""
        s, n_agents = self._sim, self.n_agents
        for name, value in self.model.start_positions().items():
            target = getattr(s, name)[:n_agents]
            target.copy_(torch.where(copies, value, target))
        s.heading[:n_agents].masked_fill_(copies, 0.0)
        s.acceleration.masked_fill_(copies, 0.0)
        s.steering.masked_fill_(copies, 0.0)
        s.t.masked_fill_(copies, 0)
        self._ghost.masked_fill_(copies, False)
        self.model.spawn_obstacles(copies)

    def crashed_vehicles(self) -> Tensor:
        """``[B, n_agents]`` bool, vehicle order: overlapping another vehicle or (bicycle) off
        the road."""
        return self.model.crashed().T

    # -------------------------------------------------------------------------- observation
    def _update_roles(self) -> None:
        """Role 0 = the learning vehicle furthest ahead (SPEC 5.4); ties to the lower index."""
        self._role_of_vehicle = descending_ranks(self._sim.x[: self.n_agents])
        self._vehicle_of_role = torch.empty_like(self._role_of_vehicle).scatter_(
            0, self._role_of_vehicle, self._agent_index
        )

    def _observed_obstacles(self, dx: Tensor, dy: Tensor) -> Tensor:
        """``[A, n_observed_obstacles, B]``: the vehicle index of each learner's observed
        obstacles (module docstring, ``obstacle_observation``)."""
        n_agents = self.n_agents
        if self.obstacle_observation == "nearest":
            distance = dx[:, n_agents:].square() + dy[:, n_agents:].square()
            nearest = distance.topk(self.n_observed_obstacles, dim=1, largest=False).indices
            return nearest + n_agents
        # per lane by |dx|, lanes in order: a loop over runs of slots in consecutive lanes on
        # [A, run, B] slices (an argmin over the slot dimension of [A, O, B] is much slower on
        # CPU); ties to the lower slot
        gap = dx[:, n_agents:].abs()  # [A, O, B]
        nearest_gap = torch.full_like(gap[:, : self.n_observed_obstacles], math.inf)
        nearest = torch.zeros_like(nearest_gap, dtype=torch.long)
        for first_slot, first_lane, count in self._lane_runs:
            lanes = slice(first_lane, first_lane + count)
            slots = gap[:, first_slot : first_slot + count]
            closer = slots < nearest_gap[:, lanes]
            nearest_gap[:, lanes] = torch.where(closer, slots, nearest_gap[:, lanes])
            index = self._slot_index[first_slot : first_slot + count]
            nearest[:, lanes] = torch.where(closer, index, nearest[:, lanes])
        return nearest

    def _observe_vehicles(self) -> Tensor:
        """Observation per learning vehicle, vehicle order: ``[A, B, obs_dim]``."""
        cfg, s, n_agents = self.cfg, self._sim, self.n_agents
        vx, vy = self.model.velocities()
        half_road = 0.5 * self.road_width
        own_features = [
            s.acceleration / cfg.max_acceleration,
            s.steering / self.max_steering,
            s.x[:n_agents] / (cfg.max_speed * self.episode_seconds),
            (s.y[:n_agents] - half_road) / half_road,
            vx[:n_agents] / cfg.max_speed,
            vy[:n_agents] / cfg.max_speed,
        ]
        if cfg.observe_heading:
            own_features.append(s.heading[:n_agents] / cfg.heading_scale)
        own = torch.stack(own_features, dim=2)  # [A, B, own_features]
        # Relative features of every vehicle seen from every learning vehicle: [4, A, V, B].
        dx = s.x[None] - s.x[:n_agents, None]
        dy = s.y[None] - s.y[:n_agents, None]
        relative = torch.stack(
            (
                (dx / cfg.observation_range).clamp_(-1.0, 1.0),
                dy / self.road_width,
                (vx[None] - vx[:n_agents, None]).div_(cfg.max_speed),
                (vy[None] - vy[:n_agents, None]).div_(cfg.max_speed),
            )
        )
        # Other learning vehicles in role order: the k-th other of p holds role k + (k >= role_p).
        other_roles = self._other_slot + (self._other_slot >= self._role_of_vehicle[:, None])
        columns = [self._vehicle_of_role.gather(0, other_roles.flatten(0, 1)).view_as(other_roles)]
        if self.n_observed_obstacles:
            columns.append(self._observed_obstacles(dx, dy))
        index = torch.cat(columns, dim=1)  # [A, seen vehicles, B]
        seen = relative.gather(2, index.expand(self.RELATIVE_FEATURES, -1, -1, -1))
        parts = [own, seen.permute(1, 3, 2, 0).flatten(2)]
        if self.observe_leader_controls:
            leader = self._vehicle_of_role[:1]  # [1, B]
            controls = torch.stack(
                (
                    s.acceleration.gather(0, leader) / cfg.max_acceleration,
                    s.steering.gather(0, leader) / self.max_steering,
                ),
                dim=2,
            )  # [1, B, 2]
            is_leader = (self._role_of_vehicle == 0)[..., None]  # [A, B, 1]
            parts.append(controls.expand(n_agents, -1, -1).masked_fill(is_leader, 0.0))
        return torch.cat(parts, dim=2)

    @staticmethod
    def _in_role_order(per_vehicle: Tensor, vehicle_of_role: Tensor) -> Tensor:
        """Reorder ``[A, B, ...]`` from vehicle order to the role order ``vehicle_of_role``."""
        index = vehicle_of_role.view(*vehicle_of_role.shape, *([1] * (per_vehicle.dim() - 2)))
        return per_vehicle.gather(0, index.expand_as(per_vehicle))

    def observe(self) -> list[Tensor]:
        """The current observation per role, each ``[B, obs_dim]``."""
        return list(self._in_role_order(self._observe_vehicles(), self._vehicle_of_role))

    # ---------------------------------------------------------------------------- interface
    def reset(self, seed: int | None = None) -> list[Tensor]:
        if seed is not None:
            self.seed(seed)
        self._spawn(torch.ones(self.num_envs, dtype=torch.bool, device=self.device))
        self._reset_counters()
        self._update_roles()
        return self.observe()

    def step(self, actions: list[Tensor]) -> Step:
        self.check_actions(actions)
        cfg, s, n_agents, model = self.cfg, self._sim, self.n_agents, self.model
        role_actions = torch.stack(actions).clamp_(-1.0, 1.0)  # [A, B, 2], roles at t
        vehicle_actions = self._in_role_order(role_actions, self._role_of_vehicle)
        if cfg.action_mode == "direct":
            s.acceleration.copy_(vehicle_actions[..., 0]).mul_(cfg.max_acceleration)
            s.steering.copy_(vehicle_actions[..., 1]).mul_(self.max_steering)
            acceleration_step = steering_step = None
        else:
            acceleration_step = vehicle_actions[..., 0] * (cfg.acceleration_rate * self.dt)
            steering_step = vehicle_actions[..., 1] * (self.steering_rate * self.dt)
        crashed = torch.zeros(n_agents, self.num_envs, dtype=torch.bool, device=self.device)
        for substep in range(cfg.substeps):
            # a copy's substeps stop once a vehicle in it is done (ghost_crashes: once every
            # learning vehicle is), where the model says so
            live = None
            if self.ghost_crashes:
                acceleration_step, steering_step = self._freeze_ghosts(
                    crashed, acceleration_step, steering_step
                )
                live = ~(crashed | self._ghost).all(0) if model.stops_at_done else None
            elif model.stops_at_done:
                live = ~crashed.any(dim=0)
            model.advance(acceleration_step, steering_step, live)
            now = model.crashed(substep)
            crashed.logical_or_(now.logical_and_(~self._ghost) if self.ghost_crashes else now)
        s.t += 1
        forward_speed = s.speed[:n_agents] * torch.cos(s.heading[:n_agents])
        speed_reward = (forward_speed / cfg.max_speed).clamp_(0.0, 1.0).sub_(1.0)
        reward_vehicle = speed_reward.masked_fill_(crashed, cfg.crash_penalty)
        if self.ghost_crashes:  # the copy goes on until every learning vehicle has crashed
            self._freeze_ghosts(crashed, None, None)
            self._ghost.logical_or_(crashed)
            any_crash = self._ghost.all(dim=0)
        else:
            any_crash = crashed.any(dim=0)
        truncated = (s.t >= cfg.episode_length) & ~any_crash
        model.update_obstacles()

        roles_at_t = self._vehicle_of_role
        self._update_roles()
        obs_vehicle = self._observe_vehicles()  # o_t+1 of every vehicle, before any reset
        next_obs = self._in_role_order(obs_vehicle, roles_at_t)
        next_role = self._role_of_vehicle.gather(0, roles_at_t)
        done = any_crash | truncated
        self._count(done, any_crash, forward_speed)
        if bool(done.any()):
            self._spawn(done)
            self._update_roles()
            obs_vehicle = self._observe_vehicles()
        obs = self._in_role_order(obs_vehicle, self._vehicle_of_role)
        return Step(
            obs=list(obs),
            next_obs=list(next_obs),
            reward=reward_vehicle.gather(0, roles_at_t).T.contiguous(),
            # Per role: only a vehicle that crashed stops bootstrapping. The others' episode is
            # cut short by someone else's crash; their future is not zero, so they bootstrap.
            terminated=crashed.gather(0, roles_at_t).T.contiguous(),
            truncated=truncated,
            next_role=next_role.T.contiguous(),
            info={"crashed": crashed.gather(0, roles_at_t).T.contiguous()},
            ended=done if self.ghost_crashes else None,
        )

    # ---------------------------------------------------------------------- state and stats
    def set_state(self, **values: Tensor | float) -> None:
        """Overwrite state fields by hand (tests, scripted scenes); see :class:`HighwayState`.

        Each value broadcasts to its field's ``[B, V]`` shape, e.g.
        ``set_state(x=torch.tensor([[0., 8.]]))`` for one copy and two vehicles. A value with
        fewer columns than its field sets the first ones: the learning vehicles and the first
        obstacle slots (author: each stream's current obstacle after a reset; the other slots
        stay as they are, inactive after a reset). Roles are recomputed from the new positions.
        """
        for name, value in values.items():
            target = getattr(self.state, name)
            value = torch.as_tensor(value, dtype=target.dtype, device=self.device)
            if target.dim() == 2 and value.dim() >= 1 and value.shape[-1] < target.shape[-1]:
                target = target[:, : value.shape[-1]]
            target.copy_(value)
        self._update_roles()

    def _reset_counters(self) -> None:
        zero = torch.zeros((), device=self.device)
        self._episodes, self._crashes = zero.clone(), zero.clone()
        self._speed_sum, self._speed_samples = zero.clone(), zero.clone()
        # Only each copy's first episode counts: an evaluation steps every copy until the
        # slowest finishes, and counting the episodes restarted meanwhile would over-weight
        # short (crashed) episodes.
        self._first_episode = torch.ones(self.num_envs, dtype=torch.bool, device=self.device)

    def _count(self, done: Tensor, terminated: Tensor, forward_speed: Tensor) -> None:
        first = self._first_episode
        self._episodes += (done & first).sum()
        self._crashes += (terminated & first).sum()
        self._speed_sum += (forward_speed * first).sum()
        self._speed_samples += first.sum() * forward_speed.shape[0]
        first &= ~done

    def evaluation_info(self) -> dict[str, Any]:
        """Crash rate and mean forward speed [m/s] of every copy's first episode since the
        last reset() (what the runner's greedy evaluation plays)."""
        episodes = float(self._episodes)
        return {
            "episodes": int(episodes),
            "crash_rate": round(float(self._crashes) / episodes, 4) if episodes else None,
            "mean_forward_speed": round(
                float(self._speed_sum) / max(float(self._speed_samples), 1.0), 4
            ),
        }

    def state_dict(self) -> dict[str, Any]:
        state = super().state_dict()
        state["highway"] = vars(self.state.clone())
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        super().load_state_dict(state)
        self.set_state(**state["highway"])
        self._ghost.zero_()

    supports_ghost_crashes = True

    def ghosts(self) -> Tensor | None:
        """``[A, B]`` bool: learning vehicles that crashed in this episode and stand as ghosts
        (``ghost_crashes``), which the obstacles ignore; None where there are none."""
        return self._ghost if self.ghost_crashes and bool(self._ghost.any()) else None

    def _freeze_ghosts(
        self, crashed: Tensor, acceleration_step: Tensor | None, steering_step: Tensor | None
    ) -> tuple[Tensor | None, Tensor | None]:
        """Ghosts, and vehicles that crashed earlier in this step, stand: no speed, controls or
        control rates (returned masked)."""
        frozen = crashed | self._ghost
        if not bool(frozen.any()):
            return acceleration_step, steering_step
        s = self._sim
        s.speed[: self.n_agents].masked_fill_(frozen, 0.0)
        s.acceleration.masked_fill_(frozen, 0.0)
        s.steering.masked_fill_(frozen, 0.0)
        if acceleration_step is None or steering_step is None:
            return acceleration_step, steering_step
        return acceleration_step.masked_fill(frozen, 0.0), steering_step.masked_fill(frozen, 0.0)

    def collision_pairs(self) -> Tensor:
        """``[A, V, 1]`` or ``[A, V, B]`` bool: the (learning vehicle, vehicle) pairs the motion
        models test for collisions: every other vehicle, ghosts excepted (``ghost_crashes``;
        a ghost's own collisions are masked in :meth:`step`, off-road ones included)."""
        if self.ghosts() is None:
            return self._not_self
        ghost = torch.zeros(self.n_vehicles, self.num_envs, dtype=torch.bool, device=self.device)
        ghost[: self.n_agents] = self._ghost
        return self._not_self & ~ghost[None]

    def tile_state(self, state: dict[str, Any], tiles: int) -> dict[str, Any]:
        highway = {
            name: value.repeat(tiles, *([1] * (value.dim() - 1)))
            for name, value in state["highway"].items()
        }
        return {"generator": state["generator"], "highway": highway}

    # ------------------------------------------------------------------------------- render
    def render(self, index: int = 0) -> np.ndarray:
        """Top-down RGB image ``[H, W, 3]`` uint8 of copy ``index``, centred on its leader.

        Road grey with white edges and dashed lane lines; the leader red, followers blue
        (darker further down the hierarchy), obstacles yellow; each vehicle's front third is
        darker to show its heading. Left road edge at the top. Inactive obstacle slots are not
        drawn.
        """
        cfg = self.cfg
        x = self.state.x[index].cpu().numpy()
        y = self.state.y[index].cpu().numpy()
        heading = self.state.heading[index].cpu().numpy()
        active = self.state.active[index].cpu().numpy()
        roles = self.role_of_vehicle[index].cpu().numpy()
        scale, margin = cfg.render_pixels_per_metre, 2.0
        x0 = x[: self.n_agents].max() - cfg.render_view_behind
        width = int(round((cfg.render_view_behind + cfg.render_view_ahead) * scale))
        height = int(round((self.road_width + 2 * margin) * scale))
        world_x = x0 + (np.arange(width) + 0.5)[None, :] / scale
        world_y = self.road_width + margin - (np.arange(height) + 0.5)[:, None] / scale
        image = np.empty((height, width, 3), dtype=np.uint8)
        image[:] = (60, 130, 60)  # grass
        on_road = (world_y >= 0) & (world_y <= self.road_width)
        image[on_road[:, 0]] = (90, 90, 90)
        line = 0.12  # m, half width of painted lines
        edges = (np.abs(world_y) < line) | (np.abs(world_y - self.road_width) < line)
        image[edges[:, 0]] = (240, 240, 240)
        boundaries = np.arange(1, cfg.n_lanes) * cfg.lane_width
        lane_line = (np.abs(world_y[..., None] - boundaries) < line).any(axis=2)
        dashes = (world_x % 6.0) < 3.0
        image[lane_line & dashes] = (240, 240, 240)
        for vehicle in range(self.n_vehicles):
            if vehicle >= self.n_agents and not active[vehicle - self.n_agents]:
                continue
            c, s = math.cos(heading[vehicle]), math.sin(heading[vehicle])
            along = (world_x - x[vehicle]) * c + (world_y - y[vehicle]) * s
            across = (world_y - y[vehicle]) * c - (world_x - x[vehicle]) * s
            body = (np.abs(along) < self.half_length) & (np.abs(across) < self.half_width)
            colour = np.array(self._colour(vehicle, roles), dtype=np.float64)
            image[body] = colour.astype(np.uint8)
            image[body & (along > self.half_length / 3)] = (0.6 * colour).astype(np.uint8)
        return image

    def _colour(self, vehicle: int, roles: np.ndarray) -> tuple[int, int, int]:
        if vehicle >= self.n_agents:
            return (230, 200, 40)
        role = int(roles[vehicle])
        if role == 0:
            return (220, 40, 40)
        shade = 1.0 - 0.5 * (role - 1) / max(self.n_agents - 2, 1)
        return (int(40 * shade), int(110 * shade), int(240 * shade))
