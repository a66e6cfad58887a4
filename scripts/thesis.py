"""The thesis's experiments (chapter 5, Figures 5.4-5.14) as resumable sweeps, and their figures.

    python scripts/thesis.py run predator_prey static      # one group: a Hydra multirun sweep
    python scripts/thesis.py run predator_prey all         # static, schedules, maddpg, exact
    python scripts/thesis.py plot predator_prey            # figures + tables into results/
    python scripts/thesis.py run highway_easy maddpg -- total_steps=50000 device=cuda

Groups (3 seeds each, the env's preset, SMARL with the thesis's alpha_over_m + unit):
``static`` alpha in {0, .25, .5, .75, 1} (Figs 5.4, 5.7, 5.10), ``schedules`` linear, exp, log,
step, sigmoid (5.5, 5.8, 5.11, 5.13), ``maddpg`` (the baseline of 5.6, 5.9, 5.12, 5.14) and
``exact`` (not in the thesis: SMARL with the exact Stackelberg gradient, static alpha 1).

A group's jobs run 2 at a time (``run --jobs N``), each in the folder a ``smarl-run -m`` sweep of
the same overrides would give it, under ``<runs>/<env>/<group>`` (``--runs``, default
``outputs/thesis``; a folder outside the clone keeps the checkpoints when the clone is laid
anew): run the same command again and a cut-off sweep continues where it stopped, a killed job
from its last checkpoint (docs/running.md "Sweeps"). A job recorded in the group's committed
results (``results/thesis/<env>/<group>/curves_eval_return.csv``) is not run again, and
``plot`` draws it from there: the results are the ledger of finished runs, so a new machine
without the run folders goes on with the jobs not yet run. Delete a group's results folder to
run it anew (e.g. after its env changed); ``run --dry-run`` prints which jobs would run, and
``run --reverse`` takes them last first: a second process on the same group (a second core)
meets the first in the middle, each leaving the jobs the other has finished or is training.
``plot`` writes, from the runs that have finished, ``results/thesis/<env>/<group>/``
(``smarl-plot``: the figure titled with its thesis number, the final-return table, and
``curves_eval_return.csv`` with every run's evaluation curve, from which ``smarl-plot <csv>``
redraws the figure without the run folders) and the comparison
``results/thesis/<env>/compare/``: MADDPG, the best static and the
best scheduled SMARL group (highest mean final leader return), plus ``exact``; and
``results/thesis/<env>/headline/``: SMARL linear beside MADDPG (the README's comparison),
and ``results/thesis/headline/``: every env's headline in one figure and one table.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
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


def sweep_jobs(env: str, group: str, extra: list[str]) -> list[tuple[int, list[str]]]:
    """The group's jobs as a ``smarl-run -m`` sweep of the same overrides numbers them:
    (job number, overrides), by Hydra's basic sweeper itself (the cartesian product in
    command-line order, seeds varying fastest)."""
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.override_parser.overrides_parser import OverridesParser

    overrides = [f"env={env}", *GROUPS[group], SEEDS, "checkpoint_interval=25000", *extra]
    parsed = OverridesParser.create().parse_overrides(overrides)
    (jobs,) = BasicSweeper.split_arguments(parsed, max_batch_size=None)
    return list(enumerate(jobs))


def override_dirname(overrides: list[str]) -> str:
    """Hydra's ``hydra.job.override_dirname`` of a job: its sorted overrides, Hydra's own
    (``hydra.*``, ``hydra/...``) excepted."""
    return ",".join(sorted(o for o in overrides if not o.lstrip("+~").startswith("hydra")))


def job_key(name: str) -> str:
    """A job's identity: its folder name without Hydra's ``<number>_`` prefix, i.e. its
    ``override_dirname`` (the sorted ``key=value`` overrides), the same whatever the job's
    number in the sweep that ran it."""
    return re.sub(r"^\d+_", "", name)


def recorded_runs(env: str, group: str) -> list[Any]:
    """The group's runs recorded in its committed results (``curves_eval_return.csv`` and its
    ``_runs.json``): finished runs, kept when their run folders are gone (a new machine)."""
    from smarl.plot import read_curves

    curves = results_dir(env, group) / "curves_eval_return.csv"
    return read_curves(curves, "eval/return") if curves.is_file() else []


def run_group(
    env: str,
    group: str,
    extra: list[str],
    jobs: int,
    dry_run: bool = False,
    reverse: bool = False,
) -> None:
    """Train the group's jobs that are neither recorded in its results nor finished in its
    sweep folder, ``jobs`` at a time, each as a one-job Hydra multirun in the folder a full
    sweep would give it (so that a job cut off in an earlier session resumes there);
    ``dry_run`` only prints what would run. ``reverse`` takes the jobs last first, so that a
    second process on the same group meets the first in the middle: each job is checked again
    just before it starts, and one that has finished or that a live process trains is left."""
    recorded = {job_key(run.folder.name) for run in recorded_runs(env, group)}
    sweep = sweep_dir(env, group)
    existing = {job_key(p.name): p.name for p in sweep.glob("*") if p.is_dir()}
    pending: list[tuple[str, list[str]]] = []  # (job folder, command)
    for number, overrides in sweep_jobs(env, group, extra):
        key = override_dirname(overrides)
        if key in recorded:
            print(f"= {group}/{key}: recorded in {results_dir(env, group)}", flush=True)
            continue
        folder = existing.get(key, f"{number}_{key}")
        if (sweep / folder / "summary.json").is_file():
            print(f"= {group}/{folder}: finished", flush=True)
            continue
        command = [str(BIN / "smarl-run"), "-m", *overrides, f"hydra.sweep.dir={sweep}"]
        pending.append((folder, [*command, f"hydra.sweep.subdir='{folder}'"]))  # holds = and ,
    if reverse:
        pending.reverse()
    if dry_run:
        for folder, _ in pending:
            print("would run:", folder, flush=True)
        return
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        codes = pool.map(lambda job: launch(sweep / job[0], job[1]), pending)
        failed = [folder for (folder, _), code in zip(pending, codes, strict=True) if code]
    if failed:
        raise SystemExit(f"thesis.py: {len(failed)} job(s) of {env}/{group} failed: {failed}")


def launch(folder: Path, command: list[str]) -> int:
    """Run ``command`` (the job of ``folder``) unless the job has finished or a live process
    trains it since the group's jobs were listed (another process on the same group)."""
    from smarl.runner import claim_holder

    if (folder / "summary.json").is_file():
        print(f"= {folder.name}: finished meanwhile", flush=True)
        return 0
    if folder.is_dir() and (pid := claim_holder(folder)) is not None:
        print(f"= {folder.name}: trained now by process {pid}", flush=True)
        return 0
    print("+", " ".join(command), flush=True)
    return subprocess.run(command, cwd=ROOT).returncode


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
    "compare": ["algo.name", "schedule.name", "schedule.alpha"],  # static groups by their alpha
}
WHAT = {
    "static": "SMARL with static alpha",
    "schedules": "SMARL with variable alpha",
    "compare": "MADDPG vs SMARL static alpha vs SMARL variable alpha",
    "headline": "SMARL with the linear schedule vs MADDPG",
    "maddpg": "MADDPG",
    "exact": "SMARL with the exact Stackelberg gradient, static alpha 1 (not in the thesis)",
}


