"""`piston-vib solve` as a real subprocess: files, header, summary, one-line errors."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import piston_vib_core as pv

REPO = Path(__file__).resolve().parents[3]
EXE = Path(sys.prefix) / "bin" / "piston-vib"


def run(*args: str, env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(EXE), *args], capture_output=True, text=True, env=env, timeout=120, check=False)


def test_solve_writes_csv_png_and_summary(tmp_path: Path, subprocess_env: dict[str, str]) -> None:
    res = run("solve", "--method", "exact", "--out", str(tmp_path), env=subprocess_env)
    assert res.returncode == 0, res.stderr
    with open(tmp_path / "solution.csv") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["t_s", "theta_rad", "Fx_N", "Fy_N", "x_m", "y_m"]
    data = np.array(rows[1:], dtype=float)
    ref = pv.solve(pv.load_preset("seed_127cc"), method="exact")
    np.testing.assert_array_equal(data[:, 4], ref.x_m)  # repr() round-trips floats exactly
    np.testing.assert_array_equal(data[:, 5], ref.y_m)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["params"] == pv.PistonParams().to_dict()
    for key in ("viscosity_pa_s", "kx_n_per_m", "ky_n_per_m", "cx_n_s_per_m", "cy_n_s_per_m"):
        assert summary["coefficients"][key] > 0
    for key in ("natural_frequency_x_rad_s", "natural_frequency_y_rad_s", "damping_ratio_x", "damping_ratio_y"):
        assert key in summary["coefficients"]
    assert summary["peaks"]["x_swing_m"] == pytest.approx(0.32e-6, rel=0.03)
    assert summary["kpis"] == ref.kpis()  # what a sweep's results.csv holds for this case
    png = (tmp_path / "solution.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000


def test_solve_defaults_and_module_entry(tmp_path: Path, subprocess_env: dict[str, str]) -> None:
    res = subprocess.run(
        [sys.executable, "-m", "piston_vib_ros", "solve", "--set", "oil_temperature_c=100", "--out", str(tmp_path)],
        capture_output=True, text=True, env=subprocess_env, timeout=120, check=False,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["method"] == "fourier" and summary["harmonics"] == 10
    assert summary["coefficients"]["viscosity_pa_s"] == pytest.approx(8.16e-3, rel=0.01)


@pytest.mark.parametrize(
    "args",
    [
        ["--set", "clearance_m=-1"],
        ["--set", "rod_length_m=0.01"],
        ["--set", "no_such_key=1"],
        ["--set", "harmonics=ten"],
        ["--preset", "no_such_preset"],
        ["--method", "magic"],
        ["--harmonics", "0"],
        ["--params", "/nonexistent/file.yaml"],
        # options that do not apply are errors, not ignored; sizes are bounded
        ["--method", "exact", "--harmonics", "20"],
        ["--method", "fourier", "--periods", "5"],
        ["--rpm", "6000"],
        ["--model", "squeeze", "--method", "exact"],
        ["--samples", "100000000"],
        ["--method", "time", "--samples", "400000", "--periods", "10"],
        ["--set", "harmonics=100000", "--samples", "20000"],
        ["--set", "clearence_m=1e-4"],
    ],
)
def test_bad_arguments_give_one_line_and_exit_2(
    args: list[str], tmp_path: Path, subprocess_env: dict[str, str]
) -> None:
    res = run("solve", *args, "--out", str(tmp_path / "o"), env=subprocess_env)
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "error" in lines[0] and "Traceback" not in res.stderr
    assert not (tmp_path / "o").exists()  # checked before anything is made


def test_messages_name_what_is_wrong(tmp_path: Path, subprocess_env: dict[str, str]) -> None:
    cases = {
        ("--set", "clearence_m=1e-4"): "unknown parameter clearence_m=0.0001: did you mean clearance_m?",
        ("--method", "exact", "--harmonics", "20"): "--harmonics applies to --method fourier only (this is exact)",
        ("--rpm", "6000"): "--rpm applies to --excitation engine only",
        ("--samples", "100000000"): "--samples 100000000 x 1 period(s) = 100,000,000 samples: at most 2,000,000",
        ("--set", "film_solver=table"): "--set film_solver: not used by the seed model under the step excitation",
        ("--model", "squeeze", "--set", "max_cycles=5"): "--set max_cycles: not used by the squeeze model under the "
        "engine excitation (time)",
        # a temperature whose feature is off: named with its switch
        ("--set", "film_temperature_source=liner", "--set", "oil_temperature_c=50"): "--set oil_temperature_c: not "
        "read: the film's temperature is not the oil's (film_temperature_source)",
        ("--set", "liner_temperature_c=120"): "--set liner_temperature_c: not read: the thermal clearance is off",
    }
    for args, text in cases.items():
        res = run("solve", *args, "--out", str(tmp_path / "o"), env=subprocess_env)
        assert res.returncode == 2 and text in res.stderr, (args, res.stderr)


def test_a_ros_params_file_is_read_as_the_dynamics_node_reads_it(
    tmp_path: Path, subprocess_env: dict[str, str]
) -> None:
    path = tmp_path / "graph.yaml"
    path.write_text(
        "/**:\n  ros__parameters:\n    oil_temperature_c: 100.0\n    model: seed\n"
        "bench_simulator:\n  ros__parameters:\n    rpm: 6000.0\n"
    )
    res = run("solve", "--params", str(path), "--out", str(tmp_path / "o"), env=subprocess_env)
    assert res.returncode == 0, res.stderr
    assert "model: node settings, not used here" in res.stderr  # said, not silently dropped
    assert json.loads((tmp_path / "o" / "summary.json").read_text())["params"]["oil_temperature_c"] == 100.0
    path.write_text("/**:\n  ros__parameters:\n    clearence_m: 1.0e-4\n")
    res = run("solve", "--params", str(path), "--out", str(tmp_path / "o2"), env=subprocess_env)
    assert res.returncode == 2 and "did you mean clearance_m?" in res.stderr and len(res.stderr.splitlines()) == 1


def test_results_outside_the_models_validity_give_one_warning(tmp_path: Path, subprocess_env: dict[str, str]) -> None:
    res = run("solve", "--method", "exact", "--out", str(tmp_path / "a"), env=subprocess_env)
    warnings = [line for line in res.stderr.splitlines() if line.startswith("warning:")]
    assert res.returncode == 0 and len(warnings) == 1, res.stderr
    assert "|x| reaches 31.8 mm, 63.7x the clearance 0.5 mm" in warnings[0]
    res = run("solve", "--excitation", "engine", "--out", str(tmp_path / "b"), env=subprocess_env)
    warnings = [line for line in res.stderr.splitlines() if line.startswith("warning:")]
    assert res.returncode == 0 and len(warnings) == 1 and "engine excitation" in warnings[0], res.stderr
    assert "beyond the stroke 50 mm" in warnings[0]
    res = run("solve", "--preset", "moto_127cc", "--model", "squeeze", "--out", str(tmp_path / "c"), env=subprocess_env)
    assert res.returncode == 0 and "warning" not in res.stderr, res.stderr


def _outputs(folder: Path) -> set[str]:
    return {p.name for p in folder.iterdir()} if folder.exists() else set()


def _wait_until_mapped(pid: int, fragment: str, timeout_s: float = 30.0) -> None:
    """Until the process has a shared library whose path holds `fragment` (it is importing it)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            if fragment in Path(f"/proc/{pid}/maps").read_text():
                return
        except OSError:
            return  # gone already
        time.sleep(0.001)


