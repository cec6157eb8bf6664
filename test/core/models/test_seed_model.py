"""The source's model (seed): coefficients, forces, Fig. 13 and 14 shapes, linearity."""

from __future__ import annotations

import math

import numpy as np
import pytest

import piston_vib_core as pv
from piston_vib_core.models.seed import seed_forces, step_excitation
from piston_vib_core.stream import make_stream

SEED = pv.load_preset("seed_127cc")


def test_three_line_notebook_use() -> None:
    sol = pv.solve(pv.load_preset("seed_127cc"), method="exact")
    assert sol.x_m.shape == sol.t_s.shape == sol.fx_n.shape


def test_coefficients_match_physics_md() -> None:
    c = pv.seed_coefficients(SEED)
    assert c.viscosity_pa_s == pytest.approx(0.0903, rel=2e-3)
    assert c.stiffness_n_per_m == pytest.approx(50.0)  # k = rc F0 / (2 rc)^2
    assert c.kx_n_per_m == pytest.approx(50.0 / 6.0)  # sin(asin(rc/L)) = 1/6
    assert c.ky_n_per_m == pytest.approx(49.3, rel=1e-3)
    assert c.cx_n_s_per_m == pytest.approx(4.6e4, rel=0.01)
    assert c.cy_n_s_per_m == pytest.approx(0.484, rel=2e-3)
    assert c.system_x.damping_ratio == pytest.approx(1.4e4, rel=0.01)


def test_eq_21_and_22_by_hand() -> None:
    r, d, length, mu = 0.02845, 0.5e-3, 0.030, 0.09
    p = SEED.replace(viscosity_pa_s=mu)
    c = pv.seed_coefficients(p)
    assert c.cx_n_s_per_m == pytest.approx(3 * (math.pi * r - d) * math.pi**2 * r**2 * length * mu / d**3)
    assert c.cy_n_s_per_m == pytest.approx(math.pi * r * length * mu / d)


def test_forces_eq_25_to_31_at_90_degrees_and_with_pressure() -> None:
    fx, fy = seed_forces(np.pi / 2, 10.0, SEED)
    r = 10.0 / 0.025  # R = T / rc at sin(theta) = 1
    phi = math.asin(0.025 / 0.15)
    assert float(fx) == pytest.approx(r * math.sin(phi))
    assert float(fy) == pytest.approx(r * math.cos(phi))
    _, fy_p = seed_forces(np.pi / 2, 10.0, SEED, pressure_pa=1e5)
    assert float(fy - fy_p) == pytest.approx(1e5 * math.pi * 0.02845**2)


def test_step_excitation_halves() -> None:
    t = np.array([0.01, 0.049, 0.051, 0.099, 0.101])
    theta, fx, fy = step_excitation(t, SEED)
    np.testing.assert_allclose(theta, 2 * np.pi * t / 0.1)
    assert (fy[[0, 1, 4]] > 4.9).all() and (fy[[2, 3]] == 0).all()
    assert (fx[[2, 3]] == 0).all() and (fx[[0, 1]] > 0).all()


def test_fig13_lateral_shape() -> None:
    sol = pv.solve(SEED, method="exact")
    t, x = sol.t_s / 0.1, sol.x_m
    pk = sol.peaks()
    # About 0.32 um of swing around a mean a0/(2 kx) of about 3.2 cm.
    assert pk["x_swing_m"] == pytest.approx(0.32e-6, rel=0.03)
    assert x.mean() == pytest.approx(0.0318, rel=0.01)
    # Peak a little before tau/2, lowest just after t = 0.
    assert 0.42 < pk["t_x_max_s"] / 0.1 < 0.48
    assert t[np.argmin(x)] < 0.1
    # Rises while the force is on (after the minimum), falls while it is off.
    on = (t > t[np.argmin(x)]) & (t < pk["t_x_max_s"] / 0.1)
    assert (np.diff(x[on]) > 0).all()
    assert (np.diff(x[t >= 0.5]) < 0).all()


def test_fig14_reciprocating_nearly_harmonic() -> None:
    sol = pv.solve(SEED, method="exact", samples_per_period=4000)
    y = sol.y_m
    spec = np.abs(np.fft.rfft(y - y.mean()))
    assert (spec[2:6] < 0.04 * spec[1]).all()
    assert np.ptp(y) == pytest.approx(8e-3, rel=0.05)
    assert y.mean() == pytest.approx(0.05, rel=0.02)


@pytest.mark.parametrize("method", ["fourier", "exact", "time"])
def test_methods_agree_where_they_should(method: str) -> None:
    sol = pv.solve(SEED, method=method, harmonics=400)
    assert np.isfinite(sol.x_m).all() and sol.t_s.size == (2000 if method != "time" else 6000)
    if method == "fourier":
        ex = pv.solve(SEED, method="exact")
        assert np.abs(sol.y_m - ex.y_m).max() < 1e-3 * np.ptp(ex.y_m)


def test_linearity_of_the_stream() -> None:
    rng = np.random.default_rng(7)
    t = np.cumsum(rng.uniform(0.5e-4, 1.5e-4, 3000))
    theta = 2 * np.pi * 50 * t
    t1, t2 = rng.normal(0, 5, t.size), np.sin(theta) * 8
    p1, p2 = rng.uniform(0, 1e6, t.size), rng.uniform(0, 1e6, t.size)
    a, b = 1.7, -0.6

    def run(torque: np.ndarray, pressure: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        out = make_stream(SEED).process(t, theta, torque, pressure_pa=pressure)
        return out.x_m, out.y_m

    x1, y1 = run(t1, p1)
    x2, y2 = run(t2, p2)
    x12, y12 = run(a * t1 + b * t2, a * p1 + b * p2)
    np.testing.assert_allclose(x12, a * x1 + b * x2, rtol=0, atol=1e-10 * np.abs(x12).max())
    np.testing.assert_allclose(y12, a * y1 + b * y2, rtol=0, atol=1e-10 * np.abs(y12).max())


def test_stream_matches_offline_solution_of_the_same_samples() -> None:
    """The streaming path (node, replay) and the offline solver are the same physics."""
    sol = pv.solve(SEED, method="time", periods=2, samples_per_period=2000)
    theta = sol.theta_rad
    # The offline solver's step force, expressed as eq 25's torque: T = R rc / sin(theta).
    stream = make_stream(SEED, hold="foh")
    with np.errstate(divide="ignore", invalid="ignore"):
        reaction = np.where(np.mod(sol.t_s, 0.1) < 0.05, SEED.step_force_n, 0.0)
        torque = np.where(np.abs(np.sin(theta)) > 1e-9, reaction * 0.025 / np.sin(theta), 0.0)
    out = stream.process(sol.t_s, theta, torque)
    sel = np.abs(np.sin(theta)) > 1e-9
    np.testing.assert_allclose(out.fx_n[sel], sol.fx_n[sel], rtol=1e-9, atol=1e-12)


def test_ten_harmonics_are_close_for_the_seed_case_as_the_readme_says() -> None:
    """README: the source's n = 10 sum is within 0.1 % of the swing of the exact solution here."""
    exact = pv.solve(SEED, method="exact")
    four = pv.solve(SEED, method="fourier", harmonics=10)
    assert np.abs(four.x_m - exact.x_m).max() < 1e-3 * np.ptp(exact.x_m)
    assert np.abs(four.y_m - exact.y_m).max() < 1e-3 * np.ptp(exact.y_m)
