"""M3DDPG (SPEC 4; thesis eq. 2.9, 2.10): the worst-case perturbation checked by hand."""

from dataclasses import dataclass

import pytest
import torch
from conftest import make_algo, make_spec, random_batch
from torch.func import functional_call

from smarl.algos.base import TrainContext
from smarl.algos.m3ddpg import perturbation_rates
from smarl.config import ConfigError
from smarl.envs.base import EnvSpec
from smarl.registry import ENVS
from smarl.runner import train
from smarl.schedules import StaticConfig, make_schedule

pytestmark = pytest.mark.usefixtures("one_thread")


def three_roles() -> EnvSpec:
    """Roles 0 and 1 are teammates, role 2 their opponent; unequal action sizes."""
    return EnvSpec(
        obs_dims=(3, 2, 4), act_dims=(2, 1, 3), levels=(0, 0, 0), episode_length=5, teams=(0, 0, 1)
    )


def built(name: str, spec: EnvSpec, seed: int = 0, **overrides):
    torch.manual_seed(seed)  # the networks' initialisation
    return make_algo(name, spec, **overrides)


def all_parameters(algo) -> list[torch.Tensor]:
    modules = (algo.actors, algo.critic, algo.target_actors, algo.target_critic)
    return [p for m in modules for p in m.parameters()]


def per_sample_gradients(critic_values, critic, obs, joint):
    """d Q_i(x_b, joint[i, b]) / d joint[i, b], one sample at a time (the independent way)."""
    grads = torch.zeros_like(joint)
    for b in range(joint.shape[1]):
        point = joint[:, b : b + 1].detach().clone().requires_grad_(True)
        q = critic_values(critic, [o[b : b + 1] for o in obs], point)  # [N, 1]
        for i in range(joint.shape[0]):
            (g,) = torch.autograd.grad(q[i, 0], point, retain_graph=True)
            grads[i, b] = g[i, 0]
    return grads


def expected_perturbation(grads, act_dims, rates):
    """eps_j = -rate_ij g_j / ||g_j||_2 per member i, sample and role j (SPEC 4), by loops."""
    eps = torch.zeros_like(grads)
    start = 0
    for j, d in enumerate(act_dims):
        cols = slice(start, start + d)
        for i in range(grads.shape[0]):
            g = grads[i, :, cols]
            eps[i, :, cols] = -rates[i, j] * g / g.norm(dim=1, keepdim=True)
        start += d
    return eps


def test_zero_rates_update_equals_maddpg_and_nonzero_rates_do_not():
    spec = three_roles()
    batch = random_batch(spec, size=16, seed=3)
    maddpg = built("maddpg", spec)
    m3 = built("m3ddpg", spec, adv_eps=0.0, adv_eps_s=0.0)
    m3_live = built("m3ddpg", spec, adv_eps=0.1, adv_eps_s=0.02)
    for p, q in zip(all_parameters(maddpg), all_parameters(m3), strict=True):
        assert torch.equal(p, q)  # same initialisation
    for _ in range(3):  # several steps: Adam's state and the targets take part too
        m_maddpg = maddpg.update(batch)
        m_m3 = m3.update(batch)
        m3_live.update(batch)
    for p, q in zip(all_parameters(maddpg), all_parameters(m3), strict=True):
        assert torch.equal(p, q)
    for key in ("critic_loss", "actor_loss"):
        assert torch.equal(m_maddpg[key], m_m3[key])
    moved = [
        not torch.equal(p, q)
        for p, q in zip(all_parameters(maddpg), all_parameters(m3_live), strict=True)
    ]
    assert any(moved)


def test_rates_follow_teams():
    rates = perturbation_rates((0, 0, 1), adv_eps=0.3, adv_eps_s=0.07)
    expected = torch.tensor([[0.0, 0.07, 0.3], [0.07, 0.0, 0.3], [0.3, 0.3, 0.0]])
    torch.testing.assert_close(rates, expected)