@pytest.mark.parametrize("moment", ["importing numpy", "importing scipy", 2.0, 5.0])
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_at_any_moment_exits_cleanly_and_leaves_all_or_nothing(
    tmp_path: Path, subprocess_env: dict[str, str], sig: int, moment: str | float
) -> None:
    """Imports take ~0.7 s, the solve ~2 s, the CSV ~10 s: the signal lands in each phase (the
    import moments are found in /proc, not guessed by a delay)."""
    out = tmp_path / "o"
    proc = subprocess.Popen(
        [str(EXE), "solve", "--method", "time", "--samples", "100000", "--periods", "10", "--out", str(out)],
        env=subprocess_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    if isinstance(moment, str):
        _wait_until_mapped(proc.pid, moment.split()[-1])
    else:
        time.sleep(moment)  # the point of the test is *when* the signal lands
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode in (128 + sig, 0), err
    assert "Traceback" not in err and len(err.strip().splitlines()) <= 1, err
    if proc.returncode:
        assert _outputs(out) - {"."} == set(), err  # no partial output, no temporary left behind
        assert err.startswith("piston-vib"), err
    else:
        assert _outputs(out) == {"solution.csv", "solution.png", "summary.json"}


def _mount_tmpfs(folder: Path, options: str) -> None:
    folder.mkdir()
    subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(folder)], check=True)


