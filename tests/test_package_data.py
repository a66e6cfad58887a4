"""The wheel ships the Hydra config (``pkg://smarl.conf``): every file of ``src/smarl/conf``
is a Python module or matched by ``[tool.setuptools.package-data]``'s globs (the slow
``test_install.py`` builds the wheel and runs from it)."""

from __future__ import annotations

import glob
from pathlib import Path

import tomllib

REPO = Path(__file__).resolve().parents[1]
CONF = REPO / "src" / "smarl" / "conf"


def test_every_config_file_is_shipped_in_the_wheel() -> None:
    pyproject = tomllib.loads((REPO / "pyproject.toml").read_text())
    patterns = pyproject["tool"]["setuptools"]["package-data"]["smarl.conf"]
    shipped = {
        Path(name)
        for pattern in patterns
        for name in glob.glob(pattern, root_dir=CONF, recursive=True)
    }
    files = {p.relative_to(CONF) for p in CONF.rglob("*") if p.is_file()}
    needed = {p for p in files if p.suffix != ".py" and "__pycache__" not in p.parts}
    assert len(needed) > 30  # conf/: the root config and every group's yaml
    assert needed <= shipped, f"not in the wheel: {sorted(map(str, needed - shipped))}"
