"""The smallest cases behind the chain [0,1,2,3]'s errors: no env, no learning peers.

Both use the chain's equilibrium in market units (SPEC 5.1): quantity shares
``x = (a + 1) / 2`` of 1/2, 1/4, 1/8, 1/16, i.e. actions 0, -0.5, -0.75, -0.875, rewards
``Q_i = 8 x_i (1 - X)``, and the action spread ``+experiment=stackelberg_exact`` gives each firm
(``max(0.3 (1 - |a|), 0.1)``: 0.3, 0.15, 0.1, 0.1), with SMARL's network classes, Adam,
learning rates decaying linearly to ``lr_final``, and the gradient clip 0.5.

``actor``: the bottom firm's policy alone, trained on the exact ``-Q_3 + reg * penalty(pre)``
with its leaders' actions drawn from that spread. Prints its action and its slopes on the three
leaders at their mean, against the best response (``a* = -0.875``, slopes -1/2): what the policy
class and the pre-activation penalty do to a response before any critic error is added.

``critic``: one critic with a head per firm, regressed on the exact rewards of joint actions
drawn from that spread. Prints the error of the action-gradient SMARL differentiates at the
equilibrium: the leader's total derivative ``dQ_0/da_0 + sum_k dQ_0/da_k da_k/da_0`` (the
responses' slopes -1/2, -1/4, -1/8) and the bottom firm's own ``dQ_3/da_3``; both are 0 exactly.

    python scripts/chain_probe.py actor --seeds 0 1 2 3 [--free 2.0] [--activation silu]
    python scripts/chain_probe.py critic --seeds 0 1 2 3 [--activation silu]

docs/market-hierarchies.md section 8.4 has the figures.
"""

from __future__ import annotations

import argparse

import torch

from smarl.nets import Actor, mlp

EQUILIBRIUM = torch.tensor([0.0, -0.5, -0.75, -0.875])
SPREAD = torch.tensor([0.3, 0.15, 0.1, 0.1])
RESPONSE_TO_LEADER = torch.tensor([1.0, -0.5, -0.25, -0.125])  # da_k / da_0 along the cascade


def rewards(actions: torch.Tensor) -> torch.Tensor:
    """``8 x_i (1 - X)`` for each firm ``i``: ``[B, 4]``."""
    x = (actions + 1) / 2
    return 8 * x * (1 - x.sum(1, keepdim=True))


def sample_actions(batch: int, respond: bool = False) -> torch.Tensor:
    """Each firm's action: the equilibrium plus its exploration noise; with ``respond`` the
    noise is added to its best response to the executed actions above it (slope -1/2 on
    each), as a replay buffer of converged policies holds them."""
    noise = SPREAD * torch.randn(batch, 4)
    if not respond:
        return (EQUILIBRIUM + noise).clamp(-1, 1)
    actions: list[torch.Tensor] = []
    for k in range(4):
        response = EQUILIBRIUM[k] - 0.5 * sum((actions[j] - EQUILIBRIUM[j] for j in range(k)), 0)
        actions.append((response + noise[:, k]).clamp(-1, 1))
    return torch.stack(actions, 1)


def with_obs(actions: torch.Tensor) -> torch.Tensor:
    """The market's observation is a constant 1, ahead of the actions."""
    return torch.cat([torch.ones(actions.shape[0], 1), actions], 1)


def fit(net: torch.nn.Module, loss_fn, args: argparse.Namespace) -> None:
    """Adam on ``loss_fn(batch)``; batches are fresh draws, or with ``--buffer`` rows drawn from
    a FIFO of that many rows that gets 64 new rows every 16 updates (SMARL's data flow: 64
    copies, 0.25 updates per env step)."""
    opt = torch.optim.Adam(net.parameters(), lr=args.lr)
    pool = sample_actions(args.buffer, args.respond) if args.buffer else None
    for t in range(args.updates):
        for group in opt.param_groups:
            group["lr"] = args.lr * (1 - (1 - args.lr_final) * t / args.updates)
        if pool is None:
            batch = sample_actions(args.batch, args.respond)
        else:
            if t % 16 == 0:
                pool = torch.cat([pool[64:], sample_actions(64, args.respond)])
            batch = pool[torch.randint(len(pool), (args.batch,))]
        loss = loss_fn(batch)
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(net.parameters(), 0.5)
        opt.step()


def probe_actor(args: argparse.Namespace) -> str:
    actor = Actor(4, 1, [64, 64], args.activation)

    def loss(actions: torch.Tensor) -> torch.Tensor:
        leaders = actions[:, :3]
        pre = actor.net(with_obs(leaders))
        penalty = (pre.abs() - args.free).clamp_min(0).pow(2).mean()  # free 0: mean(pre^2)
        own = torch.cat([leaders, torch.tanh(pre)], 1)
        return -rewards(own)[:, 3].mean() + args.reg * penalty

    fit(actor, loss, args)
    centre = EQUILIBRIUM[:3].unsqueeze(0).requires_grad_(True)
    action = actor(with_obs(centre))
    (slopes,) = torch.autograd.grad(action.sum(), centre)
    quantity = (action.item() - EQUILIBRIUM[3].item()) / (EQUILIBRIUM[3].item() + 1)
    shallow = ", ".join(f"{100 * (1 + 2 * s):+.1f}%" for s in slopes[0].tolist())
    return (
        f"a={action.item():.4f} (quantity {100 * quantity:+.1f}%)  "
        f"slopes {[round(s, 4) for s in slopes[0].tolist()]} (shallower by {shallow})"
    )


def probe_critic(args: argparse.Namespace) -> str:
    critic = mlp(5, [64, 64], 4, args.activation)
    fit(critic, lambda a: (critic(with_obs(a)) - rewards(a)).pow(2).mean(), args)
    centre = EQUILIBRIUM.unsqueeze(0).requires_grad_(True)
    q = critic(with_obs(centre))[0]
    (leader,) = torch.autograd.grad(q[0], centre, retain_graph=True)
    (bottom,) = torch.autograd.grad(q[3], centre)
    total = (leader[0] * RESPONSE_TO_LEADER).sum().item()  # exact value 0
    return (
        f"leader's total derivative {total:+.4f} (an action error of {total / 0.5:+.4f}: "
        f"its curvature is -0.5)  bottom's own dQ/da {bottom[0, 3].item():+.4f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("probe", choices=["actor", "critic"])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3])
    parser.add_argument("--activation", default="elu", help="algo.model.activation")
    parser.add_argument("--reg", type=float, default=1e-3, help="algo.actor_preact_reg")
    parser.add_argument("--free", type=float, default=0.0, help="algo.actor_preact_free")
    parser.add_argument("--updates", type=int, default=15000)  # a 4-firm run's updates
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--buffer", type=int, default=0, help="replay rows; 0 = fresh draws")
    parser.add_argument(
        "--respond", action="store_true", help="followers' actions respond to their leaders'"
    )
    parser.add_argument("--lr", type=float, default=1e-3)
    parser.add_argument("--lr-final", type=float, default=0.1)
    args = parser.parse_args()
    torch.set_num_threads(1)
    probe = probe_actor if args.probe == "actor" else probe_critic
    print(
        f"{args.probe}, {args.activation}, reg={args.reg} free={args.free}, "
        f"batch {args.batch}, respond={args.respond}, buffer={args.buffer or 'fresh'}"
    )
    for seed in args.seeds:
        torch.manual_seed(seed)
        print(f"seed {seed}: {probe(args)}")


if __name__ == "__main__":
    main()
