"""KPIs of a solution (shared by `solve` and `sweep`), the load targets, and one case end to end."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import piston_vib_core as pv
from piston_vib_core.engine.load import (
    engine_cylinder_params,
    heat_release_for_imep,
    heat_release_for_peak_pressure,
    imep_pa,
    peak_pressure_pa,
)
from piston_vib_core.results.kpis import MODEL_KPIS, kpis
from piston_vib_core.time_domain import engine_excitation
from piston_vib_ros.sweep.cases import Case, CaseSettings, run_case

EXE = Path(sys.prefix) / "bin" / "piston-vib"
SLAPPY = pv.load_preset("moto_127cc", clearance_m=200e-6, viscosity_pa_s=3e-5, film_model="full")


def test_seed_kpis_are_its_steady_state_motion() -> None:
    sol = pv.solve(pv.load_preset("seed_127cc"), method="exact")
    k = kpis(sol)
    assert list(k) == list(MODEL_KPIS["seed"])
    assert k["side_force_max_abs_n"] == sol.peaks()["fx_max_abs_n"]
    assert k["lateral_displacement_max_abs_m"] == pytest.approx(0.0318, rel=0.01)  # README: mean 3.18 cm
    assert k["lateral_displacement_mean_m"] == pytest.approx(float(sol.x_m.mean()))
    assert k["eccentricity_max_abs"] == pytest.approx(k["lateral_displacement_max_abs_m"] / 0.5e-3)


def test_time_run_kpis_come_from_the_last_period_only() -> None:
    sol = pv.solve(pv.load_preset("seed_127cc"), method="time", periods=4, samples_per_period=400)
    last = slice(3 * 400, 4 * 400)
    k = kpis(sol)
    # From rest the seed's x creeps up over many periods: the whole span's mean is far lower.
    assert k["lateral_displacement_mean_m"] == pytest.approx(float(sol.x_m[last].mean()), rel=1e-12)
    assert float(sol.x_m.mean()) < 0.9 * k["lateral_displacement_mean_m"]
    assert sol.summary()["kpi_window_s"] == pytest.approx([0.3, 0.4])


def test_squeeze_slap_kpis_count_the_last_cycles_impacts() -> None:
    sol = pv.solve(SLAPPY, model="squeeze", method="time", periods=3, samples_per_period=2000)
    k = kpis(sol)
    assert list(k) == list(MODEL_KPIS["squeeze"])
    cycle_s = 4 * np.pi / (2 * np.pi * 3000 / 60)
    last = [ev for ev in sol.info["slap_events"] if ev["t_s"] >= 2 * cycle_s - 1e-12]
    assert len(sol.info["slap_events"]) > len(last) >= 1  # earlier cycles slap too: they are not counted
    assert k["slap_count"] == len(last)
    v = [ev["impact_speed_m_per_s"] for ev in last]
    assert k["impact_velocity_max_m_per_s"] == max(v)
    assert k["impact_energy_max_j"] == pytest.approx(0.5 * SLAPPY.mass_lateral_kg * max(v) ** 2, rel=1e-12)
    assert k["transverse_kinetic_energy_j"] == pytest.approx(sum(0.5 * SLAPPY.mass_lateral_kg * u**2 for u in v))
    x = sol.x_m[-2000:]
    assert k["min_film_m"] == pytest.approx(SLAPPY.clearance_m - np.abs(x).max()) and k["min_film_m"] < 0  # in contact


def test_no_slap_gives_zero_impacts_and_a_positive_film() -> None:
    sol = pv.solve(pv.load_preset("moto_127cc"), model="squeeze", method="time", periods=2, samples_per_period=1000)
    k = kpis(sol)
    assert k["slap_count"] == 0 and k["impact_velocity_max_m_per_s"] == 0.0 and k["transverse_kinetic_energy_j"] == 0.0
    assert 0 < k["min_film_m"] < 22e-6


def test_a_non_finite_kpi_is_an_error() -> None:
    sol = pv.solve(pv.load_preset("seed_127cc"), method="exact")
    sol.x_m = sol.x_m.copy()
    sol.x_m[3] = np.nan
    with pytest.raises(ValueError, match="non-finite KPI"):
        kpis(sol)


@pytest.mark.parametrize("target", [30e5, 49.7e5, 80e5])
def test_peak_pressure_target_is_met(target: float) -> None:
    params = engine_cylinder_params(pv.load_preset("moto_127cc"))
    q = heat_release_for_peak_pressure(params, target)
    assert peak_pressure_pa(params.replace(heat_release_j=q)) == pytest.approx(target, rel=1e-9)
    # Independently: the excitation's own pressure samples, 0.036 deg apart, peak at the target.
    exc = engine_excitation(pv.load_preset("moto_127cc"), 3000.0, 1, 20000, heat_release_j=q)
    assert float(exc["pressure_pa"].max()) == pytest.approx(target, rel=2e-5)


@pytest.mark.parametrize("target", [3e5, 8e5, 12e5])
def test_imep_target_is_met(target: float) -> None:
    base = pv.load_preset("moto_127cc")
    params = engine_cylinder_params(base)
    q = heat_release_for_imep(params, target)
    assert imep_pa(params.replace(heat_release_j=q)) == pytest.approx(target, rel=1e-9)
    # Independently: the cycle integral of p dV from the excitation's samples and the exact kinematics.
    exc = engine_excitation(base, 3000.0, 1, 36000, heat_release_j=q)
    theta = np.append(exc["theta_rad"], 4 * np.pi)
    p = np.append(exc["pressure_pa"], exc["pressure_pa"][0])
    rc, rod, area = base.crank_radius_m, base.rod_length_m, base.piston_area_m2
    y_pin = rc * np.cos(theta) + np.sqrt(rod**2 - (rc * np.sin(theta)) ** 2)
    volume = area * (rc + rod - y_pin)
    imep = float(np.sum(0.5 * (p[1:] + p[:-1]) * np.diff(volume)) / (2 * rc * area))
    assert imep == pytest.approx(target, rel=1e-4)


def test_loads_below_the_motored_cycle_are_refused() -> None:
    params = engine_cylinder_params(pv.load_preset("moto_127cc"))
    with pytest.raises(ValueError, match="below the motored peak"):
        heat_release_for_peak_pressure(params, 10e5)
    with pytest.raises(ValueError, match="below the motored IMEP"):
        heat_release_for_imep(params, -1e5)


def test_a_case_with_a_load_solves_at_that_load() -> None:
    base = pv.load_preset("moto_127cc")
    settings = CaseSettings("squeeze", "time", "engine", 1000, 2, None, base.to_dict(), {"rpm": 2500.0})
    res = run_case(settings, Case(0, "k", {"peak_pressure_pa": 60e5, "clearance_m": 30e-6}))
    assert res.status == "ok", res.reason
    q = heat_release_for_peak_pressure(engine_cylinder_params(base), 60e5)
    assert res.heat_release_j == q
    ref = pv.solve(base.replace(clearance_m=30e-6), model="squeeze", method="time", periods=2, samples_per_period=1000,
                   rpm=2500.0, heat_release_j=q)  # fmt: skip
    assert res.kpis == kpis(ref)
    failed = run_case(settings, Case(1, "k2", {"peak_pressure_pa": 5e5, "clearance_m": 30e-6}))
    assert failed.status == "failed" and "below the motored peak" in failed.reason and failed.kpis == {}
    bad = run_case(settings, Case(2, "k3", {"rod_length_m": 0.02}))  # shorter than the crank radius
    assert bad.status == "failed" and "rod_length_m=0.02" in bad.reason and "crank_radius_m" in bad.reason


def test_solve_writes_the_same_kpis_into_summary_json(tmp_path: Path, subprocess_env: dict[str, str]) -> None:
    """(The seed's: test_cli_solve.)"""
    args = ["--model", "squeeze", "--preset", "moto_127cc", "--periods", "2", "--samples", "1000"]
    res = subprocess.run([str(EXE), "solve", *args, "--out", str(tmp_path)], capture_output=True, text=True,
                         env=subprocess_env, timeout=120, check=False)  # fmt: skip
    assert res.returncode == 0, res.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    ref = pv.solve(pv.load_preset("moto_127cc"), model="squeeze", method="time", periods=2, samples_per_period=1000)
    assert summary["kpis"] == kpis(ref)  # JSON keeps floats exactly
    assert summary["kpi_window_s"] == pytest.approx([0.04, 0.08])


def test_a_model_without_a_kpi_list_reports_the_motion_kpis() -> None:
    sol = pv.solve(pv.load_preset("seed_127cc"), method="exact")
    sol.model = "a_new_model"  # not in MODEL_KPIS yet: solve's summary.json must still be written
    assert list(kpis(sol)) == list(MODEL_KPIS["seed"]) and "kpis" in sol.summary()


def test_an_unconverged_periodic_solve_fails_its_case_and_warnings_go_into_the_row(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import warnings

    import piston_vib_ros.sweep.cases as cases

    real = cases.solve

    def unconverged(*args: object, **kwargs: object) -> pv.Solution:
        sol = real(*args, **kwargs)  # type: ignore[arg-type]
        sol.info["periodic"] = {"converged": False, "cycles": 200, "change": 3e-3, "tolerance": 1e-4}
        return sol

    def warns(*args: object, **kwargs: object) -> pv.Solution:
        warnings.warn("the film table was extrapolated", RuntimeWarning, stacklevel=1)
        return real(*args, **kwargs)  # type: ignore[arg-type]

    settings = CaseSettings("seed", "exact", "step", 400, 1, None, pv.PistonParams().to_dict())
    monkeypatch.setattr(cases, "solve", unconverged)
    res = run_case(settings, Case(0, "k", {"clearance_m": 3e-4}))
    assert (
        res.status == "failed" and res.reason == "no periodic steady state (cycles 200, change 0.003, tolerance 0.0001)"
    )
    monkeypatch.setattr(cases, "solve", warns)
    res = run_case(settings, Case(0, "k", {"clearance_m": 3e-4}))
    assert res.status == "ok" and res.reason == "warning: the film table was extrapolated" and res.kpis
