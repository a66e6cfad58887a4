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
