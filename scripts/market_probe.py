"""Measure why SMARL misses a market equilibrium, from a run's checkpoints (issue 14).

    python scripts/market_probe.py outputs/runs/<run> [--json out.json]

For every checkpoint of the run (keep_checkpoints / checkpoint_interval decide which exist) it
prints, at the greedy (noise-free) joint action:

* the quantities against the closed form (SPEC 5.1);
* each follower's policy slope ``dq_j/dq_i`` for every leader ``i`` of ``j`` against the closed
  form ``-1/(m_j + 1)`` (``m_j`` = firms on j's level: the sub-game below i is Cournot on the
  residual demand), and the follower's pre-tanh value (saturation: |pre| > 2 means tanh' < 0.07);
* per leader ``i`` the total derivative ``d/da_i Q_i(a_i, a_F(a_i))`` through the learned
  followers, by the critic and by the true reward, and the true reward's partials against the
  critic's ``dQ_i/da_k`` (critic error);
* where the greedy actions sit in the replay data (quantile of the stored actions);
* Adam's step per actor relative to its learning rate, ``|m| / sqrt(v)``;
* for followers with peers: the slope of the stored quantities on their leader's stored quantity
  over the whole buffer, against their current policy on the same rows (stale peers);
* per firm, its greedy quantity against its best response to the *learned* policies of the
  others (true reward, followers recomputed through their policies, peers at their learned
  response), and per leader of the firm its policy slope against that best response's slope,
  both as secants over +-``--delta`` of the leader's action; the best response's slope again
  with every policy replaced by its first-order Taylor expansion at the greedy point, which
  leaves out the learned responses' curvature (docs/market-hierarchies.md section 11).
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch

from smarl.checkpoint import load_checkpoint, typed_config
from smarl.hierarchy import Hierarchy
from smarl.registry import load_plugins

ActFn = Callable[[int, torch.Tensor], torch.Tensor]


def linearised(h: Hierarchy, act: ActFn, greedy: list[torch.Tensor]) -> ActFn:
    """Every policy replaced by its first-order Taylor expansion at the greedy joint action."""
    expansions = []
    for j in range(h.n):
        x0 = h.policy_input(j, torch.ones(1, 1), greedy).clone().requires_grad_(True)
        y0 = act(j, x0)
        (jac,) = torch.autograd.grad(y0.sum(), x0)
        expansions.append((x0.detach(), y0.detach(), jac))
    return lambda j, x: (
        expansions[j][1] + ((x - expansions[j][0]) * expansions[j][2]).sum(1, keepdim=True)
    )


def refined_argmax(grid: torch.Tensor, values: torch.Tensor) -> torch.Tensor:
    """The maximiser of ``values`` ``[..., G]`` over the evenly spaced ``grid`` ``[G]`` (along
    the last dimension), refined by the vertex of the parabola through the best grid point and
    its two neighbours (exact for a quadratic, which every firm's profit is in its own
    quantity): ``[...]``."""
    best = values.argmax(-1, keepdim=True)
    k = best.clamp(1, len(grid) - 2)
    y0, y1, y2 = (values.gather(-1, k + d).squeeze(-1) for d in (-1, 0, 1))
    bend = y0 - 2 * y1 + y2
    # a maximum at one of the grid's ends, or no downward bend: the grid point itself
    interior = (best.squeeze(-1) == k.squeeze(-1)) & (bend < 0)
    shift = torch.where(interior, 0.5 * (y0 - y2) / torch.where(interior, bend, -1.0), 0.0)
    return grid[best.squeeze(-1)] + shift * (grid[1] - grid[0])


def best_response(
    h: Hierarchy, act: ActFn, reward: Callable, i: int, leaders: dict[int, torch.Tensor]
) -> tuple[float, float]:
    """Firm ``i``'s policy action and its best response to the others' policies, given its
    leaders' actions: peers at their policies' response to those leaders, followers recomputed
    through theirs for every candidate action (a grid of 4001 with a parabola through the
    best three)."""
    n = h.n
    with torch.no_grad():
        base = h.cascade(act, [torch.ones(1, 1)] * n, leaders)
        grid = torch.linspace(-1.0, 1.0, 4001).unsqueeze(1)
        rows = grid.shape[0]
        given = {k: v.expand(rows, 1) for k, v in leaders.items()}
        given.update({p: base[p].expand(rows, 1) for p in h.peers[i]})
        given[i] = grid
        r = reward(h.cascade(act, [torch.ones(rows, 1)] * n, given))[:, i]
    return float(base[i]), float(refined_argmax(grid.squeeze(1), r))


def levels_at_best_response(
    h: Hierarchy, act: ActFn, reward: Callable, sweeps: int = 30
) -> list[float]:
    """The greedy joint action once every policy is shifted by a constant so that each firm
    plays its best response to the others (Gauss-Seidel over the firms): the equilibrium the
    learned *shapes* (slopes, curvature) give, without the firms' level errors."""
    shift = [0.0] * h.n

    def shifted(j: int, x: torch.Tensor) -> torch.Tensor:
        return act(j, x) + shift[j]

    for _ in range(sweeps):
        for i in range(h.n):
            with torch.no_grad():
                greedy = h.cascade(shifted, [torch.ones(1, 1)] * h.n)
            own, br = best_response(h, shifted, reward, i, {k: greedy[k] for k in h.leaders[i]})
            shift[i] += br - own
    with torch.no_grad():
        return [float(a) for a in h.cascade(shifted, [torch.ones(1, 1)] * h.n)]


