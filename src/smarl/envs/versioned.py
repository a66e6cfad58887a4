"""Import PettingZoo-style versioned env modules (``package.name_vN``) by name, with or without N.

PettingZoo and the packages that follow its convention (mpe2, ...) put each env in a module whose
name ends in its version, and rename the module when the env changes: mpe2 1.2 replaced
``simple_tag_v3`` by ``simple_tag_v4`` with no alias. Naming an env without its version
(``mpe2.simple_tag``) picks the newest one the installed package has, so smarl's references and
defaults work across such releases; naming a version that is not installed is an error that lists
the versions that are.
"""

from __future__ import annotations

import importlib
import pkgutil
import re
from types import ModuleType

VERSIONED = re.compile(r"^(?P<base>.+)_v(?P<version>\d+)$")


class EnvVersionError(ImportError):
    """A versioned env module that the installed package does not have."""


def installed_versions(package: str, base: str) -> dict[int, str]:
    """``{version: module name}`` of the modules ``<package>.<base>_v<N>`` that are installed."""
    pkg = importlib.import_module(package)
    found = {}
    for info in pkgutil.iter_modules(getattr(pkg, "__path__", [])):
        match = VERSIONED.match(info.name)
        if match and match["base"] == base:
            found[int(match["version"])] = f"{package}.{info.name}"
    return found


def import_env_module(name: str) -> ModuleType:
    """The module ``name`` (``package.env_vN``), or the newest installed ``package.env_v<N>`` if
    ``name`` carries no version (a module without versions is imported as it is named).

    Raises :class:`EnvVersionError`, listing what is installed, when the named version is
    missing, and ``ImportError`` when the module or its package is."""
    package, _, leaf = name.rpartition(".")
    if not package:
        return importlib.import_module(name)
    match = VERSIONED.match(leaf)
    base = match["base"] if match else leaf
    versions = installed_versions(package, base)
    if not versions:
        return importlib.import_module(name)
    if not match:
        return importlib.import_module(versions[max(versions)])
    if int(match["version"]) not in versions:
        have = ", ".join(versions[v] for v in sorted(versions))
        raise EnvVersionError(
            f"{name} is not installed; this {package} has {have} "
            f"(name it without a version, {package}.{base}, for the newest)"
        )
    return importlib.import_module(name)
