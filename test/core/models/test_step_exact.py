"""The seed model's step excitation solved exactly: against an independent closed-form route.

The step's forces on the first half period are Fx = F0 lambda sin(w t) (sin phi = lambda sin
theta exactly) and Fy = F0 cos(phi(t)), 0 on the second half (Fy jumps at both edges). The
reference here never samples them: the periodic response of m x'' + c x' + k x = F is the
periodic Green's function
    x(t) = sum_i R_i [ int_0^t e^{l_i (t - u)} F(u) du + int_0^tau e^{l_i (t + tau - u)} F(u) du / (1 - e^{l_i tau}) ],
l_i the roots of m s^2 + c s + k (numpy.roots), R_i = 1 / (m (l_i - l_j)), each integral by
adaptive quadrature (scipy quad at 2e-14) of the force itself. `solve(method="exact")` must be
within 1e-8 of that on the source's case, and on other periods, forces, masses and rods.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy.integrate import IntegrationWarning, quad

import piston_vib_core as pv
from piston_vib_core.linear.harmonic_response import HarmonicPiece, PiecewiseHarmonicForce, response_from_rest
from piston_vib_core.models.seed import cos_phi_series, seed_coefficients, step_forces

SEED = pv.load_preset("seed_127cc")


def step_force(params: pv.PistonParams, axial: bool):  # -> Callable[[float], float] on the on-half
    lam = params.crank_radius_m / params.rod_length_m
    w, f0 = 2 * math.pi / params.step_period_s, params.step_force_n
    if axial:
        return lambda u: f0 * math.sqrt(1.0 - (lam * math.sin(w * u)) ** 2)
    return lambda u: f0 * lam * math.sin(w * u)


def _integral(lam: complex, force, a: float, b: float, shift: float) -> complex:
    """int_a^b e^{lam (shift - u)} F(u) du (shift >= b, so the exponent is never positive)."""
    if b <= a:
        return 0j
    with warnings.catch_warnings():
        # quad warns that rounding keeps it from 2e-14 on some pieces; the checks below are at 1e-8.
        warnings.simplefilter("ignore", IntegrationWarning)
        val, _ = quad(
            lambda u: np.exp(lam * (shift - u)) * force(u), a, b, complex_func=True, epsabs=0.0, epsrel=2e-14, limit=500
        )
    return complex(val)


def reference(
    system: pv.SecondOrderSystem, params: pv.PistonParams, axial: bool, t_eval: np.ndarray, periodic: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """(x, v) of the periodic state (or the response from rest, periodic=False) at t in [0, tau)
    (from rest: any t >= 0, summing every on-half before t)."""
    m, c, k = system.mass_kg, system.damping_n_s_per_m, system.stiffness_n_per_m
    l1, l2 = np.roots([m, c, k]).astype(complex)
    residues = (1 / (m * (l1 - l2)), 1 / (m * (l2 - l1)))
    tau = params.step_period_s
    half = tau / 2
    force = step_force(params, axial)
    xs, vs = [], []
    for t in t_eval:
        x = v = 0j
        for lam, r in zip((l1, l2), residues, strict=True):
            if periodic:
                g = _integral(lam, force, 0.0, min(t, half), t) + _integral(lam, force, 0.0, half, t + tau) / (
                    -np.expm1(lam * tau)
                )
            else:  # every earlier on-half, shifted back to [0, tau/2)
                g = 0j
                n = 0
                while n * tau <= t:
                    g += _integral(lam, force, 0.0, min(t - n * tau, half), t - n * tau)
                    n += 1
            x += r * g
            v += r * lam * g  # d/dt of e^{lam (t - u)}; the boundary term sum_i R_i F(t) = 0
        xs.append(x.real)
        vs.append(v.real)
    return np.array(xs), np.array(vs)


def _check(sol_x: np.ndarray, sol_v: np.ndarray, ref_x: np.ndarray, ref_v: np.ndarray, tol: float) -> None:
    assert np.abs(sol_x - ref_x).max() <= tol * np.ptp(ref_x)
    assert np.abs(sol_v - ref_v).max() <= tol * np.ptp(ref_v)


def test_exact_is_the_closed_form_periodic_response_of_the_source_case() -> None:
    sol = pv.solve(SEED, method="exact")
    c = seed_coefficients(SEED)
    pick = np.arange(0, 2000, 37)
    t = sol.t_s[pick]
    for system, axial, x, v in (
        (c.system_x, False, sol.x_m, sol.vx_m_per_s),
        (c.system_y, True, sol.y_m, sol.vy_m_per_s),
    ):
        ref_x, ref_v = reference(system, SEED, axial, t)
        _check(x[pick], v[pick], ref_x, ref_v, 1e-8)
    # The figures the README gives.
    assert np.ptp(sol.x_m) == pytest.approx(0.3166e-6, rel=1e-3)
    assert sol.y_m.mean() == pytest.approx(0.05035, rel=1e-3)


@pytest.mark.parametrize(
    "changes",
    [
        {"step_period_s": 0.02, "step_force_n": -40.0},  # 3000 rpm, a negative step
        {"step_period_s": 0.5, "mass_lateral_kg": 2.0, "mass_reciprocating_kg": 0.05},
        {"rod_length_m": 0.06, "step_force_n": 300.0},  # lambda = 0.42: cos(phi) far from 1
        {"stiffness_x_n_per_m": 5e7, "viscosity_pa_s": 1e-4, "clearance_m": 2e-3},  # underdamped lateral
        {"stiffness_y_n_per_m": 0.29},  # y within 10 % of critical damping: the state-form path
    ],
)
def test_exact_on_other_periods_forces_masses_and_rods(changes: dict[str, float]) -> None:
    params = SEED.replace(**changes)
    sol = pv.solve(params, method="exact", samples_per_period=400)
    c = seed_coefficients(params)
    pick = np.arange(0, 400, 13)
    t = sol.t_s[pick]
    for system, axial, x, v in (
        (c.system_x, False, sol.x_m, sol.vx_m_per_s),
        (c.system_y, True, sol.y_m, sol.vy_m_per_s),
    ):
        ref_x, ref_v = reference(system, params, axial, t)
        _check(x[pick], v[pick], ref_x, ref_v, 1e-8)


def test_time_method_is_the_exact_response_from_rest() -> None:
    params = SEED.replace(stiffness_y_n_per_m=400.0)  # y rings and decays within the span
    sol = pv.solve(params, method="time", periods=2, samples_per_period=200)
    c = seed_coefficients(params)
    pick = np.arange(0, 400, 11)
    for system, axial, x, v in (
        (c.system_x, False, sol.x_m, sol.vx_m_per_s),
        (c.system_y, True, sol.y_m, sol.vy_m_per_s),
    ):
        ref_x, ref_v = reference(system, params, axial, sol.t_s[pick], periodic=False)
        _check(x[pick], v[pick], ref_x, ref_v, 1e-8)
    assert sol.x_m[0] == 0.0 and sol.y_m[0] == 0.0


def test_fourier_coefficients_of_the_step_are_exact() -> None:
    """a_j, b_j = (2/tau) int F cos/sin(j W t) dt by quadrature of the force itself."""
    tau = SEED.step_period_s
    big_w = 2 * math.pi / tau
    fx, fy = step_forces(SEED)
    for force_obj, axial in ((fx, False), (fy, True)):
        a, b = force_obj.fourier_coefficients(12)
        f = step_force(SEED, axial)
        for j in range(13):
            aj = 2 / tau * quad(lambda u, j=j, f=f: f(u) * math.cos(j * big_w * u), 0, tau / 2, epsrel=1e-13)[0]
            bj = 2 / tau * quad(lambda u, j=j, f=f: f(u) * math.sin(j * big_w * u), 0, tau / 2, epsrel=1e-13)[0]
            assert a[j] == pytest.approx(aj, rel=1e-11, abs=1e-13 * SEED.step_force_n)
            assert b[j] == pytest.approx(bj, rel=1e-11, abs=1e-13 * SEED.step_force_n)


def test_fourier_method_converges_to_exact_and_keeps_the_mean() -> None:
    """With exact coefficients the n-harmonic sum is off only by truncation: the mean is exact
    (a0 / 2k) and the error falls with n."""
    exact = pv.solve(SEED, method="exact")
    errors = []
    for n in (10, 40, 160):
        four = pv.solve(SEED, method="fourier", harmonics=n)
        assert four.y_m.mean() == pytest.approx(exact.y_m.mean(), rel=1e-12)
        errors.append(np.abs(four.y_m - exact.y_m).max() / np.ptp(exact.y_m))
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 2e-4


def test_cos_phi_series_sums_to_cos_phi() -> None:
    for lam in (0.0, 1 / 6, 0.42, 0.9):
        c = cos_phi_series(lam)
        theta = np.linspace(0, 2 * math.pi, 1001)
        total = np.cos(np.outer(theta, 2 * np.arange(c.size))) @ c
        np.testing.assert_allclose(total, np.sqrt(1 - (lam * np.sin(theta)) ** 2), rtol=0, atol=3e-16 * c.size)
    with pytest.raises(ValueError, match="lam"):
        cos_phi_series(1.0)


def test_piecewise_force_values_jumps_and_validation() -> None:
    fx, fy = step_forces(SEED)
    t = np.array([0.0, 0.025, 0.05, 0.075, 0.1, 0.125])
    lam = 1 / 6
    np.testing.assert_allclose(fx(t), [0.0, 5 * lam, 0.0, 0.0, 0.0, 5 * lam], atol=1e-15)
    # Fy: on at t = 0 (the value after the jump), off from tau/2, periodic.
    np.testing.assert_allclose(fy(t), [5.0, 5 * math.sqrt(1 - lam**2), 0.0, 0.0, 5.0, 5 * math.sqrt(1 - lam**2)])
    with pytest.raises(ValueError, match="contiguous"):
        PiecewiseHarmonicForce(1.0, 1.0, (HarmonicPiece(0.0, 0.4, (1.0,)), HarmonicPiece(0.5, 1.0, (0.0,))))
    with pytest.raises(ValueError, match="period"):
        PiecewiseHarmonicForce(1.0, 1.0, (HarmonicPiece(0.0, 0.5, (1.0,)),))
    system = pv.SecondOrderSystem(1.0, 0.0, 0.0)  # free mass: from rest is fine, a periodic state is not
    square = PiecewiseHarmonicForce(
        1.0, 2 * math.pi, (HarmonicPiece(0.0, 0.5, (1.0,)), HarmonicPiece(0.5, 1.0, (0.0,)))
    )
    x, v = response_from_rest(system, square, [0.0, 0.5, 1.0])
    np.testing.assert_allclose(x, [0.0, 0.125, 0.375], rtol=1e-14)
    np.testing.assert_allclose(v, [0.0, 0.5, 0.5], rtol=1e-14)


def test_sampled_periodic_state_takes_a_jump_at_the_period_boundary() -> None:
    """periodic_steady_state and fourier_coefficients with a linear hold: `force_end_n` gives the
    left limit at t0 + tau, so a square wave that is on at the start and off at the end is exact
    (the old wrap ramped it over the last interval)."""
    from scipy.linalg import expm

    system = pv.SecondOrderSystem(0.2, 130.0, 5e4)
    tau, f0, n = 0.1, 5.0, 400
    t = np.arange(n) * (tau / n)
    f = np.where(np.arange(n) < n // 2, f0, 0.0)
    # The jump at tau/2 as a repeated time: left value f0, then 0.
    t_s = np.insert(t, n // 2, t[n // 2])
    f_s = np.insert(f, n // 2, f0)
    x, v = pv.periodic_steady_state(system, t_s, f_s, tau, hold="foh", force_end_n=0.0)
    a_mat, b_vec = system.state_matrix, system.input_vector
    phi = expm(a_mat * tau / 2)
    gamma = np.linalg.solve(a_mat, (phi - np.eye(2)) @ b_vec)
    z_on_start = np.linalg.solve(np.eye(2) - phi @ phi, phi @ gamma * f0)  # "on then off"
    assert x[0] == pytest.approx(z_on_start[0], rel=1e-10)
    assert v[0] == pytest.approx(z_on_start[1], rel=1e-9, abs=1e-12)
    ramped, _ = pv.periodic_steady_state(system, t_s, f_s, tau, hold="foh")
    assert abs(ramped[0] - z_on_start[0]) > 1e-4 * abs(z_on_start[0])  # without it, the last interval ramps
    a, b = pv.fourier_coefficients(t_s, f_s, tau, 5, hold="foh", force_end_n=0.0)
    j = np.arange(1, 6)
    assert a[0] == pytest.approx(f0)
    np.testing.assert_allclose(b[1:], np.where(j % 2 == 1, 2 * f0 / (j * math.pi), 0.0), atol=1e-12)
