"""The streaming squeeze model: linear limit, wall contact and slap, chunk independence, robustness."""

from __future__ import annotations

import itertools
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import piston_vib_core as pv
from piston_vib_core.linear.linear_sdof import SecondOrderSystem, simulate
from piston_vib_core.models.squeeze import EXTRA_KEYS, SqueezeStream
from piston_vib_core.params import ParameterError, from_mapping
from piston_vib_core.stream import MODELS, make_stream
from piston_vib_core.time_domain import engine_excitation

MOTO = pv.load_preset("moto_127cc")
LAM = MOTO.crank_radius_m / MOTO.rod_length_m
EXE = Path(sys.prefix) / "bin" / "piston-vib"


def torque_giving_side_force(fn: np.ndarray, theta: np.ndarray, params: pv.PistonParams) -> np.ndarray:
    """Crank torque whose lumped side force is `fn` at constant speed: FN = T lam / (rc (cos phi + lam cos theta))."""
    lam = params.crank_radius_m / params.rod_length_m
    return fn * params.crank_radius_m * (np.sqrt(1 - (lam * np.sin(theta)) ** 2) + lam * np.cos(theta)) / lam


def test_registered_behind_the_common_interface() -> None:
    assert "squeeze" in MODELS and "squeeze" in pv.MODELS
    stream = make_stream(MOTO, "squeeze")
    assert isinstance(stream, SqueezeStream) and stream.model == "squeeze" and stream.last_time_s is None
    out = stream.process([0.0, 1e-4], [0.0, 0.03], [1.0, 2.0])
    assert set(out.extra) == set(EXTRA_KEYS) and stream.last_time_s == 1e-4
    np.testing.assert_array_equal(out.fx_n, out.extra["side_force_n"])
    with pytest.raises(ValueError, match="no options"):
        make_stream(MOTO, "squeeze", hold="zoh")
    # times before the last sample, or backwards within a batch, are refused and change nothing
    with pytest.raises(ValueError, match="before the previous sample"):
        stream.process([5e-5], [0.01], [1.0])
    with pytest.raises(ValueError, match="backwards within the batch"):
        stream.process([2e-4, 1.5e-4], [0.05, 0.04], [1.0, 1.0])
    assert stream.last_time_s == 1e-4 and len(stream.process([], [], [])) == 0


@pytest.mark.parametrize(
    ("film", "share", "viscosity", "rel_amp"),
    [
        ("full", 1.0, None, 1e-3),  # M/C0 = 0.17 us, 1000x shorter than the step: very stiff
        ("full", 1.0, 1e-4, 1e-3),  # M/C0 ~ 16 us: h C0 / M = 6
        ("full", 1.0, 1e-6, 1e-3),  # mass-dominated: h C0 / M = 0.06
        ("half", 0.5, None, 1e-6),  # half film: C0 / 2 at the centre (asymmetry grows like e)
    ],
)
def test_small_sinusoidal_side_force_matches_the_linear_solution(
    film: str, share: float, viscosity: float | None, rel_amp: float
) -> None:
    params = MOTO.replace(film_model=film, viscosity_pa_s=viscosity, side_force_model="lumped")
    stream = make_stream(params, "squeeze")
    c_lin = share * stream.c0_n_s_per_m  # type: ignore[attr-defined]
    t = np.arange(20000) * 1e-4
    w = 2 * math.pi * 50
    theta = w * t
    amp = rel_amp * params.clearance_m * c_lin * w  # |x| ~ rel_amp * clearance
    fn = amp * np.sin(theta)
    out = stream.process(t, np.mod(theta, 2 * math.pi), torque_giving_side_force(fn, theta, params))
    np.testing.assert_allclose(out.fx_n, fn, rtol=0, atol=1e-9 * amp)
    x_lin, v_lin = simulate(SecondOrderSystem(params.mass_lateral_kg, c_lin, 0.0), t, out.fx_n, hold="foh")
    assert np.abs(out.x_m - x_lin).max() < 1e-3 * np.abs(x_lin).max()
    assert np.abs(out.vx_m_per_s - v_lin).max() < 2e-3 * np.abs(v_lin).max()
    np.testing.assert_allclose(out.extra["film_damping_n_s_per_m"], c_lin, rtol=2e-3)


