"""Adaptive parameter-space noise (thesis sec. 5.2; Plappert et al. 2018)."""

import pytest
import torch
from conftest import SHORT_RUN, make_algo, make_spec
from torch import nn
from torch.func import functional_call

from smarl.algos.base import TrainContext
from smarl.config import ConfigError
from smarl.exploration import AdaptiveParameterNoise, ParamNoiseConfig, action_distance
from smarl.nets import Actor
from smarl.registry import ALGOS, UnknownNameError
from smarl.runner import train

pytestmark = pytest.mark.usefixtures("one_thread")


def toy(target: float, interval: int = 20, seed: int = 0, initial: float = 0.2):
    torch.manual_seed(seed)
    actors = nn.ModuleList([Actor(4, 2, [32, 32]), Actor(3, 1, [16])])
    noise = AdaptiveParameterNoise(
        actors, initial, target, 1.01, interval, torch.Generator().manual_seed(seed)
    )
    return actors, noise


def run_steps(actors, noise, steps: int, obs_seed: int = 1) -> torch.Tensor:
    """``steps`` exploring steps on fresh observations; returns the distances ``[steps, 2]``."""
    g = torch.Generator().manual_seed(obs_seed)
    distances = []
    for _ in range(steps):
        noise.begin_step()
        for role, dim in enumerate((4, 3)):
            noise.action(role, actors[role], torch.randn(64, dim, generator=g))
        distances.append(noise.last_distance.clone())
    return torch.stack(distances)


@pytest.mark.parametrize("target", [0.05, 0.3])
def test_action_distance_converges_to_its_target(target):
    actors, noise = toy(target)
    distances = run_steps(actors, noise, 1500)
    settled = distances[-500:]  # 25 perturbations after adapting
    # The median tracks the target (the rule moves sigma up below it and down above it) ...
    median = settled.median(dim=0).values
    torch.testing.assert_close(
        median, torch.full((2,), target, dtype=median.dtype), rtol=0.1, atol=0
    )
    # ... starting far from it (sigma 0.2 gives other distances), and sigma moved to get there.
    assert ((distances[:5] - target).abs() > 0.3 * target).any()
    assert (noise.sigma != 0.2).all()


def test_adaptation_rule():
    actors, noise = toy(0.1)
    noise.adapt(0, 0.05)  # closer than the target: more noise
    noise.adapt(1, 0.5)  # further: less
    torch.testing.assert_close(
        noise.sigma, torch.tensor([0.2 * 1.01, 0.2 / 1.01], dtype=torch.float64)
    )
    torch.testing.assert_close(noise.last_distance, torch.tensor([0.05, 0.5], dtype=torch.float64))


def group_actions(actor, sigma: float, xi: dict, x: torch.Tensor) -> torch.Tensor:
    """Row block g of ``x`` through ``theta + sigma xi[g]``, one group at a time."""
    groups = next(iter(xi.values())).shape[0]
    outputs = []
    for g, rows in enumerate(x.chunk(groups)):
        params = {k: p.detach() + sigma * xi[k][g] for k, p in actor.named_parameters()}
        outputs.append(functional_call(actor, params, (rows,)))
    return torch.cat(outputs)


@pytest.mark.parametrize("groups", [0, 1, 2])
def test_perturbed_policy_is_current_weights_plus_sigma_xi_resampled_every_interval(groups):
    actors, noise = toy(0.1, interval=3)
    noise.groups = groups
    x = torch.randn(8, 4)
    seen = []
    for step in range(7):
        noise.begin_step()
        sigma = float(noise.sigma[0])
        got = noise.action(0, actors[0], x)
        xi = noise.xi[0]
        assert xi["net.0.weight"].shape == (groups or 8, 32, 4)  # 0 groups: one per copy
        seen.append(xi["net.0.weight"].clone())
        expected = group_actions(actors[0], sigma, xi, x)
        torch.testing.assert_close(got, expected)
        torch.testing.assert_close(
            noise.last_distance[0].float(), action_distance(expected, actors[0](x)).detach()
        )
        if step == 3:  # the offset rides on the current weights: learning moves both
            with torch.no_grad():
                actors[0].net[0].bias.add_(1.0)
    same = [torch.equal(seen[k], seen[k + 1]) for k in range(6)]
    assert same == [True, True, False, True, True, False]  # new xi at steps 0, 3, 6
    if groups != 1:  # the groups explore differently
        assert not torch.allclose(got[0], got[-1])
    with pytest.raises(ValueError, match="3 groups do not divide a batch of 8 env copies"):
        noise.groups = 3
        noise.action(0, actors[0], x)


