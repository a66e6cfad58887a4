"""MADDPG's critic target and actor loss on tiny linear networks, checked by hand."""

from dataclasses import replace

import pytest
import torch
from conftest import make_algo, make_spec, random_batch
from hydra.errors import ConfigCompositionException

from smarl.algos.maddpg import reorder_to_next_roles
from smarl.config import ConfigError


def linear_maddpg(spec, **kw):
    """Actors a = tanh(W o + b) and critics Q = w . [x, a] + c (no hidden layers)."""
    kw.setdefault("actor_preact_reg", 0.0)
    return make_algo("maddpg", spec, model={"actor_hidden": [], "critic_hidden": []}, **kw)


def target_critic_input_by_hand(algo, batch):
    """``[x', a'_0, a'_1]`` with the linear target actors ``a' = tanh(W o' + b)``."""
    a_next = [torch.tanh(algo.target_actors[k].net(o)) for k, o in enumerate(batch.next_obs)]
    return torch.cat([*batch.next_obs, *a_next], 1)


def test_maddpg_ignores_levels_and_sees_no_leader_actions():
    algo = linear_maddpg(make_spec([0, 1, 2]))
    assert algo.hierarchy.levels == (0, 0, 0)
    assert all(a.net[0].in_features == 3 for a in algo.actors)


def test_critic_target_by_hand():
    spec = make_spec([0, 0], obs_dims=[2, 3], act_dims=[1, 2])
    algo = linear_maddpg(spec, gamma=0.9)
    batch = random_batch(spec, size=5)
    y = algo.critic_target(batch)

    inp = target_critic_input_by_hand(algo, batch)
    layer = algo.target_critic.net[0]
    for i in range(2):
        q_next = inp @ layer.weight[i] + layer.bias[i]
        expected = batch.reward[:, i] + 0.9 * (1 - batch.done[:, i]) * q_next.squeeze(1)
        torch.testing.assert_close(y[:, i], expected)


def test_actor_loss_and_gradient_by_hand():
    spec = make_spec([0, 0], obs_dims=[2, 2], act_dims=[1, 1])
    algo = linear_maddpg(spec)
    batch = random_batch(spec, size=6)
    grads, metrics = algo.actor_gradients(batch)
    layer = algo.critic.net[0]
    x = torch.cat(batch.obs, 1)
    for i in range(2):
        actor = algo.actors[i].net[0]
        pre = batch.obs[i] @ actor.weight.T + actor.bias  # [B, 1]
        a_i = torch.tanh(pre)
        acts = [a_i if k == i else batch.act[k] for k in range(2)]
        q = torch.cat([x, *acts], 1) @ layer.weight[i] + layer.bias[i]
        torch.testing.assert_close(metrics["actor_loss"][i], -q.mean())
        # dL/dW = -mean(w_a * (1 - tanh^2) * o): the critic's weight on a_i is row 4 + i.
        w_a = layer.weight[i, 4 + i, 0]
        dpre = -(w_a * (1 - a_i**2)) / batch.size  # [B, 1]
        torch.testing.assert_close(grads[i][0], dpre.T @ batch.obs[i])
        torch.testing.assert_close(grads[i][1], dpre.sum(0))


@pytest.mark.parametrize("peers", ["buffer", "policy"])
def test_actor_loss_sees_the_peers_the_config_names(peers):
    """``algo.peer_actions``: the other agents' actions in an actor's loss are the stored ones
    (MADDPG), or their current policies' at the stored observations."""
    spec = make_spec([0, 0, 0], obs_dims=[2, 2, 2], act_dims=[1, 1, 1])
    algo = linear_maddpg(spec, peer_actions=peers)
    batch = random_batch(spec, size=6)
    _, metrics = algo.actor_gradients(batch)
    layer = algo.critic.net[0]
    x = torch.cat(batch.obs, 1)
    now = [
        torch.tanh(o @ a.net[0].weight.T + a.net[0].bias)
        for o, a in zip(batch.obs, algo.actors, strict=True)
    ]
    for i in range(3):
        others = batch.act if peers == "buffer" else now
        acts = [now[i] if k == i else others[k] for k in range(3)]
        q = torch.cat([x, *acts], 1) @ layer.weight[i] + layer.bias[i]
        torch.testing.assert_close(metrics["actor_loss"][i], -q.mean())
        stored = [now[i] if k == i else batch.act[k] for k in range(3)]
        q_stored = torch.cat([x, *stored], 1) @ layer.weight[i] + layer.bias[i]
        assert (peers == "buffer") == bool(torch.isclose(q.mean(), q_stored.mean()))