def large_sinusoid_run(amp: float) -> tuple[pv.PistonParams, SqueezeStream, object, np.ndarray]:
    """FN = amp sin(theta) at 3000 rpm on the moto skirt with thin oil, so the skirt crosses fast."""
    params = MOTO.replace(viscosity_pa_s=1e-4, side_force_model="lumped")
    stream = SqueezeStream(params)
    w = 2 * math.pi * 50
    t = np.arange(8000) * 2.5e-5
    theta = w * t
    fn = amp * np.sin(theta)
    out = stream.process(t, np.mod(theta, 2 * math.pi), torque_giving_side_force(fn, theta, params))
    return params, stream, out, fn


def test_large_side_force_stays_within_clearance_plus_penetration_and_slaps_after_tdc() -> None:
    params, stream, out, fn = large_sinusoid_run(2e5)
    penetration = np.abs(fn).max() / params.contact_stiffness_n_per_m
    assert np.abs(out.x_m).max() > params.clearance_m  # it does reach the liner
    assert np.abs(out.x_m).max() <= params.clearance_m + penetration
    contact = np.abs(out.x_m) > params.clearance_m
    assert (out.extra["contact_force_n"][~contact] == 0).all()
    assert (out.extra["contact_force_n"][contact] * np.sign(out.x_m[contact]) >= 0).all()  # pushes, never pulls
    assert (np.abs(out.extra["contact_force_n"][contact]) > 0).mean() > 0.9
    events = stream.events
    assert len(events) >= 6
    for ev in events:
        deg = math.degrees(ev.crank_angle_rad)
        if ev.side == "thrust":  # FN turns positive at TDC: the skirt crosses and hits the thrust side
            assert 0.0 < deg < 30.0
        else:  # and back at BDC
            assert 180.0 < deg < 210.0
        assert 0 < ev.impact_speed_m_per_s < 1.0
    sides = [ev.side for ev in events]
    assert all(a != b for a, b in itertools.pairwise(sides))  # one slap per side change
    # The event time lies inside the sample where |x| first exceeds the clearance.
    first = int(np.flatnonzero(contact)[0])
    assert out.t_s[first - 1] <= events[0].t_s <= out.t_s[first]
    assert stream.pop_events() == events and stream.events == []


def test_engine_run_of_the_moto_preset_stays_off_the_liner() -> None:
    """A flooded 30 mm skirt at 22 um and 9.3 mPa s: the squeeze film alone keeps it off the liner."""
    sol = pv.solve(MOTO, model="squeeze", periods=3)
    assert sol.info["slap_events"] == [] and 0.05 < sol.info["eccentricity_max_abs"] < 0.5
    assert 400 < sol.peaks()["fx_max_abs_n"] < 700
    assert np.isfinite(sol.x_m).all() and sol.y_m.max() <= 0.0 and sol.y_m.min() == pytest.approx(-0.05)


