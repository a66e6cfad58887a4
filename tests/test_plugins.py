"""Plugins by entry point (README "Adding an algorithm or an env").

The registry imports no plugin module: every plugin, smarl's own included, is found through the
``smarl.plugins`` entry-point group, and a plugin package's config YAMLs through ``smarl.conf``.
The second test builds a tiny external package (one algorithm, one env, their YAMLs), installs
it into a temporary venv layered over this test's environment, and runs ``smarl-run`` with the
package's names from a folder outside both checkouts.
"""

from __future__ import annotations

import json
import subprocess
import sys
import sysconfig
import textwrap
from pathlib import Path

import pytest

from smarl.registry import CONF_GROUP, PLUGIN_GROUP, plugin_entry_points

PLUGIN_MODULES = ("smarl.algos", "smarl.envs", "smarl.schedules", "smarl.exploration")


def run(cmd: list[str], cwd: Path) -> subprocess.CompletedProcess:
    done = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, f"{cmd}\n{done.stdout[-2000:]}\n{done.stderr[-3000:]}"
    return done


def test_importing_the_registry_imports_no_plugin(tmp_path: Path) -> None:
    probe = (
        "import sys, smarl.registry as r\n"
        f"print(sorted(m for m in sys.modules if m.startswith({PLUGIN_MODULES!r})))\n"
        "print(r.ALGOS.names())\n"
        f"print(sorted(m for m in sys.modules if m.startswith({PLUGIN_MODULES!r}))[:4])\n"
    )
    before, algos, after = run([sys.executable, "-c", probe], tmp_path).stdout.splitlines()
    assert before == "[]"  # nothing imported by `import smarl.registry`
    assert algos == "['m3ddpg', 'maddpg', 'smarl']"  # the first lookup loads them ...
    assert after != "[]"  # ... through the entry points


def test_smarl_declares_its_own_plugins_as_entry_points() -> None:
    values = {ep.value for ep in plugin_entry_points(PLUGIN_GROUP)}
    assert set(PLUGIN_MODULES) <= values
    assert all(not ep.value.startswith("smarl.") for ep in plugin_entry_points(CONF_GROUP))


PYPROJECT = """
[build-system]
requires = ["setuptools>=68"]
build-backend = "setuptools.build_meta"

[project]
name = "smarl-demo-plugin"
version = "0.0.1"

[project.entry-points."smarl.plugins"]
demo = "smarl_demo"

[project.entry-points."smarl.conf"]
demo = "smarl_demo.conf"

[tool.setuptools.package-data]
"smarl_demo.conf" = ["**/*.yaml"]
"""

MODULE = '''
"""A third-party algorithm and env for smarl, registered by entry point."""
from dataclasses import dataclass

import torch

from smarl.algos.maddpg import MADDPG
from smarl.config import AlgoConfig, EnvConfig
from smarl.envs.base import BatchedEnv, EnvSpec, Step
from smarl.registry import ALGOS, ENVS


@dataclass
class HalfStepConfig(AlgoConfig):
    name: str = "demo_halfstep"
    step_fraction: float = 0.5  # a key of its own, typed by this schema


@ALGOS.register("demo_halfstep", config=HalfStepConfig)
class HalfStepMADDPG(MADDPG):
    """MADDPG whose actor gradients are scaled by step_fraction."""

    def apply_actor_grads(self, grads):
        f = float(self.cfg.step_fraction)
        super().apply_actor_grads([[g * f for g in gs] for gs in grads])


@dataclass
class TargetConfig(EnvConfig):
    name: str = "demo_target"
    target: float = 0.5


@ENVS.register("demo_target", config=TargetConfig)
class TargetEnv(BatchedEnv):
    """One agent, one step: reward -(a - target)^2."""

    def __init__(self, cfg, num_envs, device="cpu"):
        super().__init__(num_envs, device)
        self.cfg = cfg
        self.spec = EnvSpec(obs_dims=(1,), act_dims=(1,), levels=(0,), episode_length=1,
                            names=("agent",))
        self._obs = torch.ones(num_envs, 1, device=self.device)
        self._last = torch.zeros(num_envs, 1, device=self.device)

    def reset(self, seed=None):
        if seed is not None:
            self.seed(seed)
        return [self._obs.clone()]

    def step(self, actions):
        self.check_actions(actions)
        self._last = actions[0].clamp(-1, 1)
        done = torch.ones(self.num_envs, dtype=torch.bool, device=self.device)
        return Step(obs=[self._obs.clone()], next_obs=[self._obs.clone()],
                    reward=-(self._last - self.cfg.target) ** 2, terminated=done,
                    truncated=~done, info={})

    def evaluation_info(self):
        return {"action": round(float(self._last.mean()), 4)}
'''

