"""`commands.run_step`: one command run in-process as a step of another (the demo's info, plot, replay, solve)."""

from __future__ import annotations

import signal
from pathlib import Path

import pytest

from piston_vib_ros.commands import CommandError, run_step


def test_a_step_runs_the_command_and_returns_its_exit_code(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    handler = signal.getsignal(signal.SIGINT)
    assert run_step("solve", ["--method", "exact", "--out", str(tmp_path / "solve")]) == 0
    assert (tmp_path / "solve" / "summary.json").is_file()
    assert "wrote" in capsys.readouterr().out
    assert signal.getsignal(signal.SIGINT) is handler  # a step leaves the caller's signal handling alone


def test_a_failing_step_raises_the_commands_own_error_to_the_caller(tmp_path: Path) -> None:
    with pytest.raises(CommandError) as info:
        run_step("info", [str(tmp_path / "missing.mcap")])
    assert "missing.mcap" in str(info.value) and info.value.exit_code == 2
