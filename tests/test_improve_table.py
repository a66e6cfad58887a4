"""scripts/improve_table.py: the ladder's cells from a smarl-improve rounds.csv."""

from __future__ import annotations

import csv
import importlib.util
from pathlib import Path

SPEC = importlib.util.spec_from_file_location(
    "improve_table", Path(__file__).parents[1] / "scripts" / "improve_table.py"
)
improve_table = importlib.util.module_from_spec(SPEC)
SPEC.loader.exec_module(improve_table)


def write_rounds(folder: Path, rows: list[dict]) -> None:
    folder.mkdir()
    with (folder / "rounds.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(dict.fromkeys(k for r in rows for k in r)))
        writer.writeheader()
        writer.writerows(rows)


def row(step: int, rnd: str, leader: float, **extra) -> dict:
    return {
        "step": step,
        "round": rnd,
        "return_leader": leader,
        "return_follower_1": 2 * leader,
        "crash_rate": 0.01 * abs(leader),
        "mean_forward_speed": 5.0,
        **extra,
    }


def test_cells_of_a_two_step_run_with_a_test_row(tmp_path) -> None:
    rows = [row(0, "-1", -180.0), row(1, "0", -150.0), row(1, "1", -140.0)]
    rows += [row(2, str(r), -100.0 - r) for r in range(8)]  # last six fits: -102 .. -107
    rows.append(row(2, "test", -90.0, selected_round=3))
    write_rounds(tmp_path / "run", rows)
    cells = improve_table.summarise(tmp_path / "run")
    assert cells["base"] == "-180.0 / -360.0"
    assert cells["steps"] == "-140.0 / -280.0; -107.0 / -214.0"
    assert cells["last 6 fits"] == "-104.5 / -209.0"
    assert cells["best, test seeds (round)"] == "-90.0 / -180.0 (3)"
    assert cells["crash, m/s"] == "0.900, 5.0"  # the kept (test) learner's


def test_a_run_without_a_test_row_reports_its_last_fit(tmp_path) -> None:
    write_rounds(tmp_path / "run", [row(0, "-1", -180.0), row(1, "0", -120.0)])
    cells = improve_table.summarise(tmp_path / "run")
    assert cells["best, test seeds (round)"] == ""
    assert cells["crash, m/s"] == "1.200, 5.0"
