import pytest

from smarl.cli import CONF_DIR as CONF  # the config shipped in the package
from smarl.registry import ALGOS, ENVS, EXPLORATIONS, SCHEDULES, Registry, UnknownNameError


def test_unknown_name_lists_registered_names():
    reg: Registry = Registry("widget")
    reg.register("b")(object)
    reg.register("a")(int)
    with pytest.raises(UnknownNameError, match=r"unknown widget 'c'; registered: a, b"):
        reg.get("c")
    assert reg.get("a") is int and "a" in reg and reg.names() == ["a", "b"]


def test_duplicate_registration_is_refused():
    reg: Registry = Registry("widget")
    reg.register("a")(int)
    with pytest.raises(ValueError, match="already registered"):
        reg.register("a")(float)


@pytest.mark.parametrize(
    ("registry", "group"),
    [
        (ALGOS, "algo"),
        (ENVS, "env"),
        (SCHEDULES, "schedule"),
        (EXPLORATIONS, "algo/exploration"),
    ],
)
def test_registered_names_and_config_files_match(registry, group):
    """Every plugin has a YAML file in its group, named after it and typed by its schema, and
    every YAML file is a plugin's."""
    files = {p.stem: p for p in (CONF / group).glob("*.yaml")}
    assert set(files) == set(registry.names())
    for name, path in files.items():
        assert f"- /schema/{group}/{name}@_here_" in path.read_text(), path
