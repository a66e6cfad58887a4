"""How a follower's *curvature* steers the firm above it (docs/market-hierarchies.md 14).

A middle firm with ``n`` followers below it (``[0,1,2,...,2]``: one leader, one middle firm,
``n`` bottom firms) best-responds to its leader through its followers' total response
``B(U)``, ``U = x_L + x_m`` (quantity shares ``x = q / (A - c)``). Differentiating its
first-order condition ``1 - x_L - 2 x_m - B - x_m B' = 0`` along ``x_L`` gives its response slope

    s = -(1 + B' + x_m B'') / (2 + 2 B' + x_m B'')  =  -(1 + c) / (2 + c),
    c = (n + 1) x_m B''   (with the exact B' = -n / (n + 1)),

so linear followers (``B'' = 0``) give ``s = -1/2`` whatever their slope, and a curvature
``B''`` steepens or flattens it. A tanh policy whose pre-activation is linear in its leaders'
actions ("uncompensated") has ``x'' = tanh''(p) k^2 / 2`` at a share near 0, where tanh bends.

    python scripts/curvature_probe.py slope     # c and s for uncompensated tanh followers
    python scripts/curvature_probe.py actor --seeds 0 1 --reg 1e-3 0
    python scripts/curvature_probe.py critic --seeds 0 1 2 3

``actor``: one bottom firm's policy (SMARL's ELU actor) trained on the exact reward with its
leaders' actions drawn from ``+experiment=stackelberg_exact``'s spread (0.3 at the leader,
0.15 at the middle firm) and its peers at their exact responses; ``critic``: one SiLU critic
regressed on exact rewards from that spread (the bottom firms' own actions at their responses
plus the 0.1 noise floor) and the response a perfect actor would read from it (its argmax over
the own action, near the data). Both print the response's share, slope and curvature along the
middle firm's action at the leader's mean, and the middle slope ``s`` that curvature implies.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from typing import Any

import torch

from smarl.nets import Actor, mlp
from smarl.normalization import ActionStandardizer

X_LEADER, X_MIDDLE = 0.5, 0.25  # the closed form's shares of a leader and its middle firm
SPREAD_LEADER, SPREAD_FLOOR = 0.3, 0.1  # room-scaled exploration: max(0.3 (1 - |a|), 0.1)


def middle_slope(c: float) -> float:
    """``s = -(1 + c) / (2 + c)``: the middle firm's response slope for a curvature ``c``."""
    return -(1.0 + c) / (2.0 + c)


def bottom_share(n: int, upstream):
    """Each of ``n`` peer bottom firms' exact response share to the upstream share ``U``."""
    return (1.0 - upstream) / (n + 1)


Response = Callable[[torch.Tensor], torch.Tensor]  # upstream share -> one follower's share


def tanh_follower(n: int, x_leader: float, x_middle: float) -> Response:
    """A bottom firm's share as an uncompensated tanh policy, ``(tanh(p0 + k (U - U0)) + 1) / 2``,
    with the value and slope of the exact response at ``U0 = x_leader + x_middle``."""
    u0 = x_leader + x_middle
    t0 = 2.0 * bottom_share(n, u0) - 1.0
    p0 = math.atanh(t0)
    k = -2.0 / ((n + 1) * (1.0 - t0 * t0))
    return lambda u: (torch.tanh(p0 + k * (u - u0)) + 1.0) / 2.0


def linear_follower(n: int) -> Response:
    """The exact response, ``max((1 - U) / (n + 1), 0)``."""
    return lambda u: bottom_share(n, u).clamp_min(0.0)


def tanh_curvature(n: int, x_leader: float = X_LEADER, x_middle: float = X_MIDDLE) -> float:
    """``c = (n + 1) x_m B''`` for ``n`` uncompensated tanh followers, in closed form."""
    t0 = 2.0 * bottom_share(n, x_leader + x_middle) - 1.0
    k = -2.0 / ((n + 1) * (1.0 - t0 * t0))
    second = -t0 * (1.0 - t0 * t0) * k * k  # d^2/dU^2 of (tanh(p0 + k (U - U0)) + 1) / 2
    return (n + 1) * x_middle * n * second


