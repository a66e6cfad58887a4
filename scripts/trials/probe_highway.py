"""Highway probe (issue 33): passes, lane changes, and the critic along known trajectories.

    python probe_highway.py <run folder or checkpoint> [--copies 64]

For a one-car run: (1) rollouts of the learned actor greedy, with Gaussian noise 0.15 / 0.02,
uniform random, and the overtake and lane-line drivers: return, crash rate, m/s, passes and
lane changes per episode; (2) the critic's Q(o_t, a_t) against the discounted return G_t
along each of those trajectories (mean, and on steps where a pass happens within 8 steps);
(3) at the greedy policy's states: Q at mu(o) against the best of a 21 x 21 action grid.
"""

from __future__ import annotations

import argparse
import math
import sys

import torch

from smarl.config import typed_config
from smarl.envs.highway_drivers import drive
from smarl.evaluate import find_checkpoint
from smarl.runner import make_algo, make_env


def lane_line_actions(env) -> torch.Tensor:
    """Full throttle; hold the nearest lane line (y = 2.5 or 5.0); direct actions."""
    cfg, s = env.cfg, env.state
    n = env.n_agents
    y, v = s.y[:, :n], s.speed[:, :n].clamp(min=1.0)
    line = torch.where(y < 3.75, torch.full_like(y, 2.5), torch.full_like(y, 5.0))
    lateral = (-4.0 * (y - line)).clamp(-3.0, 3.0)
    delta = torch.atan(lateral * cfg.wheelbase / (2.0 * v))
    a1 = (delta / math.radians(cfg.max_steering)).clamp(-1, 1)
    return torch.stack([torch.ones_like(a1), a1], dim=-1)


def rollout(env, algo, policy: str, seed: int, gamma: float):
    copies, n = env.num_envs, env.n_agents
    obs = env.reset(seed=seed)
    gen = torch.Generator().manual_seed(seed)
    rewards, qs, alive_mask, passes_at = [], [], [], []
    active = torch.ones(copies, dtype=torch.bool)
    crashed = torch.zeros(copies, dtype=torch.bool)
    passes = torch.zeros(copies)
    lane_changes = torch.zeros(copies)
    speed_sum = torch.zeros(copies)
    steps = torch.zeros(copies)
    while active.any() and len(rewards) < env.cfg.episode_length:
        s = env.state
        lane_before = (s.y[:, 0] / env.cfg.lane_width).floor()
        dx_before = s.x[:, n:] - s.x[:, :1]
        if policy in ("greedy", "noise0.15", "noise0.02"):
            with torch.no_grad():
                act = algo.act(obs, explore=False)
            if policy.startswith("noise"):
                std = float(policy[5:])
                act = [(a + std * torch.randn(a.shape, generator=gen)).clamp(-1, 1) for a in act]
        elif policy == "uniform":
            act = [torch.rand(copies, 2, generator=gen) * 2 - 1]
        elif policy == "overtake":
            act = [drive(env, overtake=True)[:, 0]]
        elif policy == "laneline":
            act = [lane_line_actions(env)[:, 0]]
        with torch.no_grad():
            x = algo.normalise_obs(obs)
            q = algo.critic_values(algo.critic, x, algo.joint_actions([act]))[0]
        qs.append(q.squeeze(-1) if q.dim() > 1 else q)
        step = env.step(act)
        s = env.state
        r = step.reward[:, 0]
        done = step.terminated[:, 0] | step.truncated | step.info["crashed"][:, 0]
        rewards.append(torch.where(active, r, torch.zeros_like(r)))
        alive_mask.append(active.clone())
        # passes: an obstacle ahead before (dx > 0) is behind now, no crash, same episode
        dx_after = s.x[:, n:] - s.x[:, :1]
        passed = ((dx_before > 0) & (dx_after <= 0)).sum(1).float()
        ok = active & ~done
        passes += torch.where(ok, passed, torch.zeros_like(passed))
        passes_at.append(torch.where(ok, passed, torch.zeros_like(passed)))
        lane_after = (s.y[:, 0] / env.cfg.lane_width).floor()
        lane_changes += (ok & (lane_after != lane_before)).float()
        speed_sum += torch.where(active, s.speed[:, 0], torch.zeros(copies))
        steps += active.float()
        crashed |= active & step.info["crashed"][:, 0]
        active &= ~done
        obs = step.obs
    R = torch.stack(rewards)  # [T, B]
    Q = torch.stack(qs)
    M = torch.stack(alive_mask)
    P = torch.stack(passes_at)
    T = R.shape[0]
    G = torch.zeros_like(R)
    acc = torch.zeros(copies)
    # truncated episodes: bootstrap the tail with Q of the last step (approx: 0 beyond)
    for t in reversed(range(T)):
        acc = R[t] + gamma * acc * M[t + 1 if t + 1 < T else t].float()
        G[t] = acc
    # steps with a pass within the next 8 steps
    soon = torch.zeros_like(P, dtype=torch.bool)
    for k in range(8):
        soon[: T - k] |= P[k:] > 0
    early = M & (torch.arange(T)[:, None] < T - 100)  # G well defined (100+ steps left)
    diff = (Q - G)[early]
    diff_soon = (Q - G)[early & soon]
    return {
        "return": float(R.sum(0).mean()),
        "crash": float(crashed.float().mean()),
        "m/s": float((speed_sum / steps).mean()),
        "passes/ep": float(passes.mean()),
        "lane_changes/ep": float(lane_changes.mean()),
        "Q-G": float(diff.mean()) if diff.numel() else math.nan,
        "G": float(G[early].mean()) if early.any() else math.nan,
        "Q-G near pass": float(diff_soon.mean()) if diff_soon.numel() else math.nan,
        "n near pass": int(diff_soon.numel()),
    }


