"""``smarl-plot``: thesis-style return curves and a table of final returns for a set of runs.

    smarl-plot outputs/multirun/2025-01-01_12-00-00            # a sweep (-m) folder
    smarl-plot outputs/runs --tag train/return --out figures   # any folder holding run folders
    smarl-plot outputs/multirun/<sweep> --diagnostics         # thesis Tables 4.1/4.2

Every run folder below the given folder (one with ``.hydra/config.yaml`` and ``tb/``) is read:
its TensorBoard scalars through TensorBoard's own ``EventAccumulator`` (which also drops the
events a killed run wrote after the checkpoint it was resumed from: ``purge_step``), its
config from ``.hydra/config.yaml``. Runs are grouped by the config values that differ between
them (``algo``, ``schedule``, ``alpha``, ...), seeds excepted, as in the thesis's Figures
5.4-5.14: mean +- std over the seeds of a group of the episode return against environment
steps, one panel for the leaders (level-0 roles) and one for the followers (all lower levels;
a panel shows the mean over its roles). The final returns (the last point of each curve: the
final evaluation) go to a CSV and a markdown table, per group and role.

Beside the figure, ``curves_<tag>.csv`` holds every run's curve (one row per run, role and
step, with the run's group keys and seed), so the figures regenerate from committed data without
the event files: ``smarl-plot results/.../curves_eval_return.csv --out ...`` reads it instead of
run folders (the same figure and tables).

``--diagnostics`` instead tabulates SMARL's leader diagnostics (SPEC 3.5; thesis Tables 4.1,
4.2): per group, the mean over training of ``L_p``, ``L_f``, ``||g_p||_1`` and ``||g_f||_1`` of
the leaders (level-0 roles), mean +- std over seeds; runs of different structures (e.g. N = 3,
4, 5 agents) may be mixed there.

Std is the sample standard deviation over the runs of a group (``ddof=1``; 0 for one run).
"""

from __future__ import annotations

import argparse
import csv
import json
import logging
import math
import re
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import OmegaConf

from smarl.config import INERT_UNLESS

# Config keys that never define a group: seeds are what a group averages over; the rest do not
# change what a run computes (or are where it ran).
NON_GROUP_KEYS = ("seed", "resume", "progress", "device", "torch_threads")
# The config key a comparison sets to name a run's group (make_groups).
LABEL = "label"


@dataclass
class Curve:
    steps: np.ndarray  # int64 [T]
    values: np.ndarray  # float64 [T]


@dataclass
class RunData:
    """One run folder: its flattened config, roles, levels and scalar curves."""

    folder: Path
    config: dict[str, Any]
    roles: list[str]
    levels: list[int]
    scalars: dict[str, Curve] = field(default_factory=dict)

    def role_curve(self, tag: str, role: str) -> Curve | None:
        """The curve of ``tag`` for ``role`` (single-role runs log the tag without a suffix)."""
        return self.scalars.get(f"{tag}/{role}") or (
            self.scalars.get(tag) if len(self.roles) == 1 else None
        )


def read_scalars(tb_dir: str | Path) -> dict[str, Curve]:
    """Every scalar tag in the event files directly in ``tb_dir``, by tag.

    TensorBoard's reader applies ``purge_step`` restarts (a resumed run's events replace the
    killed process's later ones); where a step still repeats, the last value written wins.
    """
    from tensorboard.backend.event_processing import event_accumulator

    accumulator = event_accumulator.EventAccumulator(
        str(tb_dir), size_guidance={event_accumulator.SCALARS: 0}, purge_orphaned_data=True
    )
    tb_logger = logging.getLogger("tensorboard")
    level = tb_logger.level
    tb_logger.setLevel(logging.ERROR)  # a purge is expected after a resume, not a warning
    try:
        accumulator.Reload()
    finally:
        tb_logger.setLevel(level)
    curves = {}
    for tag in accumulator.Tags()["scalars"]:
        by_step = {event.step: event.value for event in accumulator.Scalars(tag)}
        steps = np.array(sorted(by_step), dtype=np.int64)
        curves[tag] = Curve(steps, np.array([by_step[s] for s in steps], dtype=np.float64))
    return curves


