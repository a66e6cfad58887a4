"""Plot market matrices side by side: every cell's worst relative error, per structure.

    python scripts/market_matrix_plot.py results/market/exact-clip results/market/exact-affine \\
        -o results/market/exact-affine/errors.png [--labels "MLP actors" "affine actors"]

Each argument is a folder written by ``scripts/market_matrix.py`` (its ``cases.csv``). The
x axis lists the structures by firm count; each cell (price x seed) is one marker, one colour
per folder, on a log axis with the issue's 5% line (issue 14).
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

MARKERS = {"120.0": "o", "60.0": "s", "1000.0": "^"}  # the matrix's three prices


def read_cells(folder: Path) -> list[dict[str, str]]:
    path = folder / "cases.csv"
    if not path.is_file():
        raise SystemExit(f"market_matrix_plot: {folder}: no cases.csv (not a matrix folder)")
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def plot(folders: list[Path], labels: list[str], out: Path) -> None:
    matrices = [read_cells(folder) for folder in folders]
    structures = sorted(
        {row["structure"] for rows in matrices for row in rows},
        key=lambda s: (len(s.split(",")), s),
    )
    fig, ax = plt.subplots(figsize=(11, 4.5))
    width = 0.7 / len(matrices)
    for m, (rows, label) in enumerate(zip(matrices, labels, strict=True)):
        colour = f"C{m}"
        for row in rows:
            x = structures.index(row["structure"]) - 0.35 + (m + 0.5) * width
            x += (int(row["seed"]) - 1) * width / 4  # seeds side by side within a folder
            marker = MARKERS.get(row["demand"], "x")
            ax.scatter(x, 100 * float(row["worst_rel_err"]), color=colour, marker=marker, s=18)
        ax.scatter([], [], color=colour, marker="o", label=f"{label} ({len(rows)} cells)")
    for demand, marker in MARKERS.items():
        ax.scatter([], [], color="grey", marker=marker, label=f"A = {float(demand):g}")
    ax.axhline(5.0, color="red", linewidth=1, linestyle="--", label="5%")
    ax.set_yscale("log")
    ax.set_xticks(range(len(structures)), [f"[{s}]" for s in structures], rotation=45, ha="right")
    ax.set_ylabel("worst relative error over the firms (%)")
    ax.set_title("SMARL (exact gradient) on the market against the closed form")
    ax.legend(fontsize=8, loc="upper left", ncol=2)
    ax.grid(axis="y", which="both", alpha=0.3)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folders", nargs="+", type=Path)
    parser.add_argument("-o", "--out", type=Path, required=True)
    parser.add_argument("--labels", nargs="+", help="one per folder; default: the folder names")
    args = parser.parse_args()
    labels = args.labels or [folder.name for folder in args.folders]
    if len(labels) != len(args.folders):
        parser.error(f"{len(args.folders)} folders but {len(labels)} labels")
    plot(args.folders, labels, args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
