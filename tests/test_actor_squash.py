"""The actors' output squash (``algo.model.actor_squash``, smarl.nets.Actor)."""

import pytest
import torch
from conftest import make_algo, make_spec, random_batch
from hydra.errors import ConfigCompositionException

from smarl.nets import Actor


def test_clip_is_the_identity_inside_the_box_and_flat_outside() -> None:
    torch.manual_seed(0)
    actor = Actor(3, 2, [8], "elu", squash="clip")
    with torch.no_grad():  # a pre-activation that leaves the box on some rows
        actor.net[-1].weight.mul_(20.0)
    x = torch.randn(64, 3, requires_grad=True)
    pre = actor.net(x)
    out = actor(x)
    torch.testing.assert_close(out, pre.clamp(-1, 1))
    inside = pre.abs() < 1
    assert inside.any() and (~inside).any()
    (grad,) = torch.autograd.grad(actor.squash(pre).sum(), pre)
    assert torch.equal(grad, inside.to(grad.dtype))  # no gradient where the action is clipped
    torch.testing.assert_close(actor.frozen(x), out)
    tanh = Actor(3, 2, [8], "elu")
    torch.testing.assert_close(tanh(x), torch.tanh(tanh.net(x)))


def test_the_update_and_acting_use_the_same_squash() -> None:
    spec = make_spec([0, 1], obs_dims=[2, 3], act_dims=[1, 2])
    algo = make_algo("smarl", spec, model={"actor_squash": "clip"})
    batch = random_batch(spec, size=16)
    with torch.no_grad():
        for actor in algo.actors:
            actor.net[-1].bias.fill_(3.0)  # every action clipped at the upper bound
    live, _ = algo.live_actions(batch)
    assert all(torch.equal(a, torch.ones_like(a)) for a in live)
    acted = algo.act(batch.obs, explore=False)
    assert all(torch.equal(a, torch.ones_like(a)) for a in acted)


def test_an_unknown_squash_is_refused_with_the_valid_ones(compose) -> None:
    with pytest.raises(ConfigCompositionException) as err:
        compose(["algo.model.actor_squash=sigmoid"])
    assert "tanh, clip" in str(err.value.__cause__)
    with pytest.raises(ValueError, match="unknown actor squash 'sigmoid'; valid: tanh, clip"):
        Actor(3, 1, [8], squash="sigmoid")