def test_critic_loss_decreases_on_a_fixed_batch():
    spec = make_spec([0, 0])
    algo = make_algo("maddpg", spec, tau=0.0)  # targets frozen: a plain regression
    batch = random_batch(spec, size=32)
    first = algo.critic_update(batch)["critic_loss"]
    for _ in range(200):
        last = algo.critic_update(batch)["critic_loss"]
    assert (last < 0.2 * first).all()


def test_update_moves_targets_by_polyak():
    spec = make_spec([0, 0])
    algo = make_algo("maddpg", spec, tau=0.25)
    pairs = [(algo.target_critic, algo.critic), (algo.target_actors, algo.actors)]
    before = [[p.clone() for p in target.parameters()] for target, _ in pairs]
    algo.update(random_batch(spec))
    for (target, online), old in zip(pairs, before, strict=True):
        online_params = list(online.parameters())
        # the online nets moved away from the old targets, so the check below can fail
        assert any(not torch.equal(a, b) for a, b in zip(old, online_params, strict=True))
        for p_t, p_old, p in zip(target.parameters(), old, online.parameters(), strict=True):
            torch.testing.assert_close(p_t, 0.75 * p_old + 0.25 * p)


def test_reorder_to_next_roles():
    # role 0's agent becomes role 1 and vice versa in copy 0; copy 1 keeps its roles
    next_obs = [torch.tensor([[1.0], [3.0]]), torch.tensor([[2.0], [4.0]])]
    roles = torch.tensor([[1, 0], [0, 1]])
    out = reorder_to_next_roles(next_obs, roles)
    torch.testing.assert_close(out[0], torch.tensor([[2.0], [3.0]]))
    torch.testing.assert_close(out[1], torch.tensor([[1.0], [4.0]]))


def test_preactivation_penalty_adds_its_gradient():
    """loss_i + reg * mean(pre_i^2): the gradient grows by reg * d mean(pre^2) / d theta."""
    spec = make_spec([0, 0], obs_dims=[2, 2], act_dims=[1, 1])
    torch.manual_seed(0)
    plain = linear_maddpg(spec)
    torch.manual_seed(0)
    regularised = linear_maddpg(spec, actor_preact_reg=0.5)
    batch = random_batch(spec, size=6)
    g0, m0 = plain.actor_gradients(batch)
    g1, m1 = regularised.actor_gradients(batch)
    torch.testing.assert_close(m0["actor_loss"], m1["actor_loss"])  # the reported loss is -Q
    for i in range(2):
        layer = plain.actors[i].net[0]
        pre = batch.obs[i] @ layer.weight.T + layer.bias
        d_weight = 0.5 * (2 * pre / batch.size).T @ batch.obs[i]
        torch.testing.assert_close(g1[i][0] - g0[i][0], d_weight)


def test_learning_rates_decay_linearly_to_lr_final():
    spec = make_spec([0, 0])
    algo = make_algo("maddpg", spec, actor_lr=1e-3, critic_lr=2e-3, lr_final=0.1)  # T = 1000
    for steps, factor in ((0, 1.0), (500, 0.55), (1000, 0.1), (5000, 0.1)):
        algo.set_progress(steps)
        assert all(g["lr"] == pytest.approx(1e-3 * factor) for g in algo.actor_opt.param_groups)
        assert algo.critic_opt.param_groups[0]["lr"] == pytest.approx(2e-3 * factor)


