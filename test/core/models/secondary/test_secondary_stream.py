"""The streaming `secondary` model: interface, chunk invariance, bad input, film failures, time-step convergence.

docs/secondary.md sections 6 and 7.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from test_secondary_common import TABLE_DIR, engine_samples

from piston_vib_core import _jit
from piston_vib_core.engine.piston_forces import forces_from_torque, torque_from_pressure
from piston_vib_core.models.secondary.presets import lu2018_params, moto_127cc_params, moto_127cc_pressure_model
from piston_vib_core.models.secondary.reynolds import ReynoldsSolver
from piston_vib_core.models.secondary.reynolds_kernel import B_CALLS, CompiledFilmStage
from piston_vib_core.models.secondary.stream import EXTRA_KEYS, STEP_OUTPUTS, SecondaryStream

MOTO_P = moto_127cc_pressure_model().pressure_pa
REQUIRED = ("e_top_m", "e_bottom_m", "tilt_rad", "h_min_m", "F_film_N", "M_film_N_m", "F_contact_N",
            "F_friction_N", "P_friction_W", "eps_top", "eps_bottom", "tilt_rate_rad_per_s", "W_thrust_N",
            "W_anti_N", "W_contact_thrust_N", "W_contact_anti_N", "p_contact_max_Pa", "K_s_J")  # fmt: skip


def _window(n: int = 240, start: float = -30.0, step: float = 0.5) -> dict[str, np.ndarray]:
    return engine_samples(3000.0, n * step, step, MOTO_P, start_deg=start)


def _run(stream: SecondaryStream, e: dict[str, np.ndarray], chunk: int) -> dict[str, np.ndarray]:
    outs = []
    n = e["t"].size
    for i in range(0, n, chunk):
        j = min(n, i + chunk)
        outs.append(stream.process(e["t"][i:j], e["theta"][i:j], np.zeros(j - i), e["omega"][i:j], e["pressure"][i:j]))
    keys = ["fx_n", "fy_n", "x_m", "y_m", "vx_m_per_s", "vy_m_per_s"]
    res = {k: np.concatenate([getattr(o, k) for o in outs]) for k in keys}
    res.update({k: np.concatenate([o.extra[k] for o in outs]) for k in EXTRA_KEYS})
    return res


def test_interface_and_outputs() -> None:
    s = SecondaryStream(moto_127cc_params())
    assert s.model == "secondary" and s.last_time_s is None
    e = _window(40)
    out = s.process(e["t"], e["theta"], np.zeros(40), e["omega"], e["pressure"])
    assert set(REQUIRED) <= set(out.extra) and set(out.extra) == set(EXTRA_KEYS)
    assert s.last_time_s == e["t"][-1] and len(out) == 40
    np.testing.assert_array_equal(out.x_m, out.extra["e_pin_m"])
    np.testing.assert_array_equal(out.fx_n, out.extra["F_side_N"])
    np.testing.assert_array_equal(out.vy_m_per_s, out.extra["U_m_per_s"])
    assert all(np.all(np.isfinite(v)) for v in out.extra.values())
    s.reset()
    assert s.last_time_s is None and s.pop_events() == [] and s.pop_cycle_summaries() == []


@pytest.mark.parametrize("solver", ["direct", "table"])
@pytest.mark.slow
def test_chunks_of_any_size_give_bit_identical_outputs(solver: str) -> None:
    p = moto_127cc_params(film_solver=solver)
    e = _window(120, start=-20.0)
    whole = _run(SecondaryStream(p, cache_dir=TABLE_DIR), e, 10**6)
    for chunk in (1, 7, 50):
        part = _run(SecondaryStream(p, cache_dir=TABLE_DIR), e, chunk)
        for k, v in whole.items():
            np.testing.assert_array_equal(part[k], v, err_msg=f"{k} with chunks of {chunk}")


@pytest.mark.slow
def test_step_equals_one_sample_process() -> None:
    """The plain-float path (the node's) gives what process() gives: outputs, last_outputs, blocks, events."""
    p = moto_127cc_params(grid_circumferential=9, grid_axial=13)
    e = engine_samples(3000.0, 730.0, 10.0, MOTO_P, start_deg=-360.0)  # 10 deg steps: virtual points
    crank = SecondaryStream(p).crank
    torque = torque_from_pressure(crank, e["theta"], e["omega"], e["pressure"])
    a, b = SecondaryStream(p), SecondaryStream(p)
    whole = b.process(e["t"], e["theta"], torque, e["omega"])  # torque only: the gas force from it
    for i in range(e["t"].size):
        r = a.step(float(e["t"][i]), float(e["theta"][i]), float(torque[i]), float(e["omega"][i]))
        o = (whole.fx_n, whole.fy_n, whole.x_m, whole.y_m, whole.vx_m_per_s, whole.vy_m_per_s)
        assert r == tuple(float(x[i]) for x in o)
        assert a.last_outputs == tuple(float(whole.extra[k][i]) for k in STEP_OUTPUTS)
    blocks_a, blocks_b = a.pop_cycle_summaries(), b.pop_cycle_summaries()
    assert len(blocks_a) == len(blocks_b) == 1
    for key, value in blocks_b[0].items():
        if isinstance(value, float):
            assert blocks_a[0][key] == pytest.approx(value, rel=1e-12), key  # friction work: summation order
        else:
            assert blocks_a[0][key] == value, key
    assert a.pop_events() == b.pop_events()
    with pytest.raises(ValueError, match="NaN"):
        a.step(float(e["t"][-1]) + 1e-3, math.nan, 0.0)
    with pytest.raises(ValueError, match="before the previous sample"):
        a.step(0.0, 0.0, 0.0)


@pytest.mark.slow
def test_step_equals_process_with_an_oval_skirt() -> None:
    """The min-film outputs of step() (both pads in one array) against process() where the ovality moves the
    minimum off the pad's centre line (negative) and where it does not (positive)."""
    e = engine_samples(3000.0, 370.0, 10.0, MOTO_P, start_deg=-20.0)
    for ovality_m in (-3e-5, 2e-5):
        p = moto_127cc_params(grid_circumferential=9, grid_axial=13, skirt_ovality_m=ovality_m)
        a, b = SecondaryStream(p), SecondaryStream(p)
        whole = b.process(e["t"], e["theta"], np.zeros(e["t"].size), e["omega"], e["pressure"])
        for i in range(e["t"].size):
            a.step(float(e["t"][i]), float(e["theta"][i]), 0.0, float(e["omega"][i]), float(e["pressure"][i]))
            assert a.last_outputs == tuple(float(whole.extra[k][i]) for k in STEP_OUTPUTS), (ovality_m, i)


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (([0.0, 1e-4], [0.0, math.nan], [0.0, 0.0]), "NaN"),
        (([0.0, 1e-4], [0.0, 0.01], [0.0, math.inf]), "NaN or Inf"),
        (([0.0, 1e-4], [0.0], [0.0, 0.0]), "samples"),
        (([1e-4, 0.0], [0.0, 0.01], [0.0, 0.0]), "backwards"),
    ],
)
def test_bad_input_raises_before_any_state_change(args: tuple, fragment: str) -> None:
    p = moto_127cc_params()
    e = _window(20)
    a, b = SecondaryStream(p), SecondaryStream(p)
    ra = a.process(e["t"][:10], e["theta"][:10], np.zeros(10), e["omega"][:10], e["pressure"][:10])
    b.process(e["t"][:10], e["theta"][:10], np.zeros(10), e["omega"][:10], e["pressure"][:10])
    with pytest.raises(ValueError, match=fragment):
        b.process(*[np.asarray(x) + e["t"][9] + 1e-3 if i == 0 else x for i, x in enumerate(args)])
    with pytest.raises(ValueError, match="before the previous sample"):
        b.process([e["t"][5]], [0.0], [0.0])
    ra = a.process(e["t"][10:], e["theta"][10:], np.zeros(10), e["omega"][10:], e["pressure"][10:])
    rb = b.process(e["t"][10:], e["theta"][10:], np.zeros(10), e["omega"][10:], e["pressure"][10:])
    np.testing.assert_array_equal(ra.x_m, rb.x_m)