def group_runs(env: str, group: str) -> list[Any]:
    """The group's finished runs (``smarl.plot.RunData``): those recorded in its results and
    those whose run folder has a ``summary.json`` (a run still training has no final point);
    a job in both is read from its folder."""
    from smarl.plot import find_runs, load_run, natural_key

    ended = [p for p in find_runs(sweep_dir(env, group)) if (p / "summary.json").is_file()]
    folders = [load_run(p) for p in ended]
    runs = {job_key(run.folder.name): run for run in recorded_runs(env, group)}
    runs.update({job_key(run.folder.name): run for run in folders})
    return sorted(runs.values(), key=lambda run: natural_key(Path(run.folder.name)))


def title(env: str, group: str) -> str:
    number = FIGURES.get(env, {}).get(group)
    name = f"{env}: {WHAT.get(group, group)}"
    return f"{name} (thesis Figure {number})" if number else name


def plot(env: str, group: str, runs: list[Any]) -> list[dict[str, Any]]:
    """Figure, final-return table and curves CSV of ``runs`` into the group's results folder;
    the table's rows."""
    from smarl.plot import plot_runs

    result = plot_runs(
        runs, results_dir(env, group), title=title(env, group), label_keys=LABEL_KEYS.get(group, ())
    )
    runs_groups = f"{result['runs']} runs in {result['groups']} groups"
    print(f"{env}/{group}: {runs_groups} -> {result['figure']}")
    return result["rows"]


def select_best(runs: list[Any], rows: list[dict[str, Any]], label_keys: Any) -> list[Any]:
    """The runs (``smarl.plot.RunData``) in the table row group with the highest mean final
    leader return among the groups with the most finished runs (a group still missing seeds
    does not win on fewer of them), grouped as the plot grouped them (by ``label_keys`` too,
    so a group of one subgroup, e.g. a schedules sweep with only linear finished, is found)."""
    from smarl.plot import make_groups

    leaders = [r for r in rows if r["level"] == 0]
    most = max(r["runs"] for r in leaders)
    best = max((r for r in leaders if r["runs"] == most), key=lambda r: r["final_mean"])["group"]
    _, groups = make_groups(runs, label_keys)
    chosen = [run for g in groups if g.label == best for run in g.runs]
    if not chosen:
        labels = [g.label for g in groups]
        raise RuntimeError(f"no runs in the best group {best!r} (groups: {labels})")
    return chosen


