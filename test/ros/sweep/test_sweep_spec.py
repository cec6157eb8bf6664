"""The sweep's spec and plan: validation (one line naming the key), sampling, what applies to what."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from sweep_util import environ, run_sweep, write_spec

import piston_vib_core as pv
from piston_vib_core.solve import MODEL_METHODS
from piston_vib_core.time_domain import SteadyStateWarning
from piston_vib_ros.sweep.cases import SOLVE_METHODS, solve_method_for
from piston_vib_ros.sweep.quantities import NOT_READ, SWITCHED, switched_off
from piston_vib_ros.sweep.sampling import plan
from piston_vib_ros.sweep.spec import SpecError, load_spec, parse_spec

HERE = Path(".")
BASE: dict[str, Any] = {"preset": "seed_127cc", "vary": {"clearance_m": [1e-4, 2e-4]}}


DROP = object()  # a key of BASE left out


def spec(**changes: Any) -> Any:
    return parse_spec({k: v for k, v in {**BASE, **changes}.items() if v is not DROP}, HERE)


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"vary": {"clearence_m": [1e-4]}}, "vary.clearence_m: unknown quantity (did you mean clearance_m?)"),
        ({"methd": "exact"}, "methd: unknown key (did you mean method?)"),
        ({"vary": {"clearance_m": []}}, "vary.clearance_m: empty list"),
        ({"vary": {"clearance_m": [1e-4, -1.0]}}, "vary.clearance_m[1]=-1.0: a finite number in (0, 0.01] [m]"),
        ({"vary": {"clearance_m": {"from": 1e-5, "to": 1.0, "count": 3}}}, "vary.clearance_m.to=1.0"),
        ({"vary": {"clearance_m": {"from": 1e-5, "to": 1e-4}}}, "vary.clearance_m.count=None"),
        ({"vary": {"clearance_m": {"from": 1e-5, "to": 1e-4, "count": 3, "step": 1}}}, "vary.clearance_m.step"),
        ({"vary": {"clearance_m": [1e-4, 1e-4]}}, "vary.clearance_m: repeated values"),
        ({"vary": {"oil_grade": {"from": 1, "to": 2, "count": 2}}}, "oil_grade takes a list of values"),
        ({"vary": {"oil_grade": ["SAE30", "SAE99"]}}, "vary.oil_grade[1]='SAE99': one of"),
        ({"vary": {}}, "vary: must map at least one quantity"),
        ({"vary": {"rpm": [1000, 2000]}}, "rpm: applies to the engine excitation only"),
        ({"model": "tertiary"}, "model='tertiary': not available in this build"),
        ({"model": "secondary", "excitation": "step"}, "the secondary model runs under the engine excitation only"),
        (
            {"model": "secondary", "excitation": "engine", "set": {"skirt_top_from_pin_m": 0.05}},
            "the secondary model: invalid parameter skirt_top_from_pin_m=0.05",
        ),
        (
            {"excitation": "engine", "set": {"heat_release_j": 200.0}, "vary": {"peak_pressure_pa": [4e6, 5e6]}},
            "give the load one way",
        ),
        (
            {"method": "magic"},
            "method 'magic': the seed model under the step excitation has fourier, exact, time, periodic",
        ),
        (
            {"excitation": "engine", "method": "fourier"},
            "method 'fourier': the seed model under the engine excitation has",
        ),
        ({"periods": 3}, "periods: applies to method time only"),
        ({"harmonics": 20}, "harmonics: applies to method fourier only"),
        ({"samples": 7}, "samples=7: must be an even integer >= 4"),
        ({"sample": {"kind": "grid", "n": 4}}, "sample.n: does not apply to grid sampling"),
        ({"sample": {"kind": "lhs"}}, "sample.n=None: lhs sampling needs an integer n >= 1"),
        ({"sample": {"kind": "halton", "n": 4}}, "sample.kind='halton'"),
        (
            {"sample": {"kind": "lhs", "n": 4}, "vary": {"clearance_m": {"from": 1e-5, "to": 1e-4, "count": 3}}},
            "vary.clearance_m.count: does not apply to lhs sampling",
        ),
        ({"set": {"clearance_m": 1e-4}}, "clearance_m: both in set and in vary"),
        ({"set": {"oil_temperature_c": 500.0}}, "set.oil_temperature_c=500.0"),
        ({"vary": {"film_model": ["full", "half"]}}, "film_model: not used by the seed model under the step"),
        ({"set": {"max_cycles": 50}}, "max_cycles: not used by the seed model under the step excitation (exact)"),
        (
            {"vary": {"piston_temperature_c": [100.0, 200.0]}},
            "piston_temperature_c: not used: the thermal clearance is off",
        ),
        ({"preset": "nope"}, "preset: invalid parameter preset='nope': unknown preset"),
        ({"params": "x.yaml"}, "preset and params: give one of them"),
        ({"preset": DROP, "params": "/nonexistent.yaml"}, "params: invalid parameter params_file='/nonexistent.yaml'"),
    ],
)
def test_a_bad_spec_is_one_error_naming_the_key(changes: dict[str, Any], message: str) -> None:
    with pytest.raises(SpecError) as info:
        spec(**changes)
    text = str(info.value)
    assert message in text and "\n" not in text, text


def test_load_quantities_exclude_each_other_and_need_the_engine() -> None:
    moto = {"preset": "moto_127cc", "model": "squeeze", "method": "time"}
    with pytest.raises(SpecError, match="peak_pressure_pa and imep_pa: give the load one way"):
        parse_spec({**moto, "vary": {"peak_pressure_pa": [5e6]}, "set": {"imep_pa": 8e5}}, HERE)
    with pytest.raises(SpecError, match="peak_pressure_pa: applies to the engine excitation only"):
        parse_spec({**moto, "excitation": "step", "vary": {"peak_pressure_pa": [5e6, 6e6]}}, HERE)
    with pytest.raises(SpecError, match="step_force_n: not used by the squeeze model under the engine"):
        parse_spec({**moto, "vary": {"step_force_n": [1.0, 2.0]}}, HERE)


def test_grid_is_every_combination_first_axis_slowest() -> None:
    s = parse_spec(
        {
            "preset": "seed_127cc",
            "vary": {"clearance_m": {"from": 1e-4, "to": 4e-4, "count": 4}, "oil_temperature_c": [40.0, 80.0]},
        },
        HERE,
    )
    cases = plan(s)
    assert [c.index for c in cases] == list(range(8))
    assert [c.values["clearance_m"] for c in cases] == [1e-4, 1e-4, 2e-4, 2e-4, 3e-4, 3e-4, 4e-4, 4e-4]
    assert [c.values["oil_temperature_c"] for c in cases[:2]] == [40.0, 80.0]
    assert len({c.key for c in cases}) == 8
    assert [c.key for c in plan(s)] == [c.key for c in cases]  # stable


def test_log_range_and_integer_quantity() -> None:
    s = spec(vary={"clearance_m": {"from": 1e-5, "to": 1e-3, "count": 3, "scale": "log"}})
    assert [c.values["clearance_m"] for c in plan(s)] == pytest.approx([1e-5, 1e-4, 1e-3], rel=1e-12)
    s = spec(method="fourier", vary={"harmonics": {"from": 5, "to": 20, "count": 4}})
    assert [c.values["harmonics"] for c in plan(s)] == [5, 10, 15, 20]
    with pytest.raises(SpecError, match="integer values between 1 and 3 repeat"):
        spec(method="fourier", vary={"harmonics": {"from": 1, "to": 3, "count": 5}})


@pytest.mark.parametrize("kind", ["lhs", "sobol"])
def test_lhs_and_sobol_cover_the_ranges_reproducibly(kind: str) -> None:
    vary = {
        "clearance_m": {"from": 1e-4, "to": 3e-4},
        "oil_temperature_c": {"from": 20.0, "to": 120.0, "scale": "log"},
        "oil_grade": ["SAE30", "SAE10W40"],
    }
    s = spec(vary=vary, sample={"kind": kind, "n": 64, "seed": 7})
    cases = plan(s)
    assert len(cases) == 64
    c = np.array([case.values["clearance_m"] for case in cases])
    t = np.array([case.values["oil_temperature_c"] for case in cases])
    assert c.min() >= 1e-4 and c.max() <= 3e-4 and t.min() >= 20.0 and t.max() <= 120.0
    # Space-filling: each quarter of each range holds a quarter of the points (exact for LHS,
    # and for a scrambled Sobol sequence of 2^6 points).
    quarters = np.floor((c - 1e-4) / 2e-4 * 4).astype(int)
    assert np.bincount(quarters, minlength=4).tolist() == [16, 16, 16, 16]
    assert np.bincount(np.floor(np.log(t / 20.0) / np.log(6.0) * 4).astype(int), minlength=4).tolist() == [16] * 4
    assert sorted({case.values["oil_grade"] for case in cases}) == ["SAE10W40", "SAE30"]
    assert [case.values for case in plan(s)] == [case.values for case in cases]
    other = plan(spec(vary=vary, sample={"kind": kind, "n": 64, "seed": 8}))
    assert [case.values for case in other] != [case.values for case in cases]


@pytest.mark.slow
def test_method_table_agrees_with_the_core() -> None:
    """Every (model, excitation, method) the sweep offers is one solve() runs."""
    params = pv.load_preset("moto_127cc", max_cycles=4)  # runs the method; convergence is not the point here
    for (model, excitation), methods in SOLVE_METHODS.items():
        for method in methods:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", SteadyStateWarning)
                p = params.replace(grid_circumferential=5, grid_axial=7) if model == "secondary" else params
                sol = pv.solve(
                    p, model=model, excitation=excitation, method=solve_method_for(model, excitation, method),
                    samples_per_period=400, periods=1,
                )  # fmt: skip
            assert sol.model == model and np.isfinite(sol.x_m).all()
    assert set(SOLVE_METHODS) == set(MODEL_METHODS)
    assert solve_method_for("seed", "step", "periodic") == "exact"


@pytest.mark.parametrize(("model", "excitation"), sorted(NOT_READ))
@pytest.mark.slow
def test_parameters_refused_as_not_read_are_not_read(model: str, excitation: str) -> None:
    """Changing any of them leaves the solution unchanged, bit for bit (else refusing them is wrong)."""
    base = pv.load_preset("moto_127cc", film_model="full")
    if model == "secondary":  # a coarse film grid: what is read does not depend on it
        base = base.replace(grid_circumferential=5, grid_axial=7)
    method = "exact" if (model, excitation) == ("seed", "step") else "time"
    args = {"model": model, "excitation": excitation, "method": method, "samples_per_period": 400, "periods": 1}
    ref = pv.solve(base, **args)
    changes = {
        "film_model": "half", "film_eccentricity_model": "short", "film_min_thickness_m": 2e-6,
        "contact_stiffness_n_per_m": 1e8, "contact_damping_n_s_per_m": 10.0, "side_force_model": "lumped",
        "rod_inertia_cg_kg_m2": 1e-3, "crankcase_pressure_pa": 2e5, "dead_centre_window_rad": 0.1,
        "stiffness_ref_displacement_m": 0.1, "stiffness_angle_rad": 0.3, "stiffness_x_n_per_m": 50.0,
        "stiffness_y_n_per_m": 70.0, "step_force_n": 9.0, "step_period_s": 0.05, "mass_reciprocating_kg": 0.25,
        # the engine excitation's cylinder
        "compression_ratio": 10.0, "compression_exponent": 1.3, "expansion_exponent": 1.3, "intake_pressure_pa": 0.9e5,
        "exhaust_pressure_pa": 1.1e5, "heat_release_j": 250.0, "intake_close_deg": -150.0, "burn_start_deg": -20.0,
        "burn_duration_deg": 45.0, "wiebe_a": 6.0, "wiebe_m": 1.5, "exhaust_open_deg": 120.0, "blowdown_deg": 60.0,
        # the secondary model's
        "pin_offset_m": 0.5e-3, "cg_offset_lateral_m": 0.2e-3, "cg_offset_axial_m": 0.002, "skirt_top_from_pin_m": 0.01,
        "piston_inertia_kg_m2": 2e-4, "skirt_profile": "none", "skirt_barrel_crown_from_top_m": 0.012,
        "skirt_barrel_drop_top_m": 15e-6, "skirt_barrel_drop_bottom_m": 5e-6,
        "skirt_profile_table": [[0.0, 1e-5], [0.03, 0.0]], "skirt_ovality_m": 5e-6, "skirt_arc_rad": 1.0,
        "oil_film_inlet_m": 5e-6, "cavitation_model": "gumbel", "surface_roughness_m": 0.3e-6,
        "asperity_eta_beta_sigma": 0.05, "asperity_sigma_over_beta": 2e-3, "composite_modulus_pa": 5e10,
        "boundary_friction_coeff": 0.12, "asperity_f52": "exact", "friction_reg_speed_m_s": 0.02,
        "rod_lateral_inertia": False, "tilt_locked": True, "grid_circumferential": 9, "grid_axial": 13,
        "slap_arrival_gap_ratio": 0.3, "integrator_tolerance_scale": 30.0, "integrator_max_step_deg": 4.0,
        "film_solver": "table", "film_wedge": False, "film_flow": "axial_only",
        "skirt_friction_in_dynamics": False, "external_force_n": 5.0, "external_moment_n_m": 0.1,
        "slap_metric": "traverse_peak", "pin_friction_coefficient": 0.05, "pin_radius_m": 0.01,
        "cavitated_shear": "full", "jfo_scheme": "explicit", "thermal_profile": "linear",
        "piston_temperature_top_c": 155.0,
        "piston_temperature_bottom_c": 145.0, "skirt_temperature_pin_delta_c": 10.0,
        "skirt_compliance": "winkler", "skirt_modulus_pa": 1e11, "skirt_wall_thickness_m": 5e-3,
        "skirt_compliance_file": "/no/such/file.csv",
    }  # fmt: skip
    for name in NOT_READ[(model, excitation)]:
        sol = pv.solve(base.replace(**{name: changes[name]}), **args)
        for field in ("fx_n", "fy_n", "x_m", "y_m"):
            assert np.array_equal(getattr(sol, field), getattr(ref, field)), (name, field)


def test_cli_bad_spec_is_one_line_exit_2_and_nothing_written(tmp_path: Path, subprocess_env: dict[str, str]) -> None:
    path = write_spec(tmp_path, {**BASE, "vary": {"clearance_m": [1e-4, 0.5]}})
    res = run_sweep(path, tmp_path / "out", env=environ(subprocess_env))
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "vary.clearance_m[1]=0.5" in lines[0] and "Traceback" not in res.stderr
    assert not (tmp_path / "out").exists()


def test_unreadable_or_broken_spec_files(tmp_path: Path) -> None:
    (tmp_path / "broken.yaml").write_text("vary: [unclosed\n")
    with pytest.raises(SpecError, match="not valid YAML") as info:
        load_spec(tmp_path / "broken.yaml")
    assert "\n" not in str(info.value)
    with pytest.raises(SpecError, match="cannot be read"):
        load_spec(tmp_path / "missing.yaml")
    (tmp_path / "list.yaml").write_text("- 1\n- 2\n")
    with pytest.raises(SpecError, match="the spec must be a YAML mapping"):
        load_spec(tmp_path / "list.yaml")


def test_the_documented_example_spec_is_valid() -> None:
    example = load_spec(Path(__file__).resolve().parents[3] / "docs" / "sweep_example.yaml")
    cases = plan(example)
    assert len(cases) == 45 and example.varied == ("rpm", "peak_pressure_pa", "clearance_m")
    assert example.has_load and example.settings.fixed == {}


SWITCH_ON = {"clearance_cold_m": [None, 2e-5], "viscosity_shear_model": ["newtonian", "cross"],
             "thermal_profile": ["off", "linear"], "film_temperature_source": ["oil", "liner"],
             "skirt_compliance": ["none", "winkler"], "cavitation_model": ["reynolds", "jfo"]}  # fmt: skip
SECONDARY_SWITCHES = ("thermal_profile", "skirt_compliance", "cavitation_model")
# a feature the preset has on, switched off for the test (the oil's temperature is the film's by default)
SWITCH_OFF = {"oil_temperature_c": {"film_temperature_source": "liner"}}


@pytest.mark.parametrize(("names", "switches"), [(names, switches) for names, switches, _, _ in SWITCHED])
def test_parameters_of_a_feature_switched_off_are_not_read(names: tuple[str, ...], switches: tuple[str, ...]) -> None:
    base = pv.load_preset("moto_127cc", film_model="full", **SWITCH_OFF.get(names[0], {}))
    assert switched_off(names[0], base.to_dict(), ()) is not None  # off in the preset (or as SWITCH_OFF says)
    # the squeeze model, or the secondary's on a coarse film grid for the skirt's own thermal profile
    model = "secondary" if switches[0] in SECONDARY_SWITCHES else "squeeze"
    if model == "secondary":
        base = base.replace(grid_circumferential=5, grid_axial=7, film_solver="direct")
    args = {"model": model, "method": "time", "samples_per_period": 400, "periods": 1}
    ref = pv.solve(base, **args)
    changes = {
        "piston_temperature_c": 200.0, "liner_temperature_c": 150.0, "piston_expansion_per_k": 25e-6,
        "liner_expansion_per_k": 12e-6, "thermal_reference_temperature_c": 30.0, "viscosity_hths_pa_s": 2e-3,
        "shear_thinning_critical_rate_per_s": 1e5, "shear_thinning_exponent": 0.6,
        "piston_temperature_top_c": 200.0, "piston_temperature_bottom_c": 100.0, "oil_temperature_c": 60.0,
        "skirt_temperature_pin_delta_c": 30.0, "skirt_modulus_pa": 2e11, "skirt_wall_thickness_m": 5e-3,
        "skirt_compliance_file": "/no/such/file.csv",  # not even looked at while skirt_compliance is none
        "jfo_scheme": "explicit",
    }  # fmt: skip
    for name in names:
        sol = pv.solve(base.replace(**{name: changes[name]}), **args)
        assert np.array_equal(sol.x_m, ref.x_m) and np.array_equal(sol.fx_n, ref.fx_n), name
    # ... and a spec may vary them together with the switch.
    for switch in switches:
        spec_model = "secondary" if switch in SECONDARY_SWITCHES else "squeeze"
        on = {switch: SWITCH_ON[switch]}
        parse_spec({"preset": "moto_127cc", "model": spec_model, "vary": {**on, names[0]: [changes[names[0]]]}}, HERE)
