"""Per-environment presets (conf/preset/<env>.yaml): chosen with the env, for every algorithm,
with the command line winning (Hydra's defaults-list interpolation ``preset: ${env}``)."""

from __future__ import annotations

import subprocess
import sys

import pytest
from hydra.errors import ConfigCompositionException

from smarl.cli import CONF_DIR

ENVS_WITH_PRESETS = sorted(
    p.stem for p in (CONF_DIR / "env").glob("*.yaml") if p.stem != "pettingzoo"
)


@pytest.mark.parametrize("env", ENVS_WITH_PRESETS)
def test_every_env_brings_a_preset(env: str) -> None:
    """Each env's YAML includes its training settings from conf/preset/ (the defaults list)."""
    text = (CONF_DIR / "env" / f"{env}.yaml").read_text()
    (line,) = [ln for ln in text.splitlines() if ln.strip().startswith("- /preset/")]
    name = line.split("/preset/")[1].split("@")[0]
    assert (CONF_DIR / "preset" / f"{name}.yaml").is_file()


@pytest.mark.parametrize("algo", ["maddpg", "smarl", "m3ddpg"])
def test_particle_preset_applies_to_every_algorithm(compose, algo: str) -> None:
    cfg = compose([f"algo={algo}", "env=predator_prey"])
    assert cfg.algo.name == algo and cfg.env.name == "predator_prey"
    assert cfg.batch_size == 1440 and cfg.algo.gamma == 0.99  # thesis (SPEC 6)
    model = cfg.algo.model
    assert list(model.actor_hidden) == [128, 128] and model.activation == "relu"
    assert cfg.algo.exploration.name == "param_noise" and cfg.algo.obs_norm


def test_market_keeps_the_root_defaults(compose) -> None:
    cfg = compose(["algo=smarl"])
    assert cfg.total_steps == 20000 and cfg.algo.gamma == 0.95 and cfg.batch_size == 256


def test_command_line_keys_win_over_the_preset(compose) -> None:
    cfg = compose(["env=keep_away", "algo.gamma=0.9", "batch_size=512"])
    assert cfg.algo.gamma == 0.9 and cfg.batch_size == 512
    assert cfg.total_steps == 400000  # the rest of the preset stays


def test_a_misspelt_key_is_still_rejected(compose) -> None:
    with pytest.raises(ConfigCompositionException):
        compose(["env=predator_prey", "algo.gammma=0.9"])


def test_cfg_job_shows_the_preset() -> None:
    shown = subprocess.run(
        [sys.executable, "-m", "smarl.cli", "env=predator_prey", "--cfg", "job"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert shown.returncode == 0, shown.stderr
    assert "batch_size: 1440" in shown.stdout and "activation: relu" in shown.stdout


# One value each env's preset sets (and None where the env has no preset): it must survive the
# choice of any exploration strategy.
PRESET_VALUE = {
    "highway_easy": ("batch_size", 512),
    "highway_hard": ("batch_size", 512),
    "keep_away": ("batch_size", 1440),
    "predator_prey": ("batch_size", 1440),
    "market": ("total_steps", 20000),  # the root defaults are the market's
    "pettingzoo": ("total_steps", 20000),  # no preset: the root defaults
}
STRATEGIES = ["gaussian", "ou", "param_noise"]


def test_every_env_is_listed() -> None:
    assert sorted(PRESET_VALUE) == sorted(p.stem for p in (CONF_DIR / "env").glob("*.yaml"))


@pytest.mark.parametrize("strategy", STRATEGIES)
@pytest.mark.parametrize("env", sorted(PRESET_VALUE))
def test_every_exploration_strategy_composes_with_every_env(compose, env: str, strategy: str):
    """``algo/exploration=...`` composes with each env's preset; the preset's other values stay,
    and its exploration values apply where they are its strategy's (the highway's Gaussian
    noise 0.15 -> 0.02, for gaussian and ou, which shares those keys)."""
    cfg = compose([f"env={env}", f"algo/exploration={strategy}"])
    assert cfg.algo.exploration.name == strategy and cfg.env.name == env
    key, value = PRESET_VALUE[env]
    assert cfg[key] == value
    if env.startswith("highway") and strategy != "param_noise":
        assert (cfg.algo.exploration.std, cfg.algo.exploration.std_final) == (0.15, 0.02)
    if strategy == "param_noise":
        assert cfg.algo.exploration.std == 0.2  # its own default: the thesis's sigma
    # the command line still wins over the preset's exploration values
    cli = compose([f"env={env}", f"algo/exploration={strategy}", "algo.exploration.std=0.07"])
    assert cli.algo.exploration.std == 0.07 and cli.algo.exploration.name == strategy
    assert cli[key] == value


def test_the_highway_preset_keeps_its_noise_without_a_strategy_choice(compose) -> None:
    cfg = compose(["env=highway_hard", "algo=smarl"])
    assert cfg.algo.exploration.name == "gaussian"
    assert (cfg.algo.exploration.std, cfg.algo.exploration.std_final) == (0.15, 0.02)
    assert cfg.algo.exploration.anneal == 0.5


def test_a_strategy_rejects_another_strategys_keys(compose) -> None:
    """The schemas stay closed: param_noise has no std_final."""
    with pytest.raises(ConfigCompositionException):
        compose(
            ["env=highway_easy", "algo/exploration=param_noise", "algo.exploration.std_final=0"]
        )
