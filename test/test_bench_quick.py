"""Each benchmark's --quick mode runs and ends with a RESULT line (smoke test, not the numbers)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parent.parent / "bench"
SCRIPTS = sorted(p.name for p in BENCH.glob("*.py") if p.name != "run_all.py" and not p.name.startswith("_"))


@pytest.mark.parametrize("script", SCRIPTS)
def test_quick_mode_prints_a_result_line(script: str, subprocess_env: dict[str, str]) -> None:
    proc = subprocess.run(
        [sys.executable, str(BENCH / script), "--quick"],
        capture_output=True, text=True, env=subprocess_env, timeout=600, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    last = [ln for ln in proc.stdout.splitlines() if ln.strip()][-1]
    assert last.startswith("RESULT ") and "=" in last, last
    for pair in last.split()[1:]:
        key, _, value = pair.partition("=")
        assert key and value, pair
