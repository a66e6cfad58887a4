"""A small typed registry: plugins (algorithms, environments, alpha schedules, explorations,
benchmark references) register themselves by name where they are defined.

    @ALGOS.register("maddpg", config=MaddpgConfig)
    class MADDPG(Algorithm): ...

Plugin modules are found through the entry-point group ``smarl.plugins`` (pytest's and Hydra's
convention): smarl's own are declared in its ``pyproject.toml``, a third-party package declares
its modules the same way, and the first registry lookup imports them all
(:func:`load_plugins`). This module imports none of them. A package's config YAMLs
(``algo/<name>.yaml``, ``env/<name>.yaml``) join Hydra's search path through the group
``smarl.conf`` (``hydra_plugins/smarl_searchpath.py``).

Registering with a ``config`` dataclass also stores it in Hydra's ConfigStore as
``schema/<group>/<name>``, which the group's YAML file lists in its defaults
(``- /schema/<group>/<name>@_here_``): a misspelt key or a wrong type in
``conf/<group>/<name>.yaml`` or on the command line then fails at start-up. The schemas live
outside the group itself, so Hydra's list of valid choices (``algo=...``) names only plugins.
"""

from __future__ import annotations

from collections.abc import Callable
from importlib.metadata import EntryPoint, entry_points
from typing import Any, Generic, TypeVar

from hydra.core.config_store import ConfigStore

T = TypeVar("T")
SCHEMA_GROUP = "schema"  # ConfigStore group of the plugin schemas: schema/<group>/<name>
PLUGIN_GROUP = "smarl.plugins"  # entry points: modules that register plugins when imported
CONF_GROUP = "smarl.conf"  # entry points: packages of config groups for Hydra's search path


class UnknownNameError(KeyError):
    """Raised for a name nobody registered; the message lists the valid names."""

    def __str__(self) -> str:  # KeyError would print the message in quotes
        return str(self.args[0])


class Registry(Generic[T]):
    """Name -> plugin (a class or factory) for one plugin kind, plus its config schema."""

    def __init__(self, kind: str, group: str | None = None) -> None:
        self.kind = kind
        self.group = group  # the Hydra config group holding one YAML file per plugin
        self._entries: dict[str, T] = {}
        self._configs: dict[str, type] = {}

    def register(self, name: str, config: type | None = None) -> Callable[[T], T]:
        """Decorator registering ``obj`` under ``name`` (and its config schema, if given)."""

        def decorator(obj: T) -> T:
            if name in self._entries and self._entries[name] is not obj:
                raise ValueError(f"{self.kind} {name!r} is already registered")
            self._entries[name] = obj
            if config is not None:
                self._configs[name] = config
                if self.group is not None:
                    ConfigStore.instance().store(
                        group=f"{SCHEMA_GROUP}/{self.group}", name=name, node=config
                    )
            return obj

        return decorator

    def get(self, name: str) -> T:
        load_plugins()
        try:
            return self._entries[name]
        except KeyError:
            raise UnknownNameError(
                f"unknown {self.kind} {name!r}; registered: {', '.join(self.names()) or 'none'}"
            ) from None

    def config(self, name: str) -> type | None:
        self.get(name)
        return self._configs.get(name)

    def names(self) -> list[str]:
        load_plugins()
        return sorted(self._entries)

    def __contains__(self, name: object) -> bool:
        load_plugins()
        return name in self._entries

    def build(self, name: str, *args: Any, **kwargs: Any) -> Any:
        return self.get(name)(*args, **kwargs)  # type: ignore[operator]


ALGOS: Registry[Any] = Registry("algorithm", group="algo")
ENVS: Registry[Any] = Registry("environment", group="env")
SCHEDULES: Registry[Any] = Registry("alpha schedule", group="schedule")
# Exploration strategies, a group inside algo (algo/exploration=gaussian|ou|param_noise)
EXPLORATIONS: Registry[Any] = Registry("exploration", group="algo/exploration")
# Reference simulators for ``smarl-bench env X --reference NAME`` (mpe2, highway-env, ...).
BENCH_REFERENCES: Registry[Any] = Registry("benchmark reference")


_plugins_loaded = False


class PluginLoadError(ImportError):
    """A ``smarl.plugins`` entry point whose module failed to import; names the package."""


def plugin_entry_points(group: str = PLUGIN_GROUP) -> list[EntryPoint]:
    """The installed entry points of ``group``, smarl's own first, then by name."""
    found = entry_points(group=group)
    return sorted(found, key=lambda ep: (not ep.value.startswith("smarl."), ep.name))


def load_plugins() -> None:
    """Import every plugin module declared in the ``smarl.plugins`` entry-point group (once),
    so that each registers itself.

    The one place plugins are loaded: every registry lookup calls it, so no caller has to, and
    :func:`smarl.config.register_schemas` calls it before Hydra composes a config."""
    global _plugins_loaded
    if _plugins_loaded:
        return
    _plugins_loaded = True  # first: the plugin modules register while being imported
    for ep in plugin_entry_points():
        try:
            ep.load()
        except Exception as err:
            dist = ep.dist.name if ep.dist is not None else "?"
            raise PluginLoadError(
                f"smarl plugin {ep.name!r} ({ep.value}, from package {dist}) failed to import: "
                f"{type(err).__name__}: {err}"
            ) from err