def test_state_dict_round_trip_continues_identically():
    actors, noise = toy(0.1, interval=4)
    run_steps(actors, noise, 6)
    state = noise.state_dict()
    after = run_steps(actors, noise, 9, obs_seed=5)
    _, restored = toy(0.1, interval=4, seed=99)  # another generator and other xi
    restored.actors = actors
    restored.load_state_dict(state)
    torch.testing.assert_close(run_steps(actors, restored, 9, obs_seed=5), after)
    torch.testing.assert_close(restored.sigma, noise.sigma)


def test_smarl_followers_see_the_perturbed_leader_action():
    """In the cascade the perturbed actor of each role stands in for the actor (SPEC 3.1)."""
    spec = make_spec([0, 1], obs_dims=[3, 2], act_dims=[2, 1])
    algo = make_algo("smarl", spec, exploration="param_noise")
    obs = [torch.randn(5, 3), torch.randn(5, 2)]
    sigma = algo.exploration.sigma.clone()  # each role acts before its own sigma adapts
    actions = algo.act(obs, explore=True)
    noise = algo.exploration

    def perturbed(i, x):
        return group_actions(algo.actors[i], float(sigma[i]), noise.xi[i], x)

    lead = perturbed(0, obs[0])
    torch.testing.assert_close(actions[0], lead)
    torch.testing.assert_close(actions[1], perturbed(1, torch.cat([obs[1], lead], 1)))
    greedy = algo.act(obs, explore=False)
    assert not torch.allclose(greedy[0], lead)
    torch.testing.assert_close(greedy[0], algo.actors[0](obs[0]))


def test_generator_is_seeded_from_the_run_seed_and_saved():
    spec = make_spec([0, 0])

    def first_xi(seed: int) -> torch.Tensor:
        torch.manual_seed(0)  # same networks; only the run seed differs
        ctx = TrainContext(spec=spec, total_steps=100, device=torch.device("cpu"), seed=seed)
        algo = ALGOS.build("maddpg", ALGOS.config("maddpg")(exploration=ParamNoiseConfig()), ctx)
        algo.act([torch.ones(4, 3)] * 2, explore=True)
        assert "generator" in algo.state_dict()["exploration"]
        return algo.exploration.xi[0]["net.0.weight"]

    assert torch.equal(first_xi(3), first_xi(3))
    assert not torch.equal(first_xi(3), first_xi(4))


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("adapt", 1.0, "adaptation factor must be > 1"),
        ("target", 0.0, "target_distance > 0"),
        ("interval", -2, "resample interval must be >= 1"),
        ("groups", -1, "groups must be >= 0"),
    ],
)
def test_bad_settings_fail_clearly(key, value, message):
    with pytest.raises(ConfigError, match=message):
        settings = {key: value}
        make_algo(
            "maddpg", make_spec([0, 0]), exploration="param_noise", exploration_settings=settings
        )
    with pytest.raises(UnknownNameError, match="registered: gaussian, ou, param_noise"):
        make_algo("maddpg", make_spec([0, 0]), exploration="boltzmann")


def test_param_noise_trains_end_to_end_on_the_market(compose, tmp_path):
    cfg = compose(["algo=smarl", "algo/exploration=param_noise", *SHORT_RUN])
    summary = train(cfg, tmp_path)
    assert summary["updates"] > 0
    state = torch.load(next((tmp_path / "checkpoints").glob("*.pt")), weights_only=True)
    noise = state["algo"]["exploration"]
    assert noise["steps"] == (1536 - 512) // 64  # one exploring step per rollout step
    assert (noise["last_distance"] > 0).all()  # every role explored with perturbed weights