def best_response_slope(
    follower: Response, n: int, x_leader: float = X_LEADER, step: float = 0.075
) -> float:
    """The middle firm's best-response slope ``d x_m / d x_L``, by argmax of its exact profit
    ``x_m (1 - x_L - x_m - n x_b(x_L + x_m))`` on a grid of 200001 shares, as a secant over
    ``+-step`` (0.075 in share: ``market_probe.py``'s 0.15 in action)."""
    grid = torch.linspace(0.0, 1.0, 200_001, dtype=torch.float64)

    def best(x_l: float) -> float:
        profit = grid * (1.0 - x_l - grid - n * follower(x_l + grid))
        return float(grid[profit.argmax()])

    return (best(x_leader + step) - best(x_leader - step)) / (2.0 * step)


def slope_table() -> None:
    print("n | bottom action | c | middle slope: formula, grid | linear followers: grid")
    for n in (1, 2, 3, 4):
        t0 = 2 * bottom_share(n, X_LEADER + X_MIDDLE) - 1
        c = tanh_curvature(n)
        grid = best_response_slope(tanh_follower(n, X_LEADER, X_MIDDLE), n)
        linear = best_response_slope(linear_follower(n), n)
        print(f"{n} | {t0:.3f} | {c:.2f} | {middle_slope(c):.3f}, {grid:.3f} | {linear:.3f}")


# ------------------------------------------------------------------ smallest learned cases
def room_std(a: float) -> float:
    """``+experiment=stackelberg_exact``'s exploration std at action ``a``."""
    return max(SPREAD_LEADER * (1 - abs(a)), SPREAD_FLOOR)


def leader_actions(
    batch: int, g: torch.Generator, x_leader: float = X_LEADER, x_middle: float = X_MIDDLE
) -> tuple[torch.Tensor, torch.Tensor]:
    """The leader's and the middle firm's explored actions around their means."""
    a_leader, a_middle = 2 * x_leader - 1, 2 * x_middle - 1
    lead = a_leader + room_std(a_leader) * torch.randn(batch, 1, generator=g)
    mid = a_middle + room_std(a_middle) * torch.randn(batch, 1, generator=g)
    return lead.clamp(-1, 1), mid.clamp(-1, 1)


def share_of(a: torch.Tensor) -> torch.Tensor:
    return (a + 1) / 2


def along_middle(response: Callable[[float], float], h: float = 0.05) -> tuple[float, float, float]:
    """A response's share, slope and curvature along the middle firm's share at the means."""
    v0, up, down = response(0.0), response(h), response(-h)
    return v0, (up - down) / (2 * h), (up + down - 2 * v0) / h**2


def report(
    label: str, n: int, x_leader: float, x_middle: float, share: float, slope: float, curv: float
) -> None:
    c = (n + 1) * x_middle * n * curv
    uncompensated = tanh_curvature(n, x_leader, x_middle) / ((n + 1) * x_middle * n)
    print(
        f"{label}: share {share:.4f} ({bottom_share(n, x_leader + x_middle):.4f}), slope "
        f"{slope:.3f} ({-1 / (n + 1):.3f}), curvature {curv:.3f} (0; uncompensated tanh "
        f"{uncompensated:.3f}) -> middle slope {middle_slope(c):.3f} (-0.5)"
    )


def adam(module: torch.nn.Module, updates: int) -> tuple[torch.optim.Adam, Any]:
    """Adam at 1e-3 with the learning rate decaying linearly to 0.1x over ``updates`` steps of
    the returned scheduler (``algo.lr_final: 0.1``)."""
    opt = torch.optim.Adam(module.parameters(), lr=1e-3)
    return opt, torch.optim.lr_scheduler.LambdaLR(opt, lambda k: 1 - 0.9 * k / updates)


def descend(opt: torch.optim.Optimizer, loss: torch.Tensor, clip: torch.nn.Module | None) -> None:
    """One optimiser step on ``loss``; ``clip``: the module whose gradient is clipped to 0.5."""
    opt.zero_grad()
    loss.backward()
    if clip is not None:
        torch.nn.utils.clip_grad_norm_(clip.parameters(), 0.5)
    opt.step()


