"""scripts/market_matrix.py: processes sharing one output folder claim their cases."""

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

_spec = importlib.util.spec_from_file_location(
    "market_matrix", Path(__file__).parents[1] / "scripts" / "market_matrix.py"
)
matrix = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(matrix)

KEY = ("0,1,2", "120.0", "12.0", "0")


def test_a_live_claim_is_respected_and_a_stale_one_taken_over(tmp_path: Path) -> None:
    claims = tmp_path / "claims"
    mine = matrix.claim(claims, KEY)
    assert mine is not None and mine.read_text() == str(os.getpid())
    assert matrix.claim(claims, KEY) is None  # held by a live process (this one)
    gone = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"],
        capture_output=True,
        text=True,
        check=True,
    )
    mine.write_text(gone.stdout.strip())  # the claimant has exited
    taken = matrix.claim(claims, KEY)
    assert taken == mine and taken.read_text() == str(os.getpid())
    assert matrix.claim(claims, ("0,1", "60.0", "20.0", "1")) is not None  # another case


def test_old_cases_gain_the_new_fields_and_the_target_table(tmp_path: Path) -> None:
    old = matrix.FIELDS[: matrix.FIELDS.index("worst_rel_err_target")]
    path = tmp_path / "cases.csv"
    path.write_text(",".join(old) + "\n" + '"0,1",120.0,12.0,0,40000,0.01,"[1]","[1]",1.0,x\n')
    matrix.upgrade_header(path)
    (row,) = matrix.read_rows(path)
    assert path.read_text().splitlines()[0] == ",".join(matrix.FIELDS)
    assert row["worst_rel_err"] == "0.01" and row["worst_rel_err_target"] == ""
    table = tmp_path / "table.md"
    matrix.write_table([row], table, "t")
    assert "target policies" not in table.read_text()
    matrix.write_table([{**row, "worst_rel_err_target": "0.07"}], table, "t")
    assert "## The target policies" in table.read_text() and "**7.0%**" in table.read_text()


def test_the_table_orders_structures_by_firms_and_gives_each_its_worst_cell() -> None:
    def row(structure: str, seed: int, err: float) -> dict[str, str]:
        return {"structure": structure, "demand": "60.0", "cost": "20.0", "seed": str(seed),
                "worst_rel_err": str(err)}  # fmt: skip

    rows = [row("0,1,2", 0, 0.01), row("0,1", 0, 0.002), row("0,1", 1, 0.06), row("0,1,2", 1, 0.03)]
    lines = matrix.markdown_table(rows, "worst_rel_err", [(60.0, 20.0, 0), (60.0, 20.0, 1)])
    assert lines[0] == "| structure | firms | 60, 20: s0 | 60, 20: s1 | worst |"
    assert lines[2] == "| [0,1] | 2 | 0.2% | **6.0%** | **6.0%** |"
    assert lines[3] == "| [0,1,2] | 3 | 1.0% | 3.0% | 3.0% |"
    assert lines[-1] == "3 of 4 cells within 5%."


def test_target_policy_quantities_read_the_final_checkpoint(compose, tmp_path: Path) -> None:
    from smarl.runner import train

    base = ["+experiment=stackelberg_exact", "env.levels=[0,1]", "progress=false"]
    base += ["total_steps=1024", "warmup_steps=256", "eval_interval=0"]
    # tau = 1: the target policies are the online ones, whose quantities the evaluation reports
    summary = train(compose([*base, "algo.tau=1.0"]), tmp_path / "copy")
    online = summary["eval"]["info"]["quantities"]
    assert matrix.target_policy_quantities(tmp_path / "copy") == online
    summary = train(compose([*base, "algo.tau=0.01"]), tmp_path / "averaged")
    averaged = matrix.target_policy_quantities(tmp_path / "averaged")
    assert averaged != summary["eval"]["info"]["quantities"]


def test_the_machine_is_recorded_with_the_kernels_that_set_the_floats() -> None:
    import torch

    where = matrix.machine()
    assert where.startswith(f"torch {torch.__version__} {torch.backends.cpu.get_cpu_capability()}")
    assert f"{os.cpu_count()} cores, load " in where


def test_the_plot_draws_every_folder_and_refuses_a_folder_without_cases(tmp_path: Path) -> None:
    script = Path(__file__).parents[1] / "scripts" / "market_matrix_plot.py"
    header = ",".join(matrix.FIELDS)
    for name, err in (("a", "0.01"), ("b", "0.002")):
        (tmp_path / name).mkdir()
        (tmp_path / name / "cases.csv").write_text(
            header + f'\n"0,1,2",120.0,12.0,0,25000,{err},"[1]","[1]",1.0,x,,,m\n'
        )
    out = tmp_path / "errors.png"
    args = [sys.executable, str(script), str(tmp_path / "a"), str(tmp_path / "b"), "-o", str(out)]
    subprocess.run(args, check=True, capture_output=True)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    bad = subprocess.run(
        [sys.executable, str(script), str(tmp_path), "-o", str(out)], capture_output=True, text=True
    )
    assert bad.returncode != 0 and "no cases.csv (not a matrix folder)" in bad.stderr
    labels = subprocess.run([*args, "--labels", "one"], capture_output=True, text=True)
    assert labels.returncode == 2 and "2 folders but 1 labels" in labels.stderr


def test_compare_counts_per_seed_and_over_all_on_the_shared_cells() -> None:
    spec = importlib.util.spec_from_file_location(
        "market_compare", Path(__file__).parents[1] / "scripts" / "market_compare.py"
    )
    compare = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(compare)
    a = {
        ("0,1", "120.0", "12.0", "0"): 0.02,
        ("0,1,1", "120.0", "12.0", "0"): 0.08,
        ("0,1", "120.0", "12.0", "1"): 0.04,
        ("0,1,2", "120.0", "12.0", "1"): 0.5,
    }
    b = {
        ("0,1", "120.0", "12.0", "0"): 0.03,
        ("0,1,1", "120.0", "12.0", "0"): 0.01,
        ("0,1", "120.0", "12.0", "1"): 0.06,
    }
    seed0, seed1, total = compare.summary_rows(a, b, within=0.05)
    assert seed0 == ["seed 0", "2", "1 / 2", "1 / 1", "5.00% / 2.00%", "8.00% / 3.00%"]
    assert seed1 == ["seed 1", "1", "1 / 0", "1 / 0", "4.00% / 6.00%", "4.00% / 6.00%"]
    assert total[:4] == ["all", "3", "2 / 2", "2 / 1"]  # ("0,1,2", seed 1) is in A only
