"""Highway driving with a position-based hierarchy (SPEC 5.4, thesis sec. 5.1.2 and 3.2.3).

``B`` copies of a straight road with ``n_lanes`` lanes are simulated together with torch
tensors. ``n_agents`` learning vehicles (2 by default) drive among ``n_obstacles`` obstacle
vehicles (3 by default) that are not trained and are respawned ahead of the leading learning
vehicle once they are left behind.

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

Two vehicle models, ``dynamics`` (SPEC 5.4; docs/highway.md compares them):

``"author"`` (default): the thesis author's simulator *(gym-highway ``agent.py`` ``Car.update_c``,
``Obstacle.update``, ``highway_core.py``, ``scenario_sorted.py``; facts only, no code)*. The
heading never changes; steering only moves a vehicle sideways. Per substep, speed first, then
position with the new speed (the author's order)::

    v += acceleration dt (clipped to [0, max_speed]);  x += v dt
    y += 2 v tan(steering) / wheelbase * dt,  then y clamped to [y_min, y_max]

Sign: positive steering moves a vehicle to the driver's left, i.e. towards larger ``y`` here.
The author's code computes ``w = v tan(d) / L`` and applies ``y += vy dt`` with ``vy = -w`` and
then ``y -= w dt`` (a lateral speed ``2 w``, twice what its ``vy`` says) in pygame screen
coordinates, where ``y`` grows downwards, i.e. to the right of a car driving in +x; so its
positive steering also goes to the driver's left. Our ``y`` values equal the author's (lane
centres 1.25, 3.75, 6.25, clamp [1, 7]) in a mirrored frame: the picture is the author's
mirrored across the road axis, which changes nothing else (the road, the spawns and the
obstacles are mirror-symmetric). The clamp replaces road edges: nothing crashes there.
Vehicles are axis-aligned ``2.375 x 1.1875`` rectangles; a learning vehicle crashes when it
overlaps an obstacle or another learning vehicle (touching is no overlap, as pygame's
``colliderect``). Learning vehicles start at rest at fixed places (x = 10 in lanes 0 and 2, a
third at x = 7.5 in lane 1, more at x = 5; ``AuthorDynamics``); obstacle ``k`` keeps lane
``k mod n_lanes``, drives at a cruise speed drawn from ``[obstacle_speed_min,
obstacle_speed_max]`` and is respawned in its lane ``[obstacle_spawn_min, obstacle_spawn_max]``
ahead of the leader once it is ``respawn_behind_leader`` behind it. An obstacle with a learning
vehicle ahead of it in its lane (nearest lane centre, as the author's ``lane_id``) drives at
``min(cruise speed, that vehicle's speed)`` (the nearest such vehicle), so obstacles never
rear-end a learner. Once a vehicle in a copy is done (crashed), that copy's remaining substeps
of the step are skipped (the author's step loop breaks), which freezes the copy.

``"bicycle"`` (our harder variant; the env before SPEC 5.4 was corrected, exactly): the
kinematic bicycle model with the reference point at the centre of gravity, half-way between
the axles (``l_r = wheelbase / 2``)::

    beta = atan(l_r / wheelbase * tan(steering))        slip angle
    x' = v cos(heading + beta),  y' = v sin(heading + beta),  heading' = v sin(beta) / l_r

Each substep is integrated exactly for constant speed and steering (the path is a circular arc;
we move along its chord), with the substep's mean speed (exact for constant acceleration), so
constant-speed circles and constant-acceleration straight lines have no integration error.
Collisions: oriented rectangles with the separating axis theorem, vectorised over
``[B, n_agents, n_vehicles]`` pairs, and each learning vehicle against both road edges (leaving
the road is a crash). Learning vehicles start at random speeds in random lanes; obstacles drive
at a constant speed and are respawned in a random lane once ``obstacle_respawn_behind`` behind
the rearmost learning vehicle. Vehicles are ``4.5 x 1.2`` (``BicycleDynamics``).

In both, obstacles do not interact with each other (they may overlap, which changes nothing for
the learners), collisions are checked every substep and a collision ends the copy's episode:
``terminated`` per role marks the vehicles that crashed (no bootstrap), the others bootstrap
from their last state; at the time limit the copy is ``truncated``.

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
  vx / max_speed, vy / max_speed (author: vy is the lateral speed ``2 v tan(steering) / L``);
  with ``observe_heading`` (off by default) also heading / heading_scale;
* every other learning vehicle, in role order (4 each): relative x / observation_range (clipped to
  [-1, 1]), relative y / road width, relative vx and vy / max_speed;
* the ``min(n_observed_obstacles, n_obstacles)`` nearest obstacles (Euclidean distance),
  nearest first, same 4 relative values;
* with ``observe_leader_controls`` (on in author dynamics, SPEC 5.4; off in bicycle, today's
  observation): the leader's acceleration / max_acceleration and steering / max_steering,
  zeros in the leader's own observation. (The author's ``scenario_sorted.py`` shows every
  vehicle the controls of all vehicles ahead of it; with 2 learners that is the leader.)

Bicycle vehicle size: the thesis says easy obstacles, centred in their lanes, let agents
"travel between the lanes" and hard ones (random lateral offset) do not. With 2.5 m lanes that
needs vehicles narrower than half a lane pair's gap, so the bicycle variant uses 4.5 m x 1.2 m
vehicles (our choice before the author's 2.375 x 1.1875 were read); the hard offset 0.65 m is
the most that keeps a 1.2 m obstacle inside its lane, ``(lane_width - vehicle_width) / 2``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
import torch
from torch import Tensor

from smarl.config import EnvConfig
from smarl.envs.base import BatchedEnv, EnvSpec, Step
from smarl.registry import ENVS

ACTION_MODES = ("rate", "direct")
DYNAMICS = ("author", "bicycle")


@dataclass
class AuthorDynamics:
    """Constants of the thesis author's vehicle model and scene (SPEC 5.4; gym-highway
    ``highway_constants.py``, ``agent.py``, ``highway_core.py``, ``scenario_sorted.py``)."""

    # Axis-aligned rectangle: CAR_WIDTH x CAR_HEIGHT = 76 x 38 px at ppu = 32 px per metre.
    vehicle_length: float = 2.375  # m
    vehicle_width: float = 1.1875  # m
    # Lateral position clamp (m), the author's int(40 / 32) and int(239 / 32): no road edge.
    y_min: float = 1.0
    y_max: float = 7.0
    # Start of learning vehicle k: at rest, x = start_x[k], centred in lane start_lane[k] (our
    # lane index 0..n_lanes-1; the author's lanes 1, 3, 2, 1, 3 are lane_id - 1).
    start_x: list[float] = field(default_factory=lambda: [10.0, 10.0, 7.5, 5.0, 5.0])
    start_lane: list[int] = field(default_factory=lambda: [0, 2, 1, 0, 2])
    start_speed: float = 0.0  # m/s
    # An obstacle this far (m) behind the leader is respawned ahead of it, in its own lane: the
    # author's test "relative x < -CAR_WIDTH / ppu" in a frame that puts the leader at x = 10.
    respawn_behind_leader: float = 12.375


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
    obstacle_respawn_behind: float = 20.0  # m behind the rearmost learning vehicle -> respawn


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
    n_obstacles: int = 3  # obstacle vehicles (not trained)
    n_observed_obstacles: int = 3  # nearest obstacles per observation (at most n_obstacles)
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
    # ContinuousAction; our option, see docs/highway-bicycle-log.md).
    action_mode: str = "rate"
    physics_hz: float = 36.0  # physics substeps per second (dt = 1 / physics_hz)
    substeps: int = 9  # physics substeps per action: 36 Hz / 9 = 4 actions per second
    episode_length: int = 240  # actions per episode: 240 / 4 Hz = 60 s
    obstacle_spawn_min: float = 70.0  # m ahead of the leading learning vehicle
    obstacle_spawn_max: float = 100.0
    obstacle_speed_min: float = 5.0  # m/s, (cruise) speed drawn per obstacle life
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
    render_pixels_per_metre: float = 5.0
    render_view_behind: float = 30.0  # m behind the leader shown by render()
    render_view_ahead: float = 110.0  # m ahead of the leader shown by render()


@dataclass
class HighwayHardConfig(HighwayConfig):
    """highway_hard: obstacles at a random lateral offset inside their lane (SPEC 5.4), so that
    driving on a lane line between obstacles no longer works. 0.65 m is the most that keeps the
    bicycle's 1.2 m wide car in a 2.5 m lane (the author's code draws +-20 px = +-0.625 m)."""

    name: str = "highway_hard"
    obstacle_offset: float = 0.65


@dataclass
class HighwayState:
    """The simulation state of all copies; vehicles are learning vehicles first, then obstacles.

    Shapes: ``[B, V]`` with ``V = n_agents + n_obstacles`` for ``x``, ``y`` [m], ``heading``
    [rad], ``speed`` [m/s]; ``[B, n_agents]`` for ``acceleration`` [m/s^2] and ``steering``
    [rad] (obstacles have neither); ``[B, n_obstacles]`` for ``cruise_speed`` [m/s] (the speed
    an obstacle drives at when no learning vehicle ahead of it in its lane is slower; author
    dynamics only); ``t`` [B] long: steps since the copy's reset.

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
    t: Tensor

    def clone(self) -> HighwayState:
        return HighwayState(**{f.name: getattr(self, f.name).clone() for f in fields(self)})

    def transposed(self) -> HighwayState:
        """The same storage seen the other way round (``[V, B]`` <-> ``[B, V]``), as views."""
        return HighwayState(
            **{f.name: getattr(self, f.name).transpose(0, -1) for f in fields(self)}
        )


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


