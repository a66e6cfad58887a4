"""Compare two market matrices cell by cell (issue 35: implicit against the policy path).

    python scripts/market_compare.py results/market/implicit-vs-policy/policy \\
        results/market/implicit-vs-policy/newton [--within 0.05]

Reads each folder's ``cases.csv`` (written by ``scripts/market_matrix.py``) and, over the cells
(structure, prices, seed) both hold, prints a markdown table per seed and over all seeds: the
cells, how many each gets within ``--within`` of the closed form, how many each is strictly
better on, and the mean and worst of the worst relative error. Cells only one side holds are
counted, not compared.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from market_matrix import case_key, read_rows  # noqa: E402


def errors(folder: Path) -> dict[tuple[str, str, str, str], float]:
    """``case key -> worst relative error`` of ``folder/cases.csv``."""
    return {case_key(row): float(row["worst_rel_err"]) for row in read_rows(folder / "cases.csv")}


def summary_rows(
    a: dict[tuple[str, ...], float], b: dict[tuple[str, ...], float], within: float
) -> list[list[str]]:
    """One row per seed and one over all seeds, for the cells both sides hold."""
    shared = sorted(set(a) & set(b))
    seeds = sorted({key[3] for key in shared}, key=int)
    rows = []
    for label, keys in [(f"seed {s}", [k for k in shared if k[3] == s]) for s in seeds] + [
        ("all", shared)
    ]:
        if not keys:
            continue
        ea, eb = [a[k] for k in keys], [b[k] for k in keys]
        a_better = sum(a[k] < b[k] for k in keys)
        b_better = sum(b[k] < a[k] for k in keys)
        rows.append(
            [
                label,
                str(len(keys)),
                f"{sum(e <= within for e in ea)} / {sum(e <= within for e in eb)}",
                f"{a_better} / {b_better}",
                f"{100 * sum(ea) / len(ea):.2f}% / {100 * sum(eb) / len(eb):.2f}%",
                f"{100 * max(ea):.2f}% / {100 * max(eb):.2f}%",
            ]
        )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("a", type=Path)
    parser.add_argument("b", type=Path)
    parser.add_argument("--within", type=float, default=0.05, help="a cell's tolerance")
    args = parser.parse_args()
    for folder in (args.a, args.b):
        if not (folder / "cases.csv").is_file():
            parser.error(f"{folder}/cases.csv does not exist")
    a, b = errors(args.a), errors(args.b)
    pct = f"{100 * args.within:g}%"
    print(f"A = {args.a}, B = {args.b}; values are A / B\n")
    print(f"| cells | both | within {pct} | better | mean error | worst error |")
    print("|---|---|---|---|---|---|")
    for row in summary_rows(a, b, args.within):
        print("| " + " | ".join(row) + " |")
    only = len(set(a) - set(b)), len(set(b) - set(a))
    if any(only):
        print(f"\nonly in A: {only[0]} cells; only in B: {only[1]} cells")


if __name__ == "__main__":
    main()
