"""SMARL's follower gradient against an independent, hand-composed computation (SPEC 3.3).

Hierarchy: 3 levels, 2 agents on the middle level: levels [0, 1, 1, 2]. For a leader i the
composed function is built here explicitly (not with Hierarchy.cascade):

    a_i = mu_i(o_i, a_L(i)),   a_j = mu_j(o_j, a_L(j)) for j in F(i), level by level,

with every leader that is not i and every peer of i taken from the buffer (or, with
``algo.peer_actions=policy``, every peer at its current policy's action).
"""

import pytest
import torch
from conftest import make_algo, make_spec, random_batch

from smarl.schedules import StaticConfig

LEVELS = [0, 1, 1, 2]


def build(
    alpha: float,
    scale: str,
    norm: str,
    levels=LEVELS,
    seed: int = 0,
    peers: str = "buffer",
    head: str = "mlp",
    primary: str = "response",
):
    torch.manual_seed(seed)
    spec = make_spec(
        levels, obs_dims=[3, 2, 4, 3][: len(levels)], act_dims=[2, 1, 2, 2][: len(levels)]
    )
    algo = make_algo(
        "smarl",
        spec,
        StaticConfig(alpha=alpha),
        model={"actor_hidden": [5], "critic_hidden": [6], "actor_head": head},
        follower_scale=scale,
        follower_norm=norm,
        actor_preact_reg=0.0,  # compared with the bare composed Q below
        peer_actions=peers,
        primary_followers=primary,
    )
    algo.actors.double()
    algo.critic.double()
    return algo, random_batch(spec, size=7, seed=seed, dtype=torch.float64)


def composed_q(
    algo, batch, i, params, live_in_own_slot=True, peers_from_policy=False, respond=True
):
    """``Q_i(x, a_L, a_i, a_F(a_i))`` as an explicit function of actor i's parameters;
    with ``respond=False`` the followers keep the buffer's actions: ``Q_i(x, a_L, a_i, a_F)``."""
    h = algo.hierarchy
    acts = list(batch.act)
    if peers_from_policy:  # mu_k(o_k, a_L(k) from the buffer), a constant for actor i
        for k in h.peers[i]:
            inp = torch.cat([batch.obs[k], *[batch.act[j] for j in h.leaders[k]]], 1)
            acts[k] = algo.actors[k](inp).detach()
    own = torch.func.functional_call(
        algo.actors[i],
        params,
        (torch.cat([batch.obs[i], *[batch.act[k] for k in h.leaders[i]]], 1),),
    )
    acts[i] = own
    for level in sorted({h.levels[j] for j in h.followers[i]} if respond else []):
        for j in [j for j in h.followers[i] if h.levels[j] == level]:
            inp = torch.cat([batch.obs[j], *[acts[k] for k in h.leaders[j]]], 1)
            acts[j] = algo.actors[j](inp)
    if not live_in_own_slot:
        acts[i] = own.detach()
    joint = torch.cat(acts, 1)
    x = torch.cat(batch.obs, 1)
    critic_in = torch.cat([x, joint], 1).expand(algo.n, -1, -1)
    return algo.critic(critic_in)[i].mean()


def grad_of(algo, batch, i, live_in_own_slot, peers_from_policy=False, respond=True):
    params = dict(algo.actors[i].named_parameters())
    loss = -composed_q(algo, batch, i, params, live_in_own_slot, peers_from_policy, respond)
    grads = torch.autograd.grad(loss, list(params.values()), allow_unused=True)
    return [
        torch.zeros_like(p) if g is None else g for p, g in zip(params.values(), grads, strict=True)
    ]


@pytest.mark.parametrize("head", ["mlp", "affine"])
def test_exact_settings_give_the_stackelberg_total_derivative(head):
    algo, batch = build(alpha=1.0, scale="alpha", norm="none", head=head)
    grads, _ = algo.actor_gradients(batch)
    for i in range(algo.n):
        expected = grad_of(algo, batch, i, live_in_own_slot=True)
        for g, e in zip(grads[i], expected, strict=True):
            torch.testing.assert_close(g, e)


def test_follower_gradient_alone_matches_the_composed_function():
    g0, _ = build(alpha=0.0, scale="alpha", norm="none")[0].actor_gradients(
        build(0, "alpha", "none")[1]
    )
    algo, batch = build(alpha=0.5, scale="alpha", norm="none")
    g_half, _ = algo.actor_gradients(batch)
    for i in range(algo.n):
        # g(0.5) - g(0) = 0.5 g_f
        g_f = [2 * (a - b) for a, b in zip(g_half[i], g0[i], strict=True)]
        full = grad_of(algo, batch, i, live_in_own_slot=True)
        primary = [e - f for e, f in zip(full, grad_of(algo, batch, i, False), strict=True)]
        expected_f = grad_of(algo, batch, i, live_in_own_slot=False)
        has_followers = bool(algo.hierarchy.followers[i])
        for g, e in zip(g_f, expected_f, strict=True):
            torch.testing.assert_close(g, e if has_followers else torch.zeros_like(e))
        for g, p in zip(g0[i], primary, strict=True):  # alpha = 0 leaves exactly g_p
            torch.testing.assert_close(g, p)