def jittered_inputs(n: int, seed: int = 5) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    h = rng.uniform(2e-5, 8e-5, n)
    h[rng.integers(0, n, n // 50)] = 0.0  # repeated stamps
    t = np.cumsum(h)
    theta = 2 * math.pi * 50 * t + 0.3 * np.sin(2 * math.pi * 100 * t)
    return {
        "t_s": t,
        "theta_rad": theta,
        "torque_n_m": 30 * np.sin(theta) + rng.normal(0, 3, n),
        "omega_rad_s": 2 * math.pi * 50 + 60 * np.cos(2 * math.pi * 100 * t),
        "pressure_pa": 1e5 + 4e6 * np.cos(0.5 * theta) ** 20,
    }


@pytest.mark.parametrize(
    ("keys", "params"),
    [
        (("t_s", "theta_rad", "torque_n_m"), MOTO),
        (("t_s", "theta_rad", "torque_n_m", "omega_rad_s"), MOTO.replace(side_force_model="lumped")),
        (("t_s", "theta_rad", "torque_n_m", "omega_rad_s", "pressure_pa"), MOTO),
        (("t_s", "theta_rad", "torque_n_m"), MOTO.replace(viscosity_pa_s=1e-5, film_model="full")),  # slaps
    ],
)
def test_chunks_in_any_split_give_exactly_the_same_result(keys: tuple[str, ...], params: pv.PistonParams) -> None:
    data = jittered_inputs(3000)
    if params.viscosity < 1e-3:
        data["torque_n_m"] = data["torque_n_m"] * 3000
    cols = {k: data[k] for k in keys}
    whole_stream = make_stream(params, "squeeze")
    whole = whole_stream.process(**cols)
    rng = np.random.default_rng(11)
    cuts = np.unique(np.concatenate(([0], rng.integers(1, 3000, 60), np.arange(0, 40), [3000])))
    split_stream = make_stream(params, "squeeze")
    parts = [split_stream.process(**{k: v[a:b] for k, v in cols.items()}) for a, b in itertools.pairwise(cuts)]
    for name in ("fx_n", "fy_n", "x_m", "y_m", "vx_m_per_s", "vy_m_per_s"):
        np.testing.assert_array_equal(np.concatenate([getattr(p, name) for p in parts]), getattr(whole, name))
    for key in EXTRA_KEYS:
        np.testing.assert_array_equal(np.concatenate([p.extra[key] for p in parts]), whole.extra[key])
    assert split_stream.events == whole_stream.events  # type: ignore[attr-defined]
    if params.viscosity < 1e-3:
        assert len(whole_stream.events) > 0  # type: ignore[attr-defined]


@pytest.mark.parametrize(
    ("keys", "params"),
    [
        (("t_s", "theta_rad", "torque_n_m"), MOTO),
        (("t_s", "theta_rad", "torque_n_m", "omega_rad_s", "pressure_pa"), MOTO.replace(side_force_model="lumped")),
        (("t_s", "theta_rad", "torque_n_m"), MOTO.replace(viscosity_pa_s=1e-5, film_model="full")),  # slaps
    ],
)
def test_step_gives_what_process_gives_sample_by_sample(keys: tuple[str, ...], params: pv.PistonParams) -> None:
    """step() is the node's single-sample path (no extra outputs): the same numbers and events as process()."""
    data = jittered_inputs(1500)
    if params.viscosity < 1e-3:
        data["torque_n_m"] = data["torque_n_m"] * 3000
    cols = {k: data[k] for k in keys}
    whole_stream = make_stream(params, "squeeze")
    whole = whole_stream.process(**cols)
    stepper = SqueezeStream(params)
    rows = np.array([stepper.step(*(float(cols[k][i]) for k in keys)) for i in range(1500)])
    for j, name in enumerate(("fx_n", "fy_n", "x_m", "y_m", "vx_m_per_s", "vy_m_per_s")):
        np.testing.assert_array_equal(rows[:, j], getattr(whole, name), err_msg=name)
    assert stepper.events == whole_stream.events  # type: ignore[attr-defined]
    assert stepper.last_time_s == whole_stream.last_time_s


def test_wrapped_and_unwrapped_crank_angle_give_the_same_result() -> None:
    data = jittered_inputs(2000)
    a = make_stream(MOTO, "squeeze").process(data["t_s"], data["theta_rad"], data["torque_n_m"])
    b = make_stream(MOTO, "squeeze").process(data["t_s"], np.mod(data["theta_rad"], 2 * math.pi), data["torque_n_m"])
    np.testing.assert_allclose(b.x_m, a.x_m, rtol=0, atol=1e-12 * np.abs(a.x_m).max())
    np.testing.assert_allclose(b.extra["omega_rad_s"], a.extra["omega_rad_s"], rtol=1e-9)
    # Derived speed: backward difference, 0 at the first sample, held over repeated stamps.
    w = a.extra["omega_rad_s"]
    h = np.diff(data["t_s"])
    moving = np.flatnonzero(h > 0) + 1
    assert w[0] == 0.0
    np.testing.assert_allclose(w[moving], np.diff(data["theta_rad"])[moving - 1] / h[moving - 1], rtol=1e-9)
    held = np.flatnonzero(h == 0) + 1
    assert held.size and (w[held] == w[held - 1]).all()


@pytest.mark.slow
def test_never_nan_and_bounded_for_wild_but_finite_input() -> None:
    rng = np.random.default_rng(2)
    for trial in range(4):
        params = MOTO.replace(
            viscosity_pa_s=[None, 1e-6, 1e-4, 5.0][trial],
            contact_damping_n_s_per_m=[0.0, 1e3, 0.0, 1e6][trial],
            film_model=["half", "full"][trial % 2],
        )
        n = 1000
        h = 10.0 ** rng.uniform(-9, -1, n)  # 1 ns .. 0.1 s steps
        t = np.cumsum(h)
        theta = rng.uniform(-1e4, 1e4, n)
        torque = rng.choice([-1.0, 1.0], n) * 10.0 ** rng.uniform(-3, 6, n)
        stream = make_stream(params, "squeeze")
        out = stream.process(t, theta, torque)
        fmax = np.abs(out.fx_n).max()
        assert all(
            np.isfinite(getattr(out, f)).all() for f in ("fx_n", "fy_n", "x_m", "y_m", "vx_m_per_s", "vy_m_per_s")
        )
        assert all(np.isfinite(v).all() for v in out.extra.values())
        # Static penetration under the largest force, twice for a suddenly applied load.
        assert np.abs(out.x_m).max() <= params.clearance_m + 2.0 * fmax / params.contact_stiffness_n_per_m
        assert stream.lateral.recoveries == 0  # type: ignore[attr-defined]  # the overflow guard never fired


def test_bad_input_raises_before_any_state_changes() -> None:
    stream = make_stream(MOTO, "squeeze")
    first = stream.process([0.0, 1e-4], [0.0, 0.03], [5.0, 6.0])
    with pytest.raises(ValueError, match="NaN"):
        stream.process([2e-4], [0.06], [math.nan])
    with pytest.raises(ValueError, match="before"):
        stream.process([0.5e-4], [0.06], [1.0])
    with pytest.raises(ValueError, match="backwards"):
        stream.process([3e-4, 2e-4], [0.06, 0.07], [1.0, 1.0])
    with pytest.raises(ValueError, match="samples"):
        stream.process([3e-4, 4e-4], [0.06], [1.0, 1.0])
    ref = make_stream(MOTO, "squeeze")
    ref.process([0.0, 1e-4], [0.0, 0.03], [5.0, 6.0])
    np.testing.assert_array_equal(stream.process([2e-4], [0.06], [7.0]).x_m, ref.process([2e-4], [0.06], [7.0]).x_m)
    assert first.x_m[0] == 0.0 and len(stream.process([], [], []).x_m) == 0
    stream.reset()
    assert stream.last_time_s is None


@pytest.mark.parametrize(
    ("key", "value", "fragment"),
    [
        ("film_model", "quarter", "one of full, half"),
        ("film_eccentricity_model", "long", "one of finite, short"),
        ("film_min_thickness_m", 0.0, "(0"),
        ("film_min_thickness_m", 30e-6, "below clearance_m"),
        ("contact_stiffness_n_per_m", -2e7, "(0"),
        ("contact_damping_n_s_per_m", -1.0, "[0"),
        ("side_force_model", "floppy", "one of lumped, rigid_rod"),
        ("rod_inertia_cg_kg_m2", -1e-3, "[0"),
        ("crankcase_pressure_pa", math.inf, "finite"),
        ("dead_centre_window_rad", 1.0, "0.5]"),
    ],
)
def test_invalid_squeeze_parameters_are_rejected_with_reasons(key: str, value: object, fragment: str) -> None:
    with pytest.raises(ParameterError) as info:
        from_mapping({key: value}, base=MOTO)
    msg = str(info.value)
    assert info.value.key == key and key in msg and repr(value) in msg and fragment in msg


def test_presets_and_seed_defaults() -> None:
    assert MOTO.clearance_m == 22e-6 and MOTO.oil_temperature_c == 110.0
    assert MOTO.viscosity == pytest.approx(9.31e-3, rel=1e-3)
    seed = pv.load_preset("seed_127cc")
    assert seed == pv.PistonParams() and seed.film_model == "full" and seed.side_force_model == "lumped"
    # The seed preset runs on the squeeze model too (0.5 mm clearance, C0 = 1.57 kN s/m).
    assert make_stream(seed, "squeeze").c0_n_s_per_m == pytest.approx(1569, rel=1e-3)  # type: ignore[attr-defined]


def test_solve_squeeze_step_excitation_drives_the_same_lateral_force_as_seed() -> None:
    seed = pv.load_preset("seed_127cc")
    sq = pv.solve(seed, model="squeeze", excitation="step", periods=2, samples_per_period=400)
    ref = pv.solve(seed, method="time", periods=2, samples_per_period=400)
    np.testing.assert_array_equal(sq.fx_n, ref.fx_n)
    # A one-sided force and no spring: the skirt walks to the thrust side and stays within the clearance.
    assert sq.x_m[-1] > 0 and np.abs(sq.x_m).max() < seed.clearance_m * 1.01
    assert sq.coefficients["c0_n_s_per_m"] == pytest.approx(1569, rel=1e-3)
    with pytest.raises(ValueError, match="time"):
        pv.solve(seed, model="squeeze", method="fourier")


def test_cli_solve_model_squeeze(tmp_path: Path, subprocess_env: dict[str, str]) -> None:
    res = subprocess.run(
        [str(EXE), "solve", "--preset", "moto_127cc", "--model", "squeeze", "--periods", "2", "--out", str(tmp_path)],
        capture_output=True, text=True, env=subprocess_env, timeout=120, check=False,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["model"] == "squeeze" and summary["method"] == "time" and summary["excitation"] == "engine"
    assert summary["c0_n_s_per_m"] == pytest.approx(1.899e6, rel=1e-3)
    assert summary["coefficients"]["c0_n_s_per_m"] == summary["c0_n_s_per_m"]
    assert summary["viscosity_pa_s"] == pytest.approx(9.31e-3, rel=1e-3)
    assert summary["slap_events"] == [] and summary["params"]["film_model"] == "half"
    rows = (tmp_path / "solution.csv").read_text().splitlines()
    assert rows[0] == "t_s,theta_rad,Fx_N,Fy_N,x_m,y_m" and len(rows) == 1 + 2 * 2000
    bad = subprocess.run(
        [str(EXE), "solve", "--model", "squeeze", "--method", "fourier", "--out", str(tmp_path / "b")],
        capture_output=True, text=True, env=subprocess_env, timeout=120, check=False,
    )  # fmt: skip
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1 and "time" in bad.stderr


def test_cli_slap_events_in_summary(tmp_path: Path, subprocess_env: dict[str, str]) -> None:
    res = subprocess.run(
        [str(EXE), "solve", "--preset", "moto_127cc", "--model", "squeeze", "--set", "viscosity_pa_s=1e-5",
         "--rpm", "3000", "--periods", "3", "--out", str(tmp_path)],
        capture_output=True, text=True, env=subprocess_env, timeout=120, check=False,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    events = json.loads((tmp_path / "summary.json").read_text())["slap_events"]
    assert events and set(events[0]) == {"t_s", "crank_angle_rad", "impact_speed_m_per_s", "side"}
    assert all(0 <= e["crank_angle_rad"] < 2 * math.pi and e["impact_speed_m_per_s"] > 0 for e in events)


def test_a_long_engine_run_in_one_call_stays_finite_bounded_and_settles() -> None:
    """20 firing cycles (100 000 samples) in one call: one finite value per sample in every output,
    the skirt inside the clearance plus its contact penetration, settled into its cycle. Its speed
    is bench/squeeze_throughput.py's (the same case; bench/run_all.py checks its target)."""
    exc = engine_excitation(MOTO, 3000.0, 20, 5000)
    n = exc["t_s"].size
    stream = make_stream(MOTO, "squeeze")
    out = stream.process(exc["t_s"], exc["theta_rad"], exc["torque_n_m"], exc["omega_rad_s"], exc["pressure_pa"])
    for field in ("fx_n", "fy_n", "x_m", "y_m", "vx_m_per_s", "vy_m_per_s"):
        values = getattr(out, field)
        assert values.shape == (n,) and np.isfinite(values).all(), field
    assert all(v.shape == (n,) and np.isfinite(v).all() for v in out.extra.values())
    fmax = np.abs(out.fx_n).max()
    assert np.abs(out.x_m).max() <= MOTO.clearance_m + 2.0 * fmax / MOTO.contact_stiffness_n_per_m
    cycles = out.x_m.reshape(20, 5000)  # settled: the last two cycles agree (they differ by ~2e-5 of max |x|)
    assert np.abs(cycles[-1] - cycles[-2]).max() < 1e-3 * np.abs(cycles[-1]).max()