@pytest.mark.skipif(os.geteuid() != 0, reason="mounting a tiny tmpfs needs root")
def test_a_full_disk_or_read_only_folder_is_one_line_and_leaves_nothing(
    tmp_path: Path, subprocess_env: dict[str, str]
) -> None:
    full, readonly = tmp_path / "full", tmp_path / "ro"
    _mount_tmpfs(full, "size=64k")
    _mount_tmpfs(readonly, "size=64k,ro")
    try:
        res = run("solve", "--out", str(full / "deep" / "er"), env=subprocess_env)  # ~100 kB CSV into 64 kB
        assert res.returncode == 1, res.stderr
        assert "No space left on device; nothing written" in res.stderr and len(res.stderr.splitlines()) == 1
        assert _outputs(full / "deep" / "er") == set()  # the folder was made; nothing in it
        res = run("solve", "--out", str(readonly / "sub"), env=subprocess_env)
        assert res.returncode == 1 and "Traceback" not in res.stderr, res.stderr
        assert "cannot create the folder (Read-only file system)" in res.stderr
        res = run("solve", "--out", str(readonly), env=subprocess_env)
        assert res.returncode == 1 and "Read-only file system" in res.stderr, res.stderr
    finally:
        for folder in (full, readonly):
            subprocess.run(["umount", str(folder)], check=False)


def test_outputs_of_a_failing_writer_are_all_or_nothing(tmp_path: Path) -> None:
    """In process: the PNG fails after the CSV and JSON were written: none of them stays."""
    from piston_vib_ros.commands.outputs import OutputError, OutputSet

    out = tmp_path / "o"
    match = r"cannot write .*solution.png: No space left on device; nothing written"
    with pytest.raises(OutputError, match=match), OutputSet(out) as outputs:
        outputs.path("solution.csv").write_text("t_s\n")
        outputs.path("summary.json").write_text("{}")
        png = outputs.path("solution.png")
        raise OSError(28, "No space left on device", str(png))
    assert _outputs(out) == set()
    with OutputSet(out) as outputs:
        outputs.path("a.txt").write_text("a")
    assert _outputs(out) == {"a.txt"}


def test_an_exception_the_stop_signal_turned_into_another_is_the_stop(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """A signal that lands inside a C extension's import comes out as that import's ImportError (numpy re-raises
    the handler's exception so): after a stop signal any exception is the stop (exit 143, one line); without one
    it is a failure and propagates."""
    from piston_vib_ros import cli
    from piston_vib_ros.commands import solve

    def interrupted_import(args: object) -> int:
        raise ImportError('PyCapsule_Import could not import module "datetime"')

    monkeypatch.setattr(solve, "run", interrupted_import)
    stopped = cli._Interrupts()
    stopped.signum = signal.SIGTERM
    argv = ["solve", "--out", str(tmp_path / "o")]
    assert cli._main(argv, stopped) == 128 + signal.SIGTERM
    assert capsys.readouterr().err.strip() == "piston-vib solve: terminated (SIGTERM)"
    with pytest.raises(ImportError, match="datetime"):
        cli._main(argv, cli._Interrupts())