@pytest.mark.parametrize("levels", [LEVELS, [0, 0, 1, 2]])
@pytest.mark.parametrize("peers", ["buffer", "policy"])
def test_primary_term_at_the_buffers_followers(levels, peers):
    """``algo.primary_followers=buffer`` (the thesis, sec. 4.1): ``g_p`` is the gradient of
    ``Q_i(x, a_L, a_i, a_F)`` with the followers' stored actions, ``g_f`` unchanged; so with
    s = alpha = 1 and no norm, ``g = grad Q(a_i, a_F buffer) + grad Q(stop_grad(a_i), a_F(a_i))``,
    which differs from the total derivative, and L_p differs from L_f."""
    algo, batch = build(
        alpha=1.0, scale="alpha", norm="none", levels=levels, peers=peers, primary="buffer"
    )
    grads, metrics = algo.actor_gradients(batch)
    from_policy = peers == "policy"
    differs = False
    for i in range(algo.n):
        g_p = grad_of(algo, batch, i, True, from_policy, respond=False)
        g_f = grad_of(algo, batch, i, False, from_policy)
        total = grad_of(algo, batch, i, True, from_policy)
        for g, p, f, t in zip(grads[i], g_p, g_f, total, strict=True):
            torch.testing.assert_close(g, p + f)
            differs |= bool((p + f - t).abs().max() > 1e-6)
    assert differs  # the buffer's followers give another gradient: the check can fail
    leaders = [i for i in range(algo.n) if algo.hierarchy.followers[i]]
    assert (metrics["L_p"][leaders] - metrics["L_f"][leaders]).abs().min() > 1e-6


def test_primary_followers_is_checked_and_the_thesis_default():
    from smarl.algos.smarl import PrimaryFollowers, SmarlConfig

    assert SmarlConfig().primary_followers is PrimaryFollowers.buffer
    with pytest.raises(ValueError, match="primary_followers|'backward'"):
        build(alpha=1.0, scale="alpha", norm="none", primary="backward")


def test_follower_gradient_by_finite_differences():
    algo, batch = build(alpha=1.0, scale="alpha", norm="none")
    grads, _ = algo.actor_gradients(batch)
    i = 0
    params = {k: v.detach().clone() for k, v in algo.actors[i].named_parameters()}
    name, index = "net.0.weight", (2, 1)
    eps = 1e-6
    with torch.no_grad():
        values = []
        for sign in (1, -1):
            p = dict(params)
            p[name] = params[name].clone()
            p[name][index] += sign * eps
            values.append(-composed_q(algo, batch, i, p))
    fd = (values[0] - values[1]) / (2 * eps)
    torch.testing.assert_close(grads[i][0][index], fd, rtol=1e-5, atol=1e-8)


@pytest.mark.parametrize("norm", ["unit", "cap"])
@pytest.mark.parametrize("scale", ["alpha_over_m", "alpha"])
def test_scaling_and_normalisation(scale, norm):
    alpha = 0.7
    g_p, _ = build(alpha=0.0, scale=scale, norm=norm)[0].actor_gradients(build(0, scale, norm)[1])
    algo, batch = build(alpha=alpha, scale=scale, norm=norm)
    g, metrics = algo.actor_gradients(batch)
    for i in range(algo.n):
        m = len(algo.hierarchy.followers[i])
        if m == 0:
            continue
        g_f = grad_of(algo, batch, i, live_in_own_slot=False)
        length = torch.sqrt(sum(x.pow(2).sum() for x in g_f))
        denom = length if norm == "unit" else max(length, torch.tensor(1.0, dtype=length.dtype))
        s = alpha / m if scale == "alpha_over_m" else alpha
        for got, gp, gf in zip(g[i], g_p[i], g_f, strict=True):
            torch.testing.assert_close(got, gp + s * gf / denom)
        torch.testing.assert_close(metrics["g_f_l1"][i], sum(x.abs().sum() for x in g_f))
    assert float(metrics["alpha"]) == pytest.approx(alpha)
    # diagnostics exist per leader; the bottom role (3) leads nobody
    for key in ("L_p", "L_f", "g_p_l1", "g_f_l1"):
        assert torch.isfinite(metrics[key][:3]).all() and torch.isnan(metrics[key][3])


def test_two_agents_on_every_level():
    algo, batch = build(alpha=1.0, scale="alpha", norm="none", levels=[0, 0, 1, 2])
    grads, _ = algo.actor_gradients(batch)
    for i in range(algo.n):
        expected = grad_of(algo, batch, i, live_in_own_slot=True)
        for g, e in zip(grads[i], expected, strict=True):
            torch.testing.assert_close(g, e)


@pytest.mark.parametrize("levels", [LEVELS, [0, 0, 1, 2], [0, 1, 1, 1]])
def test_peers_at_their_current_policies(levels):
    """``algo.peer_actions=policy``: each role's peers enter its update (its own term and its
    followers' cascade) at their current policies' actions; leaders stay the buffer's."""
    algo, batch = build(alpha=1.0, scale="alpha", norm="none", levels=levels, peers="policy")
    grads, _ = algo.actor_gradients(batch)
    differs = False
    for i in range(algo.n):
        expected = grad_of(algo, batch, i, True, peers_from_policy=True)
        buffer_peers = grad_of(algo, batch, i, True, peers_from_policy=False)
        for g, e, b in zip(grads[i], expected, buffer_peers, strict=True):
            torch.testing.assert_close(g, e)
            differs |= bool((e - b).abs().max() > 1e-6)
    assert differs  # the buffer's peers give another gradient: the check can fail


def test_a_frozen_follower_passes_gradients_to_its_input_only():
    """``Actor.frozen`` (the response cascade's follower) is ``forward`` with constant weights."""
    actor = build(1.0, "alpha", "none")[0].actors[3]
    layer = actor.net[0]
    x = torch.randn(7, layer.in_features, dtype=layer.weight.dtype, requires_grad=True)
    frozen = actor.frozen(x)
    torch.testing.assert_close(frozen, actor(x), rtol=0, atol=0)
    frozen.sum().backward()
    assert x.grad is not None and x.grad.abs().sum() > 0
    assert all(p.grad is None for p in actor.parameters())