def train_actor(
    n: int,
    seed: int,
    reg: float,
    steps: int,
    x_leader: float = X_LEADER,
    x_middle: float = X_MIDDLE,
    batch: int = 256,
) -> Actor:
    """One bottom firm's policy on ``-8 x_b (1 - X) + reg * mean(pre^2)``, peers exact."""
    torch.manual_seed(seed)
    g = torch.Generator().manual_seed(seed)
    actor = Actor(3, 1, [64, 64], "elu")
    opt, decay = adam(actor, steps)
    for _ in range(steps):
        a_leader, a_middle = leader_actions(batch, g, x_leader, x_middle)
        pre = actor.net(torch.cat([torch.ones(batch, 1), a_leader, a_middle], 1))
        upstream = share_of(a_leader) + share_of(a_middle)
        own = share_of(torch.tanh(pre))
        total = upstream + own + (n - 1) * bottom_share(n, upstream)
        descend(opt, -(8 * own * (1 - total)).mean() + reg * pre.pow(2).mean(), actor)
        decay.step()
    return actor


def actor_response(
    actor: Actor, x_leader: float = X_LEADER, x_middle: float = X_MIDDLE
) -> Callable[[float], float]:
    def response(dx_middle: float) -> float:
        inp = torch.tensor([[1.0, 2 * x_leader - 1, 2 * (x_middle + dx_middle) - 1]])
        with torch.no_grad():
            return float(share_of(actor(inp)))

    return response


def train_critic(
    n: int,
    seed: int,
    steps: int,
    x_leader: float = X_LEADER,
    x_middle: float = X_MIDDLE,
    batch: int = 256,
) -> torch.nn.Module:
    """One bottom firm's critic ``Q(a_L, a_m, a_b, a_peers)`` regressed on exact rewards."""
    torch.manual_seed(seed)
    g = torch.Generator().manual_seed(seed)
    critic = mlp(2 + n, [64, 64], 1, "silu")
    opt, decay = adam(critic, steps)
    for _ in range(steps):
        a_leader, a_middle = leader_actions(batch, g, x_leader, x_middle)
        respond = 2 * bottom_share(n, share_of(a_leader) + share_of(a_middle)) - 1
        bottoms = (respond + SPREAD_FLOOR * torch.randn(batch, n, generator=g)).clamp(-1, 1)
        actions = torch.cat([a_leader, a_middle, bottoms], 1)
        x = share_of(actions)
        reward = 8 * x[:, 2:3] * (1 - x.sum(1, keepdim=True))
        descend(opt, (critic(actions) - reward).pow(2).mean(), None)
        decay.step()
    return critic


def critic_response(
    critic: torch.nn.Module, n: int, x_leader: float = X_LEADER, x_middle: float = X_MIDDLE
) -> Callable[[float], float]:
    """The argmax over the own action near the data (a in [-1, -0.6]), peers exact."""
    grid = torch.linspace(-1.0, -0.6, 20_001).unsqueeze(1)

    def response(dx_middle: float) -> float:
        x_m = x_middle + dx_middle
        peers = 2 * bottom_share(n, x_leader + x_m) - 1
        rows = grid.shape[0]
        inp = torch.cat(
            [
                torch.full((rows, 1), 2 * x_leader - 1),
                torch.full((rows, 1), 2 * x_m - 1),
                grid,
                torch.full((rows, n - 1), peers),
            ],
            1,
        )
        with torch.no_grad():
            return float(share_of(grid[critic(inp).argmax()]))

    return response


def squash(pre: torch.Tensor, tanh_floor: float = 0.0, kind: str = "tanh") -> torch.Tensor:
    """``tanh(pre)``; with ``tanh_floor`` > 0 its backward pass uses ``max(tanh', floor)``, so
    that an action near a bound still passes on that share of its critic's gradient.
    ``kind="clip"``: ``clamp(pre, -1, 1)`` with the gradient passed straight through."""
    if kind == "clip":
        return pre + (pre.clamp(-1, 1) - pre).detach()
    action = torch.tanh(pre)
    if tanh_floor <= 0:
        return action
    slope = (1 - action.detach() ** 2).clamp_min(tanh_floor)
    return action.detach() + slope * (pre - pre.detach())