def test_perturbation_on_a_linear_critic_by_hand():
    """Q_i = w_i . [x, a] + c: grad_aj Q_i = w_i's rows of a_j, the same for every sample."""
    spec = three_roles()
    algo = make_algo("m3ddpg", spec, model={"critic_hidden": []}, adv_eps=0.3, adv_eps_s=0.07)
    batch = random_batch(spec, size=5)
    joint = algo.joint_actions([batch.act] * 3)
    eps = algo.perturbation(algo.critic, batch.obs, joint)
    weight = algo.critic.net[0].weight[..., 0].detach()  # [N, obs + act]
    rates = perturbation_rates(spec.teams, 0.3, 0.07)
    obs_total, start = sum(spec.obs_dims), 0
    for j, d in enumerate(spec.act_dims):
        cols = slice(start, start + d)
        for i in range(3):
            w = weight[i, obs_total + start : obs_total + start + d]
            expected = (-rates[i, j] * w / w.norm()).expand(5, d)
            torch.testing.assert_close(eps[i, :, cols], expected)
            # per sample: ||eps_j|| = rate_ij and eps_j points along -grad Q_i
            torch.testing.assert_close(eps[i, :, cols].norm(dim=1), rates[i, j].expand(5))
        start += d
    # First order is exact here: Q_i drops by sum_j rate_ij ||w_ij|| (before clipping).
    q = algo.critic_values(algo.critic, batch.obs, joint)
    q_eps = algo.critic_values(algo.critic, batch.obs, joint + eps)
    drop = torch.stack(
        [
            sum(
                rates[i, j] * weight[i, obs_total + s : obs_total + s + d].norm()
                for j, (s, d) in enumerate(zip((0, 2, 3), spec.act_dims, strict=True))
            )
            for i in range(3)
        ]
    )
    torch.testing.assert_close(q - q_eps, drop.unsqueeze(1).expand(3, 5))


def test_perturbation_per_sample_on_a_nonlinear_critic():
    """An MLP critic: per-sample normalisation against gradients taken one sample at a time;
    Q_i falls by sum_j rate_ij ||g_ij|| to first order (checked at two small rates)."""
    spec = three_roles()
    batch = random_batch(spec, size=7, seed=1, dtype=torch.float64)
    for rate in (1e-3, 1e-4):  # the same critic (same seed) at two rates
        algo = built("m3ddpg", spec, model={"activation": "tanh"}, adv_eps=rate, adv_eps_s=rate / 4)
        algo.critic.double()
        joint = algo.joint_actions([batch.act] * 3)
        eps = algo.perturbation(algo.critic, batch.obs, joint)
        grads = per_sample_gradients(algo.critic_values, algo.critic, batch.obs, joint)
        rates = perturbation_rates(spec.teams, rate, rate / 4).double()
        torch.testing.assert_close(eps, expected_perturbation(grads, spec.act_dims, rates))
        q = algo.critic_values(algo.critic, batch.obs, joint)
        q_eps = algo.critic_values(algo.critic, batch.obs, joint + eps)
        first_order = (grads * -eps).sum(dim=2)  # = sum_j rate_ij ||g_ij|| per sample
        assert (q_eps < q).all()
        # the remainder is second order in the rate
        assert ((q - q_eps - first_order).abs() <= 50 * rate**2).all()


def test_perturbed_actions_are_clipped_and_own_action_kept_live():
    spec = make_spec([0, 0], obs_dims=[1, 1], act_dims=[1, 1])
    algo = make_algo("m3ddpg", spec, model={"critic_hidden": []}, adv_eps=0.5)
    with torch.no_grad():  # Q_i = -a_0 - a_1 for both: the worst case raises the other's action
        algo.critic.net[0].weight.zero_()
        algo.critic.net[0].weight[:, 2:, 0] = -1.0
    live = torch.tensor([[0.2], [-0.3]], requires_grad=True)
    other = torch.tensor([[0.9], [0.1]])
    joint = torch.stack([torch.cat([live, other], 1), torch.cat([other, live], 1)])
    out = algo.adversarial_joint(algo.critic, [torch.zeros(2, 1)] * 2, joint)
    torch.testing.assert_close(out[0, :, 1], torch.tensor([1.0, 0.6]))  # 0.9 + 0.5 clipped
    torch.testing.assert_close(out[1, :, 0], torch.tensor([1.0, 0.6]))
    assert out[0, :, 0].equal(live[:, 0]) and out[1, :, 1].equal(live[:, 0])
    (grad,) = torch.autograd.grad(out.sum(), live)  # only the own columns reach the live action
    torch.testing.assert_close(grad, torch.full((2, 1), 2.0))


