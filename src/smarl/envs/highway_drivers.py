"""Hand-written highway drivers, for scale: what the learned policies' returns compare with.

    python -m smarl.envs.highway_drivers [--env highway_easy|highway_hard] [--copies 512]
        [--action-mode rate|direct] [--dynamics author|bicycle]

Prints, per driver, the mean return of each role over ``--copies`` whole episodes (one per
copy), the fraction of episodes that ended in a crash and the mean forward speed [m/s]:

* ``zero``: every action 0 (keep the initial speed and a straight heading; crashes into the
  first slower obstacle in its lane);
* ``follow``: lane keeping, no lane change, speed matched to the vehicle ahead (never faster
  than a safe gap allows);
* ``overtake``: ``follow`` plus a change to the adjacent lane with the largest free gap when
  the own lane is blocked, at up to max_speed;
* ``lane_line``: full throttle, each learning vehicle holding an inner lane line (issue 33): the
  one nearest to where it starts, ties to the lower line. With the author's start (lanes 0 and
  2 at x = 10, a third in lane 1 at x = 7.5, more at x = 5) that is y = 2.5 and y = 5.0 for the
  first two, and the third drives 2.5 m behind the first on y = 2.5 (more: 2.5 m behind those
  on their side's line); all accelerate alike, so the gaps stay. Between two centred obstacles
  in adjacent lanes a 1.1875 m wide car on the line has 6 cm to either side (highway_easy);
  highway_hard's offsets close that corridor.

The drivers read the simulation state directly (positions of every vehicle), so they are an
upper reference for what a policy that sees the SPEC 5.4 observation could do, not a baseline
that plays by the same rules.
"""

from __future__ import annotations

import argparse
import math

import torch

from smarl.envs.highway import HighwayEnv
from smarl.registry import ENVS

LOOKAHEAD = 200.0  # m: a free lane's gap
GAP_LENGTHS = 12.0 / 4.5  # following gap in car lengths


def lane_gaps(env: HighwayEnv) -> tuple[torch.Tensor, torch.Tensor]:
    """Per copy, learning vehicle and lane: the gap to the nearest vehicle ahead in that lane
    [m] and its speed, ``[B, A, L]`` each (``LOOKAHEAD`` and max_speed where the lane is free)."""
    cfg, s = env.cfg, env.state
    a = env.n_agents
    centres = (torch.arange(cfg.n_lanes) + 0.5) * cfg.lane_width  # [L]
    dx = s.x[:, None, :] - s.x[:, :a, None]  # [B, A, V]: others relative to each agent
    in_lane = (s.y[:, None, :, None] - centres).abs() < 0.5 * cfg.lane_width + env.vehicle_width
    ahead = (dx > -env.vehicle_length)[..., None] & in_lane  # [B, A, V, L]
    ahead &= ~torch.eye(a, s.x.shape[1], dtype=torch.bool)[None, :, :, None]  # not itself
    gap = torch.where(ahead, dx[..., None], torch.full_like(ahead, LOOKAHEAD, dtype=dx.dtype))
    gap, nearest = gap.min(dim=2)  # [B, A, L]
    speed = s.speed[:, None, :, None].expand_as(ahead).gather(2, nearest[:, :, None]).squeeze(2)
    return gap, torch.where(gap < LOOKAHEAD, speed, torch.full_like(speed, cfg.max_speed))


def drive(env: HighwayEnv, overtake: bool) -> torch.Tensor:
    """Actions ``[B, A, 2]`` per learning vehicle (not per role) for lane keeping, a safe
    following speed and (``overtake``) lane changes, for the env's ``action_mode`` (rates that
    reach the desired acceleration and steering within one step, or those values directly)."""
    cfg, s = env.cfg, env.state
    a = env.n_agents
    x_y, speed = s.y[:, :a], s.speed[:, :a]
    lane = (x_y / cfg.lane_width).floor().clamp(0, cfg.n_lanes - 1).long()  # [B, A]
    gap, lead_speed = lane_gaps(env)
    own_gap = gap.gather(2, lane[..., None]).squeeze(2)
    target = lane
    if overtake:
        # the adjacent lane (or the own one) with the largest gap, when the own lane is blocked
        best = lane.clone()
        best_gap = own_gap.clone()
        for step in (-1, 1):
            other = (lane + step).clamp(0, cfg.n_lanes - 1)
            other_gap = gap.gather(2, other[..., None]).squeeze(2)
            better = (other_gap > best_gap + 10.0) & (own_gap < 60.0)
            best = torch.where(better, other, best)
            best_gap = torch.where(better, other_gap, best_gap)
        target = best
    y_target = (target.float() + 0.5) * cfg.lane_width
    target_gap = torch.minimum(own_gap, gap.gather(2, target[..., None]).squeeze(2))
    target_lead = torch.where(
        own_gap <= gap.gather(2, target[..., None]).squeeze(2),
        lead_speed.gather(2, lane[..., None]).squeeze(2),
        lead_speed.gather(2, target[..., None]).squeeze(2),
    )
    # speed: approach the vehicle ahead down to a gap of 2.7 car lengths (12 m for the
    # bicycle's 4.5 m cars, 6.3 m for the author's 2.375 m ones), never above max_speed
    min_gap = GAP_LENGTHS * env.vehicle_length
    v_des = (target_lead + 0.4 * (target_gap - min_gap)).clamp(0.0, cfg.max_speed)
    a_des = (1.5 * (v_des - speed)).clamp(-cfg.max_acceleration, cfg.max_acceleration)
    # steering: a lateral speed towards the target lane's centre
    return actions(env, a_des, steering_towards(env, y_target))


