"""How much a market structure magnifies its learners' errors (issue 14), in closed form.

    python scripts/market_conditioning.py [--structures 0,1 0,1,2,2,2 ...] [--results DIR ...]

SMARL's learned followers are never exact: their responses to their leaders are a few percent
too steep or too shallow, and their quantities a little off their best response
(docs/market-hierarchies.md sections 10-12). This script asks what such errors cost *after*
every firm has optimised against the others' learned policies, with no learning noise left:

* Each level ``h`` (``m_h`` symmetric firms) plays a linear policy of the total quantity ``Q_h``
  of the levels above it, ``q_h(Q) = c_h + s_h Q``. The closed form's slope is ``-1 / (m_h + 1)``
  (SPEC 5.1: the sub-game below a firm is Cournot on the residual demand, whoever its leaders
  are). The learned slope is ``s_h = -(1 + eps_h) / (m_h + 1)``.
* Every level best-responds, at the quantities actually played, to the learned policies below
  it (its own profit, the true demand) and plays ``(1 + delta_h)`` times that best response; its
  policy passes through that point with its learned slope. The fixed point of "all levels
  do so at once" is solved by iteration (it is linear in the intercepts ``c_h``).

The output per structure: the worst firm's relative error per unit of slope error on every
follower level (``kappa_slope``: with every ``eps_h`` of the worst sign), and per unit of level
error (``kappa_level``), by central finite differences; ``5% / kappa_slope`` is the slope
accuracy the followers need for the issue's 5% target. With ``--results`` folders of
``scripts/market_matrix.py`` the measured worst errors (min / max over the cells there) are put
beside them, with the rank correlation of ``kappa_slope`` and the worst cell per structure.
"""

from __future__ import annotations

import argparse
import csv
from collections.abc import Sequence
from pathlib import Path

import torch

DEFAULT_STRUCTURES = [
    "0,1",
    "0,1,1",
    "0,0,1",
    "0,1,2",
    "0,1,1,1",
    "0,0,1,1",
    "0,1,1,2",
    "0,1,2,2",
    "0,1,2,3",
    "0,1,1,1,1",
    "0,0,0,1",
    "0,0,1,2",
    "0,0,0,1,1",
    "0,0,1,1,1",
    "0,1,1,2,2",
    "0,1,2,2,2",
]


def level_sizes(levels: Sequence[int]) -> list[int]:
    """Firms per level, top level first."""
    return [sum(1 for lv in levels if lv == level) for level in sorted(set(levels))]


def learned_equilibrium(
    sizes: Sequence[int],
    slope_err: Sequence[float],
    level_err: Sequence[float],
    iterations: int = 2000,
) -> torch.Tensor:
    """Per-firm quantity of each level (residual demand ``A - c`` = 1) at the fixed point where
    every level plays ``(1 + level_err[h])`` x its best response to the learned linear policies
    below it, those policies having slopes ``-(1 + slope_err[h]) / (m_h + 1)``."""
    m = torch.tensor(sizes, dtype=torch.float64)
    n_levels = len(sizes)
    slope = -(1.0 + torch.tensor(slope_err, dtype=torch.float64)) / (m + 1.0)
    gain = 1.0 + torch.tensor(level_err, dtype=torch.float64)
    intercept = torch.zeros(n_levels, dtype=torch.float64)
    q = torch.zeros(n_levels, dtype=torch.float64)
    for _ in range(iterations):
        # Bottom-up: the believed total response of the levels at and below l to the total X
        # above l, T_l(X) = t_l - b_l X, from the learned policies (T = 0 below the bottom).
        t = torch.zeros(n_levels + 1, dtype=torch.float64)
        b = torch.zeros(n_levels + 1, dtype=torch.float64)
        for lv in reversed(range(n_levels)):
            t[lv] = m[lv] * intercept[lv] * (1.0 - b[lv + 1]) + t[lv + 1]
            b[lv] = b[lv + 1] - m[lv] * slope[lv] * (1.0 - b[lv + 1])
        # Top-down: each level's best response at the total above it. Its price is
        # 1 - (1 - b) (Q + S) - t with S its own level's total; the symmetric Cournot optimum
        # of m firms is q = (1 - t - (1 - b) Q) / ((1 - b) (m + 1)).
        above = torch.tensor(0.0, dtype=torch.float64)
        new_q = torch.empty_like(q)
        for lv in range(n_levels):
            t_below, b_below = t[lv + 1], b[lv + 1]
            best = (1.0 - t_below - (1.0 - b_below) * above) / ((1.0 - b_below) * (m[lv] + 1.0))
            new_q[lv] = gain[lv] * best
            intercept[lv] = new_q[lv] - slope[lv] * above  # the policy passes through it
            above = above + m[lv] * new_q[lv]
        if torch.allclose(new_q, q, rtol=0.0, atol=1e-14):
            return new_q
        q = new_q
    raise RuntimeError(f"no fixed point for levels of sizes {list(sizes)}: {q.tolist()}")


