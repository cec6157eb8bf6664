"""Exact periodic steady state vs Fourier sums vs the time-domain solver (README.md, Solvers)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from piston_vib_core import SecondOrderSystem, fourier_coefficients, fourier_response, periodic_steady_state, simulate

SYS = SecondOrderSystem(0.2, 130.0, 5e4)  # wn = 500 rad/s, zeta = 0.65
TAU, F0, N = 0.1, 5.0, 4000


def square_wave(n_periods: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Off for the first half, F0 for the second; switching times are sample times."""
    k = np.arange(N * n_periods)
    return k * (TAU / N), np.where((k % N) < N // 2, 0.0, F0)


def test_example_figures() -> None:
    assert SYS.natural_frequency_rad_s == pytest.approx(500.0)
    assert SYS.damping_ratio == pytest.approx(0.65)
    t, f = square_wave()
    x, _ = periodic_steady_state(SYS, t, f, TAU, hold="zoh")
    assert x.max() == pytest.approx(1.0681e-4, rel=1e-4)


def test_exact_periodic_state_matches_half_period_closed_form() -> None:
    from scipy.linalg import expm

    t, f = square_wave()
    x, v = periodic_steady_state(SYS, t, f, TAU, hold="zoh")
    # Over a half period Phi = expm(A h), Gamma = A^-1 (Phi - I) b; "off then on"
    # gives z0 = (I - Phi^2)^-1 Gamma F0 at t = 0, and Phi z0 at t = tau/2 (force still off).
    a, b = SYS.state_matrix, SYS.input_vector
    phi = expm(a * TAU / 2)
    gamma = np.linalg.solve(a, (phi - np.eye(2)) @ b)
    z0 = np.linalg.solve(np.eye(2) - phi @ phi, gamma * F0)
    scale = np.array([1.0, SYS.natural_frequency_rad_s]) * np.abs(x).max()  # [m, m/s]
    np.testing.assert_allclose([x[0], v[0]], z0, rtol=0, atol=1e-10 * scale.max())
    np.testing.assert_allclose([x[N // 2], v[N // 2]], phi @ z0, rtol=0, atol=1e-10 * scale.max())
    assert x[0] == pytest.approx(z0[0], rel=1e-10)


@pytest.mark.parametrize(("n", "worst"), [(10, 0.088), (50, 0.0031), (200, 0.00017)])
def test_fourier_sum_error_against_exact(n: int, worst: float) -> None:
    t, f = square_wave()
    x, _ = periodic_steady_state(SYS, t, f, TAU, hold="zoh")
    a, b = fourier_coefficients(t, f, TAU, n, hold="zoh")
    xf, _ = fourier_response(SYS, a, b, TAU, t)
    err = np.abs(xf - x).max() / np.abs(x).max()
    assert err == pytest.approx(worst, rel=0.12)


def test_fourier_error_falls_as_n_to_the_minus_two() -> None:
    t, f = square_wave()
    x, _ = periodic_steady_state(SYS, t, f, TAU, hold="zoh")
    errs = []
    for n in (25, 50, 100, 200):
        a, b = fourier_coefficients(t, f, TAU, n, hold="zoh")
        errs.append(np.abs(fourier_response(SYS, a, b, TAU, t)[0] - x).max())
    slopes = np.diff(np.log(errs)) / np.diff(np.log([25, 50, 100, 200]))
    assert np.all((slopes < -1.6) & (slopes > -2.4)), slopes


def test_exact_periodic_equals_time_domain_run_to_steady_state() -> None:
    t, f = square_wave(n_periods=12)  # transient decays as exp(-325 t): gone after 1.1 s
    x_time, v_time = simulate(SYS, t, f, hold="zoh")
    x, v = periodic_steady_state(SYS, t[:N], f[:N], TAU, hold="zoh")
    np.testing.assert_allclose(x_time[-N:], x, rtol=0, atol=1e-11 * np.abs(x).max())
    np.testing.assert_allclose(v_time[-N:], v, rtol=0, atol=1e-11 * np.abs(v).max())


def test_square_wave_coefficients_are_exact() -> None:
    t, f = square_wave()
    a, b = fourier_coefficients(t, f, TAU, 9, hold="zoh")
    j = np.arange(1, 10)
    # Off then on: a0 = F0, a_j = 0, b_j = -2 F0 / (j pi) for odd j, 0 for even j.
    assert a[0] == pytest.approx(F0)
    np.testing.assert_allclose(a[1:], 0.0, atol=1e-12)
    np.testing.assert_allclose(b[1:], np.where(j % 2 == 1, -2 * F0 / (j * math.pi), 0.0), atol=1e-12)


def test_linear_hold_coefficients_of_a_sampled_sine_are_exact_for_the_interpolant() -> None:
    t = np.linspace(0, TAU, 64, endpoint=False)
    f = 2.0 + 3.0 * np.sin(2 * math.pi * t / TAU)
    a, b = fourier_coefficients(t, f, TAU, 3, hold="foh")
    # Linear interpolation of a sampled sine scales the fundamental by sinc^2(pi/64).
    s = math.sin(math.pi / 64) / (math.pi / 64)
    assert a[0] == pytest.approx(4.0)
    assert b[1] == pytest.approx(3.0 * s**2, rel=1e-12)
    np.testing.assert_allclose([a[1], a[2], b[2], a[3], b[3]], 0.0, atol=1e-12)


def test_bad_samples_rejected() -> None:
    with pytest.raises(ValueError, match="period"):
        periodic_steady_state(SYS, [0.0, 0.2], [1.0, 1.0], TAU)
    with pytest.raises(ValueError, match="decrease"):
        fourier_coefficients([0.0, 0.05, 0.01], [1.0, 1.0, 1.0], TAU, 3)