@pytest.mark.parametrize("compiled", [False, True])
def test_failed_film_solves_are_counted_and_never_give_nan(monkeypatch: pytest.MonkeyPatch, compiled: bool) -> None:
    """Every third film solve fails (numpy's LAPACK error; the compiled solve's lost definiteness)."""
    if compiled and not _jit.COMPILED:
        pytest.skip("numba is not installed: no compiled film solve")
    monkeypatch.setattr(_jit, "COMPILED", compiled)
    p = moto_127cc_params()
    s = SecondaryStream(p)
    calls = {"n": 0}
    ck: CompiledFilmStage | None = getattr(s.film, "_compiled", None)
    if compiled:
        assert ck is not None
        ck.fail_every(3)  # inside the integrator's kernel: the compiled film's own fault injection
    else:
        real = ReynoldsSolver.solve

        def flaky(self: ReynoldsSolver, *a: object, **k: object) -> object:
            calls["n"] += 1
            if calls["n"] % 3 == 0:
                raise np.linalg.LinAlgError("injected")
            return real(self, *a, **k)  # type: ignore[arg-type]

        monkeypatch.setattr(ReynoldsSolver, "solve", flaky)
    e = _window(60)
    out = s.process(e["t"], e["theta"], np.zeros(60), e["omega"], e["pressure"])
    if ck is not None:
        calls["n"] = int(ck.book[B_CALLS])
    assert s.film_failures["linalg_error"] == calls["n"] // 3 > 0
    assert all(np.all(np.isfinite(v)) for v in out.extra.values()) and np.all(np.isfinite(out.x_m))