def exact_quantities(sizes: Sequence[int]) -> torch.Tensor:
    """The closed form per level (SPEC 5.1), residual demand 1."""
    residual, out = 1.0, []
    for m in sizes:
        residual /= m + 1
        out.append(residual)
    return torch.tensor(out, dtype=torch.float64)


def sensitivities(sizes: Sequence[int], step: float = 1e-5) -> dict[str, float]:
    """``kappa_slope``, ``kappa_level``: d(worst relative error) per unit error, worst signs."""
    exact = exact_quantities(sizes)
    n_levels = len(sizes)
    zeros = [0.0] * n_levels

    def rel(slope_err: list[float], level_err: list[float]) -> torch.Tensor:
        return learned_equilibrium(sizes, slope_err, level_err) / exact - 1.0

    def kappa(of_slope: bool, levels: range) -> float:
        """Central differences, one error at a time; the worst firm's sum of |derivatives|."""

        def errors(e: list[float]) -> tuple[list[float], list[float]]:
            return (e, zeros) if of_slope else (zeros, e)

        columns = []
        for lv in levels:
            plus, minus = list(zeros), list(zeros)
            plus[lv], minus[lv] = step, -step
            columns.append((rel(*errors(plus)) - rel(*errors(minus))) / (2 * step))
        return float(torch.stack(columns, dim=1).abs().sum(dim=1).max())

    return {
        # the top level has no leader, so no response slope
        "kappa_slope": kappa(True, range(1, n_levels)),
        "kappa_level": kappa(False, range(n_levels)),
    }


def measured(results: Sequence[Path]) -> dict[str, list[float]]:
    """Worst relative errors per structure from market_matrix folders' cases.csv."""
    found: dict[str, list[float]] = {}
    for folder in results:
        with open(folder / "cases.csv", newline="") as f:
            for row in csv.DictReader(f):
                found.setdefault(row["structure"], []).append(float(row["worst_rel_err"]))
    return found


def rank_correlation(x: Sequence[float], y: Sequence[float]) -> float:
    """Spearman's rank correlation: Pearson's on the ranks, tied values sharing their mean rank."""

    def ranks(values: Sequence[float]) -> torch.Tensor:
        v = torch.tensor(values, dtype=torch.float64)
        below = (v[None, :] < v[:, None]).sum(dim=1)
        equal = (v[None, :] == v[:, None]).sum(dim=1)
        return below + (equal - 1) / 2

    rx, ry = (r - r.mean() for r in (ranks(x), ranks(y)))
    return float((rx * ry).sum() / (rx.norm() * ry.norm()))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--structures", nargs="*", default=DEFAULT_STRUCTURES)
    parser.add_argument("--results", nargs="*", type=Path, default=[])
    args = parser.parse_args()
    errors = measured(args.results)
    print(
        "| structure | firms per level | kappa_slope | kappa_level "
        "| slope accuracy for 5% | measured worst error (min-max, cells) |"
    )
    print("|---|---|---|---|---|---|")
    pairs = []
    for structure in args.structures:
        sizes = level_sizes([int(x) for x in structure.split(",")])
        k = sensitivities(sizes)
        seen = errors.get(structure)
        if seen:
            pairs.append((k["kappa_slope"], max(seen)))
        cells = f"{100 * min(seen):.1f}-{100 * max(seen):.1f}% ({len(seen)})" if seen else "-"
        print(
            f"| [{structure}] | {sizes} | {k['kappa_slope']:.2f} | {k['kappa_level']:.2f} "
            f"| {100 * 0.05 / k['kappa_slope']:.2f}% | {cells} |"
        )
    if len(pairs) > 2:
        rho = rank_correlation(*zip(*pairs, strict=True))
        print(
            f"\nSpearman rank correlation, kappa_slope vs worst error, {len(pairs)} structures: "
            f"{rho:.2f}"
        )


if __name__ == "__main__":
    main()
