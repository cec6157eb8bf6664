"""An interrupted sweep resumes with the same command and ends equal to an uninterrupted one.

Real signals to a real `piston-vib sweep` process mid-run: SIGINT to its whole process group
(what Ctrl-C in a terminal does), SIGTERM to it alone, and SIGKILL of one of its worker processes.
"""

from __future__ import annotations

import os
import signal
from pathlib import Path

import pytest
from sweep_util import (
    SLOW_SPEC,
    SLOW_TOTAL,
    comparable,
    data_rows,
    environ,
    gone,
    pool_workers,
    run_sweep,
    start_sweep,
    stop,
    wait_for,
    write_spec,
)

pytestmark = pytest.mark.slow

ARGS = ("--workers", "2", "--batch", "1", "--no-plots")
INTERRUPTED_ARGS = ("--workers", "1", "--batch", "1", "--no-plots")  # slower: time to interrupt it mid-run
SPEC, TOTAL = SLOW_SPEC, SLOW_TOTAL
Reference = tuple[list[str], list[list[str]]]


def _interrupt(tmp_path: Path, env: dict[str, str], sig: signal.Signals) -> tuple[Path, Path, int]:
    spec, out = write_spec(tmp_path, SPEC), tmp_path / "out"
    proc = start_sweep(spec, out, *INTERRUPTED_ARGS, env=env, new_group=True)
    try:
        wait_for(lambda: data_rows(out / "results.csv") >= 3, 60, "the first rows")
        workers = pool_workers(proc.pid)
        if sig == signal.SIGINT:
            os.killpg(proc.pid, sig)  # Ctrl-C: the sweep, its forkserver and its workers all get it
        else:
            proc.send_signal(sig)
        _, stderr = proc.communicate(timeout=30)
    finally:
        stop(proc)
    assert proc.returncode == (130 if sig == signal.SIGINT else 143), stderr
    assert "Traceback" not in stderr and f"interrupted ({sig.name})" in stderr, stderr
    assert "run the same command to resume" in stderr
    wait_for(lambda: gone(workers), 10, "the worker processes to end")
    written = data_rows(out / "results.csv")
    assert 3 <= written < TOTAL, written  # really interrupted mid-run
    return spec, out, written


def _assert_rows_are_the_references(out: Path, reference: Reference) -> None:
    header, rows = comparable(out / "results.csv")
    assert header == reference[0]
    by_key = {r[1]: r for r in reference[1]}
    for row in rows:
        assert row == by_key[row[1]]  # every row written before the interrupt is right


def test_sigint_then_resume_with_a_worker_killed(
    tmp_path: Path, subprocess_env: dict[str, str], sweep_reference: Reference
) -> None:
    env = environ(subprocess_env)
    spec, out, written = _interrupt(tmp_path, env, signal.SIGINT)
    _assert_rows_are_the_references(out, sweep_reference)
    # Resume, and SIGKILL one worker process while it runs: only its in-flight cases are redone.
    proc = start_sweep(spec, out, *ARGS, env=env)
    try:
        wait_for(lambda: data_rows(out / "results.csv") >= written + 3, 60, "rows of the resumed run")
        victim = pool_workers(proc.pid)[0]
        os.kill(victim, signal.SIGKILL)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        stop(proc)
    assert proc.returncode == 0, stderr
    assert f"{written} from an earlier run, {TOTAL - written} computed ({TOTAL - written} ok, 0 failed" in stdout
    retried = int(stdout.split(" retried")[0].rsplit(" ", 1)[1])
    assert 1 <= retried <= 4, stdout  # at most 2 tasks per worker in flight, one case each
    assert comparable(out / "results.csv") == sweep_reference


def test_sigterm_then_resume(tmp_path: Path, subprocess_env: dict[str, str], sweep_reference: Reference) -> None:
    env = environ(subprocess_env)
    spec, out, written = _interrupt(tmp_path, env, signal.SIGTERM)
    _assert_rows_are_the_references(out, sweep_reference)
    res = run_sweep(spec, out, *ARGS, env=env)
    assert res.returncode == 0, res.stderr
    assert f"{written} from an earlier run, {TOTAL - written} computed" in res.stdout
    assert comparable(out / "results.csv") == sweep_reference