class ProbeActor(torch.nn.Module):
    """The learner's policy of the bottom firm on ``[1, a_L, a_m]``: ``net`` gives the
    pre-activation (an MLP of all three, or with ``affine`` ``w(1) . (a_L, a_m) + b(1)``),
    ``forward`` squashes it with tanh or, for ``kind="clip"``, ``clamp(pre, -1, 1)``."""

    def __init__(self, kind: str = "tanh", affine: bool = False) -> None:
        super().__init__()
        self.kind, self.affine = kind, affine
        self.body = mlp(1, [64, 64], 3, "elu") if affine else Actor(3, 1, [64, 64], "elu").net

    def net(self, x: torch.Tensor) -> torch.Tensor:
        if not self.affine:
            return self.body(x)
        coef = self.body(x[:, :1])
        return (coef[:, :2] * x[:, 1:]).sum(1, keepdim=True) + coef[:, 2:]

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        pre = self.net(x)
        return pre.clamp(-1, 1) if self.kind == "clip" else torch.tanh(pre)


def learner_actor(kind: str, affine: bool) -> torch.nn.Module:
    """``Actor(3, 1, [64, 64], "elu")`` (the experiment's), or a :class:`ProbeActor` variant."""
    if kind == "tanh" and not affine:
        return Actor(3, 1, [64, 64], "elu")
    return ProbeActor(kind, affine)


