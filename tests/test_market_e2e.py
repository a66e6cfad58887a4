"""End to end on the market game (SPEC 5.1): the learned quantities against the closed form.

MADDPG must find Cournot-Nash; SMARL with the exact gradient (scale alpha, norm none, static
alpha 1: ``+experiment=stackelberg_exact``) must find the Stackelberg point of whatever level
structure the env has. Quantities are read from ``summary.json`` and must be within 5%.
"""

import json

import pytest

from smarl.runner import train

QUIET = ["progress=false", "eval_interval=0"]


def learned(compose, tmp_path, overrides):
    train(compose([*QUIET, *overrides]), tmp_path)
    return json.loads((tmp_path / "summary.json").read_text())["eval"]["info"]


def assert_within(quantities, target, rel=0.05):
    assert len(quantities) == len(target)
    for q, t in zip(quantities, target, strict=True):
        assert q == pytest.approx(t, rel=rel), f"learned {quantities}, expected {target}"


def test_maddpg_reaches_cournot_nash(compose, tmp_path):
    info = learned(compose, tmp_path, ["algo=maddpg", "seed=0"])
    assert info["cournot_nash"] == [36.0, 36.0]
    assert_within(info["quantities"], info["cournot_nash"])


def test_smarl_exact_finds_stackelberg(compose, tmp_path):
    # CI's fast case: the duopoly at the experiment's step rule (20k for two firms); the slow
    # tests below run every structure of issue 14 (docs/market-hierarchies.md "The step rule").
    overrides = ["+experiment=stackelberg_exact", "seed=0"]
    info = learned(compose, tmp_path, overrides)
    assert info["stackelberg"] == [54.0, 27.0]
    assert_within(info["quantities"], info["stackelberg"])


def test_smarl_exact_finds_stackelberg_of_a_three_level_chain(compose, tmp_path):
    """CI's fast case beyond the duopoly: the response cascade through two follower levels.
    By hand (A = 120, c = 12, price A - sum q): firm 2 answers q2 = (108 - q0 - q1) / 2; firm 1,
    knowing it, maximises q1 (108 - q0 - q1) / 2, so q1 = (108 - q0) / 2; firm 0 then maximises
    q0 (108 - q0) / 4: q0 = 54, q1 = 27, q2 = 13.5."""
    overrides = ["+experiment=stackelberg_exact", "env.levels=[0,1,2]", "seed=0"]
    info = learned(compose, tmp_path, overrides)
    assert info["stackelberg"] == pytest.approx([54.0, 27.0, 13.5])
    assert_within(info["quantities"], [54.0, 27.0, 13.5])


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_smarl_exact_finds_stackelberg_every_seed(compose, tmp_path, seed):
    info = learned(compose, tmp_path, ["+experiment=stackelberg_exact", f"seed={seed}"])
    assert_within(info["quantities"], info["stackelberg"])


# Every structure of up to 5 firms of issue 14 (docs/market-hierarchies.md), with the
# experiment's own step rule (20k env steps + 5k per firm beyond two) and market units
# (q_max = A - c), so that a price other than the default is the same game.
STRUCTURES = {
    "1-leader-2-followers": "[0,1,1]",
    "1-leader-3-followers": "[0,1,1,1]",
    "1-leader-4-followers": "[0,1,1,1,1]",
    "3-levels": "[0,1,2]",
    "4-levels": "[0,1,2,3]",
    "2-leaders-1-follower": "[0,0,1]",
    "2-leaders-2-followers": "[0,0,1,1]",
    "tree-0112": "[0,1,1,2]",
    "tree-0122": "[0,1,2,2]",
    "3-leaders-1-follower": "[0,0,0,1]",
    "2-leaders-chain": "[0,0,1,2]",
    "3-leaders-2-followers": "[0,0,0,1,1]",
    "2-leaders-3-followers": "[0,0,1,1,1]",
    "tree-01122": "[0,1,1,2,2]",
    "tree-01222": "[0,1,2,2,2]",
}


@pytest.mark.slow
@pytest.mark.parametrize("levels", list(STRUCTURES.values()), ids=list(STRUCTURES))
def test_smarl_exact_finds_stackelberg_other_structures(compose, tmp_path, levels):
    info = learned(compose, tmp_path, ["+experiment=stackelberg_exact", f"env.levels={levels}"])
    # seed 0 with affine actors (docs/market-hierarchies.md "What holds")
    assert_within(info["quantities"], info["stackelberg"])


@pytest.mark.slow
@pytest.mark.parametrize(
    "overrides",
    [
        ["env.demand=100", "env.cost=10"],
        # 0.17% with affine actors (results/market/exact-affine/)
        ["env.levels=[0,1,1,1]", "env.demand=60", "env.cost=20"],
    ],
    ids=["duopoly-100-10", "1-leader-3-followers-60-20"],
)
def test_smarl_exact_finds_stackelberg_other_prices(compose, tmp_path, overrides):
    info = learned(compose, tmp_path, ["+experiment=stackelberg_exact", *overrides])
    assert_within(info["quantities"], info["stackelberg"])


@pytest.mark.slow
@pytest.mark.parametrize("levels", ["[0,0,0]", "[0,1]"])
def test_maddpg_reaches_cournot_nash_other_structures(compose, tmp_path, levels):
    info = learned(compose, tmp_path, ["algo=maddpg", f"env.levels={levels}"])
    assert_within(info["quantities"], info["cournot_nash"])