def descending_ranks(values: Tensor) -> Tensor:
    """Rank of each of the ``N`` entries of ``values`` [N, B] in descending order, per column:
    0 for the largest, ties to the lower index; a permutation of ``0..N-1`` per column.

    Counting the entries ahead of each one (``[N, N, B]`` comparisons) is several times faster
    on CPU than ``argsort`` along a short leading dimension, and needs no Python loop.
    """
    n = values.shape[0]
    index = torch.arange(n, device=values.device)
    lower_index = (index[:, None] < index[None, :])[..., None]  # [q, p, 1]: q precedes p
    ahead = values[:, None] > values[None, :]  # [q, p, B]: q is ahead of p
    ahead.logical_or_((values[:, None] == values[None, :]).logical_and_(lower_index))
    return ahead.sum(dim=0)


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
        self.author = cfg.dynamics == "author"
        model = cfg.author if self.author else cfg.bicycle
        self.vehicle_length, self.vehicle_width = model.vehicle_length, model.vehicle_width
        self.observe_leader_controls = (
            self.author if cfg.observe_leader_controls is None else cfg.observe_leader_controls
        )
        n_agents, n_obstacles = cfg.n_agents, cfg.n_obstacles
        self.n_agents, self.n_obstacles = n_agents, n_obstacles
        self.n_vehicles = n_agents + n_obstacles
        self.n_observed_obstacles = min(cfg.n_observed_obstacles, n_obstacles)
        self.dt = 1.0 / cfg.physics_hz
        self.road_width = cfg.n_lanes * cfg.lane_width
        self.half_length = 0.5 * self.vehicle_length
        self.half_width = 0.5 * self.vehicle_width
        self.rear_to_cg = 0.5 * cfg.wheelbase  # l_r
        self.max_steering = math.radians(cfg.max_steering)
        self.steering_rate = math.radians(cfg.steering_rate)
        self.episode_seconds = cfg.episode_length * cfg.substeps * self.dt
        self.own_features = self.OWN_FEATURES + int(cfg.observe_heading)
        obs_dim = self.own_features + self.RELATIVE_FEATURES * (
            n_agents - 1 + self.n_observed_obstacles
        )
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
        )
        b, dev = num_envs, self.device
        self._sim = HighwayState(  # vehicle-major: what the simulation computes on
            x=torch.zeros(self.n_vehicles, b, device=dev),
            y=torch.zeros(self.n_vehicles, b, device=dev),
            heading=torch.zeros(self.n_vehicles, b, device=dev),
            speed=torch.zeros(self.n_vehicles, b, device=dev),
            acceleration=torch.zeros(n_agents, b, device=dev),
            steering=torch.zeros(n_agents, b, device=dev),
            cruise_speed=torch.zeros(n_obstacles, b, device=dev),
            t=torch.zeros(b, dtype=torch.long, device=dev),
        )
        self.state = self._sim.transposed()  # [B, V] views of the same storage
        agent_index = torch.arange(n_agents, device=dev)
        self._agent_index = agent_index[:, None].expand(n_agents, b)
        # [A, V, 1]: pairs to test for collisions (every learning vehicle vs every other one).
        self._not_self = (agent_index[:, None] != torch.arange(self.n_vehicles, device=dev))[
            ..., None
        ]
        # The k-th other learning vehicle of p in role order holds role k + (k >= p's role).
        self._other_slot = torch.arange(n_agents - 1, device=dev)[None, :, None]
        # Author dynamics: obstacle k keeps lane k mod n_lanes, [n_obstacles, B].
        self._obstacle_lane = (torch.arange(n_obstacles, device=dev) % cfg.n_lanes)[:, None]
        self._obstacle_lane = self._obstacle_lane.expand(n_obstacles, b)
        self._vehicle_of_role = self._agent_index.clone()  # [A, B]: vehicle holding role k
        self._role_of_vehicle = self._agent_index.clone()  # [A, B]: role held by vehicle p
        self._reset_counters()
        self._spawn(torch.ones(b, dtype=torch.bool, device=dev))
        self._update_roles()

    @staticmethod
    def _validate(cfg: HighwayConfig) -> None:
        problems = []
        if cfg.n_agents < 1 or cfg.n_obstacles < 0 or cfg.n_observed_obstacles < 0:
            problems.append("need n_agents >= 1, n_obstacles >= 0 and n_observed_obstacles >= 0")
        if cfg.dynamics not in DYNAMICS:
            raise ValueError(
                f"{cfg.name}: dynamics must be one of {', '.join(DYNAMICS)}, got {cfg.dynamics!r}"
            )
        model = cfg.author if cfg.dynamics == "author" else cfg.bicycle
        if model.vehicle_width >= cfg.lane_width:
            problems.append("vehicle_width must be below lane_width")
        max_offset = 0.5 * (cfg.lane_width - model.vehicle_width)
        if not 0.0 <= cfg.obstacle_offset <= max_offset + 1e-9:
            problems.append(f"obstacle_offset must lie in [0, {max_offset:g}] to stay in the lane")
        if cfg.substeps < 1 or cfg.physics_hz <= 0 or cfg.episode_length < 1:
            problems.append("need substeps >= 1, physics_hz > 0, episode_length >= 1")
        if cfg.action_mode not in ACTION_MODES:
            problems.append(
                f"action_mode must be one of {', '.join(ACTION_MODES)}, got {cfg.action_mode!r}"
            )
        if cfg.obstacle_spawn_min > cfg.obstacle_spawn_max:
            problems.append("obstacle_spawn_min must not exceed obstacle_spawn_max")
        if cfg.dynamics == "author":
            author = cfg.author
            if not author.y_min < author.y_max:
                problems.append("author.y_min must be below author.y_max")
            if min(len(author.start_x), len(author.start_lane)) < cfg.n_agents:
                problems.append("author.start_x and author.start_lane need n_agents entries")
            if any(not 0 <= lane < cfg.n_lanes for lane in author.start_lane[: cfg.n_agents]):
                problems.append("author.start_lane entries must lie in [0, n_lanes)")
        if problems:
            raise ValueError(f"{cfg.name}: " + "; ".join(problems))

    @property
    def vehicle_of_role(self) -> Tensor:
        """``[B, n_agents]``: the learning vehicle holding role k (0 = leader) in each copy."""
        return self._vehicle_of_role.T

    @property
    def role_of_vehicle(self) -> Tensor:
        """``[B, n_agents]``: the role held by learning vehicle p in each copy."""
        return self._role_of_vehicle.T

    # ----------------------------------------------------------------------------- spawning
    def _uniform(self, rows: int, low: float, high: float) -> Tensor:
        u = torch.rand(rows, self.num_envs, generator=self.generator, device=self.device)
        return u.mul_(high - low).add_(low)

    def _random_permutation(self, size: int) -> Tensor:
        """A uniformly random permutation of ``0..size-1`` per copy, ``[size, B]``."""
        noise = torch.rand(size, self.num_envs, generator=self.generator, device=self.device)
        return descending_ranks(noise)

    def _lane_centre(self, lane: Tensor) -> Tensor:
        return (lane.to(torch.float32) + 0.5) * self.cfg.lane_width

    def _agent_starts(self) -> dict[str, Tensor]:
        """Start positions and speeds of the learning vehicles, ``[A, B]`` each."""
        cfg, n_agents, b = self.cfg, self.n_agents, self.num_envs
        if self.author:  # fixed places, at rest (the author's scenario)
            author, dev = cfg.author, self.device
            start_x = torch.tensor(author.start_x[:n_agents], device=dev)[:, None]
            start_lane = torch.tensor(author.start_lane[:n_agents], device=dev)[:, None]
            return {
                "x": start_x.expand(n_agents, b),
                "y": self._lane_centre(start_lane).expand(n_agents, b),
                "speed": torch.full((n_agents, b), author.start_speed, device=dev),
            }
        bicycle = cfg.bicycle
        rows = -(-n_agents // cfg.n_lanes)  # ceil: rows of n_lanes slots
        slot = self._random_permutation(rows * cfg.n_lanes)[:n_agents]
        row_gap = bicycle.agent_spawn_jitter + 2.0 * bicycle.vehicle_length
        row_offset = (slot // cfg.n_lanes).to(torch.float32).mul_(row_gap)
        return {
            "x": self._uniform(n_agents, 0.0, bicycle.agent_spawn_jitter).sub_(row_offset),
            "y": self._lane_centre(slot % cfg.n_lanes),
            "speed": self._uniform(n_agents, bicycle.agent_speed_min, bicycle.agent_speed_max),
        }

    def _spawn(self, copies: Tensor) -> None:
        """Start a new episode in the copies where ``copies`` [B] is True (roles not updated)."""
        cfg, s, n_agents = self.cfg, self._sim, self.n_agents
        agents = self._agent_starts()
        for name, value in agents.items():
            target = getattr(s, name)[:n_agents]
            target.copy_(torch.where(copies, value, target))
        s.heading[:n_agents].masked_fill_(copies, 0.0)
        s.acceleration.masked_fill_(copies, 0.0)
        s.steering.masked_fill_(copies, 0.0)
        s.t.masked_fill_(copies, 0)
        if self.n_obstacles:
            if self.author:  # obstacle k in lane k mod n_lanes, for its whole life
                lanes = self._obstacle_lane
            else:  # distinct lanes at the start (as far as lanes go), random lanes on respawn
                width = max(self.n_obstacles, cfg.n_lanes)
                lanes = self._random_permutation(width)[: self.n_obstacles] % cfg.n_lanes
            self._place_obstacles(copies.expand(self.n_obstacles, -1), lanes)

    def _place_obstacles(self, which: Tensor, lanes: Tensor | None = None) -> None:
        """(Re)spawn the obstacles where ``which`` [n_obstacles, B] is True, ahead of the leader,
        in ``lanes`` (random lanes where None; author dynamics: each obstacle's own lane)."""
        cfg, s, n = self.cfg, self._sim, self.n_obstacles
        if lanes is None and self.author:
            lanes = self._obstacle_lane
        elif lanes is None:
            lanes = torch.randint(
                cfg.n_lanes, (n, self.num_envs), generator=self.generator, device=self.device
            )
        leader_x = s.x[: self.n_agents].amax(dim=0)
        y = self._lane_centre(lanes)
        if cfg.obstacle_offset > 0:
            y.add_(self._uniform(n, -cfg.obstacle_offset, cfg.obstacle_offset))
        obstacles = {
            "x": self._uniform(n, cfg.obstacle_spawn_min, cfg.obstacle_spawn_max).add_(leader_x),
            "y": y,
            "speed": self._uniform(n, cfg.obstacle_speed_min, cfg.obstacle_speed_max),
        }
        for name, value in obstacles.items():
            target = getattr(s, name)[self.n_agents :]
            target.copy_(torch.where(which, value, target))
        s.cruise_speed.copy_(torch.where(which, obstacles["speed"], s.cruise_speed))
        s.heading[self.n_agents :].masked_fill_(which, 0.0)

    def _respawn_left_behind(self) -> None:
        """Respawn obstacles left behind: more than ``author.respawn_behind_leader`` behind the
        leader (author) or ``bicycle.obstacle_respawn_behind`` behind the last learner."""
        if not self.n_obstacles:
            return
        x = self._sim.x
        if self.author:
            reference = x[: self.n_agents].amax(dim=0) - self.cfg.author.respawn_behind_leader
        else:
            reference = x[: self.n_agents].amin(dim=0) - self.cfg.bicycle.obstacle_respawn_behind
        left_behind = x[self.n_agents :] < reference
        if bool(left_behind.any()):
            self._place_obstacles(left_behind)

    # ------------------------------------------------------------------------------ physics
    def _advance_author(
        self, acceleration_step: Tensor | None, steering_step: Tensor | None, live: Tensor
    ) -> None:
        """One substep of the author's model (module docstring): action rates (none in direct
        mode), speed, then position with the new speed, lateral clamp; obstacles at their
        cruise speed or that of the nearest learning vehicle ahead in their lane if slower.
        Copies where ``live`` [B] bool is False (a vehicle is done) stay frozen."""
        cfg, s, n_agents = self.cfg, self._sim, self.n_agents
        live = live.to(s.x.dtype)
        live_dt = live * self.dt  # [B]: dt, or 0 where the author's loop would have stopped
        if acceleration_step is not None and steering_step is not None:
            s.acceleration.addcmul_(acceleration_step, live)
            s.acceleration.clamp_(-cfg.max_acceleration, cfg.max_acceleration)
            s.steering.addcmul_(steering_step, live).clamp_(-self.max_steering, self.max_steering)
        speed = s.speed[:n_agents]
        speed.addcmul_(s.acceleration, live_dt).clamp_(0.0, cfg.max_speed)
        s.x[:n_agents].addcmul_(speed, live_dt)
        # Lateral speed 2 v tan(steering) / L, positive = towards larger y (the driver's left);
        # the author's code moves y by -w dt twice per substep (vy = -w, then y -= w dt) in a
        # frame whose y points to the driver's right, see the module docstring.
        lateral = torch.tan(s.steering).mul_(speed).mul_(2.0 / cfg.wheelbase)
        s.y[:n_agents].addcmul_(lateral, live_dt).clamp_(cfg.author.y_min, cfg.author.y_max)
        if self.n_obstacles:
            obstacle_speed = self._obstacle_speeds()
            s.speed[n_agents:].copy_(obstacle_speed)
            s.x[n_agents:].addcmul_(obstacle_speed, live_dt)

    def _lanes(self) -> Tensor:
        """``[V, B]`` long: the lane whose centre is nearest to each vehicle (the author's
        ``lane_id - 1``; an obstacle's is its spawn lane, as its offset keeps it inside)."""
        lane = self._sim.y.div(self.cfg.lane_width).floor_()
        return lane.clamp_(0, self.cfg.n_lanes - 1).long()

    def _obstacle_speeds(self) -> Tensor:
        """``[n_obstacles, B]``: ``min(cruise speed, speed of the nearest learning vehicle
        ahead in the obstacle's lane)`` (the author's ``Obstacle.update``; SPEC 5.4)."""
        s, n_agents = self._sim, self.n_agents
        lanes = self._lanes()
        same_lane = lanes[:n_agents, None] == lanes[None, n_agents:]  # [A, O, B]
        gap = s.x[:n_agents, None] - s.x[None, n_agents:]  # [A, O, B]: learner ahead if > 0
        ahead = same_lane.logical_and_(gap > 0)
        nearest = gap.masked_fill_(~ahead, math.inf).argmin(dim=0)  # [O, B]
        ahead_speed = s.speed[:n_agents].gather(0, nearest)
        slower = torch.minimum(s.cruise_speed, ahead_speed)
        return torch.where(ahead.any(dim=0), slower, s.cruise_speed)

    def _advance_bicycle(
        self, acceleration_step: Tensor | None, steering_step: Tensor | None
    ) -> None:
        """One physics substep of ``dt``: action rates (none in direct mode), bicycle model,
        obstacles straight on."""
        cfg, s, dt, n_agents = self.cfg, self._sim, self.dt, self.n_agents
        if acceleration_step is not None and steering_step is not None:
            s.acceleration.add_(acceleration_step)
            s.acceleration.clamp_(-cfg.max_acceleration, cfg.max_acceleration)
            s.steering.add_(steering_step).clamp_(-self.max_steering, self.max_steering)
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
        if self.n_obstacles:
            s.x[n_agents:].add_(s.speed[n_agents:], alpha=dt)

    def _crashed(self) -> Tensor:
        """``[A, B]`` bool: learning vehicle overlapping another vehicle or (bicycle) off the
        road."""
        return self._crashed_author() if self.author else self._crashed_bicycle()

    def _crashed_author(self) -> Tensor:
        """Axis-aligned overlap of equal rectangles: |dx| < length and |dy| < width."""
        s, n_agents = self._sim, self.n_agents
        near_x = (s.x[None] - s.x[:n_agents, None]).abs_().lt_(self.vehicle_length)
        near_y = (s.y[None] - s.y[:n_agents, None]).abs_().lt_(self.vehicle_width)
        return near_x.logical_and_(near_y).logical_and_(self._not_self).any(dim=1)

    def _crashed_bicycle(self) -> Tensor:
        s, n_agents = self._sim, self.n_agents
        heading_a, y_a = s.heading[:n_agents], s.y[:n_agents]
        overlap = rectangles_overlap(
            s.x[None] - s.x[:n_agents, None],
            s.y[None] - y_a[:, None],
            heading_a[:, None],
            s.heading[None],
            self.half_length,
            self.half_width,
        )
        hit = overlap.logical_and_(self._not_self).any(dim=1)
        lateral_extent = torch.sin(heading_a).abs_().mul_(self.half_length)
        lateral_extent.add_(torch.cos(heading_a).abs_(), alpha=self.half_width)
        off_road = (y_a < lateral_extent).logical_or_(y_a > self.road_width - lateral_extent)
        return hit.logical_or_(off_road)

    def crashed_vehicles(self) -> Tensor:
        """``[B, n_agents]`` bool, vehicle order: overlapping another vehicle or (bicycle) off
        the road."""
        return self._crashed().T

    # -------------------------------------------------------------------------- observation
    def _update_roles(self) -> None:
        """Role 0 = the learning vehicle furthest ahead (SPEC 5.4); ties to the lower index."""
        self._role_of_vehicle = descending_ranks(self._sim.x[: self.n_agents])
        self._vehicle_of_role = torch.empty_like(self._role_of_vehicle).scatter_(
            0, self._role_of_vehicle, self._agent_index
        )

    def _observe_vehicles(self) -> Tensor:
        """Observation per learning vehicle, vehicle order: ``[A, B, obs_dim]``."""
        cfg, s, n_agents = self.cfg, self._sim, self.n_agents
        if self.author:  # heading 0: vx is the speed, vy the lateral speed (learners only)
            vx = s.speed
            vy = torch.zeros_like(s.speed)
            vy[:n_agents] = torch.tan(s.steering).mul_(s.speed[:n_agents]).mul_(2 / cfg.wheelbase)
        else:
            vx = s.speed * torch.cos(s.heading)
            vy = s.speed * torch.sin(s.heading)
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
            distance = dx[:, n_agents:].square() + dy[:, n_agents:].square()
            nearest = distance.topk(self.n_observed_obstacles, dim=1, largest=False).indices
            columns.append(nearest + n_agents)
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
        cfg, s, n_agents = self.cfg, self._sim, self.n_agents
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
        for _ in range(cfg.substeps):
            if self.author:  # a copy's substeps stop once a vehicle in it is done (author)
                self._advance_author(acceleration_step, steering_step, ~crashed.any(dim=0))
            else:  # the bicycle variant runs all substeps, as before SPEC 5.4 was corrected
                self._advance_bicycle(acceleration_step, steering_step)
            crashed.logical_or_(self._crashed())
        s.t += 1
        forward_speed = s.speed[:n_agents] * torch.cos(s.heading[:n_agents])
        speed_reward = (forward_speed / cfg.max_speed).clamp_(0.0, 1.0).sub_(1.0)
        reward_vehicle = speed_reward.masked_fill_(crashed, cfg.crash_penalty)
        any_crash = crashed.any(dim=0)
        truncated = (s.t >= cfg.episode_length) & ~any_crash
        self._respawn_left_behind()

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
        )

    # ---------------------------------------------------------------------- state and stats
    def set_state(self, **values: Tensor | float) -> None:
        """Overwrite state fields by hand (tests, scripted scenes); see :class:`HighwayState`.

        Each value broadcasts to its field's ``[B, V]`` shape, e.g.
        ``set_state(x=torch.tensor([[0., 8.]]))`` for one copy and two vehicles. Roles are
        recomputed from the new positions.
        """
        for name, value in values.items():
            target = getattr(self.state, name)
            target.copy_(torch.as_tensor(value, dtype=target.dtype, device=self.device))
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

    # ------------------------------------------------------------------------------- render
    def render(self, index: int = 0) -> np.ndarray:
        """Top-down RGB image ``[H, W, 3]`` uint8 of copy ``index``, centred on its leader.

        Road grey with white edges and dashed lane lines; the leader red, followers blue
        (darker further down the hierarchy), obstacles yellow; each vehicle's front third is
        darker to show its heading. Left road edge at the top.
        """
        cfg = self.cfg
        x = self.state.x[index].cpu().numpy()
        y = self.state.y[index].cpu().numpy()
        heading = self.state.heading[index].cpu().numpy()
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
