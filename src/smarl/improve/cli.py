"""``smarl-improve <run> [KEY=VALUE ...]``: the command line of :func:`smarl.improve.improve`."""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import fields
from importlib.resources import files
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from smarl.config import ConfigError
from smarl.improve.config import PER_STEP, ImproveConfig, improve_config
from smarl.improve.loop import improve

USAGE = (
    "usage: smarl-improve <run folder or checkpoint> [recipe=NAME] [KEY=VALUE ...] "
    "(keys: ImproveConfig)"
)


def recipe(name: str) -> dict[str, Any]:
    """The settings of ``conf/improve/<name>.yaml``, what ``smarl-run ... improve=<name>``
    selects (``rollout``: the highway recipe), so that both commands read it from one file."""
    folder = Path(str(files("smarl.conf"))) / "improve"
    path = folder / f"{name}.yaml"
    if not path.is_file():
        names = ", ".join(sorted(p.stem for p in folder.glob("*.yaml")))
        raise ConfigError(f"recipe={name}: no conf/improve/{name}.yaml; recipes: {names}")
    settings = OmegaConf.to_container(OmegaConf.load(path))
    settings.pop("defaults", None)
    return settings


def parse_args(argv: Sequence[str]) -> tuple[str, ImproveConfig]:
    """The run and its settings: ``recipe=NAME``'s (:func:`recipe`) if given, then every
    ``KEY=VALUE`` (winning over the recipe's)."""
    if not argv or argv[0].startswith("-") or "=" in argv[0]:
        raise ConfigError(USAGE)
    types = {f.name: f for f in fields(ImproveConfig)}
    values: dict[str, Any] = {}
    recipes = [arg.partition("=")[2] for arg in argv[1:] if arg.startswith("recipe=")]
    if len(recipes) > 1:
        raise ConfigError(f"one recipe= at most, got {len(recipes)}")
    if recipes:
        values = recipe(recipes[0])
    for arg in argv[1:]:
        if arg.startswith("recipe="):
            continue
        key, sep, value = arg.partition("=")
        if not sep or key not in types:
            raise ConfigError(f"unknown argument {arg!r}; keys: {', '.join(types)}")
        kind = types[key].type
        if key == "hidden" or (key in PER_STEP and ("," in value or "[" in value)):
            try:
                values[key] = [int(v) for v in value.strip("[]").split(",") if v]
            except ValueError:
                raise ConfigError(f"{key} takes integers, got {value!r}") from None
        else:
            cast, what = {
                "int": (int, "an integer"),
                "int | list[int]": (int, "an integer, or one per step (6,12)"),
                "float": (float, "a number"),
                "str": (str, "a string"),
            }[str(kind)]
            try:
                values[key] = cast(value)
            except ValueError:
                raise ConfigError(f"{key} takes {what}, got {value!r}") from None
    return argv[0], improve_config(values)


def main(argv: Sequence[str] | None = None) -> None:
    try:
        run, cfg = parse_args(sys.argv[1:] if argv is None else list(argv))
        improve(run, cfg, log=lambda line: print(line, flush=True))
    except ConfigError as error:
        raise SystemExit(f"smarl-improve: error: {error}") from None
