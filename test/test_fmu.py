"""piston-vib fmu: the FMU simulated by FMPy on a "target" without piston_vib equals the core.

The target is a throwaway virtualenv (not --system-site-packages) with only numpy, scipy and
FMPy (requirements/fmu-target.txt), built once per test session under pytest's temporary
folder from pip's cache (about 15 s; the simulations then take about a second each). The
simulation runs in a folder of its own with PYTHONPATH cleared, so the only piston_vib_core it
can import is the one inside the FMU, and it checks that.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from mcap_util import REPO, assert_one_line_error, run_cli

from piston_vib_core.params import load_preset
from piston_vib_core.stream import make_stream

N, H = 400, 2.5e-4  # steps, step size [s]

_SIMULATE = """
import json, sys
import numpy as np
try:
    import piston_vib_core  # noqa: F401
except ImportError:
    pass
else:
    raise SystemExit("the target must not see piston_vib_core outside the FMU")
from fmpy import simulate_fmu
fmu, inputs, start_values = sys.argv[1], np.load(sys.argv[2]), json.loads(sys.argv[3])
res = simulate_fmu(
    fmu, start_time=0.0, stop_time=float(inputs["time"][-1]), step_size=float(inputs["time"][1]),
    output_interval=float(inputs["time"][1]), input=inputs, start_values=start_values,
    output=["Fx_N", "Fy_N", "x_m", "y_m", "vx_m_per_s", "vy_m_per_s"],
    logger=lambda *args: print(args[-1].decode(), file=sys.stderr), debug_logging=True,
)
core = sys.modules["piston_vib_core"].__file__
np.save(sys.argv[4], np.column_stack([res[n] for n in res.dtype.names]))
print(json.dumps({"core": core}))
"""


@pytest.fixture(scope="session")
def target_python(tmp_path_factory: pytest.TempPathFactory) -> Path:
    venv = tmp_path_factory.getbasetemp() / "fmu_target_venv"
    py = venv / "bin" / "python"
    if not py.exists():
        base = getattr(sys, "_base_executable", sys.executable)
        subprocess.run([base, "-m", "venv", str(venv)], check=True, timeout=300)
        pip = [str(py), "-m", "pip", "install", "--quiet", "--disable-pip-version-check"]
        req = REPO / "requirements" / "fmu-target.txt"
        subprocess.run([*pip, "-r", str(req)], check=True, timeout=600)
        subprocess.run([*pip, "--no-deps", "FMPy==0.3.32"], check=True, timeout=300)
    return py


def _inputs(with_pressure: bool) -> np.ndarray:
    t = np.arange(N + 1) * H
    rpm = 3000.0
    omega = 2 * math.pi * rpm / 60 * (1 + 0.05 * np.sin(2 * math.pi * 25 * t))
    theta = np.cumsum(np.concatenate(([0.0], omega[:-1] * H)))  # unwrapped: 4-stroke friendly
    rec = np.zeros(N + 1, [("time", "f8"), ("theta_rad", "f8"), ("omega_rad_s", "f8"), ("torque_n_m", "f8")] + (
        [("pressure_pa", "f8")] if with_pressure else []
    ))  # fmt: skip
    rec["time"], rec["theta_rad"], rec["omega_rad_s"] = t, theta, omega
    rec["torque_n_m"] = 20 * np.sin(theta) + 35 * np.exp(-(((np.mod(theta, 4 * math.pi) - 0.3) / 0.4) ** 2))
    if with_pressure:
        rec["pressure_pa"] = 1e5 + 4.5e6 * np.exp(-(((np.mod(theta, 4 * math.pi) - 0.2) / 0.35) ** 2))
    return rec


def _simulate(py: Path, fmu: Path, rec: np.ndarray, start_values: dict, tmp: Path) -> tuple[np.ndarray, str]:
    np.save(tmp / "inputs.npy", rec)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
    # Without it the host aborts at exit about one run in four, after the results are complete (README, FMU).
    env["OPENBLAS_NUM_THREADS"] = "1"
    run_dir = tmp / "run"
    run_dir.mkdir(exist_ok=True)
    proc = subprocess.run(
        [str(py), "-c", _SIMULATE, str(fmu), str(tmp / "inputs.npy"), json.dumps(start_values), str(tmp / "out.npy")],
        capture_output=True, text=True, cwd=run_dir, env=env, timeout=300, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    return np.load(tmp / "out.npy"), json.loads(proc.stdout.strip().splitlines()[-1])["core"]


def _core(rec: np.ndarray, params, model: str, with_pressure: bool) -> np.ndarray:
    """The core on the FMU's samples: doStep(t, h) is the sample at t + h with the inputs set at t."""
    stream = make_stream(params, model)
    p = rec["pressure_pa"][:-1] if with_pressure else None
    out = stream.process(rec["time"][1:], rec["theta_rad"][:-1], rec["torque_n_m"][:-1], rec["omega_rad_s"][:-1], p)
    return np.column_stack([out.fx_n, out.fy_n, out.x_m, out.y_m, out.vx_m_per_s, out.vy_m_per_s])