def learner(
    n: int,
    seed: int,
    x_leader: float,
    x_middle: float,
    rows: int,
    report_every: int,
    reg: float = 1e-3,
    tanh_floor: float = 0.0,
    critic_updates: int = 1,
    kind: str = "tanh",
    affine: bool = False,
    action_norm_rate: float = 0.0,
) -> list[tuple[int, float, float, float, float]]:
    """One bottom firm's actor *and* critic learning together against fixed leaders (means at
    ``x_leader``, ``x_middle``, room-scaled spreads) and ``n - 1`` peers at their exact
    responses plus noise, from a FIFO replay of 4096 rows: 64 rows a rollout, 16 updates
    (``updates_per_step=0.25``), batch 256, critic then actor, Adam 1e-3 decaying to 1e-4,
    gradient clip 0.5, penalty ``reg``, as ``+experiment=stackelberg_exact`` trains a bottom firm
    (``tanh_floor``: see :func:`squash`; ``critic_updates`` critic steps before each actor
    step, the last batch shared; ``kind``/``affine``: see :class:`ProbeActor`, where the clip
    passes the actor's gradient straight through and penalises only ``|pre| - 1 > 0``;
    ``action_norm_rate``: the critic sees standardised actions, ``algo.critic.action_norm_rate``).
    Every ``report_every`` rows: (rows, the policy's share, slope and curvature along the
    middle firm's share, the critic argmax's curvature)."""
    torch.manual_seed(seed)
    g = torch.Generator().manual_seed(seed)
    actor = learner_actor(kind, affine)
    critic = mlp(2 + n, [64, 64], 1, "silu")
    norm = ActionStandardizer(2 + n, action_norm_rate) if action_norm_rate > 0 else None

    def q(actions: torch.Tensor) -> torch.Tensor:
        return critic(actions if norm is None else norm(actions))

    total_updates = rows // 64 * 16
    (opt_a, decay_a), (opt_c, decay_c) = adam(actor, total_updates), adam(critic, total_updates)
    buffer = torch.empty(0, 2 + n)
    out = []
    for rollout in range(rows // 64):
        lead, mid = leader_actions(64, g, x_leader, x_middle)
        with torch.no_grad():
            own = actor(torch.cat([torch.ones(64, 1), lead, mid], 1))
        peers = 2 * bottom_share(n, share_of(lead) + share_of(mid)) - 1
        bottoms = torch.cat([own, peers.expand(64, n - 1)], 1)
        std = (SPREAD_LEADER * (1 - bottoms.abs())).clamp_min(SPREAD_FLOOR)
        bottoms = (bottoms + std * torch.randn(64, n, generator=g)).clamp(-1, 1)
        buffer = torch.cat([buffer, torch.cat([lead, mid, bottoms], 1)])[-4096:]
        for _ in range(16):
            for _ in range(critic_updates):
                batch = buffer[torch.randint(0, len(buffer), (256,), generator=g)]
                x = share_of(batch)
                reward = 8 * x[:, 2:3] * (1 - x.sum(1, keepdim=True))
                if norm is not None:
                    norm.update(batch)
                descend(opt_c, (q(batch) - reward).pow(2).mean(), critic)
            pre = actor.net(torch.cat([torch.ones(256, 1), batch[:, :2]], 1))
            joint = torch.cat([batch[:, :2], squash(pre, tanh_floor, kind), batch[:, 3:]], 1)
            excess = pre if kind == "tanh" else (pre.abs() - 1).clamp_min(0)
            descend(opt_a, -q(joint).mean() + reg * excess.pow(2).mean(), actor)
            decay_a.step()
            decay_c.step()
        done = (rollout + 1) * 64
        if done % report_every == 0:
            pol = along_middle(actor_response(actor, x_leader, x_middle))
            arg = along_middle(critic_response(q, n, x_leader, x_middle))
            out.append((done, *pol, arg[2]))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="mode", required=True)
    sub.add_parser("slope")
    for mode in ("actor", "critic", "learner"):
        p = sub.add_parser(mode)
        p.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
        p.add_argument("--n", type=int, default=3, help="bottom firms ([0,1,2,2,2]: 3)")
        p.add_argument(
            "--at",
            nargs=2,
            type=float,
            default=[54.0, 27.0],
            metavar=("Q_LEADER", "Q_MIDDLE"),
            help="the leaders' mean quantities at (120, 12); [0,1,2,2,2]'s trap: 79 18.6",
        )
        if mode == "learner":
            p.add_argument("--rows", type=int, default=70_000, help="env steps (70k: the rule's)")
        else:
            p.add_argument("--steps", type=int, default=6000)
        if mode != "critic":
            p.add_argument("--reg", type=float, nargs="+", default=[1e-3, 0.0])
        if mode == "learner":
            p.add_argument("--tanh-floor", type=float, default=0.0, help="see squash()")
            p.add_argument("--critic-updates", type=int, default=1)
            p.add_argument("--squash", choices=["tanh", "clip"], default="tanh")
            p.add_argument("--affine", action="store_true")
            p.add_argument("--action-norm-rate", type=float, default=0.0)
    args = parser.parse_args()
    if args.mode == "slope":
        slope_table()
        return
    n = args.n
    x_leader, x_middle = (q / 108.0 for q in args.at)
    for seed in args.seeds:
        if args.mode == "actor":
            for reg in args.reg:
                actor = train_actor(n, seed, reg, args.steps, x_leader, x_middle)
                found = along_middle(actor_response(actor, x_leader, x_middle))
                report(f"actor reg {reg:g} seed {seed}", n, x_leader, x_middle, *found)
        elif args.mode == "critic":
            critic = train_critic(n, seed, args.steps, x_leader, x_middle)
            found = along_middle(critic_response(critic, n, x_leader, x_middle))
            report(f"critic seed {seed}", n, x_leader, x_middle, *found)
        else:
            for reg in args.reg:
                found = learner(
                    n,
                    seed,
                    x_leader,
                    x_middle,
                    args.rows,
                    10_048,
                    reg,
                    args.tanh_floor,
                    args.critic_updates,
                    args.squash,
                    args.affine,
                    args.action_norm_rate,
                )
                for done, *policy, argmax in found:
                    label = (
                        f"learner reg {reg:g} seed {seed} rows {done} (critic argmax {argmax:.3f})"
                    )
                    report(label, n, x_leader, x_middle, *policy)


if __name__ == "__main__":
    main()
