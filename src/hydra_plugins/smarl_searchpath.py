"""Hydra search-path plugin: the config groups of smarl's third-party plugins.

A package that adds algorithms or envs to smarl ships their YAMLs in a package of its own
(``mypkg/conf/algo/<name>.yaml``, ``mypkg/conf/env/<name>.yaml``) and declares it:

    [project.entry-points."smarl.conf"]
    mypkg = "mypkg.conf"

Hydra discovers this module in its ``hydra_plugins`` namespace package (the convention for
Hydra plugins) and appends ``pkg://mypkg.conf`` to the search path after smarl's own
``pkg://smarl.conf``, so ``smarl-run algo=<name>`` finds the file. The package's Python side
registers through the ``smarl.plugins`` group (:mod:`smarl.registry`).
"""

from __future__ import annotations

from hydra.core.config_search_path import ConfigSearchPath
from hydra.plugins.search_path_plugin import SearchPathPlugin


class SmarlPluginConfigs(SearchPathPlugin):
    def manipulate_search_path(self, search_path: ConfigSearchPath) -> None:
        from smarl.registry import CONF_GROUP, plugin_entry_points

        for ep in plugin_entry_points(CONF_GROUP):
            search_path.append(provider=f"smarl-plugin-{ep.name}", path=f"pkg://{ep.value}")
