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
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap_util import REPO, assert_one_line_error, read_mcap_ros2, run_cli

from piston_vib_core.params_files import load_preset
from piston_vib_core.stream import make_stream
from piston_vib_ros import topics

pytestmark = pytest.mark.slow

N, H = 400, 2.5e-4  # steps, step size [s]
BASIC = ("Fx_N", "Fy_N", "x_m", "y_m", "vx_m_per_s", "vy_m_per_s")  # every FMU's outputs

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
stop = float(sys.argv[5]) if len(sys.argv) > 5 else float(inputs["time"][-1])
step = float(sys.argv[6]) if len(sys.argv) > 6 else float(inputs["time"][1])
res = simulate_fmu(
    fmu, start_time=0.0, stop_time=stop, step_size=step, output_interval=step,
    input=inputs if inputs.dtype.names != ("time",) else None, start_values=start_values,
    logger=lambda *args: print(args[-1].decode(), file=sys.stderr), debug_logging=True,
)
core = sys.modules["piston_vib_core"].__file__
np.save(sys.argv[4], res)  # every output, by name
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


def _target_env() -> dict[str, str]:
    """The host's environment: no project paths, the default BLAS thread settings."""
    drop = ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV", "OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
    return {k: v for k, v in os.environ.items() if k not in drop}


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


def _simulate_proc(
    py: Path, fmu: Path, rec: np.ndarray, start_values: dict, tmp: Path, *span: float
) -> subprocess.CompletedProcess[str]:
    """FMPy's simulate_fmu of `fmu` in a subprocess of the target (an abort is a negative exit code);
    `rec`: the input table (a "time" column only: no inputs); `span`: stop time and step size if not
    the table's."""
    np.save(tmp / "inputs.npy", rec)
    run_dir = tmp / "run"
    run_dir.mkdir(exist_ok=True)
    (tmp / "out.npy").unlink(missing_ok=True)
    args = [str(fmu), str(tmp / "inputs.npy"), json.dumps(start_values), str(tmp / "out.npy"), *map(repr, span)]
    return subprocess.run(
        [str(py), "-c", _SIMULATE, *args],
        capture_output=True, text=True, cwd=run_dir, env=_target_env(), timeout=300, check=False,
    )  # fmt: skip


def _simulate(
    py: Path, fmu: Path, rec: np.ndarray, start_values: dict, tmp: Path, *span: float
) -> tuple[np.ndarray, str]:
    """The FMU's outputs (a structured array: time and every output by name) and the core it ran;
    the host must have exited 0 (an abort at its exit is a negative exit code)."""
    proc = _simulate_proc(py, fmu, rec, start_values, tmp, *span)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return np.load(tmp / "out.npy"), json.loads(proc.stdout.strip().splitlines()[-1])["core"]


def _columns(res: np.ndarray, names=BASIC) -> np.ndarray:
    return np.column_stack([res[n] for n in ("time", *names)])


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
    res, core_file = _simulate(target_python, fmu, rec, {}, tmp_path)
    got = _columns(res)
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
    res, _ = _simulate(target_python, fmu, rec, {"mass_lateral_kg": 0.5, "use_omega_input": False}, tmp_path)
    got = _columns(res)
    params = load_preset("seed_127cc", mass_lateral_kg=0.5)
    stream = make_stream(params, "seed")
    out = stream.process(rec["time"][1:], rec["theta_rad"][:-1], rec["torque_n_m"][:-1])  # speed derived
    want = np.column_stack([out.fx_n, out.fy_n, out.x_m, out.y_m, out.vx_m_per_s, out.vy_m_per_s])
    assert _max_rel(got[1:, 1:], want) <= 1e-9
    proc = _simulate_proc(target_python, fmu, rec, {"crank_radius_m": 5.0}, tmp_path)
    assert proc.returncode != 0 and not (tmp_path / "out.npy").exists()
    assert "invalid parameter crank_radius_m=5.0" in proc.stderr  # the core's reason, in the FMU's log


