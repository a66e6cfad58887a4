"""``pip install .`` (not editable) gives working commands, run from a folder outside the checkout.

Slow (about a minute): a temporary venv gets a non-editable install of a copy of this checkout;
its dependencies come from the test's own environment (a ``.pth`` line), so nothing is
downloaded. Then ``smarl-run`` trains 2000 steps in an empty folder, and ``smarl-eval`` and
``smarl-plot`` read the run: all three must find the config shipped inside the package.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.slow


def run(cmd: list[str], cwd: Path) -> subprocess.CompletedProcess:
    done = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, f"{cmd}\n{done.stdout[-2000:]}\n{done.stderr[-2000:]}"
    return done


def test_non_editable_install_runs_from_any_folder(tmp_path: Path) -> None:
    source = tmp_path / "source"  # a clean copy: the build leaves nothing in the checkout
    listed = ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"]
    files = run(listed, REPO).stdout.split("\0")  # what a commit of the tree would hold
    for name in filter(None, files):
        if (REPO / name).is_file() and not (REPO / name).is_symlink():
            (source / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / name, source / name)
    venv = tmp_path / "venv"
    run([sys.executable, "-m", "venv", str(venv)], tmp_path)
    py = venv / "bin" / "python"
    site = run([str(py), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"], tmp_path)
    (Path(site.stdout.strip()) / "deps.pth").write_text(sysconfig.get_path("purelib") + "\n")
    run(
        [str(py), "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation", str(source)],
        tmp_path,
    )
    where = run([str(py), "-c", "import smarl.conf, smarl; print(smarl.__file__)"], tmp_path)
    assert where.stdout.strip().startswith(site.stdout.strip())  # the wheel, not the checkout

    work = tmp_path / "elsewhere"
    work.mkdir()
    bin_dir = venv / "bin"
    done = run(
        [
            str(bin_dir / "smarl-run"),
            "total_steps=2000",
            "num_envs=16",
            "warmup_steps=320",
            "eval_interval=1000",
            "eval_episodes=4",
            "progress=false",
            "hydra.run.dir=outputs/run",
        ],
        work,
    )
    assert "eval return" in done.stdout
    run_dir = work / "outputs" / "run"
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["env_steps"] == 2000
    evaluated = run([str(bin_dir / "smarl-eval"), str(run_dir), "episodes=4"], work)
    assert "return" in evaluated.stdout
    run([str(bin_dir / "smarl-plot"), str(work / "outputs"), "--out", str(work / "plots")], work)
    assert list((work / "plots").glob("*.png"))
