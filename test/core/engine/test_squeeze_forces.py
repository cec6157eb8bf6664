"""Piston forces of the squeeze model: kinematics, torque <-> pressure, the rigid rod, signs."""

from __future__ import annotations

import math

import numpy as np
import pytest

import piston_vib_core as pv
from piston_vib_core.engine import kinematics as kin_mod
from piston_vib_core.engine.piston_forces import (
    CrankTrainModel,
    forces_from_pressure,
    forces_from_torque,
    kinematics,
    max_rotary_inertia_correction_n,
    torque_from_pressure,
)

SEED = pv.PistonParams()
LUMPED = CrankTrainModel.from_params(SEED)
# A rod inertia other than the two-mass default (a uniform bar's), so the rigid rod differs from the lumped one.
UNIFORM_BAR = SEED.rod_mass_kg * SEED.rod_length_m**2 / 12.0
RIGID = CrankTrainModel.from_params(SEED.replace(side_force_model="rigid_rod", rod_inertia_cg_kg_m2=UNIFORM_BAR))
RC, ROD, LAM = SEED.crank_radius_m, SEED.rod_length_m, SEED.crank_radius_m / SEED.rod_length_m


def crank_motion(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """theta, omega, alpha of a crank at ~3000 rpm with a strong cyclic speed variation."""
    w0, amp, big = 314.0, 0.4, 2 * 314.0
    theta = 0.3 + w0 * t + amp * np.sin(big * t)
    return theta, w0 + amp * big * np.cos(big * t), -amp * big * big * np.sin(big * t)


def five_point(f, t: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """First and second derivatives by 5-point central differences."""
    fm2, fm1, f0, fp1, fp2 = (f(t + k * h) for k in (-2, -1, 0, 1, 2))
    d1 = (fm2 - 8 * fm1 + 8 * fp1 - fp2) / (12 * h)
    d2 = (-fm2 + 16 * fm1 - 30 * f0 + 16 * fp1 - fp2) / (12 * h * h)
    return d1, d2


def test_kinematics_against_finite_differences_with_varying_speed() -> None:
    t = np.linspace(0.0, 0.04, 401)
    theta, omega, alpha = crank_motion(t)
    k = kinematics(LUMPED, theta, omega, alpha)

    def y_of_t(tt: np.ndarray) -> np.ndarray:
        th = crank_motion(tt)[0]
        return RC * np.cos(th) + np.sqrt(ROD**2 - (RC * np.sin(th)) ** 2)

    def phi_of_t(tt: np.ndarray) -> np.ndarray:
        return np.arcsin(LAM * np.sin(crank_motion(tt)[0]))

    v_fd, a_fd = five_point(y_of_t, t, 2e-5)
    np.testing.assert_allclose(k.y_pin_m, y_of_t(t), rtol=1e-15, atol=1e-15)
    np.testing.assert_allclose(k.v_pin_m_per_s, v_fd, rtol=0, atol=1e-7 * np.abs(v_fd).max())
    np.testing.assert_allclose(k.a_pin_m_per_s2, a_fd, rtol=0, atol=1e-5 * np.abs(a_fd).max())
    dphi_fd, ddphi_fd = five_point(phi_of_t, t, 2e-5)
    np.testing.assert_allclose(k.phi_dot_rad_s, dphi_fd, rtol=0, atol=1e-7 * np.abs(dphi_fd).max())
    np.testing.assert_allclose(k.phi_ddot_rad_s2, ddphi_fd, rtol=0, atol=1e-5 * np.abs(ddphi_fd).max())
    # The core kinematics module says the same.
    np.testing.assert_allclose(k.a_pin_m_per_s2, kin_mod.pin_acceleration_m_per_s2(theta, omega, RC, ROD, alpha))
    np.testing.assert_allclose(k.v_pin_m_per_s, kin_mod.pin_velocity_m_per_s(theta, omega, RC, ROD))


def test_sign_convention_inertia_unloads_the_rod_at_tdc() -> None:
    """Fp = Fg + m a, a in +y: at TDC a < 0, so inertia pulls the rod (the form with a minus sign
    is for a measured towards the crank)."""
    w = 2 * math.pi * 50
    f = forces_from_pressure(LUMPED, 0.0, w, LUMPED.crankcase_pressure_pa)  # no net gas force
    a_tdc = -RC * w * w * (1 + LAM)
    assert float(f.kin.a_pin_m_per_s2) == pytest.approx(a_tdc)
    # The axial mass on the pin is the whole piston assembly (piston + pin + rings, mass_lateral_kg).
    assert float(f.pin_force_n) == pytest.approx(SEED.mass_lateral_kg * a_tdc) and float(f.pin_force_n) < 0
    # Lumped forces and torque agree with kinematics.py (alpha = 0).
    theta = np.linspace(-3, 3, 61)
    p = 1e5 + 3e6 * np.exp(-(theta**2))
    f = forces_from_pressure(LUMPED, theta, w, p)
    fg = (p - 1e5) * SEED.piston_area_m2
    fp = kin_mod.pin_force_n(fg, theta, w, LUMPED.reciprocating_mass_kg, RC, ROD)
    np.testing.assert_allclose(f.side_force_n, kin_mod.side_force_from_pin_force_n(fp, theta, RC, ROD), rtol=1e-12)
    np.testing.assert_allclose(f.torque_n_m, kin_mod.torque_from_pin_force_n_m(fp, theta, RC, ROD), rtol=1e-12)


def test_gas_force_pushes_the_piston_to_the_thrust_side_in_the_power_stroke() -> None:
    f = forces_from_pressure(LUMPED, np.radians([30.0, 90.0, 150.0, -30.0, -90.0]), 0.0, 50e5)
    assert (f.side_force_n[:3] > 0).all() and (f.side_force_n[3:] < 0).all()
    assert (f.torque_n_m[:3] > 0).all()


@pytest.mark.parametrize("model", [LUMPED, RIGID], ids=["lumped", "rigid_rod"])
def test_side_force_from_torque_equals_side_force_from_the_pressure_behind_it(model: CrankTrainModel) -> None:
    t = np.linspace(0.0, 0.05, 2001)
    theta, omega, alpha = crank_motion(t)
    theta = np.concatenate((theta, [0.0, math.pi, 2 * math.pi, 1e-12, math.pi - 1e-9]))  # dead centres exactly
    omega = np.concatenate((omega, [300.0] * 5))
    alpha = np.concatenate((alpha, [5e3] * 5))
    rng = np.random.default_rng(3)
    pressure = 1e5 + rng.uniform(0, 6e6, theta.size)
    from_p = forces_from_pressure(model, theta, omega, pressure, alpha)
    torque = torque_from_pressure(model, theta, omega, pressure, alpha)
    from_t = forces_from_torque(model, theta, omega, torque, alpha)
    scale = np.abs(from_p.side_force_n).max()
    np.testing.assert_allclose(from_t.side_force_n, from_p.side_force_n, rtol=0, atol=1e-12 * scale)
    # The axial pin force is exact where the torque's lever is long, regularised at dead centres.
    lever = np.abs(from_p.kin.lever_m)
    delta = RC * math.sin(model.dead_centre_window_rad)
    far = lever > 30 * delta
    np.testing.assert_allclose(from_t.pin_force_n[far], from_p.pin_force_n[far], rtol=2e-3)
    assert np.isfinite(from_t.pin_force_n).all()
    dead = lever < 1e-9
    np.testing.assert_allclose(from_t.gas_force_n[dead], 0.0, atol=1e-3)  # torque says nothing there


def test_pin_force_from_torque_has_bounded_noise_gain() -> None:
    theta = np.linspace(-0.2, 0.2, 4001)
    base = forces_from_torque(LUMPED, theta, 300.0, np.zeros_like(theta))
    bumped = forces_from_torque(LUMPED, theta, 300.0, np.ones_like(theta))  # +1 N m everywhere
    gain = np.abs(bumped.gas_force_n - base.gas_force_n)
    delta = RC * math.sin(LUMPED.dead_centre_window_rad)
    assert gain.max() <= 1 / (2 * delta) * (1 + 1e-9)


def _newton_euler_rigid_rod(model: CrankTrainModel, t: np.ndarray, fg: float) -> tuple[np.ndarray, np.ndarray]:
    """Side force and crank torque of a rigid rod by an independent route: positions of A, B, G
    and the rod angle differentiated numerically, then Newton-Euler for piston and rod with
    moments about the CG, solved as one 5x5 linear system per sample."""
    j, mr, ig, mp = model.rod_mass_ratio, model.rod_mass_kg, model.rod_inertia_cg_kg_m2, model.piston_mass_kg

    def points(tt: np.ndarray) -> dict[str, np.ndarray]:
        th = crank_motion(tt)[0]
        b = np.stack([-RC * np.sin(th), RC * np.cos(th)])
        a = np.stack([np.zeros_like(th), b[1] + np.sqrt(ROD**2 - b[0] ** 2)])
        g = b + j * (a - b)
        beta = np.arctan2(a[1] - b[1], a[0] - b[0])  # angle of B->A from +x
        return {"a": a, "b": b, "g": g, "beta": beta}

    h = 2e-5
    samples = [points(t + k * h) for k in (-2, -1, 0, 1, 2)]

    def acc(key: str) -> np.ndarray:
        fm2, fm1, f0, fp1, fp2 = (s[key] for s in samples)
        return (-fm2 + 16 * fm1 - 30 * f0 + 16 * fp1 - fp2) / (12 * h * h)

    p0 = samples[2]
    a_a, a_g, beta_dd = acc("a"), acc("g"), acc("beta")
    side, torque = np.empty(t.size), np.empty(t.size)
    for i in range(t.size):
        ra = p0["a"][:, i] - p0["g"][:, i]
        rb = p0["b"][:, i] - p0["g"][:, i]
        # unknowns: Px, Py (rod on piston), Bx, By (crank pin on rod), N (liner on piston)
        m = np.array(
            [
                [1, 0, 0, 0, 1],  # piston x: Px + N = mp * 0
                [0, 1, 0, 0, 0],  # piston y: Py - Fg = mp a_Ay
                [-1, 0, 1, 0, 0],  # rod x: Bx - Px = mr a_Gx
                [0, -1, 0, 1, 0],  # rod y: By - Py = mr a_Gy
                # rod moment about G: ra x (-P) + rb x Bf = I_G beta''
                [ra[1], -ra[0], -rb[1], rb[0], 0],
            ],
            dtype=float,
        )
        rhs = np.array([0.0, fg + mp * a_a[1, i], mr * a_g[0, i], mr * a_g[1, i], ig * beta_dd[i]])
        px, _py, bx, by, _n = np.linalg.solve(m, rhs)
        side[i] = px
        b = p0["b"][:, i]
        torque[i] = b[0] * (-by) - b[1] * (-bx)  # B x (force of the rod on the crank pin)
    return side, torque


@pytest.mark.parametrize("fg", [0.0, 8000.0])
def test_rigid_rod_against_an_independent_newton_euler_solution(fg: float) -> None:
    t = np.linspace(0.0, 0.02, 97)
    theta, omega, alpha = crank_motion(t)
    pressure = RIGID.crankcase_pressure_pa + fg / RIGID.piston_area_m2
    f = forces_from_pressure(RIGID, theta, omega, pressure, alpha)
    side, torque = _newton_euler_rigid_rod(RIGID, t, fg)
    np.testing.assert_allclose(f.side_force_n, side, rtol=0, atol=2e-6 * np.abs(side).max())
    np.testing.assert_allclose(f.torque_n_m, torque, rtol=0, atol=2e-6 * np.abs(torque).max())


@pytest.mark.parametrize("model", [LUMPED, RIGID], ids=["lumped", "rigid_rod"])
def test_torque_by_the_energy_balance(model: CrankTrainModel) -> None:
    """Lagrange / power balance: T omega = -Fg dy/dt - dKE/dt of piston and rod."""
    t = np.linspace(0.0, 0.02, 201)
    theta, omega, alpha = crank_motion(t)
    fg = 5000.0
    f = forces_from_pressure(model, theta, omega, model.crankcase_pressure_pa + fg / model.piston_area_m2, alpha)
    j, mr = model.rod_mass_ratio, model.rod_mass_kg

    def kinetic_energy(tt: np.ndarray) -> np.ndarray:
        h = 1e-6
        th_m, th_p = crank_motion(tt - h)[0], crank_motion(tt + h)[0]

        def pts(th: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            b = np.stack([-RC * np.sin(th), RC * np.cos(th)])
            a = np.stack([np.zeros_like(th), b[1] + np.sqrt(ROD**2 - b[0] ** 2)])
            return a, b, np.arctan2(a[1] - b[1], a[0] - b[0])

        (am, bm, betam), (ap, bp, betap) = pts(th_m), pts(th_p)
        va, vb, wr = (ap - am) / (2 * h), (bp - bm) / (2 * h), (betap - betam) / (2 * h)
        if model.side_force_model == "lumped":
            return 0.5 * model.reciprocating_mass_kg * (va**2).sum(0) + 0.5 * (1 - j) * mr * (vb**2).sum(0)
        vg = vb + j * (va - vb)
        return (
            0.5 * model.piston_mass_kg * (va**2).sum(0)
            + 0.5 * mr * (vg**2).sum(0)
            + 0.5 * model.rod_inertia_cg_kg_m2 * wr**2
        )

    dke = five_point(kinetic_energy, t, 1e-5)[0]
    power_gas = -fg * f.kin.v_pin_m_per_s
    np.testing.assert_allclose(f.torque_n_m * omega, power_gas - dke, rtol=0, atol=1e-5 * np.abs(power_gas).max())


def test_rigid_rod_equals_lumped_when_inertia_is_the_two_mass_value() -> None:
    two_mass = SEED.replace(side_force_model="rigid_rod", rod_inertia_cg_kg_m2=LUMPED.two_mass_inertia_kg_m2)
    model = CrankTrainModel.from_params(two_mass)
    t = np.linspace(0.0, 0.04, 301)
    theta, omega, alpha = crank_motion(t)
    p = 1e5 + 4e6 * np.cos(theta) ** 8
    a, b = forces_from_pressure(model, theta, omega, p, alpha), forces_from_pressure(LUMPED, theta, omega, p, alpha)
    np.testing.assert_allclose(a.side_force_n, b.side_force_n, rtol=0, atol=1e-9 * np.abs(b.side_force_n).max())
    np.testing.assert_allclose(a.torque_n_m, b.torque_n_m, rtol=0, atol=1e-9 * np.abs(b.torque_n_m).max())


def test_default_rod_inertia_is_the_two_mass_value_and_a_uniform_bar_would_be_off_by_about_150_n() -> None:
    """Default I_G (null) = mr j (1 - j) L^2: the rigid rod then equals the lumped one. A uniform
    bar (mr L^2 / 12, the old default) gives 148 N (CG mid-rod) and 139 N (j = 0.4)."""
    j, mr, rod = SEED.rod_mass_ratio, SEED.rod_mass_kg, SEED.rod_length_m
    assert SEED.rod_inertia_kg_m2 == pytest.approx(mr * j * (1 - j) * rod**2, rel=1e-15)
    default_rigid = CrankTrainModel.from_params(SEED.replace(side_force_model="rigid_rod"))
    assert default_rigid.rod_inertia_cg_kg_m2 == pytest.approx(LUMPED.two_mass_inertia_kg_m2, rel=1e-15)
    w = 2 * math.pi * 3000 / 60
    assert max_rotary_inertia_correction_n(default_rigid, w) == pytest.approx(0.0, abs=1e-9)
    mid = CrankTrainModel.from_params(
        SEED.replace(rod_mass_ratio=0.5, side_force_model="rigid_rod", rod_inertia_cg_kg_m2=UNIFORM_BAR)
    )
    assert max_rotary_inertia_correction_n(mid, w) == pytest.approx(148.0, abs=0.5)
    assert max_rotary_inertia_correction_n(RIGID, w) == pytest.approx(139.2, abs=0.5)  # CG at j = 0.4
    theta = np.linspace(0, 2 * math.pi, 3601)
    diff = (
        forces_from_pressure(RIGID, theta, w, 1e5).side_force_n
        - forces_from_pressure(LUMPED, theta, w, 1e5).side_force_n
    )
    assert np.abs(diff).max() == pytest.approx(max_rotary_inertia_correction_n(RIGID, w), rel=1e-9)


OFFSET = CrankTrainModel.from_params(SEED.replace(pin_offset_m=1.5e-3))


@pytest.mark.parametrize("model", [LUMPED, RIGID, OFFSET], ids=["lumped", "rigid_rod", "pin_offset"])
def test_one_sample_in_plain_floats_is_the_array_result_bit_for_bit(model: CrankTrainModel) -> None:
    """The single-sample path (plain floats in, scalars out) runs the same operations as the array path."""
    t = np.linspace(0.0, 0.04, 97)
    theta, omega, alpha = crank_motion(t)
    pressure = 1e5 + 5e6 * np.exp(-(((np.mod(theta, 4 * np.pi) - 0.3) / 0.5) ** 2))
    torque = 40.0 * np.sin(2 * theta)
    arrays = forces_from_pressure(model, theta, omega, pressure, alpha)
    for i in range(t.size):
        one = forces_from_pressure(model, float(theta[i]), float(omega[i]), float(pressure[i]), float(alpha[i]))
        assert not isinstance(one.side_force_n, np.ndarray)  # scalars: no array set up per sample
        got = (one.side_force_n, one.pin_force_n, one.torque_n_m, one.kin.y_pin_m, one.kin.v_pin_m_per_s)
        want = (
            arrays.side_force_n,
            arrays.pin_force_n,
            arrays.torque_n_m,
            arrays.kin.y_pin_m,
            arrays.kin.v_pin_m_per_s,
        )
        assert [float(v) for v in got] == [float(v[i]) for v in want]
    if model.pin_offset_m == 0.0:  # the torque inversion (a centred pin only)
        arrays = forces_from_torque(model, theta, omega, torque, alpha)
        for i in range(t.size):
            one = forces_from_torque(model, float(theta[i]), float(omega[i]), float(torque[i]), float(alpha[i]))
            assert float(one.side_force_n) == float(arrays.side_force_n[i])
            assert float(one.pin_force_n) == float(arrays.pin_force_n[i])