def test_actor_loss_and_gradient_use_the_perturbed_q():
    """eq. 2.9 with the perturbation a constant: d/dtheta_i -mean Q_i(x, a*_-i, mu_i(o_i))."""
    spec = three_roles()
    algo = make_algo(
        "m3ddpg",
        spec,
        model={"activation": "tanh"},
        adv_eps=0.2,
        adv_eps_s=0.05,
        actor_preact_reg=0.0,
    )
    batch = random_batch(spec, size=6, seed=2)
    grads, metrics = algo.actor_gradients(batch)
    rates = perturbation_rates(spec.teams, 0.2, 0.05)
    live = [algo.actors[i](batch.obs[i]) for i in range(3)]
    per_member = [[live[k] if k == i else batch.act[k] for k in range(3)] for i in range(3)]
    joint = algo.joint_actions(per_member)
    g = per_sample_gradients(algo.critic_values, algo.critic, batch.obs, joint)
    worst = (joint.detach() + expected_perturbation(g, spec.act_dims, rates)).clamp(-1, 1)
    for i in range(3):
        acts = list(worst[i].split(spec.act_dims, dim=1))
        acts[i] = live[i]
        joint_i = torch.cat(acts, 1).unsqueeze(0).expand(3, -1, -1)
        loss = -algo.critic_values(algo.critic, batch.obs, joint_i)[i].mean()
        torch.testing.assert_close(metrics["actor_loss"][i], loss.detach())
        expected = torch.autograd.grad(loss, list(algo.actors[i].parameters()))
        for got, want in zip(grads[i], expected, strict=True):
            torch.testing.assert_close(got, want)


def test_critic_target_uses_perturbed_target_actions():
    """eq. 2.10: y_i = r_i + gamma (1-done) Q'_i(x', a'*_-i, a'_i), eps from the target critic."""
    spec = three_roles()
    algo = make_algo(
        "m3ddpg", spec, model={"activation": "tanh"}, gamma=0.9, adv_eps=0.3, adv_eps_s=0.1
    )
    with torch.no_grad():  # make the target networks differ from the live ones
        for p in algo.target_critic.parameters():
            p.add_(0.3 * torch.randn_like(p))
    batch = random_batch(spec, size=6, seed=4)
    y = algo.critic_target(batch)
    with torch.no_grad():
        next_act = [
            functional_call(
                algo.target_actors[k],
                dict(algo.target_actors[k].named_parameters()),
                (batch.next_obs[k],),
            )
            for k in range(3)
        ]
    joint = algo.joint_actions([next_act] * 3)
    g = per_sample_gradients(algo.critic_values, algo.target_critic, batch.next_obs, joint)
    rates = perturbation_rates(spec.teams, 0.3, 0.1)
    worst = (joint + expected_perturbation(g, spec.act_dims, rates)).clamp(-1, 1)
    own = algo.own_columns.expand_as(joint)
    worst = torch.where(own, joint, worst)
    with torch.no_grad():
        q_next = algo.critic_values(algo.target_critic, batch.next_obs, worst).T
    expected = batch.reward + 0.9 * (1 - batch.done) * q_next
    torch.testing.assert_close(y, expected)


def test_teams_come_from_the_env_or_the_config():
    for env_name, teams in (("predator_prey", (0, 1, 1, 1)), ("keep_away", (0, 1, 1))):
        env = ENVS.build(env_name, ENVS.config(env_name)(), num_envs=1)
        assert env.spec.teams == teams
        algo = make_algo("m3ddpg", env.spec, adv_eps=0.2, adv_eps_s=0.01)
        assert algo.teams == teams
    market = ENVS.build("market", ENVS.config("market")(), num_envs=1)
    assert make_algo("m3ddpg", market.spec).teams == (0, 1)  # every firm its own team
    override = make_algo("m3ddpg", three_roles(), teams=[1, 1, 1], adv_eps=0.2, adv_eps_s=0.01)
    s = 0.01  # all teammates now; act_dims (2, 1, 3): columns of roles 0, 0, 1, 2, 2, 2
    expected = torch.tensor([[0, 0, s, s, s, s], [s, s, 0, s, s, s], [s, s, s, 0, 0, 0]])
    torch.testing.assert_close(override.column_rates[:, 0], expected)


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"teams": [0, 1]}, r"algo.teams=\[0, 1\] needs one team per role \(3 roles"),
        ({"adv_eps": -0.1}, "algo.adv_eps must be a finite number >= 0"),
        ({"adv_eps_s": float("nan")}, "algo.adv_eps_s must be a finite number >= 0"),
    ],
)
def test_bad_settings_fail_clearly(overrides, message):
    with pytest.raises(ConfigError, match=message):
        make_algo("m3ddpg", three_roles(), **overrides)