@pytest.mark.slow
def test_torque_input_derives_the_gas_force_as_the_core_does() -> None:
    p = lu2018_params()
    e = engine_samples(1680.0, 60.0, 0.5, lambda th: 1e5 + 8e6 * np.exp(-((th - 0.3) ** 2) / 0.02), start_deg=20.0)
    s = SecondaryStream(p)
    torque = torque_from_pressure(s.crank, e["theta"], e["omega"], e["pressure"])
    out = s.process(e["t"], e["theta"], torque, e["omega"])
    ref = forces_from_torque(s.crank, e["theta"], e["omega"], torque, np.zeros(e["t"].size)).gas_force_n
    np.testing.assert_allclose(out.extra["F_gas_N"], ref, rtol=1e-12)
    # away from the dead centres the regularised inversion is exact to (delta / D)^2, about 0.3 % at 30 deg
    far = np.degrees(e["theta"]) >= 30.0
    exact = (e["pressure"] - 1e5) * p.piston_area_m2
    np.testing.assert_allclose(out.extra["F_gas_N"][far], exact[far], rtol=0.005, atol=1e-3 * exact.max())


@pytest.mark.slow
def test_wrapped_angle_input_and_derived_speed() -> None:
    p = moto_127cc_params()
    e = _window(80, start=-10.0)
    a = SecondaryStream(p).process(e["t"], e["theta"], np.zeros(80), e["omega"], e["pressure"])
    wrapped = np.mod(e["theta"] + 2 * math.pi, 4 * math.pi) - 2 * math.pi
    b = SecondaryStream(p).process(e["t"], wrapped, np.zeros(80), e["omega"], e["pressure"])
    np.testing.assert_allclose(a.x_m, b.x_m, rtol=1e-9, atol=1e-15)  # sin/cos of th and th - 4 pi: last bits only
    np.testing.assert_allclose(a.extra["crank_angle_deg"], b.extra["crank_angle_deg"], atol=1e-9)
    c = SecondaryStream(p).process(e["t"], e["theta"], np.zeros(80), None, e["pressure"])  # omega derived
    np.testing.assert_allclose(c.extra["omega_rad_s"][1:], e["omega"][1:], rtol=1e-9)