def flatten(node: Any, prefix: str = "") -> dict[str, Any]:
    """``{"algo": {"name": "smarl"}}`` -> ``{"algo.name": "smarl"}``; lists become strings."""
    if isinstance(node, dict):
        flat: dict[str, Any] = {}
        for key, value in node.items():
            flat.update(flatten(value, f"{prefix}{key}."))
        return flat
    return {prefix[:-1]: str(node) if isinstance(node, list) else node}


def find_runs(folder: str | Path) -> list[Path]:
    """Run folders (``.hydra/config.yaml`` and ``tb/``) at or below ``folder``, in natural
    order: a sweep's jobs as numbered (``2_...`` before ``10_...``), so groups follow the
    sweep's order (alpha 0, .25, .5, ...; the schedules as listed)."""
    folder = Path(folder)
    candidates = [folder, *(p.parent.parent for p in folder.rglob(".hydra/config.yaml"))]
    runs = {
        p.resolve()
        for p in candidates
        if (p / ".hydra" / "config.yaml").is_file() and (p / "tb").is_dir()
    }
    return sorted(runs, key=natural_key)


def natural_key(path: Path) -> list[Any]:
    """``path``'s text with each run of digits compared as a number."""
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", str(path))]


def roles_and_levels(folder: Path, config: Any) -> tuple[list[str], list[int]]:
    """From ``summary.json``; for a run that has none yet, from the env its config builds."""
    summary_path = folder / "summary.json"
    if summary_path.is_file():
        summary = json.loads(summary_path.read_text())
        if "levels" in summary:
            return list(summary["roles"]), [int(x) for x in summary["levels"]]
    from smarl.config import typed_config
    from smarl.runner import make_env

    spec = make_env(typed_config(config), 1).spec
    return list(spec.names), list(spec.levels)


def load_run(folder: Path) -> RunData:
    config = OmegaConf.to_container(OmegaConf.load(folder / ".hydra" / "config.yaml"))
    roles, levels = roles_and_levels(folder, config)
    return RunData(folder, flatten(config), roles, levels, read_scalars(folder / "tb"))


def group_keys(runs: Sequence[RunData]) -> list[str]:
    """The config keys whose values differ between the ``runs`` that have them (seeds and the
    like excepted). A key only some runs have (``algo.follower_norm`` with ``algo=maddpg,smarl``)
    follows from another choice and defines no group unless it varies itself."""
    keys = sorted({key for run in runs for key in run.config})
    return [
        key
        for key in keys
        if key not in NON_GROUP_KEYS
        and not key.rpartition(".")[2].startswith("render_")  # display only (env.render_*)
        and len({json.dumps(run.config[key], default=str) for run in runs if is_active(run, key)})
        > 1
    ]


def is_active(run: RunData, key: str) -> bool:
    """``run`` has ``key`` and it changes something there (:data:`INERT_UNLESS`)."""
    condition = INERT_UNLESS.get(key)
    return key in run.config and (condition is None or run.config.get(condition[0]) == condition[1])


def ignores_schedule(run: RunData) -> bool:
    """A run of a registered algorithm that reads no alpha schedule (MADDPG, M3DDPG): its
    ``schedule.*`` settings are the config's defaults and name no difference."""
    from smarl.registry import ALGOS

    name = run.config.get("algo.name")
    return name in ALGOS and not getattr(ALGOS.get(name), "uses_schedule", True)


def group_label(run: RunData, keys: Sequence[str]) -> str:
    """``algo=smarl, schedule.alpha=0.5``: ``group.name`` keys are shown as the group choice;
    ``schedule.*`` keys are left out for algorithms that read no schedule."""
    if not keys:
        return "all runs"
    skip_schedule = ignores_schedule(run)
    parts = []
    for key in (k for k in keys if is_active(run, k)):
        if skip_schedule and key.startswith("schedule."):
            continue
        if key == LABEL:
            parts.append(str(run.config[key]))
            continue
        shown = key[: -len(".name")] if key.endswith(".name") else key
        parts.append(f"{shown}={run.config.get(key)}")
    return ", ".join(parts)