def best_responses(
    h: Hierarchy, act: ActFn, reward: Callable, greedy: list[torch.Tensor], delta: float, to_q
) -> dict[str, Any]:
    """Per firm: (policy, best response) quantity; per leader l: the secant slopes over +-delta
    of the policy, of the best response, and of the best response to linearised policies; and
    the equilibrium with every firm's level moved to its best response, the policies' shapes as
    learned."""
    flat = linearised(h, act, greedy)
    out: dict[str, Any] = {}
    for i in range(h.n):
        at = {k: greedy[k] for k in h.leaders[i]}
        own, br = best_response(h, act, reward, i, at)
        row: dict[str, Any] = {"q(policy,br)": (round(to_q(own), 3), round(to_q(br), 3))}
        for lead in h.leaders[i]:
            ends = []
            for d in (-delta, delta):
                moved = {**at, lead: greedy[lead] + d}
                ends.append(
                    best_response(h, act, reward, i, moved)
                    + best_response(h, flat, reward, i, moved)[1:]
                )
            row[f"slope<-{lead}(policy,br,br_linear)"] = tuple(
                round((b - a) / (2 * delta), 4) for a, b in zip(*ends, strict=True)
            )
        out[str(i)] = row
    out["q_levels_at_br"] = [round(to_q(a), 3) for a in levels_at_best_response(h, act, reward)]
    return out


def bottom_curvatures(
    h: Hierarchy,
    act: ActFn,
    value: Callable[[list[torch.Tensor]], torch.Tensor],
    greedy: list[torch.Tensor],
    step: float = 0.1,
) -> dict[str, tuple[float, ...]]:
    """Per bottom-level firm ``j`` and leader ``l``: the second difference along ``a_l`` (+-step,
    the other leaders at the greedy point, peers at their policies' response) of ``j``'s policy,
    of the argmax of ``value`` (``[N, B]``: a critic, or the true reward) over ``j``'s own action
    (4001 points within +-0.3 of the policy's action, refined), and of an uncompensated tanh
    with the policy's slope, ``-2 t s^2 / (1 - t^2)``. Which of actor and critic bends a
    response (docs/market-hierarchies.md 14.2)."""
    out: dict[str, tuple[float, ...]] = {}
    offsets = torch.linspace(-0.3, 0.3, 4001).unsqueeze(1)
    for j in range(h.n):
        if h.followers[j] or not h.leaders[j]:
            continue
        for lead in h.leaders[j]:
            policy, argmax = [], []
            for d in (-step, 0.0, step):
                acts = [g.clone() for g in greedy]
                acts[lead] = acts[lead] + d
                with torch.no_grad():
                    for k in (j, *h.peers[j]):
                        acts[k] = act(k, h.policy_input(k, torch.ones(1, 1), acts))
                    grid = (acts[j] + offsets).clamp(-1, 1)
                    rows = [a.expand(grid.shape[0], 1) for a in acts]
                    rows[j] = grid
                    policy.append(float(acts[j]))
                    argmax.append(float(refined_argmax(grid.squeeze(1), value(rows)[j])))
            t, s = policy[1], (policy[2] - policy[0]) / (2 * step)
            second = [(v[0] + v[2] - 2 * v[1]) / step**2 for v in (policy, argmax)]
            out[f"{j}<-{lead}"] = tuple(
                round(x, 3) for x in (*second, -2 * t * s * s / max(1 - t * t, 1e-12))
            )
    return out


