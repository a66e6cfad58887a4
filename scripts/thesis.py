"""The thesis's experiments (chapter 5, Figures 5.4-5.14) as resumable sweeps, and their figures.

    python scripts/thesis.py run predator_prey static      # one group: a Hydra multirun sweep
    python scripts/thesis.py run predator_prey all         # static, schedules, maddpg, exact
    python scripts/thesis.py plot predator_prey            # figures + tables into results/
    python scripts/thesis.py run highway_easy maddpg -- total_steps=50000 device=cuda

Groups (3 seeds each, the env's preset, SMARL with the thesis's alpha_over_m + unit):
``static`` alpha in {0, .25, .5, .75, 1} (Figs 5.4, 5.7, 5.10), ``schedules`` linear, exp, log,
step, sigmoid (5.5, 5.8, 5.11, 5.13), ``maddpg`` (the baseline of 5.6, 5.9, 5.12, 5.14) and
``exact`` (not in the thesis: SMARL with the exact Stackelberg gradient, static alpha 1).

Sweeps run with the joblib launcher, 2 jobs at a time (``-- hydra.launcher.n_jobs=1`` for one),
into ``<runs>/<env>/<group>`` (``--runs``, default ``outputs/thesis``; a folder outside the
clone keeps the checkpoints when the clone is laid anew): run the same command again and a
cut-off sweep continues where it stopped (docs/running.md "Sweeps").
``plot`` writes, from the runs that have finished, ``results/thesis/<env>/<group>/``
(``smarl-plot``: the figure titled with its thesis number, the final-return table, and
``curves_eval_return.csv`` with every run's evaluation curve, from which ``smarl-plot <csv>``
redraws the figure without the run folders) and the comparison
``results/thesis/<env>/compare/``: MADDPG, the best static and the
best scheduled SMARL group (highest mean final leader return), plus ``exact``; and
``results/thesis/<env>/headline/``: SMARL linear beside MADDPG (the README's comparison).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path
from typing import Any

SEEDS = "seed=0,1,2"
GROUPS: dict[str, list[str]] = {
    "static": ["algo=smarl", "schedule=static", "schedule.alpha=0,0.25,0.5,0.75,1.0"],
    "schedules": ["algo=smarl", "schedule=linear,exp,log,step,sigmoid"],
    "maddpg": ["algo=maddpg"],
    "exact": [
        "algo=smarl",
        "algo.follower_scale=alpha",
        "algo.follower_norm=none",
        "algo.primary_followers=response",
        "schedule=static",
        "schedule.alpha=1.0",
    ],
}
ROOT = Path(__file__).resolve().parents[1]
# the console scripts of the interpreter running this file (its venv), activated or not
BIN = Path(sys.executable).parent


RUNS = ROOT / "outputs" / "thesis"
RESULTS = ROOT / "results" / "thesis"


def sweep_dir(env: str, group: str) -> Path:
    return RUNS / env / group


def results_dir(env: str, group: str) -> Path:
    return RESULTS / env / group


def run_group(env: str, group: str, extra: list[str]) -> None:
    command = [
        str(BIN / "smarl-run"),
        "-m",
        "hydra/launcher=parallel",
        f"env={env}",
        *GROUPS[group],
        SEEDS,
        "checkpoint_interval=25000",
        *extra,
        f"hydra.sweep.dir={sweep_dir(env, group)}",
    ]
    print("+", " ".join(command), flush=True)
    subprocess.run(command, check=True, cwd=ROOT)


# The thesis's figure for each env and group ("compare": MADDPG beside the best static and the
# best scheduled SMARL group, and our exact-gradient row).
FIGURES = {
    "highway_easy": {"static": "5.4", "schedules": "5.5", "compare": "5.6"},
    "highway_hard": {"static": "5.7", "schedules": "5.8", "compare": "5.9"},
    "predator_prey": {"static": "5.10", "schedules": "5.11", "compare": "5.12"},
    "keep_away": {"schedules": "5.13", "compare": "5.14"},
}
# what a group's legend names (smarl-plot shows the keys that differ, and these always)
LABEL_KEYS = {
    "static": ["schedule.alpha"],
    "schedules": ["schedule.name"],
    "maddpg": ["algo.name"],
    "exact": ["algo.name", "algo.follower_norm"],
}
WHAT = {
    "static": "SMARL with static alpha",
    "schedules": "SMARL with variable alpha",
    "compare": "MADDPG vs SMARL static alpha vs SMARL variable alpha",
    "headline": "SMARL with the linear schedule vs MADDPG",
}


def finished_runs(env: str, group: str) -> list[Path]:
    """The group's run folders whose run has ended (``summary.json``): a run still training
    has no final point yet."""
    from smarl.plot import find_runs

    return [p for p in find_runs(sweep_dir(env, group)) if (p / "summary.json").is_file()]


def title(env: str, group: str) -> str:
    number = FIGURES.get(env, {}).get(group)
    name = f"{env}: {WHAT.get(group, group)}"
    return f"{name} (thesis Figure {number})" if number else name


def plot(env: str, group: str, runs: list[Path]) -> list[dict[str, Any]]:
    """Figure, final-return table and curves CSV of ``runs`` into the group's results folder;
    the table's rows."""
    from smarl.plot import plot_folder

    result = plot_folder(
        runs, results_dir(env, group), title=title(env, group), label_keys=LABEL_KEYS.get(group, ())
    )
    runs_groups = f"{result['runs']} runs in {result['groups']} groups"
    print(f"{env}/{group}: {runs_groups} -> {result['figure']}")
    return result["rows"]