@pytest.mark.slow
def test_coarse_samples_are_refined_to_half_degree_steps() -> None:
    p = moto_127cc_params(grid_circumferential=9, grid_axial=13)
    fine = engine_samples(3000.0, 720.0, 0.5, MOTO_P)
    coarse = {k: v[::12] for k, v in fine.items()}  # 6 deg per sample: 11 virtual points each
    a = SecondaryStream(p).process(fine["t"], fine["theta"], np.zeros(fine["t"].size), fine["omega"], fine["pressure"])
    b = SecondaryStream(p).process(
        coarse["t"], coarse["theta"], np.zeros(coarse["t"].size), coarse["omega"], coarse["pressure"]
    )
    assert b.extra["integrator_steps"][1:].min() >= 12
    # the pressure is linear between the coarse samples, so only its 6 deg resolution differs
    assert np.abs(b.x_m - a.x_m[::12]).max() < 0.1 * p.clearance_m


@pytest.mark.slow
def test_tightening_the_tolerances_tenfold_moves_cycle_outputs_by_less_than_one_percent() -> None:
    p = moto_127cc_params(grid_circumferential=9, grid_axial=13, cavitation_model="gumbel")
    e = engine_samples(3000.0, 540.0 + 720.0, 0.5, MOTO_P)
    cyc = slice(1080, None)  # the first complete cycle, -360 .. 360 deg
    runs = []
    for scale in (1.0, 0.1):
        out = SecondaryStream(p, tolerance_scale=scale).process(
            e["t"], e["theta"], np.zeros(e["t"].size), e["omega"], e["pressure"]
        )
        x = {k: v[cyc] for k, v in out.extra.items()}
        runs.append((x, {
            "friction_loss_j": float(np.trapezoid(x["P_friction_W"], e["t"][cyc])),
            "min_film_m": float(x["h_min_m"].min()),
            "max_tilt_rad": float(np.abs(x["tilt_rad"]).max()),
            "max_kinetic_energy_j": float(x["K_s_J"].max()),
            "max_abs_e_top_m": float(np.abs(x["e_top_m"]).max()),
            "max_side_force_n": float(np.abs(x["F_side_N"]).max()),
        }))  # fmt: skip
    (xa, a), (xb, b) = runs
    for key, value in a.items():
        assert b[key] == pytest.approx(value, rel=0.01), key
    c = p.clearance_m
    for key in ("e_top_m", "e_bottom_m"):
        assert np.abs(xa[key] - xb[key]).max() < 0.01 * c
    assert xb["integrator_steps"].sum() > 1.5 * xa["integrator_steps"].sum()


WARM_THEN_STEP = r"""
import math, sys
from piston_vib_core.models.secondary.presets import moto_127cc_params
from piston_vib_core.models.secondary.stream import TRACK_EVERY_SAMPLES, SecondaryStream
st = SecondaryStream(moto_127cc_params(film_solver="table"), cache_dir=sys.argv[1])
st.warm_up()
assert st.last_time_s is None and st.pop_events() == [] and st.pop_cycle_summaries() == []
print("WARMED", file=sys.stderr, flush=True)
w = 2.0 * math.pi * 3000.0 / 60.0
for i in range(3 * TRACK_EVERY_SAMPLES):  # 18 deg a sample: the tracker fed three times
    st.step(i * 1e-3, -math.pi + w * i * 1e-3, 0.0, w)
st.pop_events()
print("STEPPED", file=sys.stderr, flush=True)
"""


@pytest.mark.slow
@pytest.mark.skipif(not _jit.COMPILED, reason="numba is not installed: nothing compiles")
def test_after_warm_up_no_live_sample_waits_for_the_compiler(tmp_path: Path) -> None:
    """On an empty kernel cache, `warm_up` compiles every kernel of the live path, the cycle tracker's too
    (step() feeds it only every TRACK_EVERY_SAMPLES): the samples after it compile nothing."""
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", _jit.NO_JIT_ENV)}
    env["XDG_CACHE_HOME"] = str(tmp_path / "xdg")
    proc = subprocess.run([sys.executable, "-c", WARM_THEN_STEP, str(tmp_path / "tables")], env=env,
                          capture_output=True, text=True, check=True, timeout=600)  # fmt: skip
    before, _, after = proc.stderr.partition("WARMED")
    assert "compiled the kernel run_points" in before  # the cache was empty: warm_up compiled
    assert "STEPPED" in after
    assert "compiled the kernel" not in after, after
