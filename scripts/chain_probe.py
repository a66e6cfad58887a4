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
Then the response a perfect actor would learn from the bottom firm's head (its argmax over the
own action) and firm 2's best response through it: the critic's share of a learned response's
error, with no actor in the loop. ``actor`` prints the same for the learned actor: its share.

``learner``: one firm's actor *and* its critic (``--ensemble`` heads, the actor follows their
mean; the bottom firm, or with ``--firm 2`` or ``1`` a middle firm whose followers respond
exactly, level by level, with its total derivative printed), learning together from a FIFO
replay of their own noisy actions (room-scaled std
``max(sigma (1 - |a|), floor)``, 64 rows every 16 updates, ``--critic-updates`` critic steps per
actor step), against leaders that do not learn: the smallest case of SMARL's data flow. Prints
the greedy action at the leaders' mean against the best response, and there the actor's
critic's own ``dQ/da``, a witness critic's (trained on the same batches, never followed by the
actor) and the true one.

    python scripts/chain_probe.py actor --seeds 0 1 2 3 [--free 2.0] [--activation silu]
    python scripts/chain_probe.py critic --seeds 0 1 2 3 [--activation silu] \
        [--critic-hidden 256 256]
    python scripts/chain_probe.py learner --seeds 0 1 --buffer 4096 --critic-activation silu \
        [--firm 2] [--reg 0] [--critic-updates 4] [--free 2] [--ensemble 4] [--floor 0.2]

docs/market-hierarchies.md sections 9-12 have the figures.
"""

from __future__ import annotations

import argparse

import torch
from market_probe import refined_argmax  # scripts/ is on sys.path when run as a script

from smarl.nets import Actor, CriticEnsemble, mlp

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


def penalty(pre: torch.Tensor, free: float) -> torch.Tensor:
    """The pre-activation penalty ``mean(relu(|pre| - free)^2)``; free 0: MADDPG's mean(pre^2)."""
    return (pre.abs() - free).clamp_min(0).pow(2).mean()


def decay_lr(opt: torch.optim.Optimizer, base: float, t: int, args: argparse.Namespace) -> None:
    """Linear decay from ``base`` to ``lr_final * base`` over ``--updates`` (SMARL's lr_final)."""
    for group in opt.param_groups:
        group["lr"] = base * (1 - (1 - args.lr_final) * t / args.updates)


def regress_step(net: CriticEnsemble, opt: torch.optim.Optimizer, pred, target) -> None:
    """One clipped Adam step on the members' summed mean squared errors (SMARL's critic step)."""
    opt.zero_grad()
    (pred - target).pow(2).mean(-1).sum().backward()
    net.clip_member_grads_(0.5)
    opt.step()


def fit(net: torch.nn.Module, loss_fn, args: argparse.Namespace) -> None:
    """Adam on ``loss_fn(batch)``; batches are fresh draws, or with ``--buffer`` rows drawn from
    a FIFO of that many rows that gets 64 new rows every 16 updates (SMARL's data flow: 64
    copies, 0.25 updates per env step)."""
    opt = torch.optim.Adam(net.parameters(), lr=args.lr)
    pool = sample_actions(args.buffer, args.respond) if args.buffer else None
    for t in range(args.updates):
        decay_lr(opt, args.lr, t, args)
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
    actor = Actor(4, 1, args.actor_hidden, args.activation)

    def loss(actions: torch.Tensor) -> torch.Tensor:
        leaders = actions[:, :3]
        pre = actor.net(with_obs(leaders))
        own = torch.cat([leaders, torch.tanh(pre)], 1)
        return -rewards(own)[:, 3].mean() + args.reg * penalty(pre, args.free)

    fit(actor, loss, args)
    centre = EQUILIBRIUM[:3].unsqueeze(0).requires_grad_(True)
    action = actor(with_obs(centre))
    (slopes,) = torch.autograd.grad(action.sum(), centre)
    quantity = (action.item() - EQUILIBRIUM[3].item()) / (EQUILIBRIUM[3].item() + 1)
    shallow = ", ".join(f"{100 * (1 + 2 * s):+.1f}%" for s in slopes[0].tolist())
    return (
        f"a={action.item():.4f} (quantity {100 * quantity:+.1f}%)  "
        f"slopes {[round(s, 4) for s in slopes[0].tolist()]} (shallower by {shallow})"
    ) + through_bottom(actor)