def select_best(runs: list[Any], rows: list[dict[str, Any]], label_keys: Any) -> list[Path]:
    """The folders of the runs (``smarl.plot.RunData``) in the table row group with the highest
    mean final leader return, grouped as the plot grouped them (by ``label_keys`` too, so a
    group of one subgroup, e.g. a schedules sweep with only linear finished, is found)."""
    from smarl.plot import make_groups

    best = max((r for r in rows if r["level"] == 0), key=lambda r: r["final_mean"])["group"]
    _, groups = make_groups(runs, label_keys)
    chosen = [run.folder for g in groups if g.label == best for run in g.runs]
    if not chosen:
        labels = [g.label for g in groups]
        raise RuntimeError(f"no runs in the best group {best!r} (groups: {labels})")
    return chosen


def plot_env(env: str) -> None:
    from smarl.plot import load_run

    compare: list[Path] = []
    linear: list[Path] = []  # the README's headline: SMARL linear beside MADDPG
    maddpg: list[Path] = []
    for group in GROUPS:
        runs = finished_runs(env, group)
        if not runs:
            continue
        rows = plot(env, group, runs)
        if group in ("static", "schedules"):
            loaded = [load_run(p) for p in runs]
            compare += select_best(loaded, rows, LABEL_KEYS[group])
            if group == "schedules":
                linear = [r.folder for r in loaded if r.config.get("schedule.name") == "linear"]
        else:
            compare += runs
            if group == "maddpg":
                maddpg = runs
    if compare:
        plot(env, "compare", compare)
    if linear and maddpg:
        plot(env, "headline", linear + maddpg)


def main(argv: list[str] | None = None) -> None:
    global RUNS, RESULTS
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p_run = sub.add_parser("run", help="run one group's sweep (or all)")
    p_run.add_argument("env")
    p_run.add_argument("group", choices=[*GROUPS, "all"])
    p_run.add_argument("overrides", nargs="*", help="Hydra overrides for every job (after --)")
    p_plot = sub.add_parser("plot", help="figures and tables of an env's finished groups")
    p_plot.add_argument("env")
    parser.add_argument("--runs", type=Path, default=RUNS, help="where the sweeps live")
    parser.add_argument("--results", type=Path, default=RESULTS, help="where plot writes")
    args = parser.parse_args(argv)
    RUNS, RESULTS = args.runs.resolve(), args.results.resolve()
    if args.command == "run":
        for group in GROUPS if args.group == "all" else [args.group]:
            run_group(args.env, group, args.overrides)
    else:
        plot_env(args.env)


if __name__ == "__main__":
    sys.exit(main())