def test_fmu_command_errors_are_one_line(tmp_path: Path) -> None:
    assert_one_line_error(run_cli("fmu", "-o", str(tmp_path / "x.zip")), "ends in .fmu")
    (tmp_path / "a_file").write_text("not a folder")
    assert_one_line_error(run_cli("fmu", "-o", str(tmp_path / "a_file" / "x.fmu")), "cannot write")
    (tmp_path / "a_file").unlink()
    assert_one_line_error(run_cli("fmu", "-o", str(tmp_path / "x.fmu"), "--set", "clearance_m=-1"), "clearance_m")
    assert_one_line_error(
        run_cli("fmu", "-o", str(tmp_path / "x.fmu"), "--excitation", "engine", "--use-pressure-input"),
        "--use-pressure-input is for --excitation inputs",
    )
    assert list(tmp_path.iterdir()) == []


# --- the model description as strict importers read it -------------------------------------------

SCHEMA = REPO / "test" / "data" / "fmi2" / "fmi2ModelDescription.xsd"
_VALIDATE = """
import json, sys
from fmpy.validation import validate_fmu
print(json.dumps(validate_fmu(sys.argv[1])))
"""


def _validated_description(target_python: Path, fmu: Path, tmp: Path) -> Any:
    """The FMU's modelDescription.xml (an lxml root), after FMPy's validator (nothing reported) and the
    FMI 2.0 XSD (libxml2) have passed it."""
    from lxml import etree

    proc = subprocess.run(
        [str(target_python), "-c", _VALIDATE, str(fmu)],
        capture_output=True, text=True, cwd=tmp, env=_target_env(), timeout=300, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert json.loads(proc.stdout) == []  # FMPy's validator: schema, names, units, model structure
    with zipfile.ZipFile(fmu) as z:
        xml = z.read("modelDescription.xml")
    schema = etree.XMLSchema(etree.parse(str(SCHEMA)))
    root = etree.fromstring(xml)
    assert schema.validate(root), schema.error_log  # libxml2 against the standard's XSD
    assert root.get("fmiVersion") == "2.0" and root.find("CoSimulation") is not None
    return root


def _by_causality(variables: list[Any]) -> dict[str, list[str]]:
    """causality -> the variables' names in order; every variable has a description."""
    out: dict[str, list[str]] = {}
    for v in variables:
        out.setdefault(v.get("causality", "local"), []).append(v.get("name"))
        assert v.get("description"), v.get("name")
    return out


def _doc_units() -> dict[str, str]:
    """name -> unit of every three-column table row of docs/fmu.md."""
    listed = {}
    for line in (REPO / "docs" / "fmu.md").read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("| ") and len(cells) == 3:
            listed[cells[0]] = cells[1]
    return listed


def _build(tmp: Path, model: str, excitation: str = "inputs", pressure: bool = False) -> Path:
    fmu = tmp / f"{model}_{excitation}.fmu"
    args = ["fmu", "-o", str(fmu), "--preset", "moto_127cc", "--model", model, "--excitation", excitation]
    for key, value in (SECONDARY_SET if model == "secondary" else {}).items():
        args += ["--set", f"{key}={json.dumps(value)}"]
    proc = run_cli(*args, *(["--use-pressure-input"] if pressure else []))
    assert proc.returncode == 0, proc.stderr
    return fmu


@pytest.mark.parametrize("excitation", ["inputs", "engine"])
@pytest.mark.parametrize("model", ["seed", "squeeze", "secondary"])
def test_model_description_is_valid_fmi2_for_fmpy_and_the_schema(
    target_python: Path, tmp_path: Path, model: str, excitation: str
) -> None:
    fmu = _build(tmp_path, model, excitation)
    root = _validated_description(target_python, fmu, tmp_path)
    variables = root.findall("ModelVariables/ScalarVariable")
    by_causality = _by_causality(variables)
    outputs = by_causality["output"]
    want = list(BASIC)
    if model == "secondary":
        from piston_vib_core.models.secondary.stream import STEP_OUTPUTS

        want += list(STEP_OUTPUTS) + ["last_cycle." + f for f in topics.CYCLE_SUMMARY_FIELDS]
    assert outputs == want
    inputs = ["theta_rad", "omega_rad_s", "torque_n_m", "pressure_pa"] if excitation == "inputs" else []
    assert by_causality.get("input", []) == inputs
    if excitation == "engine":
        assert {"rpm", "speed_variation", "speed_variation_order", "fired"} <= set(by_causality["parameter"])

    # ModelStructure: every output, in Outputs and in InitialUnknowns, each with its (empty) dependencies
    index = {str(i): v.get("name") for i, v in enumerate(variables, start=1)}
    for tag in ("Outputs", "InitialUnknowns"):
        unknowns = root.findall(f"ModelStructure/{tag}/Unknown")
        assert [index[u.get("index")] for u in unknowns] == outputs, tag
        assert all(u.get("dependencies") == "" for u in unknowns), tag
    # units: every unit used is defined, with base units; the ones the names say
    defined = {u.get("name"): u for u in root.findall("UnitDefinitions/Unit")}
    for v in variables:
        real = v.find("Real")
        if real is not None and real.get("unit"):
            assert real.get("unit") in defined, v.get("name")
            assert defined[real.get("unit")].find("BaseUnit") is not None
        if v.get("causality") == "output":
            assert v.get("initial") == "calculated" and real is not None and real.get("start") is None
        if v.get("causality") in ("input", "parameter"):
            assert v[0].get("start") is not None, v.get("name")
    unit = {v.get("name"): v.find("Real").get("unit") for v in variables if v.find("Real") is not None}
    assert unit["Fx_N"] == "N" and unit["vx_m_per_s"] == "m/s" and unit["clearance_m"] == "m"
    assert unit["oil_temperature_c"] == "deg C" and defined["deg C"].find("BaseUnit").get("offset") == "273.15"
    if excitation == "inputs":
        assert unit["theta_rad"] == "rad" and unit["torque_n_m"] == "N m" and unit["pressure_pa"] == "Pa"
    if model == "secondary":
        assert unit["M_film_N_m"] == "N m" and unit["P_friction_W"] == "W" and unit["last_cycle.fmep_pa"] == "Pa"
        cycle_vars = [v for v in variables if v.get("name").startswith("last_cycle.")]
        assert all(v.get("variability") == "discrete" for v in cycle_vars)
    # docs/fmu.md lists every input, output and engine parameter, with its unit
    listed = _doc_units()
    engine = ["rpm", "speed_variation", "speed_variation_order", "fired"] if excitation == "engine" else []
    for name in [*inputs, *outputs, *engine]:
        assert name in listed, f"docs/fmu.md does not list {name}"
        assert listed[name] == (unit.get(name) or "1"), name
    params = load_preset("moto_127cc", **(SECONDARY_SET if model == "secondary" else {}))
    starts = {v.get("name"): v[0].get("start") for v in variables}
    name = "stiffness_angle_rad" if model == "seed" else "clearance_m"  # seed's has 17 digits
    assert float(starts[name]) == getattr(params, name)  # round-trips, all digits
    # only what the model reads is a parameter: no engine description, no setting of another model or method
    parameters = set(by_causality["parameter"])
    assert not {"cylinders", "layout", "cylinder_pitch_m", "harmonics", "max_cycles"} & parameters
    assert ("stiffness_angle_rad" in parameters) == (model == "seed")
    assert ("heat_release_j" in parameters) == (excitation == "engine")  # the inputs give the pressure


# --- driven by a bench's signals, the same as replay -----------------------------------------------


def _replay_of_the_fmu_samples(tmp: Path, rec: np.ndarray, model: str) -> dict[str, list]:
    """`piston-vib replay` of the samples the FMU solves: at t_k+1, the inputs set at t_k (held
    over the step), from a CSV in SI units."""
    path = tmp / "bench.csv"
    lines = ["t_s [s],theta [rad],omega [rad/s],torque [N m],p [Pa]"]
    for k in range(N):
        row = (
            rec["time"][k + 1],
            rec["theta_rad"][k],
            rec["omega_rad_s"][k],
            rec["torque_n_m"][k],
            rec["pressure_pa"][k],
        )
        lines.append(",".join(repr(float(v)) for v in row))
    path.write_text("\n".join(lines) + "\n")
    out = tmp / "replay.mcap"
    args = ["replay", "--input", str(path), "-o", str(out), "--model", model, "--preset", "moto_127cc", "--quiet",
            "--map", "t_s=t_s", "theta_rad=theta", "omega_rad_s=omega", "torque_n_m=torque",
            "pressure_pa=p"]  # fmt: skip
    for key, value in (SECONDARY_SET if model == "secondary" else {}).items():
        args += ["--set", f"{key}={json.dumps(value)}"]
    proc = run_cli(*args)
    assert proc.returncode == 0, proc.stderr
    return {topic: [m for _, m in msgs] for topic, msgs in read_mcap_ros2(out).items()}


def _rows(msg: dict) -> np.ndarray:
    """A Float64MultiArray's first 2-dim block as rows."""
    dims = msg["layout"]["dim"]
    rows, width = dims[0]["size"], dims[1]["size"]
    return np.asarray(msg["data"][: rows * width], dtype=float).reshape(rows, width)


def _close(got: np.ndarray, want: np.ndarray, what: str) -> float:
    got, want = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
    assert got.shape == want.shape, what
    scale = max(float(np.abs(want).max()), 1e-300)
    err = float(np.abs(got - want).max()) / scale
    assert err <= 1e-12, f"{what}: {err:.2e}"
    return err


@pytest.mark.parametrize("model", ["seed", "squeeze", "secondary"])
def test_fmu_driven_by_a_table_of_bench_signals_equals_replay(target_python: Path, tmp_path: Path, model: str) -> None:
    fmu = _build(tmp_path, model, pressure=True)
    rec = _inputs(True)
    res, _ = _simulate(target_python, fmu, rec, {}, tmp_path)
    msgs = _replay_of_the_fmu_samples(tmp_path, rec, model)
    disp = msgs["/" + topics.DISPLACEMENT_TOPIC]
    wrench = msgs["/" + topics.WRENCH_TOPIC]
    vel = msgs["/" + topics.VELOCITY_TOPIC]
    assert len(disp) == len(wrench) == len(vel) == N
    worst = 0.0
    for name, want in (
        ("x_m", [m["vector"]["x"] for m in disp]),
        ("y_m", [m["vector"]["y"] for m in disp]),
        ("Fx_N", [m["wrench"]["force"]["x"] for m in wrench]),
        ("Fy_N", [m["wrench"]["force"]["y"] for m in wrench]),
        ("vx_m_per_s", [m["vector"]["x"] for m in vel]),
        ("vy_m_per_s", [m["vector"]["y"] for m in vel]),
    ):
        assert np.abs(want).max() > 0, name
        worst = max(worst, _close(res[name][1:], want, name))
    if model == "secondary":
        table = np.vstack([_rows(m) for m in msgs["/" + topics.SECONDARY_TOPIC]])
        assert table.shape == (N, len(topics.SECONDARY_FIELDS))
        for j, name in enumerate(topics.SECONDARY_FIELDS[1:], start=1):
            worst = max(worst, _close(res[name][1:], table[:, j], name))
        assert np.abs(table[:, topics.SECONDARY_FIELDS.index("F_film_N")]).max() > 0
        # the last cycle's metrics: once per cycle, the rows replay writes, in order
        blocks = [_rows(m)[0] for m in msgs["/" + topics.CYCLE_SUMMARY_TOPIC]]
        assert len(blocks) >= 2
        names = ["last_cycle." + f for f in topics.CYCLE_SUMMARY_FIELDS]
        got = np.column_stack([res[n] for n in names])
        changed = np.flatnonzero(np.any(got[1:] != got[:-1], axis=1)) + 1
        assert not got[: changed[0]].any()  # 0 until the first cycle is final
        for j, name in enumerate(topics.CYCLE_SUMMARY_FIELDS):
            worst = max(worst, _close(got[changed, j], [b[j] for b in blocks], "last_cycle." + name))
    print(f"{model}: FMU vs replay, largest difference {worst:.2e} of the signal")


def test_fmu_with_the_engine_excitation_equals_the_core(target_python: Path, tmp_path: Path) -> None:
    from piston_vib_core.engine.excitation import CrankMotion, EngineExcitation

    fmu = _build(tmp_path, "squeeze", "engine")
    settings = {"rpm": 2400.0, "speed_variation": 0.04, "fired": True}
    time_only = np.zeros(2, [("time", "f8")])
    res, _ = _simulate(target_python, fmu, time_only, settings, tmp_path, N * H, H)
    t = res["time"][1:]
    params = load_preset("moto_127cc")
    e = EngineExcitation(params, CrankMotion(2400.0, 0.04, 0.5)).at(t)
    out = make_stream(params, "squeeze").process(t, e.theta_rad, e.torque_n_m, e.omega_rad_s, e.pressure_pa)
    assert np.abs(out.fx_n).max() > 0
    for name, want in zip(BASIC, (out.fx_n, out.fy_n, out.x_m, out.y_m, out.vx_m_per_s, out.vy_m_per_s), strict=True):
        _close(res[name][1:], want, name)


# --- an engine: every cylinder and the block -------------------------------------------------------

ENGINE_W = 2 * math.pi * 1680.0 / 60  # lu2018_i4's speed


def _engine_inputs(cylinders: int, measured: dict[int, float]) -> np.ndarray:
    """The engine's crank (unwrapped, speed varying 3 %) and cylinder K's pressure for K in `measured`
    (its model's times the factor given), as FMPy's input table."""
    from piston_vib_core.engine.engine_stream import EngineCylinders

    t = np.arange(N + 1) * H * 4  # 0.4 s: 5.6 revolutions
    omega = ENGINE_W * (1 + 0.03 * np.sin(2 * math.pi * 14 * t))
    theta = np.cumsum(np.concatenate(([0.0], omega[:-1] * H * 4)))
    names = [f"cylinder_{k}.pressure_pa" for k in range(1, cylinders + 1)]
    rec = np.zeros(N + 1, [("time", "f8"), ("theta_rad", "f8"), ("omega_rad_s", "f8")] + [(n, "f8") for n in names])
    rec["time"], rec["theta_rad"], rec["omega_rad_s"] = t, theta, omega
    model = EngineCylinders(load_preset("lu2018_i4"), "squeeze").model_pressures_pa(theta)
    for k, factor in measured.items():
        rec[f"cylinder_{k}.pressure_pa"] = factor * model[k - 1]
    return rec


def test_engine_fmu_equals_the_engine_stream(target_python: Path, tmp_path: Path) -> None:
    """lu2018_i4: cylinders 2 and 3 on measured pressures (1.2 x their model), 1 and 4 on their model, and
    cylinder 3's own clearance set at initialisation: every cylinder's outputs and the block's equal
    EngineStream.process of the same samples."""
    from piston_vib_core.engine.engine_stream import EngineStream
    from piston_vib_core.engine.shaking import OUTPUT_COLUMNS
    from piston_vib_core.params import from_mapping

    fmu = tmp_path / "engine.fmu"
    args = ["fmu", "-o", str(fmu), "--preset", "lu2018_i4", "--model", "squeeze", "--use-pressure-input"]
    proc = run_cli(*args, "--set", "cylinder_3.clearance_m=60e-6")
    assert proc.returncode == 0, proc.stderr
    assert "engine of 4 cylinders" in proc.stdout
    rec = _engine_inputs(4, {2: 1.2, 3: 1.2})
    start = {"cylinder_1.use_pressure_input": False, "cylinder_4.use_pressure_input": False,
             "cylinder_3.clearance_m": 70e-6}  # fmt: skip
    res, _ = _simulate(target_python, fmu, rec, start, tmp_path)
    params = from_mapping({**load_preset("lu2018_i4").to_dict(), "cylinder_3.clearance_m": 70e-6})
    measured = [None, rec["cylinder_2.pressure_pa"][:-1], rec["cylinder_3.pressure_pa"][:-1], None]
    t, theta, omega = rec["time"][1:], rec["theta_rad"][:-1], rec["omega_rad_s"][:-1]
    want = EngineStream(params, "squeeze").process(t, theta, np.zeros(N), omega, measured)
    worst = 0.0
    for k, cylinder in enumerate(want.cylinders, start=1):
        refs = (cylinder.fx_n, cylinder.fy_n, cylinder.x_m, cylinder.y_m, cylinder.vx_m_per_s, cylinder.vy_m_per_s)
        for name, ref in zip(BASIC, refs, strict=True):
            assert np.abs(ref).max() > 0, name
            worst = max(worst, _close(res[f"cylinder_{k}.{name}"][1:], ref, f"cylinder_{k}.{name}"))
    for name in OUTPUT_COLUMNS:
        worst = max(worst, _close(res[name][1:], want.engine[name], name))
    # the measured pressures and cylinder 3's clearance were used: the all-model engine of the preset differs
    plain = EngineStream(load_preset("lu2018_i4"), "squeeze").process(t, theta, np.zeros(N), omega)
    assert np.abs(plain.engine["T_reaction_N_m"] - res["T_reaction_N_m"][1:]).max() > 1.0
    assert np.abs(plain.cylinders[2].x_m - res["cylinder_3.x_m"][1:]).max() > 1e-7
    print(f"engine FMU vs EngineStream, largest difference {worst:.2e} of the signal")


def test_secondary_engine_fmu_under_the_engine_excitation_equals_the_engine_stream(
    target_python: Path, tmp_path: Path
) -> None:
    """moto_v2_90 (two cylinders, secondary): the engine excitation's crank, every cylinder's outputs, its
    per-sample secondary quantities and its last cycle's metrics equal EngineStream.process."""
    from piston_vib_core.engine.engine_stream import EngineStream
    from piston_vib_core.engine.excitation import CrankMotion
    from piston_vib_core.models.secondary.stream import STEP_OUTPUTS

    fmu = tmp_path / "v2.fmu"
    args = ["fmu", "-o", str(fmu), "--preset", "moto_v2_90", "--model", "secondary", "--excitation", "engine"]
    for key, value in SECONDARY_SET.items():
        args += ["--set", f"{key}={json.dumps(value)}"]
    proc = run_cli(*args)
    assert proc.returncode == 0, proc.stderr
    time_only = np.zeros(2, [("time", "f8")])
    steps = 600
    res, _ = _simulate(target_python, fmu, time_only, {"rpm": 3000.0, "speed_variation": 0.02}, tmp_path,
                       steps * H, H)  # fmt: skip
    t = res["time"][1:]
    theta, omega, _ = CrankMotion(3000.0, 0.02, 0.5).at(t)
    params = load_preset("moto_v2_90", **SECONDARY_SET)
    engine = EngineStream(params, "secondary")
    want = engine.process(t, theta, np.zeros(t.size), omega)
    for k, cylinder in enumerate(want.cylinders, start=1):
        _close(res[f"cylinder_{k}.x_m"][1:], cylinder.x_m, f"cylinder_{k}.x_m")
        _close(res[f"cylinder_{k}.Fx_N"][1:], cylinder.fx_n, f"cylinder_{k}.Fx_N")
        for name in ("e_top_m", "tilt_rad", "F_film_N", "h_min_m"):
            _close(res[f"cylinder_{k}.{name}"][1:], cylinder.extra[name], f"cylinder_{k}.{name}")
        assert f"cylinder_{k}.{STEP_OUTPUTS[0]}" in res.dtype.names
    _close(res["F_shake_z_N"][1:], want.engine["F_shake_z_N"], "F_shake_z_N")
    _close(res["F_side_sum_N"][1:], want.engine["F_side_sum_N"], "F_side_sum_N")
    # each cylinder's last complete cycle (3000 rpm over 0.15 s: 3.75 cycles, cylinder 2 fires 270 deg later)
    for k, stream in enumerate(engine.streams, start=1):
        blocks = [b for b in stream.pop_cycle_summaries() if b.get("complete")]
        assert blocks, k
        got = res[f"cylinder_{k}.last_cycle.fmep_pa"]
        assert got[-1] == pytest.approx(blocks[-1]["fmep_pa"], rel=1e-12), k
        assert got[0] == 0.0


def test_motored_engine_fmu_runs_every_cylinder_without_heat_release(target_python: Path, tmp_path: Path) -> None:
    """lu2018_i4 under the engine excitation with fired false: every cylinder on its motored pressure (heat
    release 0, also where a cylinder has its own), as EngineStream of the motored parameters."""
    from piston_vib_core.engine.engine_stream import EngineStream
    from piston_vib_core.engine.excitation import CrankMotion
    from piston_vib_core.params import from_mapping

    fmu = tmp_path / "motored.fmu"
    proc = run_cli("fmu", "-o", str(fmu), "--preset", "lu2018_i4", "--model", "squeeze", "--excitation", "engine",
                   "--set", "cylinder_2.heat_release_j=3000")  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    time_only = np.zeros(2, [("time", "f8")])
    res, _ = _simulate(target_python, fmu, time_only, {"fired": False}, tmp_path, N * H * 4, H * 4)
    t = res["time"][1:]
    theta, omega, _ = CrankMotion(1680.0).at(t)  # the preset's operating point: the FMU's rpm start value
    values = {**load_preset("lu2018_i4").to_dict(), "heat_release_j": 0.0, "cylinder_2.heat_release_j": 0.0}
    want = EngineStream(from_mapping(values), "squeeze").process(t, theta, np.zeros(t.size), omega)
    fired = EngineStream(load_preset("lu2018_i4"), "squeeze").process(t, theta, np.zeros(t.size), omega)
    for name in ("T_reaction_N_m", "F_side_sum_N"):
        _close(res[name][1:], want.engine[name], name)
        assert np.abs(fired.engine[name] - want.engine[name]).max() > 0.1 * np.abs(want.engine[name]).max()
    _close(res["cylinder_2.Fx_N"][1:], want.cylinders[1].fx_n, "cylinder_2.Fx_N")


def test_engine_fmu_model_description(target_python: Path, tmp_path: Path) -> None:
    from piston_vib_core.engine.shaking import OUTPUT_COLUMNS

    fmu = tmp_path / "engine.fmu"
    proc = run_cli("fmu", "-o", str(fmu), "--preset", "lu2018_i4", "--model", "squeeze",
                   "--set", "cylinder_3.clearance_m=60e-6")  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    root = _validated_description(target_python, fmu, tmp_path)
    variables = root.findall("ModelVariables/ScalarVariable")
    by_causality = _by_causality(variables)
    cylinders = [f"cylinder_{k}." for k in range(1, 5)]
    assert by_causality["input"] == ["theta_rad", "omega_rad_s", *(c + "pressure_pa" for c in cylinders)]
    assert by_causality["output"] == [c + name for c in cylinders for name in BASIC] + list(OUTPUT_COLUMNS)
    parameters = set(by_causality["parameter"])
    assert {c + "use_pressure_input" for c in cylinders} <= parameters
    assert {"cylinder_3.clearance_m", "heat_release_j", "clearance_m"} <= parameters  # the model's pressures
    assert not {"cylinders", "layout", "firing_order", "crank_throw_deg", "use_omega_input", "torque_n_m"} & (
        parameters | set(by_causality["input"])
    )
    starts = {v.get("name"): v[0].get("start") for v in variables}
    assert float(starts["cylinder_3.clearance_m"]) == 60e-6
    assert starts["cylinder_1.use_pressure_input"] == "false"
    unit = {v.get("name"): v.find("Real").get("unit") for v in variables if v.find("Real") is not None}
    assert unit["M_shake_y_N_m"] == "N m" and unit["cylinder_2.pressure_pa"] == "Pa"
    # docs/fmu.md lists the engine's inputs and outputs (cylinder K's as cylinder_K.<name>)
    listed = _doc_units()
    for name in [*by_causality["input"], *by_causality["output"]]:
        own = name.split(".", 1)[1] if name.startswith("cylinder_") else name
        key = "cylinder_K." + own if own == "pressure_pa" else own
        assert key in listed, f"docs/fmu.md does not list {key}"
        assert listed[key] == (unit.get(name) or "1"), name


def test_engine_fmu_refuses_what_it_does_not_read(tmp_path: Path) -> None:
    out = tmp_path / "engine.fmu"
    assert_one_line_error(
        run_cli("fmu", "-o", str(out), "--preset", "lu2018_i4", "--model", "squeeze", "--set", "harmonics=50"),
        "--set harmonics: not used by the squeeze model's FMU",
    )
    assert_one_line_error(
        run_cli("fmu", "-o", str(out), "--preset", "moto_127cc", "--set", "heat_release_j=300"),
        "--set heat_release_j: not used by the seed model's FMU (excitation inputs)",
    )
    assert not out.exists()


# --- a clean exit of the host, whatever its thread settings ----------------------------------------


@pytest.mark.timeout(1500)
def test_the_host_exits_cleanly_40_runs_with_default_blas_threads(target_python: Path, tmp_path: Path) -> None:
    fmu = _build(tmp_path, "squeeze", pressure=True)
    rec = _inputs(True)[:101]
    assert "OPENBLAS_NUM_THREADS" not in _target_env()
    codes = []
    for _ in range(40):
        proc = _simulate_proc(target_python, fmu, rec, {}, tmp_path)
        codes.append(proc.returncode)
        assert proc.returncode >= 0, f"run {len(codes)}: signal {-proc.returncode}: {proc.stderr[-1500:]}"
        assert proc.returncode == 0, proc.stderr[-3000:]
    assert codes == [0] * 40


# At exit, pythonfmu's binary frees its interpreter state (a static shared_ptr's destructor) and
# then resets that pointer again from its ELF destructor (`_dl_fini` -> finalizePythonInterpreter),
# writing into the freed block (docs/fmu.md). The FMU resets it itself at the host's Python exit
# (export/fmu_exit.py): seen from a debugger, that reset finds the state alive, and the ELF
# destructor's finds it empty. Deterministic, where the abort it prevents comes in some runs only.
_GDB = """set pagination off
set breakpoint pending on
set print thread-events off
break finalizePythonInterpreter
commands
silent
printf "RESET state=%#lx\\n", *(long*)((char*)&'(anonymous namespace)::pyState' + 8)
bt 2
continue
end
run
"""


@pytest.mark.timeout(900)
def test_the_binarys_interpreter_state_is_released_before_its_destructors_run(
    target_python: Path, tmp_path: Path
) -> None:
    gdb = shutil.which("gdb")
    if gdb is None:
        pytest.skip("gdb is not installed")
    fmu = _build(tmp_path, "squeeze", pressure=True)
    rec = _inputs(True)[:21]
    np.save(tmp_path / "inputs.npy", rec)
    (tmp_path / "gdb.cmd").write_text(_GDB)
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    args = [str(fmu), str(tmp_path / "inputs.npy"), "{}", str(tmp_path / "out.npy")]
    proc = subprocess.run(
        [gdb, "-nx", "-batch", "-x", str(tmp_path / "gdb.cmd"), "--args", str(target_python), "-c", _SIMULATE, *args],
        capture_output=True, text=True, cwd=run_dir, env=_target_env(), timeout=900, check=False,
    )  # fmt: skip
    out = proc.stdout + proc.stderr
    if "ptrace: Operation not permitted" in out:
        pytest.skip("gdb may not trace processes here")
    assert "exited normally" in out, out[-3000:]
    assert (tmp_path / "out.npy").exists()
    resets = []  # (state pointer, caller) of each call of finalizePythonInterpreter
    lines = out.splitlines()
    for i, line in enumerate(lines):
        if line.startswith("RESET state="):
            caller = next((x for x in lines[i + 1 : i + 4] if x.startswith("#1")), "")
            resets.append((int(line.split("=", 1)[1], 16), caller))
    assert len(resets) == 2, out[-3000:]
    (ours, ours_caller), (elf, elf_caller) = resets
    assert ours != 0 and "_dl_call_fini" not in ours_caller  # the FMU's own reset: the state alive
    assert elf == 0 and "_dl_call_fini" in elf_caller  # the binary's ELF destructor: nothing left to free


# After a failed call (here: an invalid parameter at fmi2ExitInitializationMode, which returns
# fmi2Fatal), FMI allows one more call, fmi2FreeInstance. pythonfmu's error path has released the
# slave's class, the slave and its log list already and fmi2FreeInstance releases them again; the
# FMU takes those references before the exception leaves it (export/fmu_exit.py). Python's debug
# allocator fills freed objects, so a second release of a freed object crashes here every time.
_FREE_AFTER_FATAL = """
import gc, sys
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

md = read_model_description(sys.argv[1])
vr = {v.name: v.valueReference for v in md.modelVariables}
fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(sys.argv[1]),
                modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bad")
fmu.instantiate()
fmu.setupExperiment(startTime=0.0)
fmu.enterInitializationMode()
fmu.setReal([vr["crank_radius_m"]], [5.0])
try:
    fmu.exitInitializationMode()
except FMICallException as exc:
    print("status", exc.status)
gc.collect()  # what the error path left to the collector is collected
fmu.freeInstance()
gc.collect()
print("freed")
"""


def test_freeing_the_instance_after_a_failed_initialisation_is_clean(target_python: Path, tmp_path: Path) -> None:
    fmu = _build(tmp_path, "squeeze")
    env = {**_target_env(), "PYTHONMALLOC": "debug"}
    proc = subprocess.run(
        [str(target_python), "-c", _FREE_AFTER_FATAL, str(fmu)],
        capture_output=True, text=True, cwd=tmp_path, env=env, timeout=300, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, f"exit {proc.returncode}: {proc.stderr[-3000:]}"
    assert proc.stdout.split() == ["status", "4", "freed"]  # fmi2Fatal, then a clean free and exit