def _max_rel(got: np.ndarray, want: np.ndarray) -> float:
    scale = np.maximum(np.abs(want).max(axis=0), 1e-300)
    return float((np.abs(got - want) / scale).max())


# the secondary on a coarse film grid (the FMU's path, not the film, is under test), its profile as a table:
# a list parameter, fixed in the FMU at build time
SECONDARY_SET = {"grid_circumferential": 5, "grid_axial": 7, "skirt_profile": "table",
                 "skirt_profile_table": [[0.0, 2e-5], [0.0165, 0.0], [0.03, 1e-5]]}  # fmt: skip


@pytest.mark.parametrize(
    ("preset", "model", "pressure"),
    [("seed_127cc", "seed", False), ("moto_127cc", "squeeze", True), ("moto_127cc", "secondary", True)],
)
def test_fmu_on_a_target_without_piston_vib_equals_the_core(
    target_python: Path, tmp_path: Path, preset: str, model: str, pressure: bool
) -> None:
    fmu = tmp_path / "piston_vib.fmu"
    args = ["fmu", "-o", str(fmu), "--preset", preset, "--model", model]
    changes = SECONDARY_SET if model == "secondary" else {}
    for key, value in changes.items():
        args += ["--set", f"{key}={json.dumps(value)}"]
    proc = run_cli(*args, *(["--use-pressure-input"] if pressure else []))
    assert proc.returncode == 0, proc.stderr
    with zipfile.ZipFile(fmu) as z:
        names = set(z.namelist())
        description = z.read("modelDescription.xml").decode()
    assert "resources/piston_vib_core/stream.py" in names and "binaries/linux64/PistonVib.so" in names
    assert not any("piston_vib_ros" in n for n in names)
    params = load_preset(preset, **changes)
    assert 'name="clearance_m"' in description and f'start="{params.clearance_m!r}"' in description

    rec = _inputs(pressure)
    got, core_file = _simulate(target_python, fmu, rec, {}, tmp_path)
    assert "piston_vib_core" in core_file and not core_file.startswith(str(REPO))  # the FMU's own copy
    assert got.shape == (N + 1, 7)
    np.testing.assert_array_equal(got[:, 0], rec["time"])
    want = _core(rec, params, model, pressure)
    assert np.abs(want).max(axis=0)[[0, 1, 2, 3]].min() > 0  # a real response, not zeros
    err = _max_rel(got[1:, 1:], want)
    print(f"{model}: max relative difference FMU vs core {err:.2e}")
    assert err <= 1e-9, err


def test_fmu_parameters_apply_and_bad_ones_fail_the_initialisation(target_python: Path, tmp_path: Path) -> None:
    fmu = tmp_path / "piston_vib.fmu"
    assert run_cli("fmu", "-o", str(fmu)).returncode == 0
    rec = _inputs(False)
    got, _ = _simulate(target_python, fmu, rec, {"mass_lateral_kg": 0.5, "use_omega_input": False}, tmp_path)
    params = load_preset("seed_127cc", mass_lateral_kg=0.5)
    stream = make_stream(params, "seed")
    out = stream.process(rec["time"][1:], rec["theta_rad"][:-1], rec["torque_n_m"][:-1])  # speed derived
    want = np.column_stack([out.fx_n, out.fy_n, out.x_m, out.y_m, out.vx_m_per_s, out.vy_m_per_s])
    assert _max_rel(got[1:, 1:], want) <= 1e-9
    np.save(tmp_path / "inputs.npy", rec)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    proc = subprocess.run(
        [str(target_python), "-c", _SIMULATE, str(fmu), str(tmp_path / "inputs.npy"), '{"crank_radius_m": 5.0}',
         str(tmp_path / "bad.npy")],
        capture_output=True, text=True, cwd=tmp_path, env=env, timeout=300, check=False,
    )  # fmt: skip
    assert proc.returncode != 0 and not (tmp_path / "bad.npy").exists()
    assert "invalid parameter crank_radius_m=5.0" in proc.stderr  # the core's reason, in the FMU's log


def test_fmu_command_errors_are_one_line(tmp_path: Path) -> None:
    assert_one_line_error(run_cli("fmu", "-o", str(tmp_path / "x.zip")), "ends in .fmu")
    (tmp_path / "a_file").write_text("not a folder")
    assert_one_line_error(run_cli("fmu", "-o", str(tmp_path / "a_file" / "x.fmu")), "cannot write")
    (tmp_path / "a_file").unlink()
    assert_one_line_error(run_cli("fmu", "-o", str(tmp_path / "x.fmu"), "--set", "clearance_m=-1"), "clearance_m")
    assert list(tmp_path.iterdir()) == []
