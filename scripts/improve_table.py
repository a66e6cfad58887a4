"""Tabulate smarl-improve runs from their rounds.csv (issue 33's ladder, from committed files).

    python scripts/improve_table.py results/highway/improve/easy_*_recipe \
        results/highway/improve/easy_maddpg_s2_step2_recipe

One row per folder: the base (the run's greedy actors), each step's last fit, the mean of the
last step's final six fits (consecutive fits differ by up to 19 on highway_easy), and, where
the step kept its best-validated fit (``select=best``), that fit's evaluation on the test seeds
and its round. Returns are the leader's / the follower's (mean over the fit's evaluation
episodes); crash rate and m/s are the kept learner's (test row, else last fit).
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path


def summarise(folder: Path) -> dict[str, str]:
    """The table's cells for one smarl-improve folder (its ``rounds.csv``)."""
    rows = list(csv.DictReader((folder / "rounds.csv").open()))
    returns = [key for key in rows[0] if key.startswith("return_")]

    def pair(row: dict[str, str]) -> str:
        return " / ".join(f"{float(row[key]):.1f}" for key in returns)

    fits = [r for r in rows if r["round"] not in ("-1", "test")]
    steps = sorted({int(r["step"]) for r in fits})
    last_step = [r for r in fits if int(r["step"]) == steps[-1]]
    tail = last_step[-6:]
    tail_mean = " / ".join(f"{sum(float(r[key]) for r in tail) / len(tail):.1f}" for key in returns)
    test = [r for r in rows if r["round"] == "test" and int(r["step"]) == steps[-1]]
    kept = test[-1] if test else last_step[-1]
    return {
        "folder": folder.name,
        "base": pair(rows[0]) if rows[0]["round"] == "-1" else "",
        "steps": "; ".join(pair([r for r in fits if int(r["step"]) == s][-1]) for s in steps),
        f"last {len(tail)} fits": tail_mean,
        "best, test seeds (round)": f"{pair(test[-1])} ({test[-1]['selected_round']})"
        if test
        else "",
        "crash, m/s": f"{float(kept['crash_rate']):.3f}, {float(kept['mean_forward_speed']):.1f}",
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+", type=Path, help="folders holding rounds.csv")
    args = parser.parse_args()
    table = [summarise(folder) for folder in args.folders if (folder / "rounds.csv").is_file()]
    if not table:
        raise SystemExit("improve_table.py: no rounds.csv in the folders given")
    columns = list(table[0])
    print("| " + " | ".join(columns) + " |")
    print("|" + "---|" * len(columns))
    for row in table:
        print("| " + " | ".join(row[c] for c in columns) + " |")


if __name__ == "__main__":
    main()
