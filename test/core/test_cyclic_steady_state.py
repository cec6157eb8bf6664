"""The model-agnostic periodic steady state (cyclic.py) and `solve --method periodic` for squeeze."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import piston_vib_core as pv
from piston_vib_core.core_types import StreamOutput
from piston_vib_core.cyclic import CycleExcitation, lateral_change_ratio, run_to_steady_state
from piston_vib_core.models.seed import seed_coefficients, seed_forces
from piston_vib_core.stream import make_stream
from piston_vib_core.time_domain import SteadyStateWarning, engine_excitation

MOTO = pv.load_preset("moto_127cc")
EXE = Path(sys.prefix) / "bin" / "piston-vib"
# A seed model whose lateral DOF forgets its start in ~0.5 s (a stiff spring), so that cycling
# to the periodic state is practical and the exact periodic state is known (periodic.py).
FAST_SEED = pv.load_preset("seed_127cc").replace(stiffness_x_n_per_m=1.0e5, stiffness_y_n_per_m=2.0e3)


def _seed_cycle(params: pv.PistonParams) -> tuple[CycleExcitation, dict]:
    exc = engine_excitation(params, 1200.0, 1, 400)
    cycle = CycleExcitation.from_arrays(
        exc["t_s"], exc["theta_rad"], exc["torque_n_m"], exc["cycle_s"], 4 * math.pi, exc["omega_rad_s"],
        exc["pressure_pa"],
    )  # fmt: skip
    return cycle, exc


def test_linear_stream_converges_to_the_exact_periodic_state() -> None:
    """On the (linear) seed stream, the cycles converge geometrically to the exact periodic state
    of its forces; the driver stops within the tolerance, and its estimate of what is left
    bounds the true distance."""
    cycle, exc = _seed_cycle(FAST_SEED)
    made = []

    def make():  # -> PistonStream
        made.append(1)
        return make_stream(FAST_SEED)

    tol = 1e-6
    run = run_to_steady_state(make, cycle, lateral_change_ratio(FAST_SEED.clearance_m), tol, 400)
    rep = run.report
    assert len(made) == 1  # one stream, its state carried from cycle to cycle
    assert rep.converged and rep.change <= tol and rep.cycles == len(rep.changes) + 1
    assert rep.changes[-2] > tol  # it stopped at the first cycle within the tolerance
    coeffs = seed_coefficients(FAST_SEED)
    fx, _ = seed_forces(exc["theta_rad"], exc["torque_n_m"], FAST_SEED, exc["pressure_pa"])
    x_exact, _ = pv.periodic_steady_state(coeffs.system_x, exc["t_s"], fx, exc["cycle_s"], hold="foh")
    error = np.abs(run.output.x_m - x_exact).max() / FAST_SEED.clearance_m
    # Geometric convergence: what is left is change r / (1 - r); the estimate says the same.
    assert rep.remaining_estimate is not None
    assert 0.3 * rep.remaining_estimate < error < 3.0 * rep.remaining_estimate
    assert run.output.t_s[0] == pytest.approx(exc["t_s"][0] + (rep.cycles - 1) * exc["cycle_s"])


def test_not_converged_is_reported_not_raised() -> None:
    cycle, _ = _seed_cycle(FAST_SEED)
    run = run_to_steady_state(lambda: make_stream(FAST_SEED), cycle, lateral_change_ratio(1e-3), 1e-12, 3)
    assert not run.report.converged and run.report.cycles == 3 and len(run.report.changes) == 2
    d = run.report.to_dict()
    assert set(d) >= {"converged", "cycles", "change", "tolerance", "max_cycles", "changes", "remaining_estimate"}
    with pytest.raises(ValueError, match="tolerance"):
        run_to_steady_state(lambda: make_stream(FAST_SEED), cycle, lateral_change_ratio(1e-3), 0.0, 3)
    with pytest.raises(ValueError, match="period"):
        CycleExcitation.from_arrays([0.0, 0.2], [0.0, 1.0], [0.0, 0.0], 0.1, 2 * math.pi)


def test_custom_measure_sees_consecutive_cycles() -> None:
    cycle, _ = _seed_cycle(FAST_SEED)
    seen: list[tuple[float, float]] = []

    def measure(previous: StreamOutput, current: StreamOutput) -> float:
        """y change in metres"""
        seen.append((float(previous.t_s[0]), float(current.t_s[0])))
        return float(np.abs(current.y_m - previous.y_m).max())

    run = run_to_steady_state(lambda: make_stream(FAST_SEED), cycle, measure, 1e-9, 500)
    period = cycle.period_s
    assert all(b - a == pytest.approx(period) for a, b in seen)
    assert run.report.measure == "y change in metres" and run.report.converged


def test_squeeze_periodic_state_repeats_and_matches_a_long_run_from_rest() -> None:
    sol = pv.solve(MOTO, model="squeeze", method="periodic")
    rep = sol.info["periodic"]
    assert sol.method == "periodic" and rep["converged"] and rep["change"] <= MOTO.periodic_tol_ratio
    assert 5 < rep["cycles"] < 60  # the "about 30 cycles" from rest, stopped at 1e-4 c
    assert sol.t_s[0] == 0.0 and sol.t_s.size == 2000  # times of the first cycle
    # A run from rest over many more cycles ends on the same cycle (to a few tolerances).
    long = pv.solve(MOTO, model="squeeze", method="time", periods=60)
    last = long.x_m[-2000:]
    assert np.abs(sol.x_m - last).max() < 5 * MOTO.periodic_tol_ratio * MOTO.clearance_m
    # ... and the third cycle from rest (the old README figure) is far from it.
    third = long.x_m[4000:6000]
    assert np.abs(sol.x_m).max() - np.abs(third).max() > 0.1 * np.abs(sol.x_m).max()


def test_squeeze_periodic_warns_when_it_cannot_converge() -> None:
    params = MOTO.replace(max_cycles=3)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sol = pv.solve(params, model="squeeze", method="periodic")
    assert any(issubclass(w.category, SteadyStateWarning) for w in caught)
    assert not sol.info["periodic"]["converged"] and sol.info["periodic"]["cycles"] == 3


def test_seed_has_exact_not_periodic() -> None:
    with pytest.raises(ValueError, match="exact"):
        pv.solve(MOTO, model="seed", method="periodic")
    with pytest.raises(ValueError, match="time, periodic"):
        pv.solve(MOTO, model="squeeze", method="fourier")


def test_cli_periodic_writes_the_report_and_exits_3_when_not_converged(
    tmp_path: Path, subprocess_env: dict[str, str]
) -> None:
    def run(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [str(EXE), "solve", "--preset", "moto_127cc", "--model", "squeeze", "--method", "periodic", *args],
            capture_output=True, text=True, env=subprocess_env, timeout=120, check=False,
        )  # fmt: skip

    ok = run("--out", str(tmp_path / "ok"))
    assert ok.returncode == 0, ok.stderr
    summary = json.loads((tmp_path / "ok" / "summary.json").read_text())
    rep = summary["periodic"]
    assert rep["converged"] and rep["tolerance"] == MOTO.periodic_tol_ratio and rep["cycles"] >= 2
    assert rep["change"] <= rep["tolerance"] and len(rep["changes"]) == rep["cycles"] - 1
    assert "periodic:" in ok.stdout and (tmp_path / "ok" / "solution.csv").is_file()
    bad = run("--set", "max_cycles=2", "--out", str(tmp_path / "bad"))
    assert bad.returncode == 3
    lines = bad.stderr.strip().splitlines()
    assert len(lines) == 1 and "no periodic steady state after 2 cycles" in lines[0]
    assert (tmp_path / "bad" / "solution.csv").is_file()  # the last cycle is still written
    seed = subprocess.run(
        [str(EXE), "solve", "--method", "periodic", "--out", str(tmp_path / "s")],
        capture_output=True, text=True, env=subprocess_env, timeout=120, check=False,
    )  # fmt: skip
    assert seed.returncode == 2 and "--method exact" in seed.stderr
