
import pytest

from smarl.cli import CONF_DIR as CONF  # the config shipped in the package
from smarl.registry import ALGOS, ENVS, SCHEDULES, Registry, UnknownNameError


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
    ("registry", "group"), [(ALGOS, "algo"), (ENVS, "env"), (SCHEDULES, "schedule")]
)
def test_registered_names_and_config_files_match(registry, group):
    """Every plugin has a YAML file in its group and every YAML file names a plugin."""
    files = {p.stem: p for p in (CONF / group).glob("*.yaml")}
    names_in_files = set()
    for path in files.values():
        line = next(ln for ln in path.read_text().splitlines() if ln.startswith("name:"))
        names_in_files.add(line.split(":", 1)[1].split("#")[0].strip())
    assert names_in_files <= set(registry.names()), "a config file names an unregistered plugin"
    assert set(registry.names()) <= names_in_files, "a registered plugin has no config file"
