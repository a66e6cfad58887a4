"""``smarl-improve <run> [KEY=VALUE ...]``: the command line of :func:`smarl.improve.improve`."""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import fields
from typing import Any

from smarl.config import ConfigError
from smarl.improve.config import PER_STEP, ImproveConfig
from smarl.improve.loop import improve

USAGE = "usage: smarl-improve <run folder or checkpoint> [KEY=VALUE ...] (keys: ImproveConfig)"


def parse_args(argv: Sequence[str]) -> tuple[str, ImproveConfig]:
    if not argv or argv[0].startswith("-") or "=" in argv[0]:
        raise ConfigError(USAGE)
    types = {f.name: f for f in fields(ImproveConfig)}
    values: dict[str, Any] = {}
    for arg in argv[1:]:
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
    return argv[0], ImproveConfig(**values)


def main(argv: Sequence[str] | None = None) -> None:
    try:
        run, cfg = parse_args(sys.argv[1:] if argv is None else list(argv))
        improve(run, cfg, log=lambda line: print(line, flush=True))
    except ConfigError as error:
        raise SystemExit(f"smarl-improve: error: {error}") from None
