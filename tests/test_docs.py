"""The docs' generated tables match the raw runs they are computed from."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_time_to_result_tables_match_their_raw_runs() -> None:
    result = subprocess.run(
        [sys.executable, "scripts/time_to_result.py", "--check"], cwd=ROOT, capture_output=True, text=True
    )
    assert result.returncode == 0, result.stderr