ALGO_YAML = """
defaults:
  - /schema/algo/demo_halfstep@_here_
  - exploration: gaussian
  - _self_
step_fraction: 0.5
"""

ENV_YAML = """
defaults:
  - /schema/env/demo_target@_here_
  - _self_
name: demo_target
target: 0.5
"""


def write_package(root: Path) -> Path:
    files = {
        "pyproject.toml": PYPROJECT,
        "smarl_demo/__init__.py": MODULE,
        "smarl_demo/conf/__init__.py": "",
        "smarl_demo/conf/algo/demo_halfstep.yaml": ALGO_YAML,
        "smarl_demo/conf/env/demo_target.yaml": ENV_YAML,
    }
    for name, text in files.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text(textwrap.dedent(text).lstrip())
    return root


def test_an_external_package_adds_an_algorithm_and_an_env(tmp_path: Path) -> None:
    package = write_package(tmp_path / "smarl-demo-plugin")
    venv = tmp_path / "venv"
    run([sys.executable, "-m", "venv", "--without-pip", str(venv)], tmp_path)
    py = venv / "bin" / "python"
    site = run([str(py), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"], tmp_path)
    # layered over this environment: smarl, torch, hydra and their .pth files (editable smarl)
    base = sysconfig.get_path("purelib")
    (Path(site.stdout.strip()) / "smarl_base.pth").write_text(
        f"import site; site.addsitedir({base!r})\n"
    )
    pip = [sys.executable, "-m", "pip", "--python", str(py), "install", "-q"]
    run([*pip, "--no-deps", "--no-build-isolation", str(package)], tmp_path)

    work = tmp_path / "elsewhere"
    work.mkdir()
    smarl_run = Path(sys.executable).parent / "smarl-run"  # the script, run by the new venv
    done = run(
        [
            str(py),
            str(smarl_run),
            "algo=demo_halfstep",
            "env=demo_target",
            "algo.step_fraction=0.25",
            "total_steps=1024",
            "num_envs=64",
            "warmup_steps=256",
            "batch_size=64",
            "eval_interval=0",
            "eval_episodes=4",
            "progress=false",
            "hydra.run.dir=outputs/run",
        ],
        work,
    )
    assert "[demo_halfstep on demo_target, seed 0]" in done.stdout
    summary = json.loads((work / "outputs" / "run" / "summary.json").read_text())
    assert summary["algo"] == "demo_halfstep" and summary["env_steps"] == 1024
    saved = (work / "outputs" / "run" / ".hydra" / "config.yaml").read_text()
    assert "step_fraction: 0.25" in saved and "target: 0.5" in saved

    # the package's names join the lists of valid ones; a misspelt key of its schema is refused
    bad = subprocess.run(
        [str(py), str(smarl_run), "algo=demo_halfstep", "env=demo_target", "algo.stepfraction=1"],
        cwd=work,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert bad.returncode != 0 and "stepfraction" in bad.stderr
    unknown = subprocess.run(
        [str(py), str(smarl_run), "algo=nope"], cwd=work, capture_output=True, text=True
    )
    assert "demo_halfstep" in unknown.stderr and "maddpg" in unknown.stderr


@pytest.mark.parametrize("group", [PLUGIN_GROUP, CONF_GROUP])
def test_entry_point_groups_are_named_as_documented(group: str) -> None:
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    assert f'"{group}"' in readme or f"`{group}`" in readme