def steering_towards(env: HighwayEnv, y_target: torch.Tensor) -> torch.Tensor:
    """Steering [rad] ``[B, A]`` for a lateral speed towards ``y_target`` (at most 1.5 m/s)."""
    cfg, s = env.cfg, env.state
    a = env.n_agents
    y, heading, speed = s.y[:, :a], s.heading[:, :a], s.speed[:, :a]
    moving = speed.clamp(min=1.0)
    lateral_des = (-0.8 * (y - y_target)).clamp(-1.5, 1.5)
    if cfg.dynamics == "author":  # lateral speed = 2 v tan(steering) / wheelbase, heading 0
        return torch.atan(lateral_des * cfg.wheelbase / (2.0 * moving)).clamp(-0.3, 0.3)
    # bicycle: its heading reached in about 0.3 s (heading' ~= v * steering / wheelbase)
    psi_des = (lateral_des / moving).clamp(-0.1, 0.1)
    return (cfg.wheelbase * (psi_des - heading) / (0.3 * moving)).clamp(-0.3, 0.3)


def actions(env: HighwayEnv, a_des: torch.Tensor, delta_des: torch.Tensor) -> torch.Tensor:
    """Actions ``[B, A, 2]`` that reach acceleration ``a_des`` [m/s^2] and steering
    ``delta_des`` [rad] within one step (rates) or set them (direct)."""
    cfg, s = env.cfg, env.state
    per_action = cfg.substeps / cfg.physics_hz  # s per action
    if cfg.action_mode == "direct":
        a0 = a_des / cfg.max_acceleration
        a1 = delta_des / math.radians(cfg.max_steering)
    else:
        a0 = (a_des - s.acceleration) / (cfg.acceleration_rate * per_action)
        a1 = (delta_des - s.steering) / (math.radians(cfg.steering_rate) * per_action)
    return torch.stack([a0, a1], dim=-1).clamp(-1.0, 1.0)


def lane_lines(env: HighwayEnv) -> torch.Tensor:
    """``[B, A]``: the inner lane line nearest to each learning vehicle now, ties to the lower
    one (read at the start of an episode: the line the ``lane_line`` driver holds)."""
    cfg = env.cfg
    lines = torch.arange(1, max(cfg.n_lanes, 2)) * cfg.lane_width  # [L - 1]
    y = env.state.y[:, : env.n_agents, None]
    return lines[(y - lines).abs().argmin(dim=-1)]  # argmin: the first of equal ones


def drive_lane_line(env: HighwayEnv, lines: torch.Tensor) -> torch.Tensor:
    """Full throttle on the lane lines ``lines`` [B, A] (``lane_lines`` at the start)."""
    a_des = torch.full_like(lines, env.cfg.max_acceleration)
    return actions(env, a_des, steering_towards(env, lines))


def evaluate(env: HighwayEnv, driver: str, seed: int = 0) -> dict[str, float]:
    """One episode per copy of ``env`` with ``driver`` (zero | follow | overtake | lane_line):
    mean return per role, crash rate (episodes ended by a collision) and mean forward speed
    [m/s]."""
    if driver not in DRIVERS:
        raise ValueError(f"unknown driver {driver!r}; valid: {', '.join(DRIVERS)}")
    copies, n = env.num_envs, env.n_agents
    env.reset(seed=seed)
    lines = lane_lines(env)
    returns = torch.zeros(copies, n)
    crashed = torch.zeros(copies, dtype=torch.bool)
    speed_sum, speed_count = torch.zeros(()), torch.zeros(())
    active = torch.ones(copies, dtype=torch.bool)
    while active.any():
        if driver == "zero":
            per_vehicle = torch.zeros(copies, n, 2)
        elif driver == "lane_line":
            per_vehicle = drive_lane_line(env, lines)
        else:
            per_vehicle = drive(env, overtake=driver == "overtake")
        by_role = per_vehicle.gather(1, env.vehicle_of_role[..., None].expand(-1, -1, 2))
        forward = env.state.speed[:, :n] * torch.cos(env.state.heading[:, :n])
        step = env.step(list(by_role.unbind(dim=1)))
        returns += step.reward * active[:, None]
        crashed |= active & step.terminated_per_role().any(dim=1)
        speed_sum += (forward * active[:, None]).sum()
        speed_count += active.sum() * n
        active &= ~step.done
    out = {f"return/{name}": returns[:, k].mean().item() for k, name in enumerate(env.spec.names)}
    out["crash_rate"] = crashed.float().mean().item()
    out["mean_forward_speed"] = (speed_sum / speed_count).item()
    return out


DRIVERS = ("zero", "follow", "overtake", "lane_line")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="highway_easy", choices=["highway_easy", "highway_hard"])
    parser.add_argument("--action-mode", default="rate", choices=["rate", "direct"])
    parser.add_argument("--dynamics", default="author", choices=["author", "bicycle"])
    parser.add_argument("--copies", type=int, default=512)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torch.set_num_threads(1)
    cfg = ENVS.config(args.env)(action_mode=args.action_mode, dynamics=args.dynamics)
    env = HighwayEnv(cfg, args.copies)
    for driver in DRIVERS:
        figures = evaluate(env, driver, args.seed)
        print(driver, {k: round(v, 2) for k, v in figures.items()})


if __name__ == "__main__":
    main()
