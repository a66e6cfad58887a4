"""The thesis author's highway simulator (``dynamics=author``, the default; SPEC 5.4).

Facts read from gym-highway (``agent.py`` ``Car.update_c`` and ``Obstacle.update``,
``highway_core.py`` ``HighwaySimulator.act`` and ``check_collisions``, ``scenario_sorted.py``,
``highway_env.py``; branch ``driving_varying_fgs``, the thesis's code), no code copied.

Motion. The heading never changes; steering only moves a vehicle sideways. Per substep of
``dt``, speed first, then position with the new speed (the author's order)::

    v += acceleration dt (clipped to [0, max_speed]);  x += v dt
    y += 2 v tan(steering) / wheelbase * dt,  then y clamped to [y_min, y_max]

The author computes ``w = v tan(d) / L``, sets ``vy = -w``, moves ``y += vy dt`` and then
``y -= w dt`` again (a lateral speed ``2 w``) in pygame screen coordinates, whose ``y`` grows
downwards, i.e. to the right of a car driving in +x; so his positive steering moves a car to
the driver's left. **Our frame** is his mirrored across the road axis: ``y`` grows to the
driver's left (from the right road edge), positive steering moves towards larger ``y``; lane
centres 1.25, 3.75, 6.25 and the clamp [1, 7] are his numbers. The clamp replaces road edges:
nothing crashes there.

Observed lateral speed. The author observes ``vy = -w`` in his frame: half the speed that moves
the car, pointing the way it moves. Ours is the same in our frame, ``vy = +w = v tan(d) / L``
towards larger ``y`` (``observe_full_lateral_speed=true``: the speed that moves it, ``2 w``,
our observation before issue 33). Obstacles have ``vy = 0``.

Collisions. Vehicles are axis-aligned ``2.375 x 1.1875`` rectangles; a learning vehicle crashes
when it overlaps an obstacle or another learning vehicle (touching is no overlap, as pygame's
``colliderect``). The author checks every substep, the first after a reset included: his
``collision_count_lock`` is set at a reset and released at the end of the next ``act()``, which
runs before that substep's ``check_collisions()``, so it never skips one in his continuous
multi-agent env. ``check_first_substep=false`` skips that check (SPEC 5.4's reading of the
lock). With the default start (at rest, 2.5 m or more apart, obstacles 60 m ahead) nothing can
collide in that substep either way. Once a vehicle in a copy is done, that copy's remaining
substeps of the step are skipped (the author's step loop breaks), which freezes the copy.

Start. Learning vehicles start at rest at fixed places: x = 10 in lanes 0 and 2, a third at
x = 7.5 in lane 1, more at x = 5 (``start_x``, ``start_lane``).

Obstacles. Obstacle ``k`` of ``n_obstacles`` is a *stream* in lane ``k mod n_lanes`` (the
author has 3, one per lane). A stream has one *current* obstacle, spawned
``uniform(obstacle_spawn_min, obstacle_spawn_max)`` = 60-90 ahead of the leader (the author's
``uniform(70, 100)`` in a camera frame that holds the leader at x = 10), centred in its lane
plus ``uniform(-obstacle_offset, obstacle_offset)`` (hard: his +-20 px = +-0.625), at a cruise
speed ``uniform(obstacle_speed_min, obstacle_speed_max)``. Once the current one is
``respawn_behind_leader`` (12.375) behind the leader, a new current one is spawned and the old
one drives on at ``min(its speed then, the new one's cruise speed)`` until the *last* learning
vehicle is ``remove_behind_last`` (14.375) past it; then it leaves the road. So a lane can
hold several obstacles. Every obstacle drives at ``min(cruise speed, speed of the nearest
learning vehicle ahead of it in its lane)`` (a learner's lane: the nearest lane centre, the
author's ``lane_id``), so obstacles never rear-end a learner.

Obstacle slots. Each copy has ``slots_per_obstacle`` slots per stream (slot ``j * n_obstacles +
k`` belongs to stream ``k``): its current obstacle and old ones still on the road. A slot not
in use is *inactive*: at ``x = -1e6``, at rest, never near a learner, so it never collides and
is never observed. When a stream spawns with every slot in use, the old obstacle farthest from
every learning vehicle gives its slot up (``HighwayEnv.dropped_obstacles`` counts these, the
one place where we differ from the author's unbounded list). ``slots_per_obstacle=1`` is the
env before issue 33: the obstacle itself is respawned ahead, once 12.375 behind the leader.
Spawns and removals are checked once per step, after its substeps (the author: every substep;
at most 0.22 s later, which moves nothing that can touch a learner).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import torch
from torch import Tensor

from smarl.envs.highway_motion import MotionModel

if TYPE_CHECKING:
    from smarl.envs.highway import HighwayConfig, HighwayEnv

INACTIVE_X = -1.0e6  # m: where an obstacle slot not in use waits


@dataclass
class AuthorDynamics:
    """Constants of the thesis author's vehicle model and scene (SPEC 5.4; gym-highway
    ``highway_constants.py``, ``agent.py``, ``highway_core.py``, ``scenario_sorted.py``)."""

    # Axis-aligned rectangle: CAR_WIDTH x CAR_HEIGHT = 76 x 38 px at ppu = 32 px per metre.
    vehicle_length: float = 2.375  # m
    vehicle_width: float = 1.1875  # m
    # Lateral position clamp (m), the author's int(40 / 32) and int(239 / 32) on his 7.5 m,
    # three-lane road: no road edge. null y_max = the road's width less 0.5 m (his 7 for three
    # lanes), so that a car cannot drive beside a narrower road (n_lanes=2: 4.5).
    y_min: float = 1.0
    y_max: float | None = None
    # Start of learning vehicle k: at rest, x = start_x[k], centred in lane start_lane[k] (our
    # lane index 0..n_lanes-1; the author's lanes 1, 3, 2, 1, 3 are lane_id - 1).
    start_x: list[float] = field(default_factory=lambda: [10.0, 10.0, 7.5, 5.0, 5.0])
    start_lane: list[int] = field(default_factory=lambda: [0, 2, 1, 0, 2])
    start_speed: float = 0.0  # m/s
    # Obstacles are spawned this far (m) ahead of the leader: the author's uniform(70, 100) in
    # a frame holding the leader at x = 10 (70 / 100: SPEC 5.4's first reading, before issue 33).
    obstacle_spawn_min: float = 60.0
    obstacle_spawn_max: float = 90.0
    # A stream's current obstacle this far (m) behind the leader is replaced by a new one ahead:
    # the author's test "relative x < -CAR_WIDTH / ppu" in the frame with the leader at x = 10.
    respawn_behind_leader: float = 12.375
    # An old obstacle leaves the road once the last learner is this far (m) past it: the
    # author's -CAR_WIDTH / ppu - 10 - 2.
    remove_behind_last: float = 14.375
    # Slots per obstacle stream (its current obstacle and old ones still on the road); 1 = the
    # obstacle itself respawned ahead (the env before issue 33). See the module docstring: with
    # 4 the overtake driver's returns are those of 8 (no slot ever given up) to 0.3.
    slots_per_obstacle: int = 4
    # Observe the lateral speed that moves the car, 2 v tan(d) / L (before issue 33), instead of
    # the author's vy, half of it.
    observe_full_lateral_speed: bool = False
    # Check collisions in the first substep after a reset (the author's code does; false skips
    # it, SPEC 5.4's reading of collision_count_lock). See the module docstring.
    check_first_substep: bool = True


def lateral_limit(cfg: HighwayConfig) -> float:
    """The clamp's upper end, ``author.y_max`` or (null) the road's width less 0.5 m."""
    y_max = cfg.author.y_max
    return cfg.n_lanes * cfg.lane_width - 0.5 if y_max is None else float(y_max)


class AuthorModel(MotionModel):
    """``dynamics=author``: see the module docstring."""

    name = "author"
    stops_at_done = True  # the author's step loop breaks once a vehicle is done
    observe_leader_controls = True  # SPEC 5.4, the author's scenario_sorted.py
    obstacle_observation = "per_lane"  # the author's scenario_sorted.py

    def __init__(self, env: HighwayEnv) -> None:
        super().__init__(env)
        cfg, dev = env.cfg, env.device
        self.streams = cfg.n_obstacles
        self.slots = cfg.author.slots_per_obstacle
        n_slots = self.streams * self.slots
        # [O, 1]: the lane of each obstacle slot, slot j * streams + k in lane k mod n_lanes.
        self.slot_lane = (torch.arange(n_slots, device=dev) % max(self.streams, 1))[:, None]
        self.slot_lane = self.slot_lane % cfg.n_lanes
        self.lane_centre = env._lane_centre(self.slot_lane[: self.streams])  # [K, 1]
        self.slot_index = torch.arange(self.slots, device=dev)[:, None, None]  # [J, 1, 1]
        self.y_max = lateral_limit(cfg)

    @staticmethod
    def constants(cfg: HighwayConfig) -> AuthorDynamics:
        return cfg.author

    @staticmethod
    def obstacle_slots(cfg: HighwayConfig) -> int:
        return cfg.n_obstacles * cfg.author.slots_per_obstacle

    @staticmethod
    def problems(cfg: HighwayConfig) -> list[str]:
        author, problems = cfg.author, []
        road_width = cfg.n_lanes * cfg.lane_width
        y_max = lateral_limit(cfg)
        if not author.y_min < y_max:
            problems.append(f"author.y_min must be below author.y_max ({y_max:g})")
        if y_max > road_width or author.y_min < 0:
            problems.append(
                f"author.y_min and author.y_max ({author.y_min:g}, {y_max:g}) must lie on the "
                f"road, [0, n_lanes * lane_width = {road_width:g}]"
            )
        bad_lanes = [
            lane for lane in author.start_lane[: cfg.n_agents] if not 0 <= lane < cfg.n_lanes
        ]
        if bad_lanes:
            problems.append(
                f"author.start_lane {bad_lanes} of the first n_agents = {cfg.n_agents} lies "
                f"outside the road's lanes 0..{cfg.n_lanes - 1}"
            )
        if min(len(author.start_x), len(author.start_lane)) < cfg.n_agents:
            problems.append(
                f"author.start_x and author.start_lane need n_agents = {cfg.n_agents} entries"
            )
        if author.obstacle_spawn_min > author.obstacle_spawn_max:
            problems.append("author.obstacle_spawn_min must not exceed author.obstacle_spawn_max")
        if author.slots_per_obstacle < 1:
            problems.append("author.slots_per_obstacle must be >= 1")
        if author.respawn_behind_leader < 0 or author.remove_behind_last < 0:
            problems.append(
                "need author.respawn_behind_leader >= 0, author.remove_behind_last >= 0"
            )
        return problems

    # ----------------------------------------------------------------------- episodes
    def start_positions(self) -> dict[str, Tensor]:
        """Fixed places, at rest (the author's scenario)."""
        env, author = self.env, self.cfg.author
        n_agents, b, dev = env.n_agents, env.num_envs, env.device
        start_x = torch.tensor(author.start_x[:n_agents], device=dev)[:, None]
        start_lane = torch.tensor(author.start_lane[:n_agents], device=dev)[:, None]
        return {
            "x": start_x.expand(n_agents, b),
            "y": env._lane_centre(start_lane).expand(n_agents, b),
            "speed": torch.full((n_agents, b), author.start_speed, device=dev),
        }

    def spawn_obstacles(self, copies: Tensor) -> None:
        """Every slot of the copies inactive, then one current obstacle per stream in its first
        slot."""
        if not self.streams:
            return
        self._deactivate(copies.expand(self.streams * self.slots, -1))
        first = torch.zeros(self.slots, self.streams, 1, dtype=torch.bool, device=self.env.device)
        first[0] = True
        self._spawn((first & copies).flatten(0, 1), self._draw())

    def _deactivate(self, which: Tensor) -> None:
        """Slots where ``which`` [O, B] is True leave the road."""
        s, n_agents = self.env._sim, self.env.n_agents
        s.x[n_agents:].masked_fill_(which, INACTIVE_X)
        s.speed[n_agents:].masked_fill_(which, 0.0)
        s.cruise_speed.masked_fill_(which, 0.0)
        s.active.masked_fill_(which, False)
        s.current.masked_fill_(which, False)

    def _draw(self) -> dict[str, Tensor]:
        """A new current obstacle for every stream, ``[K, B]`` each: ahead of the leader, in
        the stream's lane (hard: offset), a new cruise speed."""
        env, cfg, author = self.env, self.cfg, self.cfg.author
        k = self.streams
        y = self.lane_centre.expand(k, env.num_envs).clone()
        if cfg.obstacle_offset > 0:
            y.add_(env._uniform(k, -cfg.obstacle_offset, cfg.obstacle_offset))
        spawn = env._uniform(k, author.obstacle_spawn_min, author.obstacle_spawn_max)
        speed = env._uniform(k, cfg.obstacle_speed_min, cfg.obstacle_speed_max)
        leader_x = env._sim.x[: env.n_agents].amax(dim=0)
        return {"x": spawn.add_(leader_x), "y": y, "speed": speed, "cruise_speed": speed}

    def _spawn(self, which: Tensor, new: dict[str, Tensor]) -> None:
        """The obstacles ``new`` (:meth:`_draw`) become current in the slots where ``which``
        [O, B] is True (at most one slot per stream and copy)."""
        s, n_agents, j, k = self.env._sim, self.env.n_agents, self.slots, self.streams
        which3 = which.view(j, k, -1)
        for name, value in new.items():
            target = getattr(s, name)
            target = (target if name == "cruise_speed" else target[n_agents:]).view(j, k, -1)
            target.copy_(torch.where(which3, value, target))
        s.active.logical_or_(which)
        s.current.logical_or_(which)

    def update_obstacles(self) -> None:
        """Old obstacles the last learner left ``remove_behind_last`` behind leave the road; a
        current one ``respawn_behind_leader`` behind the leader is replaced (module docstring)."""
        if not self.streams:
            return
        env, author, s = self.env, self.cfg.author, self.env._sim
        n_agents, j, k, b = env.n_agents, self.slots, self.streams, env.num_envs
        x, learners_x = s.x[n_agents:], s.x[:n_agents]
        ghosts = env.ghosts()  # (branch rollouts) crashed learners the obstacles ignore
        last_x = learners_x if ghosts is None else learners_x.masked_fill(ghosts, math.inf)
        lead_x = learners_x if ghosts is None else learners_x.masked_fill(ghosts, -math.inf)
        active, current = s.active, s.current
        past_last = x < last_x.amin(dim=0) - author.remove_behind_last
        gone = active & ~current & past_last
        due = current & (x < lead_x.amax(dim=0) - author.respawn_behind_leader)
        any_gone, any_due = torch.stack((gone.any(), due.any())).tolist()
        if not any_due:
            if any_gone:
                self._deactivate(gone)
            return
        # The old current obstacle drives on at min(its speed now, the new one's cruise speed).
        new = self._draw()
        due3 = due.view(j, k, b)
        cruise3 = s.cruise_speed.view(j, k, b)
        slower = torch.minimum(new["speed"], s.speed[n_agents:].view(j, k, b))
        cruise3.copy_(torch.where(due3, slower, cruise3))
        current.logical_and_(~due)
        gone.logical_or_(due & past_last)  # already past the last learner: leaves at once
        self._deactivate(gone)
        # The new one's slot: the stream's first free one, else the old obstacle farthest from
        # every learning vehicle gives its slot up.
        free = ~active.view(j, k, b)
        has_free = free.any(dim=0)
        first_free = free.to(torch.uint8).argmax(dim=0)
        distance = (x[None] - last_x[:, None]).abs_().amin(dim=0)
        distance.masked_fill_(~(active & ~current), -1.0)
        farthest = distance.view(j, k, b).argmax(dim=0)
        due_stream = due3.any(dim=0)
        self.dropped += (due_stream & ~has_free).sum()
        slot = torch.where(has_free, first_free, farthest)
        self._spawn(((self.slot_index == slot) & due_stream).flatten(0, 1), new)

    # ------------------------------------------------------------------------ physics
    def advance(
        self,
        acceleration_step: Tensor | None,
        steering_step: Tensor | None,
        live: Tensor | None,
    ) -> None:
        """Action rates (none in direct mode), speed, then position with the new speed,
        lateral clamp; obstacles at their cruise speed or that of the nearest learning vehicle
        ahead in their lane if slower. Copies where ``live`` [B] is False stay frozen."""
        env, cfg, s = self.env, self.cfg, self.env._sim
        n_agents = env.n_agents
        assert live is not None  # stops_at_done: the env passes which copies still run
        live = live.to(s.x.dtype)
        live_dt = live * env.dt  # [B]: dt, or 0 where the author's loop would have stopped
        if acceleration_step is not None and steering_step is not None:
            s.acceleration.addcmul_(acceleration_step, live)
            s.acceleration.clamp_(-cfg.max_acceleration, cfg.max_acceleration)
            s.steering.addcmul_(steering_step, live).clamp_(-env.max_steering, env.max_steering)
        speed = s.speed[:n_agents]
        speed.addcmul_(s.acceleration, live_dt).clamp_(0.0, cfg.max_speed)
        s.x[:n_agents].addcmul_(speed, live_dt)
        # Lateral speed 2 v tan(steering) / L towards larger y (the driver's left), see the
        # module docstring for the author's frame.
        lateral = torch.tan(s.steering).mul_(speed).mul_(2.0 / cfg.wheelbase)
        s.y[:n_agents].addcmul_(lateral, live_dt).clamp_(cfg.author.y_min, self.y_max)
        if self.streams:
            obstacle_speed = self._obstacle_speeds()
            s.speed[n_agents:].copy_(obstacle_speed)
            s.x[n_agents:].addcmul_(obstacle_speed, live_dt)

    def _obstacle_speeds(self) -> Tensor:
        """``[O, B]``: ``min(cruise speed, speed of the nearest learning vehicle ahead in the
        obstacle's lane)`` (the author's ``Obstacle.update``; inactive slots: 0).

        A loop over the few learning vehicles on ``[O, B]`` tensors: an ``argmin`` over the
        learner dimension of ``[A, O, B]`` is ~40x slower on CPU (its leading dimension is
        strided). Ties go to the lower learner index, as ``argmin`` would."""
        s, n_agents, cfg = self.env._sim, self.env.n_agents, self.cfg
        lanes = s.y[:n_agents].div(cfg.lane_width).floor_().clamp_(0, cfg.n_lanes - 1).long()
        obstacles_x = s.x[n_agents:]
        nearest_gap = torch.full_like(obstacles_x, math.inf)
        ahead_speed = s.cruise_speed.clone()  # no learner ahead: the cruise speed
        ghosts = self.env.ghosts()
        for learner in range(n_agents):
            gap = s.x[learner] - obstacles_x  # [O, B]: the learner is ahead if > 0
            closer = (lanes[learner] == self.slot_lane).logical_and_(gap > 0)
            if ghosts is not None:
                closer.logical_and_(~ghosts[learner])
            closer.logical_and_(gap < nearest_gap)
            nearest_gap = torch.where(closer, gap, nearest_gap)
            ahead_speed = torch.where(closer, s.speed[learner], ahead_speed)
        return torch.minimum(s.cruise_speed, ahead_speed)

    def crashed(self, substep: int = 1) -> Tensor:
        """Axis-aligned overlap of equal rectangles: |dx| < length and |dy| < width (not in
        a reset's first substep where ``check_first_substep`` is off)."""
        env, s, n_agents = self.env, self.env._sim, self.env.n_agents
        near_x = (s.x[None] - s.x[:n_agents, None]).abs_().lt_(self.vehicle_length)
        near_y = (s.y[None] - s.y[:n_agents, None]).abs_().lt_(self.vehicle_width)
        hit = near_x.logical_and_(near_y).logical_and_(env.collision_pairs()).any(dim=1)
        if substep == 0 and not self.cfg.author.check_first_substep:
            hit.logical_and_(s.t != 0)
        return hit

    # -------------------------------------------------------------------- observation
    def velocities(self) -> tuple[Tensor, Tensor]:
        """Heading 0: ``vx`` is the speed; ``vy`` the author's ``w`` (or ``2 w``) for
        learning vehicles, 0 for obstacles."""
        s, n_agents = self.env._sim, self.env.n_agents
        vy = torch.zeros_like(s.speed)
        scale = (2.0 if self.cfg.author.observe_full_lateral_speed else 1.0) / self.cfg.wheelbase
        vy[:n_agents] = torch.tan(s.steering).mul_(s.speed[:n_agents]).mul_(scale)
        return s.speed, vy

    def obstacle_lanes(self) -> list[int]:
        return self.slot_lane.flatten().tolist()