def test_twin_critics_bootstrap_from_the_smaller_head():
    spec = make_spec([0, 0], obs_dims=[2, 3], act_dims=[1, 2])
    algo = linear_maddpg(spec, gamma=0.9, critic={"twin": True})
    assert algo.critic.members == 4  # member h * N + i
    batch = random_batch(spec, size=5)
    y = algo.critic_target(batch)
    inp = target_critic_input_by_hand(algo, batch)
    layer = algo.target_critic.net[0]
    for i in range(2):
        heads = [(inp @ layer.weight[h * 2 + i] + layer.bias[h * 2 + i]).squeeze(1) for h in (0, 1)]
        expected = batch.reward[:, i] + 0.9 * (1 - batch.done[:, i]) * torch.minimum(*heads)
        torch.testing.assert_close(y[:, i], expected)
    # the actors follow the first head only
    x = torch.cat(batch.obs, 1)
    q_first = algo.critic_values(algo.critic, batch.obs, algo.joint_actions([batch.act] * 2))
    first = algo.critic.net[0]
    for i in range(2):
        by_hand = torch.cat([x, *batch.act], 1) @ first.weight[i] + first.bias[i]
        torch.testing.assert_close(q_first[i], by_hand.squeeze(1))
    # and the update trains both heads of every role
    before = algo.critic.net[0].weight.detach().clone()
    algo.critic_update(batch)
    assert (algo.critic.net[0].weight.detach() != before).flatten(1).any(1).all()


def test_huber_critic_loss_by_hand():
    """Quadratic within delta of the target, linear beyond; each row's gradient bounded."""
    spec = make_spec([0, 0], obs_dims=[2, 3], act_dims=[1, 2])
    torch.manual_seed(0)
    algo = linear_maddpg(
        spec, gamma=0.9, critic={"loss": "huber", "huber_delta": 0.5}, grad_clip=0.0
    )
    batch = random_batch(spec, size=16)
    batch.reward[:4] -= 250.0  # a few rare, large rewards (crashes)
    target = algo.critic_target(batch)
    layer = algo.critic.net[0]
    x = torch.cat([*batch.obs, *batch.act], 1)
    q = torch.stack([(x @ layer.weight[i] + layer.bias[i]).squeeze(1) for i in range(2)], 1)
    error = (q - target).detach()
    by_hand = torch.where(error.abs() <= 0.5, 0.5 * error**2, 0.5 * (error.abs() - 0.25))
    metrics = algo.critic_update(batch)
    torch.testing.assert_close(metrics["critic_loss"], by_hand.mean(0))
    # d loss / d q is the error clipped to +-delta, so the bias gradient is its mean
    bias_grad = layer.bias.grad.flatten()
    torch.testing.assert_close(bias_grad, error.clamp(-0.5, 0.5).mean(0))


def test_unknown_critic_loss_is_refused(compose):
    with pytest.raises(ConfigCompositionException) as err:
        compose(["algo.critic.loss=l1"])  # an Enum: Hydra names the valid values
    assert "mse, huber" in str(err.value.__cause__)


def test_bound_bootstrap_clips_q_next_to_the_return_range():
    """Rewards in [-250, 0] and gamma 0.9: every Q' is clipped into [-2500, 0]."""
    base = make_spec([0, 0], obs_dims=[2, 3], act_dims=[1, 2])
    spec = replace(base, reward_bounds=(-250.0, 0.0))
    algo = linear_maddpg(spec, gamma=0.9, critic={"bound_bootstrap": True})
    assert algo.bootstrap_bounds == pytest.approx((-2500.0, 0.0))
    layer = algo.target_critic.net[0]
    with torch.no_grad():
        layer.bias[0] += 1e4  # role 0's target critic extrapolates far above any return
        layer.bias[1] -= 1e5  # role 1's far below
    batch = random_batch(spec, size=5)
    y = algo.critic_target(batch)
    not_done = 1 - batch.done
    torch.testing.assert_close(y[:, 0], batch.reward[:, 0] + 0.9 * not_done[:, 0] * 0.0)
    torch.testing.assert_close(y[:, 1], batch.reward[:, 1] - 0.9 * not_done[:, 1] * 2500.0)
    with pytest.raises(ConfigError, match="declares its reward bounds"):
        linear_maddpg(base, critic={"bound_bootstrap": True})
    with pytest.raises(ConfigError, match="needs gamma < 1"):
        linear_maddpg(spec, critic={"bound_bootstrap": True}, gamma=1.0)