def mean_std(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and sample std (ddof=1, 0 for a single row) over axis 0."""
    mean = rows.mean(axis=0)
    std = rows.std(axis=0, ddof=1) if rows.shape[0] > 1 else np.zeros_like(mean)
    return mean, std


def align(curves: Sequence[Curve]) -> tuple[np.ndarray, np.ndarray]:
    """The steps every curve has, and the curves' values there: ``[len(curves), T]``."""
    steps = curves[0].steps
    for curve in curves[1:]:
        steps = np.intersect1d(steps, curve.steps)
    return steps, np.stack([c.values[np.searchsorted(c.steps, steps)] for c in curves])


def panel_curve(run: RunData, tag: str, roles: Sequence[str]) -> Curve | None:
    """The mean over ``roles`` of their curves, on the steps they all have."""
    curves = [run.role_curve(tag, role) for role in roles]
    if not curves or any(c is None for c in curves):
        return None
    steps, values = align(curves)
    return Curve(steps, values.mean(axis=0))


@dataclass
class Group:
    label: str
    values: dict[str, Any]  # the grouping keys' values
    runs: list[RunData]


def make_groups(
    runs: Sequence[RunData], label_keys: Sequence[str] = ()
) -> tuple[list[str], list[Group]]:
    """Groups of ``runs`` by the keys whose values differ, plus ``label_keys`` (shown even
    where every run agrees, e.g. a sweep of one alpha), in that order. Runs that carry a
    ``label`` (a comparison across sweeps names its groups so) are grouped by it alone."""
    if all(LABEL in run.config for run in runs):
        keys = [LABEL]
    else:
        differing = group_keys(runs)
        present = [k for k in label_keys if any(k in run.config for run in runs)]
        keys = [*present, *(k for k in differing if k not in present)]
    groups: dict[str, Group] = {}
    for run in runs:
        label = group_label(run, keys)
        groups.setdefault(label, Group(label, {k: run.config.get(k) for k in keys}, []))
        groups[label].runs.append(run)
    return keys, list(groups.values())


def panels_of(run: RunData) -> list[tuple[str, list[str]]]:
    """(title, roles) per panel: leaders (level 0), then followers (levels >= 1) if any."""
    leaders = [r for r, lv in zip(run.roles, run.levels, strict=True) if lv == 0]
    followers = [r for r, lv in zip(run.roles, run.levels, strict=True) if lv > 0]
    panels = [("leaders (level 0)" if followers else "all agents (level 0)", leaders)]
    if followers:
        panels.append(("followers (levels >= 1)", followers))
    return panels


def draw_panel(
    ax: Any, groups: Sequence[Group], tag: str, roles: Sequence[str], heading: str
) -> None:
    """Mean +- std over each group's runs of ``tag`` (the mean over ``roles``) on ``ax``."""
    for index, group in enumerate(groups):
        curves = [c for c in (panel_curve(run, tag, roles) for run in group.runs) if c]
        if not curves:
            continue
        steps, rows = align(curves)
        mean, std = mean_std(rows)
        color = f"C{index % 10}"
        ax.plot(steps, mean, color=color, label=f"{group.label} (n={len(curves)})")
        ax.fill_between(steps, mean - std, mean + std, color=color, alpha=0.2, linewidth=0)
    ax.set_title(f"{heading}: {', '.join(roles)}", fontsize=10)
    ax.set_xlabel("environment steps")
    ax.set_ylabel(f"episode return ({tag})")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)


def plot_groups(groups: Sequence[Group], tag: str, path: Path, title: str | None = None) -> None:
    """Mean +- std over each group's runs of ``tag``, a panel per hierarchy part."""
    plot_grid([("", groups)], tag, path, title)


