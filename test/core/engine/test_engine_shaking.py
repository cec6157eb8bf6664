"""Shaking forces and moments of an engine's moving masses against closed forms from the parameters alone.

The masses are the two-mass rod's, composed here from the parameters (m_rec = piston assembly + j rod,
m_rot = (1 - j) rod); the slider-crank acceleration is written here in its own form (the second
derivative of y = r cos th + sqrt(l^2 - r^2 sin^2 th)), not taken from the code.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from piston_vib_core.engine.cylinder_layout import CylinderLayout
from piston_vib_core.engine.engine_stream import crank_train
from piston_vib_core.engine.piston_forces import CrankTrainModel
from piston_vib_core.engine.shaking import inertia_loads
from piston_vib_core.params import PistonParams
from piston_vib_core.params_files import load_preset

N = 3600  # samples per revolution


def masses(p: PistonParams) -> tuple[float, float]:
    j = p.rod_mass_ratio
    return p.mass_lateral_kg + j * p.rod_mass_kg, (1.0 - j) * p.rod_mass_kg


def piston_acceleration(theta: np.ndarray, r: float, length: float, omega: float) -> np.ndarray:
    """d2y/dt2 at constant omega, y = r cos th + S, S = sqrt(l^2 - r^2 sin^2 th)."""
    s, c = np.sin(theta), np.cos(theta)
    root = np.sqrt(length**2 - (r * s) ** 2)
    d2y = -r * c - r**2 * np.cos(2 * theta) / root - r**4 * s**2 * c**2 / root**3
    return omega**2 * d2y


def loads(p: PistonParams, rpm: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """(theta over one revolution, F (n, 3), M (n, 3), omega) of the engine `p` at constant speed."""
    layout = CylinderLayout.from_params(p)
    omega = 2 * math.pi * rpm / 60
    theta = np.arange(N) * (2 * math.pi / N)
    cranks = [CrankTrainModel.from_params(p.cylinder(k)) for k in range(1, p.cylinders + 1)]
    force, moment = inertia_loads(layout, cranks, theta, omega)
    return theta, force, moment, omega


def order(signal: np.ndarray, k: int) -> complex:
    """The k-th order (per revolution) Fourier coefficient: signal ~ Re(c e^{i k theta}), |c| the amplitude."""
    return complex(2.0 * np.fft.rfft(signal)[k] / signal.size)


def test_inline_4_flat_crank_has_no_primary_force_or_any_moment_and_a_secondary_of_4_m_r_w2_lambda() -> None:
    p = load_preset("lu2018_i4")
    _, force, moment, omega = loads(p, 1680.0)
    m_rec, _ = masses(p)
    r, length = p.crank_radius_m, p.rod_length_m
    lam = r / length
    primary_scale = m_rec * r * omega**2
    assert np.abs(force[:, :2]).max() < 1e-9 * primary_scale  # nothing across the cylinders
    assert abs(order(force[:, 2], 1)) < 1e-9 * primary_scale  # no primary force
    pitch = p.cylinder_pitch_m
    assert pitch is not None
    assert np.abs(moment).max() < 1e-9 * primary_scale * pitch  # mirror symmetric: no moment at all
    secondary = abs(order(force[:, 2], 2))
    leading = 4 * m_rec * r * omega**2 * lam
    assert secondary == pytest.approx(leading, rel=lam**2)  # to leading order in lambda
    # and the next term of the series: 4 m r w^2 (lambda + lambda^3 / 4), the rest O(lambda^5)
    assert secondary == pytest.approx(4 * m_rec * r * omega**2 * (lam + lam**3 / 4), rel=0.2 * lam**4)
    # + 4 m r w^2 lambda cos 2 theta: at theta = 0 all pistons are at a dead centre, decelerating towards the
    # crank, so their inertia forces -m a point away from it (+z)
    assert order(force[:, 2], 2).real > 0 and abs(order(force[:, 2], 2).imag) < 1e-9 * primary_scale


def test_even_firing_inline_3_has_no_primary_or_secondary_force_and_a_rocking_moment_sqrt3_m_r_w2_a() -> None:
    a = 0.08
    # All of the rod at the small end (j = 1), so the rocking moment is the reciprocating masses' alone.
    p = load_preset("seed_127cc", cylinders=3, firing_order="1-3-2", cylinder_pitch_m=a, rod_mass_ratio=1.0)
    _, force, moment, omega = loads(p, 3000.0)
    m_rec, m_rot = masses(p)
    assert m_rot == 0.0
    r = p.crank_radius_m
    scale = m_rec * r * omega**2
    for k in (1, 2):
        assert abs(order(force[:, 2], k)) < 1e-9 * scale
    assert np.abs(force[:, :2]).max() < 1e-9 * scale
    assert abs(order(moment[:, 1], 1)) == pytest.approx(math.sqrt(3) * m_rec * r * omega**2 * a, rel=1e-9)
    assert abs(order(moment[:, 1], 2)) == pytest.approx(math.sqrt(3) * m_rec * r * omega**2 * a * p.crank_radius_m
                                                        / p.rod_length_m, rel=0.05)  # fmt: skip
    assert np.abs(moment[:, [0, 2]]).max() < 1e-9 * scale * a  # the pistons move in the x-z plane


def test_even_firing_inline_3_rotating_masses_add_a_rotating_primary_moment_sqrt3_m_rot_r_w2_a() -> None:
    a = 0.08
    p = load_preset("seed_127cc", cylinders=3, firing_order="1-3-2", cylinder_pitch_m=a)
    _, _, moment, omega = loads(p, 3000.0)
    m_rec, m_rot = masses(p)
    r = p.crank_radius_m
    # M_y: reciprocating and rotating in phase (cos), M_z: the rotating part alone (sin): a rotating vector.
    assert abs(order(moment[:, 2], 1)) == pytest.approx(math.sqrt(3) * m_rot * r * omega**2 * a, rel=1e-9)
    assert abs(order(moment[:, 1], 1)) == pytest.approx(math.sqrt(3) * (m_rec + m_rot) * r * omega**2 * a, rel=1e-9)


def test_90_deg_v_twin_primary_force_of_the_reciprocating_masses_has_constant_magnitude() -> None:
    p = load_preset("moto_v2_90", rod_mass_ratio=1.0)  # reciprocating masses only
    theta, force, _, omega = loads(p, 3000.0)
    m_rec, _ = masses(p)
    r = p.crank_radius_m
    cy, cz = order(force[:, 1], 1), order(force[:, 2], 1)
    primary = np.hypot((cy * np.exp(1j * theta)).real, (cz * np.exp(1j * theta)).real)
    assert np.ptp(primary) < 1e-9 * m_rec * r * omega**2
    assert primary.mean() == pytest.approx(m_rec * r * omega**2, rel=1e-9)
    assert np.abs(force[:, 0]).max() == 0.0


def test_exact_sums_equal_a_direct_per_cylinder_sum_for_a_v4_with_offsets() -> None:
    """A V4 at 60 deg with its own throws and the secondary model's pin offset: F and M at every sample
    against the test's own point-mass sum (the positions differentiated twice in crank angle)."""
    d_p = 1.0e-3
    p = load_preset(
        "moto_127cc",
        cylinders=4,
        layout="v",
        bank_angle_deg=60.0,
        crank_throw_deg="0,40,180,220",
        firing_order="1-3-2-4",
        pin_offset_m=d_p,
    )
    layout = CylinderLayout.from_params(p)
    assert layout.firing_phase_deg == pytest.approx((0.0, 260.0, 180.0, 440.0))
    omega = 2 * math.pi * 5000 / 60
    theta = np.arange(N) * (2 * math.pi / N)
    cranks = [crank_train(p.cylinder(k), "secondary") for k in range(1, 5)]
    assert all(crank.pin_offset_m == d_p for crank in cranks)
    force, moment = inertia_loads(layout, cranks, theta, omega)
    m_rec, m_rot = masses(p)
    r, length = p.crank_radius_m, p.rod_length_m
    h = 1e-4  # [rad] central difference step of the positions in crank angle
    expect_f = np.zeros((N, 3))
    expect_m = np.zeros((N, 3))
    for c in range(1, 5):
        beta = math.radians(layout.bank_deg[c - 1])
        v = np.array([0.0, -math.sin(beta), math.cos(beta)])
        u = np.array([0.0, math.cos(beta), math.sin(beta)])
        x = np.array([layout.x_m[c - 1], 0.0, 0.0])

        def positions(th: np.ndarray, c: int = c, v: np.ndarray = v, u: np.ndarray = u, x: np.ndarray = x):
            tc = th + math.radians(layout.crank_offset_deg[c - 1])
            pin = x + d_p * u + (r * np.cos(tc) + np.sqrt(length**2 - (r * np.sin(tc) + d_p) ** 2))[:, None] * v
            big_end = x + r * (np.cos(tc)[:, None] * v - np.sin(tc)[:, None] * u)
            return pin, big_end

        (pin, big), (pin_p, big_p), (pin_m, big_m) = positions(theta), positions(theta + h), positions(theta - h)
        acc_pin = (pin_p - 2 * pin + pin_m) / h**2 * omega**2
        acc_big = (big_p - 2 * big + big_m) / h**2 * omega**2
        expect_f += -m_rec * acc_pin - m_rot * acc_big
        expect_m += np.cross(pin, -m_rec * acc_pin) + np.cross(big, -m_rot * acc_big)
    scale = (m_rec + m_rot) * r * omega**2
    np.testing.assert_allclose(force, expect_f, rtol=0, atol=1e-5 * scale)
    np.testing.assert_allclose(moment, expect_m, rtol=0, atol=1e-5 * scale * 0.1)
    assert np.abs(force).max() > 0.1 * scale  # an unbalanced layout: the comparison is not of zeros


def test_the_piston_acceleration_is_the_exact_slider_crank_one() -> None:
    """A single's force along its axis: -m_rec times the closed-form acceleration, plus the big end's
    centrifugal force."""
    p = load_preset("lu2018")
    theta, force, _, omega = loads(p, 1680.0)
    m_rec, m_rot = masses(p)
    r = p.crank_radius_m
    expect = -m_rec * piston_acceleration(theta, r, p.rod_length_m, omega) + m_rot * r * omega**2 * np.cos(theta)
    np.testing.assert_allclose(force[:, 2], expect, rtol=0, atol=1e-9 * m_rec * r * omega**2)