def test_actor_final_init_starts_the_policies_near_zero_actions():
    spec = make_spec([0, 0], obs_dims=[6, 6], act_dims=[2, 2])
    algo = make_algo("maddpg", spec, model={"actor_final_init": 3e-3})
    for actor in algo.actors:
        out = actor.net[-1]
        assert out.weight.abs().max() <= 3e-3 and out.bias.abs().max() <= 3e-3
        assert out.weight.std() > 1e-3  # drawn, not zeroed
        actions = actor(torch.randn(1000, 6))
        assert actions.abs().max() < 0.05  # 64 hidden units of O(1) times weights of 3e-3
    default = make_algo("maddpg", spec)
    assert default.actors[0].net[-1].weight.abs().max() > 0.1  # PyTorch's U(+-1/sqrt(64))


def test_non_positive_actor_final_init_is_refused():
    with pytest.raises(
        ConfigError, match="algo.model.actor_final_init must be > 0 or null, got 0.0"
    ):
        make_algo("maddpg", make_spec([0, 0]), model={"actor_final_init": 0.0})


def test_critic_l2_decays_the_critic_weights_only() -> None:
    """``algo.critic.l2`` (the thesis's critic L2 1e-2, SPEC 6): with zero gradients, one Adam
    step moves every critic parameter towards 0 and leaves the actors alone."""
    algo = make_algo("maddpg", make_spec([0, 0]), critic={"l2": 1e-2})
    assert algo.critic_opt.param_groups[0]["weight_decay"] == 1e-2
    assert all(group["weight_decay"] == 0.0 for group in algo.actor_opt.param_groups)
    before = [p.detach().clone() for p in algo.critic.parameters()]
    for p in algo.critic.parameters():
        p.grad = torch.zeros_like(p)
    algo.critic_opt.step()
    for old, new in zip(before, algo.critic.parameters(), strict=True):
        moved = old.abs() > 1e-3
        assert (new.detach().abs()[moved] < old.abs()[moved]).all()


def activations_in(net: torch.nn.Module) -> set[type]:
    return {type(m) for m in net.modules()} & {torch.nn.ELU, torch.nn.SiLU, torch.nn.Tanh}


def test_critic_activation_overrides_the_actors_for_the_critics_only():
    spec = make_spec([0, 1])
    split = make_algo("maddpg", spec, model={"activation": "elu", "critic_activation": "silu"})
    assert all(activations_in(actor) == {torch.nn.ELU} for actor in split.actors)
    assert activations_in(split.critic) == activations_in(split.target_critic) == {torch.nn.SiLU}
    same = make_algo("maddpg", spec, model={"activation": "tanh"})  # null: the actors' one
    assert activations_in(same.critic) == {torch.nn.Tanh}


def test_a_batch_that_never_bootstraps_has_the_reward_as_target():
    """One-step episodes (the market) skip the target networks: ``y = r``, as the formula says."""
    spec = make_spec([0, 0], obs_dims=[2, 3], act_dims=[1, 2])
    algo = linear_maddpg(spec, gamma=0.9)
    batch = random_batch(spec, size=5)
    mixed = replace(batch, done=torch.tensor([[1.0, 1.0]] * 4 + [[1.0, 0.0]]))
    y_mixed = algo.critic_target(mixed)  # one row bootstraps: the full formula
    torch.testing.assert_close(y_mixed[:4], mixed.reward[:4], rtol=0, atol=0)
    assert not torch.equal(y_mixed[4], mixed.reward[4])
    ended = replace(batch, done=torch.ones_like(batch.done))
    torch.testing.assert_close(algo.critic_target(ended), ended.reward, rtol=0, atol=0)
