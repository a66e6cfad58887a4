"""How much a group's evaluation curves move between consecutive evaluations (issue 34, the
thesis's "sudden rises of alpha destabilise the hard scenario", Fig. 5.8).

    python scripts/trials/curve_volatility.py results/thesis/highway_hard/schedules [--role leader]

Per group (the ``schedule=`` of the run name), over its runs: the mean |change| between
consecutive evaluations, the largest single change, and the worst evaluation.
"""

from __future__ import annotations

import argparse
import csv
import re
import statistics
from collections import defaultdict
from pathlib import Path

parser = argparse.ArgumentParser()
parser.add_argument("group", type=Path)
parser.add_argument("--role", default="leader")
parser.add_argument("--key", default="schedule", help="the override that names a group")
args = parser.parse_args()
curves: dict[str, list[tuple[int, float]]] = defaultdict(list)
with open(args.group / "curves_eval_return.csv") as f:
    for row in csv.DictReader(f):
        if row["role"] == args.role:
            curves[row["run"]].append((int(row["step"]), float(row["value"])))
groups: dict[str, list[tuple[float, float, float]]] = defaultdict(list)
for run, points in curves.items():
    values = [v for _, v in sorted(points)]
    changes = [abs(b - a) for a, b in zip(values, values[1:], strict=False)]
    name = re.search(rf"{re.escape(args.key)}=([^,]+)", run).group(1)
    groups[name].append((statistics.mean(changes), max(changes), min(values)))
print(f"| {args.key} | mean abs change | largest change | worst evaluation | runs |")
print("|---|---|---|---|---|")
for name, stats in groups.items():
    mean = statistics.mean(s[0] for s in stats)
    largest, worst = max(s[1] for s in stats), min(s[2] for s in stats)
    print(f"| {name} | {mean:.1f} | {largest:.1f} | {worst:.1f} | {len(stats)} |")