def probe_checkpoint(state: dict[str, Any], delta: float = 0.15) -> dict[str, Any]:
    from smarl.buffer import ReplayBuffer
    from smarl.runner import make_algo, make_env

    cfg = typed_config(state["config"])
    env = make_env(cfg, 1)
    algo = make_algo(cfg, env)
    algo.load_state_dict(state["algo"])
    h = algo.hierarchy
    n = algo.n

    q_max = env.q_max
    obs = [torch.ones(1, 1) for _ in range(n)]

    def reward(actions: list[torch.Tensor]) -> torch.Tensor:
        return env.profits(env.quantities(actions))[0] / env.reward_scale

    def followers_of(i: int, a_i: torch.Tensor) -> list[torch.Tensor]:
        greedy_given = {k: greedy[k] for k in range(n) if k not in h.followers[i]}
        greedy_given[i] = a_i
        return h.cascade(lambda j, x: algo.actors[j](x), obs, greedy_given)

    with torch.no_grad():
        greedy = h.cascade(lambda j, x: algo.actors[j](x), obs)
    out: dict[str, Any] = {
        "env_steps": int(state["loop"]["env_steps"]),
        "q": [round(float(a) * 0.5 * q_max + 0.5 * q_max, 3) for a in greedy],
        "target": [round(x, 3) for x in env.stackelberg],
    }
    # follower policy slopes and saturation
    slopes, pre = {}, {}
    for j in range(n):
        x = h.policy_input(j, obs[j], greedy).clone()
        pre[j] = round(float(algo.actors[j].net(x).detach()), 3)
        if not h.leaders[j]:
            continue
        x.requires_grad_(True)
        a = algo.actors[j](x)
        (grad,) = torch.autograd.grad(a.sum(), x)
        m = len(h.peers[j]) + 1
        for col, i in enumerate(h.leaders[j]):
            slopes[f"{j}<-{i}"] = (round(float(grad[0, 1 + col]), 4), round(-1 / (m + 1), 4))
    out["slope(meas,true)"] = slopes
    out["pre_tanh"] = pre
    # leaders' total derivatives: critic vs true reward through the learned followers
    totals = {}
    for i in range(n):
        if not h.followers[i]:
            continue
        a_i = greedy[i].clone().requires_grad_(True)
        acts = followers_of(i, a_i)
        joint = torch.cat(acts, 1).expand(n, -1, -1)
        q = algo.critic_values(algo.critic, obs, joint)[i].sum()
        (g_crit,) = torch.autograd.grad(q, a_i)
        a_i2 = greedy[i].clone().requires_grad_(True)
        (g_true,) = torch.autograd.grad(reward(followers_of(i, a_i2))[i], a_i2)
        totals[i] = (round(float(g_crit), 4), round(float(g_true), 4))
    out["dQi/dai total (critic,true)"] = totals
    # partial gradients of every critic at the greedy point
    partial = {}
    a = torch.cat([g.detach() for g in greedy], 1).requires_grad_(True)
    qv = algo.critic_values(algo.critic, obs, a.expand(n, -1, -1))
    acts = [a[:, k : k + 1] for k in range(n)]
    r = reward(acts)
    for i in range(n):
        (gc,) = torch.autograd.grad(qv[i].sum(), a, retain_graph=True)
        (gt,) = torch.autograd.grad(r[i], a, retain_graph=True)
        partial[i] = [
            (round(float(c), 3), round(float(t), 3)) for c, t in zip(gc[0], gt[0], strict=True)
        ]
    out["dQi/dak (critic,true)"] = partial
    # where the greedy actions lie in the stored data
    buffer = ReplayBuffer(env.spec, int(cfg.buffer_size), "cpu")
    buffer.load_state_dict(state["buffer"])
    recent = buffer.gather(torch.arange(max(0, len(buffer) - 20000), len(buffer)))
    # Stale peers: a follower's actor update takes its peers' actions from the buffer. Per
    # follower j with a leader i: regression slope of the stored quantities q_j on the stored
    # q_i over the whole buffer, against the current policy of j evaluated on the same rows.
    rows = buffer.gather(torch.arange(len(buffer)))
    with torch.no_grad():
        current = [algo.actors[j](h.policy_input(j, rows.obs[j], rows.act)) for j in range(n)]

    def regression(x: torch.Tensor, y: torch.Tensor) -> float:
        x = x - x.mean()
        return float((x * (y - y.mean())).sum() / (x * x).sum())

    out["peer_slope(stored,current)"] = {
        f"{j}<-{i}": (
            round(regression(rows.act[i][:, 0], rows.act[j][:, 0]), 4),
            round(regression(rows.act[i][:, 0], current[j][:, 0]), 4),
        )
        for j in range(n)
        if h.peers[j] and h.leaders[j]
        for i in h.leaders[j][:1]
    }
    out["buffer_rows"] = len(buffer)
    out["data_quantile"] = [
        round(float((recent.act[k][:, 0] < greedy[k][0, 0]).float().mean()), 3) for k in range(n)
    ]
    out["data_q_std"] = [round(float(recent.act[k][:, 0].std()) * 0.5 * q_max, 2) for k in range(n)]
    # Adam's step per parameter relative to its learning rate, |m| / sqrt(v), mean over each
    # actor's parameters: near 1 = it moves at full speed, << 1 = its recent gradients are
    # small against the squared gradients it remembers (beta2 = 0.999: ~1000 updates)
    opt = state["algo"]["actor_opt"]["state"]
    ratios, k = [], 0
    for actor in algo.actors:
        vals = []
        for _ in actor.parameters():
            st = opt[k]
            vals.append((st["exp_avg"].abs() / (st["exp_avg_sq"].sqrt() + 1e-8)).mean())
            k += 1
        ratios.append(round(float(torch.stack(vals).mean()), 4))
    out["adam_step_ratio"] = ratios

    def critic_value(acts: list[torch.Tensor]) -> torch.Tensor:
        rows = [torch.ones(acts[0].shape[0], 1)] * n
        return algo.critic_values(algo.critic, rows, torch.cat(acts, 1).expand(n, -1, -1))

    out["curvature(policy,critic_argmax,uncompensated)"] = bottom_curvatures(
        h, lambda j, x: algo.actors[j](x), critic_value, greedy
    )
    out["best_response"] = best_responses(
        h,
        lambda j, x: algo.actors[j](x),
        lambda acts: env.profits(env.quantities(acts)),
        greedy,
        delta,
        lambda a: a * 0.5 * q_max + 0.5 * q_max,
    )
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument(
        "--delta", type=float, default=0.15, help="leader action offset for the secant slopes"
    )
    args = parser.parse_args()
    load_plugins()
    torch.set_num_threads(1)
    results = []
    for path in sorted((args.run / "checkpoints").glob("*.pt")):
        res = probe_checkpoint(load_checkpoint(path), args.delta)
        results.append(res)
        print(json.dumps(res))
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
