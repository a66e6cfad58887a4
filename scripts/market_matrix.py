"""Run market cases one after another and tabulate the worst relative error (issue 14).

    python scripts/market_matrix.py results/market/exact-affine \\
        --structures 0,1 0,1,1 --prices 120,12 60,20 --seeds 0 [--extra algo.x=y ...]

Each case is ``+experiment=stackelberg_exact env.levels=[...] env.demand=A env.cost=c seed=S``
plus ``--extra`` (e.g. ``algo.follower_scale=alpha_over_m algo.follower_norm=unit`` for the
thesis's settings), trained in this process, one at a time. After every case the row is
appended to ``<out>/cases.csv`` (cases already there are skipped, so an interrupted matrix
continues) and ``<out>/table.md`` is rewritten. Several processes may share one ``<out>``, with
the same or overlapping case lists: a process claims a case in ``<out>/claims/`` before it runs
it (a claim whose process is gone is taken over), and rereads ``cases.csv`` before each case.
The table holds the worst relative error ``max_k |q_k - q*_k| / q*_k`` over the firms, per
structure (columns: price x seed). Without ``--structures`` only the table is rewritten from
``cases.csv``.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

FIELDS = [
    "structure",
    "demand",
    "cost",
    "seed",
    "total_steps",
    "worst_rel_err",
    "quantities",
    "stackelberg",
    "wall_s",
    "overrides",
    # the same, of the target (Polyak-averaged) policies' greedy joint action at the end
    "worst_rel_err_target",
    "quantities_target",
    # where it ran: floats differ between CPU kernels (AVX2 / AVX-512), so a seed fixes a run
    # on one kind of machine only; and the load, which the wall time depends on
    "machine",
]


def machine() -> str:
    """``torch <version> <cpu capability>, <cores> cores, load <1-min load average>``."""
    import torch

    return (
        f"torch {torch.__version__} {torch.backends.cpu.get_cpu_capability()}, "
        f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}"
    )


def case_key(row: dict[str, str]) -> tuple[str, str, str, str]:
    return (row["structure"], str(float(row["demand"])), str(float(row["cost"])), str(row["seed"]))


def claim(claims: Path, key: tuple[str, ...]) -> Path | None:
    """Claim a case for this process: the claim file's path, or None where a live process
    holds it. A claim holds the claimant's pid; one whose process is gone is taken over."""
    claims.mkdir(parents=True, exist_ok=True)
    path = claims / ("_".join(key).replace(",", "-") + ".claim")
    for _ in range(2):
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            try:
                os.kill(int(path.read_text() or 0), 0)
                return None  # its process is alive
            except (ProcessLookupError, ValueError, FileNotFoundError):
                path.unlink(missing_ok=True)  # stale: take it over
                continue
        with os.fdopen(fd, "w") as f:
            f.write(str(os.getpid()))
        return path
    return None


def worst_relative_error(quantities: list[float], target: list[float]) -> float:
    return max(abs(q - t) / t for q, t in zip(quantities, target, strict=True))


def read_rows(path: Path) -> list[dict[str, str]]:
    if not path.exists():
        return []
    with path.open() as f:
        return list(csv.DictReader(f))


def upgrade_header(path: Path) -> None:
    """Rewrite ``cases.csv`` with every field of :data:`FIELDS` (empty where a row written
    before a field existed has none), so that rows of this version can be appended to it."""
    if not path.exists():
        return
    with path.open() as f:
        header = next(csv.reader(f), [])
    if header == FIELDS:
        return
    rows = read_rows(path)
    tmp = path.with_suffix(".tmp")
    with tmp.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=FIELDS, restval="")
        writer.writeheader()
        writer.writerows(rows)
    tmp.replace(path)


def target_policy_quantities(run_dir: Path) -> list[float]:
    """The greedy quantities of the target policies in the run's final checkpoint: the Polyak
    average of the policy over its last ~1/tau updates, where the online policy (the
    evaluation's) carries the last updates' tracking noise."""
    import torch

    from smarl.checkpoint import typed_config
    from smarl.evaluate import find_checkpoint
    from smarl.runner import make_algo, make_env

    _, state = find_checkpoint(run_dir)  # the newest that verifies
    cfg = typed_config(state["config"])
    env = make_env(cfg, 1)
    algo = make_algo(cfg, env)
    algo.load_state_dict(state["algo"])
    obs = algo.normalise_obs(env.reset())
    with torch.no_grad():
        actions = algo.hierarchy.cascade(lambda j, x: algo.target_actors[j](x), obs)
    return [round(float(q), 4) for q in env.quantities(actions)[0]]


def markdown_table(
    rows: list[dict[str, str]], field: str, columns: list[tuple[float, float, int]]
) -> list[str]:
    """One line per structure (fewest firms first), one column per (demand, cost, seed) and
    the worst of them, ``field`` as a percentage."""
    cells: dict[str, dict[tuple[float, float, int], float]] = {}
    for r in rows:
        if r.get(field):
            key = (float(r["demand"]), float(r["cost"]), int(r["seed"]))
            cells.setdefault(r["structure"], {})[key] = float(r[field])
    lines = [
        "| structure | firms | "
        + " | ".join(f"{a:g}, {c:g}: s{s}" for a, c, s in columns)
        + " | worst |",
        "|---|---|" + "---|" * (len(columns) + 1),
    ]

    def percent(err: float | None) -> str:
        return "-" if err is None else (f"**{err:.1%}**" if err > 0.05 else f"{err:.1%}")

    # by the number of firms, then by levels: the single leaders before the deeper trees
    for firms, structure in sorted((len(s.split(",")), s) for s in cells):
        by_case = cells[structure]
        values = [percent(by_case.get(column)) for column in columns]
        worst = percent(max(by_case.values()))
        lines.append(f"| [{structure}] | {firms} | " + " | ".join(values) + f" | {worst} |")
    within = [float(r[field]) <= 0.05 for r in rows if r.get(field)]
    return [*lines, "", f"{sum(within)} of {len(within)} cells within 5%."]


