import subprocess
import sys

import pytest
from hydra.errors import ConfigCompositionException

from smarl.cli import CONF_DIR as CONF  # the config shipped in the package
from smarl.registry import ALGOS, ENVS, SCHEDULES


def group_members(group):
    return sorted(p.stem for p in (CONF / group).glob("*.yaml"))


@pytest.mark.parametrize("group", ["algo", "env", "schedule"])
def test_every_group_member_composes_and_builds_its_schema(compose, group):
    registry = {"algo": ALGOS, "env": ENVS, "schedule": SCHEDULES}[group]
    members = group_members(group)
    assert (
        set(members)
        >= {
            "algo": {"maddpg", "m3ddpg", "smarl"},
            "env": {"market"},
            "schedule": {"static", "linear", "adaptive"},
        }[group]
    )
    for member in members:
        cfg = compose([f"{group}={member}"])
        node = cfg[group]
        schema = registry.config(node.name)
        from omegaconf import OmegaConf

        obj = OmegaConf.to_object(node)
        assert isinstance(obj, schema), f"{group}={member} is not typed by {schema}"


def test_misspelt_key_fails_at_composition(compose):
    with pytest.raises(ConfigCompositionException):
        compose(["algo.actor_lrr=0.1"])
    with pytest.raises(ConfigCompositionException):
        compose(["batchsize=3"])


def test_wrong_type_fails_at_composition(compose):
    with pytest.raises(ConfigCompositionException):
        compose(["batch_size=lots"])


@pytest.mark.parametrize("group", ["algo", "env", "schedule"])
def test_unknown_group_member_lists_only_plugins(compose, group):
    with pytest.raises(ConfigCompositionException) as err:
        compose([f"{group}=nope"])
    listed = str(err.value).split("Available options")[1].split("Config search path")[0]
    assert sorted(listed.split()[2:]) == group_members(group)  # after "in '<group>':"
    assert "schema" not in listed  # the schemas live in schema/<group>, not among the choices


def run_cli(*args, tmp_path):
    return subprocess.run(
        [sys.executable, "-m", "smarl.cli", *args, f"hydra.run.dir={tmp_path}"],
        capture_output=True,
        text=True,
        timeout=120,
    )


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["algo=nope"], "Could not find 'algo/nope'"),
        (["env=nope"], "Could not find 'env/nope'"),
        (["trainn.seed=3"], "trainn"),
        (
            ["batch_size=512", "buffer_size=256"],
            "batch_size (512) is larger than buffer_size (256)",
        ),
        (["algo=smarl", "env.levels=[0,0]"], "smarl needs at least two hierarchy levels"),
        (["algo=smarl", "schedule.alpha=1.5"], "schedule.alpha must be in [0, 1]"),
        (["schedule=nope"], "Could not find 'schedule/nope'"),
        (["algo.actor_lr=-1"], "algo.actor_lr must be > 0, got -1.0"),
        (["algo=smarl", "algo.gamma=1.5"], "algo.gamma must be in [0, 1], got 1.5"),
        (["algo.critic.l2=-1"], "algo.critic.l2 must be >= 0 (0 = off), got -1.0"),
        (["algo.obs_norm_clip=0"], "algo.obs_norm_clip must be > 0, got 0.0"),
        (
            ["algo/exploration=param_noise", "algo.exploration.groups=3", "num_envs=64"],
            "algo.exploration.groups (3) must divide num_envs (64)",
        ),
        (["device=cuda:99"], "device='cuda:99': "),  # CPU build or too few GPUs: one line
        (["device=mps"], "device='mps' is not supported; valid: cpu, cuda"),
    ],
)
def test_bad_input_gives_one_clear_error(tmp_path, args, expected):
    result = run_cli(*args, tmp_path=tmp_path)
    assert result.returncode != 0
    assert expected in result.stderr, result.stderr
    assert "Traceback" not in result.stderr
    if expected.startswith("Could not find"):  # Hydra's own message: the valid names follow
        group = expected.split("'")[1].split("/")[0]
        assert f"Available options in '{group}':" in result.stderr, result.stderr
    elif expected != "trainn":  # smarl's checks: exactly one line
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("smarl-run: error: "), result.stderr
