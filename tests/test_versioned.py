"""``import_env_module``: versioned env modules by name, with or without the version."""

import sys

import pytest

from smarl.envs.versioned import EnvVersionError, import_env_module


@pytest.fixture
def fake_package(tmp_path, monkeypatch):
    """A package ``fakeenvs`` with ``tag_v1``, ``tag_v3`` and an unversioned ``plain``."""
    pkg = tmp_path / "fakeenvs"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    for name in ("tag_v1", "tag_v3", "tagger_v9", "plain"):
        (pkg / f"{name}.py").write_text(f"NAME = {name!r}\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    yield "fakeenvs"
    for name in [m for m in sys.modules if m.startswith("fakeenvs")]:
        del sys.modules[name]


def test_no_version_picks_the_newest(fake_package) -> None:
    assert import_env_module("fakeenvs.tag").NAME == "tag_v3"  # not tagger_v9
    assert import_env_module("fakeenvs.tag_v1").NAME == "tag_v1"
    assert import_env_module("fakeenvs.plain").NAME == "plain"


def test_a_missing_version_lists_the_installed_ones(fake_package) -> None:
    with pytest.raises(
        EnvVersionError,
        match=r"fakeenvs\.tag_v2 is not installed; .*tag_v1, "
        r"fakeenvs\.tag_v3 \(name it without a version, fakeenvs\.tag,",
    ):
        import_env_module("fakeenvs.tag_v2")
    with pytest.raises(ModuleNotFoundError):
        import_env_module("fakeenvs.nothing")
    with pytest.raises(ModuleNotFoundError):
        import_env_module("no_such_package_xyz.tag")