def grid_check(env, algo, seed: int) -> dict:
    """At the greedy policy's states: Q(mu) vs the best Q over a 21x21 action grid."""
    obs = env.reset(seed=seed)
    gaps, frac_far = [], []
    grid = torch.linspace(-1, 1, 21)
    actions = torch.cartesian_prod(grid, grid)  # [441, 2]
    for t in range(120):
        with torch.no_grad():
            act = algo.act(obs, explore=False)
            x = algo.normalise_obs(obs)
            if t % 10 == 0:
                q_mu = algo.critic_values(algo.critic, x, algo.joint_actions([act]))[0].flatten()
                b = x[0].shape[0]
                xs = [xi.repeat_interleave(len(actions), 0) for xi in x]
                a_rep = actions.repeat(b, 1)
                q_grid = algo.critic_values(algo.critic, xs, algo.joint_actions([[a_rep]]))[0]
                q_grid = q_grid.view(b, len(actions))
                best, idx = q_grid.max(1)
                gaps.append((best - q_mu).mean().item())
                dist = (actions[idx] - act[0]).norm(dim=1)
                frac_far.append(((best - q_mu > 1.0) & (dist > 0.5)).float().mean().item())
        obs = env.step(act).obs
    return {"grid_best - Q(mu)": sum(gaps) / len(gaps), "frac states better far": sum(frac_far) / len(frac_far)}


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("path")
    p.add_argument("--copies", type=int, default=64)
    p.add_argument("--policies", default="greedy,noise0.15,noise0.02,uniform,overtake,laneline")
    args = p.parse_args()
    _, state = find_checkpoint(args.path)
    cfg = typed_config(state["config"])
    env = make_env(cfg, args.copies)
    algo = make_algo(cfg, env)
    algo.load_state_dict(state["algo"])
    print(f"checkpoint at {state['loop']['env_steps']} env steps", flush=True)
    gamma = float(cfg.algo.gamma)
    for policy in args.policies.split(","):
        res = rollout(env, algo, policy, seed=123, gamma=gamma)
        print(f"{policy:10s} " + "  ".join(f"{k} {v:.3g}" for k, v in res.items()), flush=True)
    print(grid_check(env, algo, seed=7))




def exploration_passes(path: str, copies: int = 64) -> None:
    """Passes per episode of the run's final (greedy) policy under several explorations."""
    import copy

    _, state = find_checkpoint(path)
    cfg = typed_config(state["config"])
    env = make_env(cfg, copies)
    algo = make_algo(cfg, env)
    algo.load_state_dict(state["algo"])
    actor = algo.actors[0]

    def run(kind: str, scale: float, extra: float = 0.0, seed: int = 5) -> dict:
        gen = torch.Generator().manual_seed(seed)
        obs = env.reset(seed=seed)
        n = env.n_agents
        ou = torch.zeros(copies, 2)
        held = torch.zeros(copies, 2)
        perturbed = copy.deepcopy(actor)
        if kind == "param":
            with torch.no_grad():
                for p in perturbed.parameters():
                    p.add_(scale * torch.randn(p.shape, generator=gen))
        active = torch.ones(copies, dtype=torch.bool)
        passes = torch.zeros(copies)
        crashed = torch.zeros(copies, dtype=torch.bool)
        speed = torch.zeros(copies)
        dist = []
        for t in range(env.cfg.episode_length):
            with torch.no_grad():
                a = algo.act(obs, explore=False)[0]
                if kind == "param":
                    x = algo.normalise_obs(obs)[0]
                    pa = perturbed(x) if not hasattr(perturbed, "act") else perturbed.act(x)
                    dist.append((pa - a).pow(2).mean().sqrt().item())
                    a = pa
            if kind == "gauss":
                a = a + scale * torch.randn(copies, 2, generator=gen)
            elif kind == "ou":
                ou = ou + extra * (-ou) + scale * torch.randn(copies, 2, generator=gen)
                a = a + ou
            elif kind == "held":
                if t % int(extra) == 0:
                    held = scale * torch.randn(copies, 2, generator=gen)
                a = a + held
            a = a.clamp(-1, 1)
            s = env.state
            dx_before = s.x[:, n:] - s.x[:, :1]
            step = env.step([a])
            s = env.state
            dx_after = s.x[:, n:] - s.x[:, :1]
            done = step.terminated[:, 0] | step.truncated
            ok = active & ~done
            passed = ((dx_before > 0) & (dx_after <= 0)).sum(1).float()
            passes += torch.where(ok, passed, torch.zeros_like(passed))
            crashed |= active & step.info["crashed"][:, 0]
            speed += torch.where(active, s.speed[:, 0], torch.zeros(copies))
            active &= ~done
            obs = step.obs
            if not active.any():
                break
        out = {"passes/ep": round(float(passes.mean()), 2), "crash": round(float(crashed.float().mean()), 3),
               "m/s": round(float(speed.mean()) / env.cfg.episode_length, 2)}
        if dist:
            out["action dist"] = round(sum(dist) / len(dist), 3)
        return out

    for kind, scale, extra in [("gauss", 0.0, 0), ("gauss", 0.15, 0), ("gauss", 0.3, 0), ("gauss", 0.6, 0),
                               ("ou", 0.1, 0.15), ("ou", 0.05, 0.02), ("held", 0.3, 8), ("held", 0.6, 8),
                               ("param", 0.05, 0), ("param", 0.1, 0), ("param", 0.2, 0)]:
        print(kind, scale, extra, run(kind, scale, extra), flush=True)


if __name__ == "__main__":
    if sys.argv[1] == "explore":
        exploration_passes(sys.argv[2])
    else:
        sys.exit(main())