def labelled(runs: list[Any], group: str) -> list[Any]:
    """Copies of ``runs`` named for ``compare/``'s legend and table by their group: "MADDPG",
    "SMARL static alpha=0.5", "SMARL log", "SMARL exact gradient" (the settings that differ
    between the groups would make a legend wider than its panel)."""
    from dataclasses import replace

    from smarl.plot import LABEL

    def name(run: Any) -> str:
        if group == "static":
            return f"SMARL static alpha={run.config.get('schedule.alpha')}"
        if group == "schedules":
            return f"SMARL {run.config.get('schedule.name')}"
        return {"maddpg": "MADDPG", "exact": "SMARL exact gradient"}.get(group, group)

    return [replace(run, config={**run.config, LABEL: name(run)}) for run in runs]


def plot_env(env: str) -> None:
    compare: list[Any] = []
    linear: list[Any] = []  # the README's headline: SMARL linear beside MADDPG
    maddpg: list[Any] = []
    for group in GROUPS:
        runs = group_runs(env, group)
        if not runs:
            continue
        if group not in ("static", "schedules"):  # one group: named as compare/ names it
            runs = labelled(runs, group)
        rows = plot(env, group, runs)
        if group in ("static", "schedules"):
            chosen = select_best(runs, rows, LABEL_KEYS[group])
            compare += labelled(chosen, group)
            if group == "schedules":
                linear = labelled(
                    [r for r in runs if r.config.get("schedule.name") == "linear"], group
                )
        else:
            compare += runs
            if group == "maddpg":
                maddpg = runs
    if compare:
        plot(env, "compare", compare)
    if linear and maddpg:
        plot(env, "headline", linear + maddpg)
    plot_headline_grid()


def plot_headline_grid() -> Path | None:
    """``results/thesis/headline/``: every env's headline (SMARL linear beside MADDPG) in one
    figure, a row per env (leaders and followers in separate panels), and one table of their
    final returns; from the envs' ``headline/curves_eval_return.csv``. None if no env has one."""
    from smarl.plot import final_rows, make_groups, plot_grid, read_curves

    order = [*FIGURES, *sorted(p.name for p in RESULTS.iterdir() if p.name not in FIGURES)]
    rows, lines = [], []
    for env in order:
        curves = RESULTS / env / "headline" / "curves_eval_return.csv"
        if not curves.is_file():
            continue
        keys, groups = make_groups(read_curves(curves, "eval/return"))
        rows.append((env, groups))
        for row in final_rows(groups, keys, "eval/return"):
            mean, std = row["final_mean"], row["final_std"]
            spread = f"{mean:.4g} ± {std:.2g}" if row["runs"] > 1 else f"{mean:.4g}"
            lines.append(f"| {env} | {row['group']} | {row['role']} | {row['runs']} | {spread} |")
    if not rows:
        return None
    out = RESULTS / "headline"
    out.mkdir(parents=True, exist_ok=True)
    figure = out / "eval_return.png"
    plot_grid(rows, "eval/return", figure, title=f"{WHAT['headline']}, per env (chapter 5)")
    header = ["Final eval/return (mean ± sample std over seeds), SMARL linear beside MADDPG", ""]
    header += ["| env | group | role | runs | final return |", "|---|---|---|---|---|"]
    (out / "final_eval_return.md").write_text("\n".join([*header, *lines]) + "\n")
    print(f"headline: {len(rows)} envs -> {figure}")
    return figure


def main(argv: list[str] | None = None) -> None:
    global RUNS, RESULTS
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p_run = sub.add_parser("run", help="run one group's sweep (or all)")
    p_run.add_argument("env")
    p_run.add_argument("group", choices=[*GROUPS, "all"])
    p_run.add_argument("overrides", nargs="*", help="Hydra overrides for every job (after --)")
    p_run.add_argument("--jobs", type=int, default=2, help="jobs at a time (default 2)")
    p_run.add_argument("--dry-run", action="store_true", help="print the jobs it would run")
    p_run.add_argument(
        "--reverse", action="store_true", help="last job first (a second process on the group)"
    )
    p_plot = sub.add_parser("plot", help="figures and tables of an env's finished groups")
    p_plot.add_argument("env")
    parser.add_argument("--runs", type=Path, default=RUNS, help="where the sweeps live")
    parser.add_argument("--results", type=Path, default=RESULTS, help="where plot writes")
    args = parser.parse_args(argv)
    RUNS, RESULTS = args.runs.resolve(), args.results.resolve()
    if args.command == "run":
        if any(o.startswith("hydra.launcher.") for o in args.overrides):
            parser.error("jobs run one Hydra job each; set how many at a time with --jobs N")
        for group in GROUPS if args.group == "all" else [args.group]:
            run_group(args.env, group, args.overrides, args.jobs, args.dry_run, args.reverse)
    else:
        plot_env(args.env)


if __name__ == "__main__":
    sys.exit(main())
