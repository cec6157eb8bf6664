"""Each benchmark's --quick mode runs and ends with a RESULT line (smoke test, not the numbers)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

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


def test_the_runner_says_which_benchmark_runs_and_how_far_it_is(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import importlib.util

    spec = importlib.util.spec_from_file_location("run_all", BENCH / "run_all.py")
    assert spec is not None and spec.loader is not None
    run_all = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(run_all)
    monkeypatch.setattr(run_all, "HEARTBEAT_S", 0.2)
    script = tmp_path / "slow_bench.py"
    script.write_text(
        '"""Measures nothing, slowly."""\nimport time\nprint("first figure")\ntime.sleep(1.0)\nprint("RESULT x=1")\n'
    )
    code, output, seconds = run_all._run(script, ["--quick"], 2, 5)
    out = capsys.readouterr().out
    assert code == 0 and output[-1].strip() == "RESULT x=1" and seconds >= 1.0
    assert out.startswith("== [2/5] slow_bench.py --quick: Measures nothing, slowly.")
    assert out.index("first figure") < out.index("slow_bench.py still running") < out.index("RESULT x=1")