def probe_critic(args: argparse.Namespace) -> str:
    critic = mlp(5, args.critic_hidden, 4, args.activation)
    fit(critic, lambda a: (critic(with_obs(a)) - rewards(a)).pow(2).mean(), args)
    centre = EQUILIBRIUM.unsqueeze(0).requires_grad_(True)
    q = critic(with_obs(centre))[0]
    (leader,) = torch.autograd.grad(q[0], centre, retain_graph=True)
    (bottom,) = torch.autograd.grad(q[3], centre)
    total = (leader[0] * RESPONSE_TO_LEADER).sum().item()  # exact value 0
    return (
        f"leader's total derivative {total:+.4f} (an action error of {total / 0.5:+.4f}: "
        f"its curvature is -0.5)  bottom's own dQ/da {bottom[0, 3].item():+.4f}"
    ) + through_bottom(CriticResponse(critic, head=3))


class CriticResponse(torch.nn.Module):
    """The response a perfect actor would learn from ``critic``'s head ``head``: the argmax of
    that head over the firm's own action (a grid of 1001 on [-1, 0] and a parabola), given the
    actions above it, ``with_obs(above)`` ``[B, 1 + head] -> [B, 1]``. It separates the
    critic's share of a learned response's error (level, slope, curvature) from the actor's."""

    def __init__(self, critic: torch.nn.Module, head: int) -> None:
        super().__init__()
        self.critic, self.head = critic, head
        self.grid = torch.linspace(-1.0, 0.0, 1001)

    def forward(self, obs_above: torch.Tensor) -> torch.Tensor:
        rows, size = obs_above.shape[0], len(self.grid)
        joint = torch.cat(
            [obs_above.repeat_interleave(size, 0), self.grid.repeat(rows).unsqueeze(1)], 1
        )
        values = self.critic(joint)[:, self.head].reshape(rows, size)
        return refined_argmax(self.grid, values).unsqueeze(1)


def chain_response(above: torch.Tensor) -> torch.Tensor:
    """The exact (Stackelberg) response of the chain's next firm to the ``j`` firms above it,
    ``[B, j] -> [B, 1]``: ``x_j = (1 - sum_{i<j} x_i) / 2``, i.e. ``a_j = -sum_{i<j} x_i``
    (the firms below j respond in turn)."""
    return -((above + 1) / 2).sum(1, keepdim=True).clamp(max=1.0)


def firm2_best_response(bottom: torch.nn.Module | None, above: torch.Tensor) -> float:
    """Firm 2's best response (true reward, a grid of 4001 and a parabola through the best
    three) to firms 0 and 1 at ``above`` ``[2]``, with firm 3 responding through ``bottom``'s
    policy, or exactly (``None``)."""
    grid = torch.linspace(-1.0, 0.0, 4001).unsqueeze(1)
    joint = torch.cat([above.expand(len(grid), 2), grid], 1)
    with torch.no_grad():
        a3 = chain_response(joint) if bottom is None else bottom(with_obs(joint))
        r = rewards(torch.cat([joint, a3], 1))[:, 2]
    return float(refined_argmax(grid.squeeze(1), r))