def minimax_cournot(n: int, demand: float, cost: float, q_max: float, adv_eps: float) -> float:
    """The symmetric fixed point of M3DDPG on the market (SPEC 5.1), all firms on one level.

    Firm i's profit falls in every other quantity (d pi_i / d q_j = -q_i < 0), so the worst case
    raises each q_j by one normalised step: ``adv_eps`` in action units, ``delta = adv_eps q_max
    / 2`` in quantity. Firm i best-responds to ``q_j + delta``: ``A - c - 2 q_i - sum_j (q_j +
    delta) = 0``; symmetric: ``q = (A - c - (n - 1) delta) / (n + 1)`` (36 - 25 adv_eps here).
    """
    delta = adv_eps * q_max / 2
    return (demand - cost - (n - 1) * delta) / (n + 1)


def test_minimax_cournot_closed_form():
    assert minimax_cournot(2, 120, 12, 150, 0.0) == 36.0  # Cournot-Nash
    assert minimax_cournot(2, 120, 12, 150, 0.2) == 31.0
    assert minimax_cournot(2, 120, 12, 150, 0.36) == 27.0  # joint monopoly: (A - c) / 4 each


SETTINGS = [  # the action box and critics the closed-form checks were measured with
    "algo=m3ddpg",
    "algo.model.activation=elu",
    "algo.model.critic_hidden=[64,64]",
    "env.q_max=150",  # adv_eps is in action units, so q_max sets delta
    "env.reward_scale=1000",
    "progress=false",
]


def test_m3ddpg_moves_from_cournot_nash_to_its_minimax_point(compose, tmp_path):
    """6000 steps (about 15 s each): without the perturbation the firms end near Cournot-Nash
    (36), with adv_eps = 0.2 near the minimax fixed point (31). Measured, seeds 0-2: 34.5-36.4
    and 29.7-31.5; the slow test below holds the fixed point within 5% at 20k steps."""
    means = {}
    for adv_eps in (0.0, 0.2):
        cfg = compose([*SETTINGS, f"algo.adv_eps={adv_eps}", "total_steps=6000"])
        quantities = train(cfg, tmp_path / str(adv_eps))["eval"]["info"]["quantities"]
        expected = minimax_cournot(2, 120.0, 12.0, 150.0, adv_eps)
        assert quantities == pytest.approx([expected] * 2, rel=0.06), (adv_eps, quantities)
        means[adv_eps] = sum(quantities) / 2
    assert means[0.0] - means[0.2] > 3.0  # the perturbation, not noise, moved them


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1])
def test_m3ddpg_on_the_market_reaches_the_minimax_fixed_point(compose, tmp_path, seed):
    """Measured (seeds 0, 1): 30.2/31.5 and 31.2/31.1 against 31 (Cournot-Nash 36)."""
    cfg = compose([*SETTINGS, "algo.adv_eps=0.2", "total_steps=20000", f"seed={seed}"])
    quantities = train(cfg, tmp_path)["eval"]["info"]["quantities"]
    expected = minimax_cournot(2, 120.0, 12.0, 150.0, 0.2)
    assert quantities == pytest.approx([expected] * 2, rel=0.05), quantities


def test_smarl_with_m3ddpg_perturbation_is_refused():
    """SMARL's actor update never applies M3DDPG's hook, so a class mixing them is refused."""
    from smarl.algos.m3ddpg import M3DDPG, M3ddpgConfig
    from smarl.algos.smarl import SMARL, SmarlConfig

    class RobustSMARL(SMARL, M3DDPG):
        pass

    @dataclass
    class RobustConfig(SmarlConfig, M3ddpgConfig):
        pass

    spec = EnvSpec(obs_dims=(3, 3), act_dims=(1, 1), levels=(0, 1), episode_length=1)
    ctx = TrainContext(
        spec=spec,
        total_steps=10,
        device=torch.device("cpu"),
        schedule=make_schedule(StaticConfig(alpha=1.0), total_steps=10),
    )
    with pytest.raises(ConfigError, match="SMARL does not combine with M3DDPG"):
        RobustSMARL(RobustConfig(name="robust"), ctx)