def plot_grid(
    rows: Sequence[tuple[str, Sequence[Group]]],
    tag: str,
    path: Path,
    title: str | None = None,
) -> None:
    """One row of panels per ``(name, groups)`` (e.g. one env each), a panel per hierarchy
    part (leaders, then followers), as :func:`plot_groups` draws one."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    layouts = [panels_of(groups[0].runs[0]) for _, groups in rows]
    width = max(len(panels) for panels in layouts)
    fig, axes = plt.subplots(
        len(rows), width, figsize=(6.4 * width, 4.4 * len(rows)), squeeze=False
    )
    for axes_row, (name, groups), panels in zip(axes, rows, layouts, strict=True):
        for ax, (panel, roles) in zip(axes_row, panels, strict=False):
            draw_panel(ax, groups, tag, roles, f"{name}: {panel}" if name else panel)
        for ax in axes_row[len(panels) :]:
            ax.axis("off")
    fig.suptitle(title or f"{tag}: mean ± std over seeds", fontsize=11)
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.35 / fig.get_figheight()))  # room for the title
    fig.savefig(path, dpi=110)
    plt.close(fig)


def final_rows(groups: Sequence[Group], keys: Sequence[str], tag: str) -> list[dict[str, Any]]:
    """Per group and role: the final value of ``tag`` (mean, std over the group's runs)."""
    rows = []
    for group in groups:
        first = group.runs[0]
        for role, level in zip(first.roles, first.levels, strict=True):
            finals = [c.values[-1] for run in group.runs if (c := run.role_curve(tag, role))]
            seeds = [run.config.get("seed") for run in group.runs]
            mean, std = mean_std(np.array(finals)[:, None]) if finals else ([math.nan], [math.nan])
            rows.append(
                {
                    "group": group.label,
                    **{key: group.values[key] for key in keys},
                    "role": role,
                    "level": level,
                    "runs": len(finals),
                    "seeds": " ".join(str(s) for s in seeds),
                    "final_mean": float(mean[0]),
                    "final_std": float(std[0]),
                }
            )
    return rows


def write_tables(rows: Sequence[dict[str, Any]], csv_path: Path, md_path: Path, tag: str) -> None:
    with open(csv_path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    lines = [
        f"Final {tag} (mean ± sample std over seeds)",
        "",
        "| group | role | level | runs | final return |",
        "|---|---|---|---|---|",
    ]
    lines += [
        f"| {r['group']} | {r['role']} | {r['level']} | {r['runs']} | "
        f"{r['final_mean']:.4g} ± {r['final_std']:.2g} |"
        for r in rows
    ]
    md_path.write_text("\n".join(lines) + "\n")


DIAGNOSTICS = ("L_p", "L_f", "g_p_l1", "g_f_l1")  # train/<name>/<role>, SMARL's leaders


def diagnostics_table(
    folder: str | Path | Sequence[str | Path], out: str | Path | None = None
) -> dict[str, Any]:
    """Tables 4.1/4.2: mean over training of each leader diagnostic, mean +- std over seeds,
    for the runs below ``folder`` (or below each of several folders, as :func:`plot_folder`).

    Beside ``diagnostics.csv``/``.md`` (a row per group), ``diagnostics_runs.csv`` has a row
    per run: its means and ``L_f_above_L_p``, the fraction of logged points where the leader's
    loss at its followers' current responses exceeds the one at the buffer's actions."""
    folders = [folder] if isinstance(folder, str | Path) else list(folder)
    runs = load_runs(folders, "train/L_p")
    keys, groups = make_groups(runs)
    rows, run_rows = [], []
    for group in groups:
        per_run = []  # [runs, diagnostics]: each run's mean over its leaders and logged points
        for run in group.runs:
            leaders = [r for r, lv in zip(run.roles, run.levels, strict=True) if lv == 0]
            values = []
            for name in DIAGNOSTICS:
                curves = [c for role in leaders if (c := run.role_curve(f"train/{name}", role))]
                values.append(float(np.mean([c.values.mean() for c in curves])) if curves else None)
            if None in values:
                continue
            per_run.append(values)
            above = [
                float(np.mean(f.values > p.values))
                for role in leaders
                if (p := run.role_curve("train/L_p", role))
                and (f := run.role_curve("train/L_f", role))
                and len(p.values) == len(f.values)
            ]
            run_rows.append(
                {
                    "run": run_id(run),
                    "group": group.label,
                    "seed": run.config.get("seed"),
                    **{name: value for name, value in zip(DIAGNOSTICS, values, strict=True)},
                    "L_f_above_L_p": float(np.mean(above)) if above else None,
                }
            )
        if not per_run:
            continue
        mean, std = mean_std(np.array(per_run))
        row: dict[str, Any] = {"group": group.label, **{k: group.values[k] for k in keys}}
        row["agents"] = len(group.runs[0].roles)
        row["runs"] = len(per_run)
        for name, m, s in zip(DIAGNOSTICS, mean, std, strict=True):
            row[f"{name}_mean"], row[f"{name}_std"] = float(m), float(s)
        rows.append(row)
    if not rows:
        raise ValueError(f"no run in {folders[0]} logged SMARL's diagnostics (train/L_p, ...)")
    out = Path(out) if out is not None else Path(folders[0]) / "plots"
    out.mkdir(parents=True, exist_ok=True)
    csv_path, md_path = out / "diagnostics.csv", out / "diagnostics.md"
    for path, table in ((csv_path, rows), (out / "diagnostics_runs.csv", run_rows)):
        with open(path, "w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=list(table[0]))
            writer.writeheader()
            writer.writerows(table)
    header = "| group | agents | runs | L_p | L_f | ‖g_p‖₁ | ‖g_f‖₁ |"
    lines = ["Leader diagnostics, mean over training (mean ± sample std over seeds)", "", header]
    lines.append("|---|---|---|---|---|---|---|")
    for r in rows:
        cells = [f"{r[f'{n}_mean']:.4g} ± {r[f'{n}_std']:.2g}" for n in DIAGNOSTICS]
        lines.append(f"| {r['group']} | {r['agents']} | {r['runs']} | " + " | ".join(cells) + " |")
    md_path.write_text("\n".join(lines) + "\n")
    return {
        "csv": csv_path,
        "markdown": md_path,
        "runs_csv": out / "diagnostics_runs.csv",
        "groups": len(rows),
        "runs": len(runs),
    }


CURVE_FIELDS = ("run", "role", "level", "step", "value")


def run_id(run: RunData) -> str:
    """``<sweep>/<job>``: unique across the folders of one comparison."""
    return f"{run.folder.parent.name}/{run.folder.name}"


def runs_sidecar(path: Path) -> Path:
    return path.with_name(path.stem + "_runs.json")


def write_curves(runs: Sequence[RunData], tag: str, path: Path) -> None:
    """Every run's ``tag`` curve per role, one row per step, and beside it
    (``<name>_runs.json``) each run's flattened config, from which :func:`read_curves`
    rebuilds the same groups."""
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(CURVE_FIELDS)
        for run in runs:
            for role, level in zip(run.roles, run.levels, strict=True):
                curve = run.role_curve(tag, role)
                for step, value in zip(curve.steps, curve.values, strict=True) if curve else ():
                    writer.writerow((run_id(run), role, level, int(step), repr(float(value))))
    configs = {run_id(run): run.config for run in runs}
    runs_sidecar(path).write_text(json.dumps(configs, indent=1, sort_keys=True, default=str))


def read_curves(path: str | Path, tag: str) -> list[RunData]:
    """The runs of a ``curves_<tag>.csv`` and its ``_runs.json`` (:func:`write_curves`)."""
    path = Path(path)
    configs = json.loads(runs_sidecar(path).read_text())
    roles: dict[str, dict[str, tuple[int, list[int], list[float]]]] = {}
    with open(path, newline="") as handle:
        for row in csv.DictReader(handle):
            points = roles.setdefault(row["run"], {}).setdefault(
                row["role"], (int(row["level"]), [], [])
            )
            points[1].append(int(row["step"]))
            points[2].append(float(row["value"]))
    runs = []
    for name, per_role in roles.items():
        scalars = {
            f"{tag}/{role}": Curve(np.array(steps, dtype=np.int64), np.array(values))
            for role, (_, steps, values) in per_role.items()
        }
        levels = [level for level, _, _ in per_role.values()]
        runs.append(RunData(Path(name), configs[name], list(per_role), levels, scalars))
    return runs


def load_runs(folders: Sequence[str | Path], tag: str) -> list[RunData]:
    """The runs below each folder (run folders with ``tb/``) or in each curves CSV."""
    runs: dict[str, RunData] = {}
    for folder in folders:
        if str(folder).endswith(".csv"):
            found = read_curves(folder, tag)
        else:
            found = [load_run(path) for path in find_runs(folder)]
        for run in found:
            runs.setdefault(run_id(run), run)
    if not runs:
        raise FileNotFoundError(
            f"no run folders (with .hydra/config.yaml and tb/) or curves in {folders[0]}"
        )
    return list(runs.values())


def plot_folder(
    folder: str | Path | Sequence[str | Path],
    out: str | Path | None = None,
    tag: str = "eval/return",
    title: str | None = None,
    label_keys: Sequence[str] = (),
) -> dict[str, Any]:
    """Figures and tables for the runs below ``folder`` (or below each of several folders, e.g.
    to compare groups of different sweeps; or in curves CSVs); returns the paths written."""
    folders = [folder] if isinstance(folder, str | Path) else list(folder)
    runs = load_runs(folders, tag)
    out = Path(out) if out is not None else Path(folders[0]).with_suffix("") / "plots"
    # a curves CSV read as input is not rewritten from itself
    rewrite = not any(Path(f).resolve() == (out / curves_name(tag)).resolve() for f in folders)
    return plot_runs(runs, out, tag, title, label_keys, write_curves_csv=rewrite)


def curves_name(tag: str) -> str:
    return f"curves_{tag.replace('/', '_')}.csv"


def plot_runs(
    runs: Sequence[RunData],
    out: str | Path,
    tag: str = "eval/return",
    title: str | None = None,
    label_keys: Sequence[str] = (),
    write_curves_csv: bool = True,
) -> dict[str, Any]:
    """The figure, final-return tables and curves CSV of ``runs`` (from run folders or curves
    CSVs, :func:`load_runs`) into ``out``; returns the paths written, the group and run
    counts and the table's rows."""
    structures = {(tuple(r.roles), tuple(r.levels)) for r in runs}
    if len(structures) > 1:
        raise ValueError(
            f"runs for {out} have different roles/levels ({len(structures)} kinds); "
            "plot one env at a time"
        )
    if not any(run.role_curve(tag, run.roles[0]) for run in runs):
        raise ValueError(f"no run for {out} has the scalar {tag!r}")
    keys, groups = make_groups(runs, label_keys)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    stem = tag.replace("/", "_")
    figure = out / f"{stem}.png"
    csv_path, md_path = out / f"final_{stem}.csv", out / f"final_{stem}.md"
    curves_path = out / curves_name(tag)
    plot_groups(groups, tag, figure, title)
    rows = final_rows(groups, keys, tag)
    write_tables(rows, csv_path, md_path, tag)
    if write_curves_csv:
        write_curves(runs, tag, curves_path)
    return {
        "figure": figure,
        "csv": csv_path,
        "markdown": md_path,
        "curves": curves_path,
        "groups": len(groups),
        "runs": len(runs),
        "rows": rows,
    }


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="smarl-plot", description="Return curves (mean ± std over seeds) and final returns."
    )
    parser.add_argument(
        "folder", nargs="+", help="a multirun folder, or any folders holding run folders"
    )
    parser.add_argument("--out", default=None, help="output folder (default: <folder>/plots)")
    parser.add_argument(
        "--tag", default="eval/return", help="scalar to plot (default: %(default)s)"
    )
    parser.add_argument("--title", default=None, help="the figure's title")
    parser.add_argument(
        "--diagnostics",
        action="store_true",
        help="SMARL's leader diagnostics table (thesis Tables 4.1, 4.2) instead of curves",
    )
    args = parser.parse_args(argv)
    try:
        if args.diagnostics:
            result = diagnostics_table(args.folder, args.out)
            print(f"{result['runs']} runs in {result['groups']} groups")
            print(Path(result["markdown"]).read_text(), end="")
            return
        result = plot_folder(args.folder, args.out, args.tag, args.title)
    except (FileNotFoundError, ValueError) as err:
        print(f"smarl-plot: error: {err}", file=sys.stderr)
        sys.exit(2)
    print(f"{result['runs']} runs in {result['groups']} groups")
    print(Path(result["markdown"]).read_text(), end="")
    for key in ("figure", "csv", "markdown", "curves"):
        print(f"  {key}: {result[key]}")


if __name__ == "__main__":
    main()