def through_bottom(bottom: torch.nn.Module, delta: float = 0.15) -> str:
    """What a learned bottom firm does to its leader's best response: firm 2's best-response
    level and its secant slopes over +-delta on firms 0 and 1, through the learned firm 3
    against through the exact one (level -0.75, slopes -1/2). A firm 3 right to first order
    (level and slopes) can still move them by its curvature, which firm 2's exact gradient
    differentiates (docs/market-hierarchies.md section 11)."""
    centre = EQUILIBRIUM[:2]
    slopes = []
    for col in range(2):
        step = torch.zeros(2)
        step[col] = delta
        high = firm2_best_response(bottom, centre + step)
        low = firm2_best_response(bottom, centre - step)
        slopes.append(round((high - low) / (2 * delta), 4))
    return (
        f"  firm 2's best response through it: a={firm2_best_response(bottom, centre):.4f}, "
        f"slopes {slopes} (exact follower: -0.75, [-0.5, -0.5])"
    )


def probe_learner(args: argparse.Namespace) -> str:
    """Firm ``--firm``'s actor and its critic, learning together from a replay of their own
    noisy actions (SMARL's data flow), against leaders that do not learn; the firms below it
    (``--firm 1`` or ``2``) respond exactly, level by level, and explore with their spread, and
    the actor differentiates through those responses, as SMARL's response cascade does."""
    if args.buffer < 64:
        raise SystemExit("chain_probe.py learner: --buffer must be >= 64 replay rows, e.g. 4096")
    k = args.firm
    actor = Actor(1 + k, 1, args.actor_hidden, args.activation)
    heads = args.ensemble
    activation = args.critic_activation or args.activation
    critic_net = CriticEnsemble(heads, 5, args.critic_hidden, activation)

    def critic(joint: torch.Tensor) -> torch.Tensor:  # [B, 5] -> [B, heads]
        return critic_net(joint.expand(heads, -1, -1)).T

    # a witness: one more critic trained on the same batches that the actor never follows;
    # where it is right and the actor's critic is not, the actor selects its critic's errors
    witness = CriticEnsemble(1, 5, args.critic_hidden, activation)
    opt_witness = torch.optim.Adam(witness.parameters(), lr=args.lr)

    lrs = {"actor": args.actor_lr or args.lr, "critic": args.lr}
    opt_actor = torch.optim.Adam(actor.parameters(), lr=lrs["actor"])
    opt_critic = torch.optim.Adam(critic_net.parameters(), lr=lrs["critic"])

    def with_own(leaders: torch.Tensor, own: torch.Tensor) -> torch.Tensor:
        """The joint action from the leaders' and the learner's; the firms below the learner
        respond exactly, level by level (the response cascade)."""
        joint = torch.cat([leaders, own], 1)
        while joint.shape[1] < 4:
            joint = torch.cat([joint, chain_response(joint)], 1)
        return joint

    def explore(count: int) -> torch.Tensor:
        joint = sample_actions(count, args.respond)
        with torch.no_grad():
            greedy = actor(with_obs(joint[:, :k]))
        std = (args.sigma * (1 - greedy.abs())).clamp_min(args.floor)
        joint[:, k : k + 1] = (greedy + std * torch.randn_like(greedy)).clamp(-1, 1)
        for j in range(k + 1, 4):  # followers explore around their exact responses
            noise = SPREAD[j] * torch.randn(count, 1)
            joint[:, j : j + 1] = (chain_response(joint[:, :j]) + noise).clamp(-1, 1)
        return joint

    def fit_critics(batch: torch.Tensor) -> None:
        target = rewards(batch)[:, k]
        regress_step(critic_net, opt_critic, critic(with_obs(batch)).T, target)
        regress_step(witness, opt_witness, witness(with_obs(batch).unsqueeze(0)), target)

    pool = explore(args.buffer)
    for t in range(args.updates):
        for name, opt in (("actor", opt_actor), ("critic", opt_critic), ("critic", opt_witness)):
            decay_lr(opt, lrs[name], t, args)
        if t % 16 == 0:  # 64 copies, 0.25 updates per env step
            pool = torch.cat([pool[64:], explore(64)])
        for _ in range(args.critic_updates):
            batch = pool[torch.randint(len(pool), (args.batch,))]
            fit_critics(batch)
        pre = actor.net(with_obs(batch[:, :k]))
        live = with_own(batch[:, :k], torch.tanh(pre))
        actor_loss = -critic(with_obs(live)).mean() + args.reg * penalty(pre, args.free)
        opt_actor.zero_grad()
        actor_loss.backward()
        torch.nn.utils.clip_grad_norm_(actor.parameters(), 0.5)
        opt_actor.step()
    leaders = EQUILIBRIUM[:k].unsqueeze(0).requires_grad_(True)
    (slopes,) = torch.autograd.grad(actor(with_obs(leaders)).sum(), leaders)
    with torch.no_grad():
        greedy = actor(with_obs(EQUILIBRIUM[:k].unsqueeze(0)))
    action = greedy.item()

    def total_derivative(value) -> float:
        """``d/da_k value(a_<k, a_k, a_F(a_k))`` at the greedy action."""
        own = greedy.clone().requires_grad_(True)
        (grad,) = torch.autograd.grad(value(with_own(EQUILIBRIUM[:k].unsqueeze(0), own)), own)
        return grad.item()

    by_critic = total_derivative(lambda j: critic(with_obs(j)).mean())
    by_witness = total_derivative(lambda j: witness(with_obs(j).unsqueeze(0)).sum())
    by_reward = total_derivative(lambda j: rewards(j)[0, k])
    quantity = (action - EQUILIBRIUM[k].item()) / (EQUILIBRIUM[k].item() + 1)
    return (
        f"firm {k}: a={action:.4f} (quantity {100 * quantity:+.1f}%)  at it dQ/da: critic "
        f"{by_critic:+.4f}, witness {by_witness:+.4f}, true {by_reward:+.4f}"
        f"  slopes {[round(x, 3) for x in slopes[0].tolist()]} (best response -0.5)"
    ) + (through_bottom(actor) if k == 3 else "")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("probe", choices=["actor", "critic", "learner"])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3])
    parser.add_argument("--activation", default="elu", help="algo.model.activation")
    parser.add_argument(
        "--actor-hidden", type=int, nargs="+", default=[64, 64], help="algo.model.actor_hidden"
    )
    parser.add_argument(
        "--critic-hidden", type=int, nargs="+", default=[64, 64], help="algo.model.critic_hidden"
    )
    parser.add_argument("--reg", type=float, default=1e-3, help="algo.actor_preact_reg")
    parser.add_argument(
        "--free", type=float, default=0.0, help="penalty only beyond |pre| > free (a trial)"
    )
    parser.add_argument("--updates", type=int, default=15000)  # a 4-firm run's updates
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--buffer", type=int, default=0, help="replay rows; 0 = fresh draws")
    parser.add_argument(
        "--respond", action="store_true", help="followers' actions respond to their leaders'"
    )
    parser.add_argument("--critic-activation", default=None, help="learner's critic; None = same")
    parser.add_argument("--ensemble", type=int, default=1, help="learner: critic heads, mean")
    parser.add_argument("--sigma", type=float, default=0.3, help="learner: room-scaled std")
    parser.add_argument("--floor", type=float, default=0.1, help="learner: the std's floor")
    parser.add_argument("--firm", type=int, choices=[1, 2, 3], default=3, help="learner: which")
    parser.add_argument("--critic-updates", type=int, default=1, help="learner: per actor update")
    parser.add_argument("--lr", type=float, default=1e-3)
    parser.add_argument("--actor-lr", type=float, default=None, help="learner; None = --lr")
    parser.add_argument("--lr-final", type=float, default=0.1)
    args = parser.parse_args()
    torch.set_num_threads(1)
    probe = {"actor": probe_actor, "critic": probe_critic, "learner": probe_learner}[args.probe]
    print(
        f"{args.probe}, {args.activation}, reg={args.reg} free={args.free}, "
        f"batch {args.batch}, respond={args.respond}, buffer={args.buffer or 'fresh'}"
    )
    for seed in args.seeds:
        torch.manual_seed(seed)
        print(f"seed {seed}: {probe(args)}")


if __name__ == "__main__":
    main()