def write_table(rows: list[dict[str, str]], path: Path, title: str) -> None:
    """Markdown: one line per structure, one column per price x seed (prices in the order they
    were first run, seeds ascending), worst relative error; the README's layout. A second
    table holds the target policies' error where the rows have it."""
    prices = list(dict.fromkeys((float(r["demand"]), float(r["cost"])) for r in rows))
    seeds = sorted({int(r["seed"]) for r in rows})
    columns = [(a, c, s) for a, c in prices for s in seeds]
    lines = [
        f"# {title}",
        "",
        "Worst relative error over the firms, `max_k |q_k - q*_k| / q*_k`, of the greedy "
        "quantities against the closed form (SPEC 5.1). Bold: above 5%. `-`: not run.",
        "",
        *markdown_table(rows, "worst_rel_err", columns),
    ]
    if any(r.get("worst_rel_err_target") for r in rows):
        lines += [
            "",
            "## The target policies",
            "",
            "The same error of the target (Polyak-averaged, `algo.tau`) policies' greedy joint "
            "action in the final checkpoint, for the cases run since it is recorded.",
            "",
            *markdown_table(rows, "worst_rel_err_target", columns),
        ]
    path.write_text("\n".join(lines) + "\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--structures", nargs="*", default=[], help="e.g. 0,1 0,1,1")
    parser.add_argument("--prices", nargs="+", default=["120,12"], help="A,c pairs")
    parser.add_argument("--seeds", nargs="+", type=int, default=[0])
    parser.add_argument("--extra", nargs="*", default=[], help="more Hydra overrides")
    parser.add_argument("--title", help="default: the experiment and the --extra overrides")
    args = parser.parse_args()
    if args.title is None:  # the table says what it measured, whoever reruns it
        args.title = " ".join(["SMARL on the market: +experiment=stackelberg_exact", *args.extra])

    from smarl.cli import compose
    from smarl.runner import train

    args.out.mkdir(parents=True, exist_ok=True)
    csv_path = args.out / "cases.csv"
    rows = read_rows(csv_path)
    if not args.structures:  # no cases: rewrite the table from cases.csv
        write_table(rows, args.out / "table.md", args.title)
        sys.exit(0)
    for seed in args.seeds:  # seed-major: a full pass over the cases before the next seed
        for price in args.prices:
            demand, cost = (float(x) for x in price.split(","))
            for structure in args.structures:
                row = {"structure": structure, "demand": demand, "cost": cost, "seed": seed}
                key = case_key({k: str(v) for k, v in row.items()})
                if key in {case_key(r) for r in read_rows(csv_path)}:
                    continue  # done, here or by another process
                claimed = claim(args.out / "claims", key)
                if claimed is None:
                    continue  # another process is running it
                overrides = [
                    "+experiment=stackelberg_exact",
                    f"env.levels=[{structure}]",
                    f"env.demand={demand}",
                    f"env.cost={cost}",
                    f"seed={seed}",
                    "progress=false",
                    "eval_interval=0",
                    *args.extra,
                ]
                cfg = compose(overrides)
                run_dir = Path(tempfile.mkdtemp(prefix="market_matrix_"))
                where = machine()  # the load before this run adds to it
                start = time.perf_counter()
                try:
                    summary = train(cfg, run_dir)
                    target_quantities = target_policy_quantities(run_dir)
                finally:
                    shutil.rmtree(run_dir, ignore_errors=True)
                info = summary["eval"]["info"]
                row.update(
                    total_steps=summary["env_steps"],
                    worst_rel_err=round(
                        worst_relative_error(info["quantities"], info["stackelberg"]), 5
                    ),
                    quantities=json.dumps(info["quantities"]),
                    stackelberg=json.dumps(info["stackelberg"]),
                    wall_s=round(time.perf_counter() - start, 1),
                    overrides=" ".join(overrides),
                    worst_rel_err_target=round(
                        worst_relative_error(target_quantities, info["stackelberg"]), 5
                    ),
                    quantities_target=json.dumps(target_quantities),
                    machine=where,
                )
                upgrade_header(csv_path)
                new = not csv_path.exists()
                with csv_path.open("a", newline="") as f:
                    writer = csv.DictWriter(f, fieldnames=FIELDS)
                    if new:
                        writer.writeheader()
                    writer.writerow(row)
                claimed.unlink(missing_ok=True)
                rows = read_rows(csv_path)  # other processes may append to the same file
                write_table(rows, args.out / "table.md", args.title)
                print(
                    f"[{structure}] A={demand:g} c={cost:g} seed={seed}: worst rel err "
                    f"{row['worst_rel_err']:.2%} ({row['wall_s']} s) {info['quantities']}",
                    flush=True,
                )
    sys.exit(0)


if __name__ == "__main__":
    main()
