"""Exact slider-crank kinematics and the forces it transmits (docs/models.md).

theta is the crank angle from top dead centre [rad], omega = dtheta/dt [rad/s], alpha =
domega/dt [rad/s^2]; lambda = rc / L. y_pin is the pin's distance from the crank axis, along
the cylinder axis (positive away from the crank). The rod angle phi satisfies
L sin(phi) = rc sin(theta). All functions take arrays and broadcast.

Forces: Fp is the axial force pushing the pin towards the crank. Newton along +y for the
reciprocating mass, m_rec a = -Fg + Fp, gives Fp = Fg + m_rec a with a = d2y_pin/dt2 in +y.
(The form Fg - m_rec a holds for a measured towards the crank; at TDC the
inertia must unload the rod, and only the + sign here does.) The side (thrust) force on the
liner is FN = Fp tan(phi) and the crank torque is T = Fp rc sin(theta + phi) / cos(phi).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def _arr(x: ArrayLike) -> FloatArray:
    return np.asarray(x, dtype=float)


def rod_angle_rad(theta_rad: ArrayLike, crank_radius_m: float, rod_length_m: float) -> FloatArray:
    """phi = asin(lambda sin theta) [rad] (eq 23)."""
    return np.arcsin((crank_radius_m / rod_length_m) * np.sin(_arr(theta_rad)))


def pin_position_m(theta_rad: ArrayLike, crank_radius_m: float, rod_length_m: float) -> FloatArray:
    """y_pin = rc cos(theta) + sqrt(L^2 - rc^2 sin^2 theta) [m]."""
    th = _arr(theta_rad)
    return crank_radius_m * np.cos(th) + np.sqrt(rod_length_m**2 - (crank_radius_m * np.sin(th)) ** 2)


def pin_velocity_m_per_s(
    theta_rad: ArrayLike, omega_rad_s: ArrayLike, crank_radius_m: float, rod_length_m: float
) -> FloatArray:
    """v = -rc w sin(theta) [1 + lambda cos(theta) / sqrt(1 - lambda^2 sin^2 theta)] [m/s]."""
    th, w = _arr(theta_rad), _arr(omega_rad_s)
    lam = crank_radius_m / rod_length_m
    s, c = np.sin(th), np.cos(th)
    return -crank_radius_m * w * s * (1.0 + lam * c / np.sqrt(1.0 - (lam * s) ** 2))


def pin_acceleration_m_per_s2(
    theta_rad: ArrayLike,
    omega_rad_s: ArrayLike,
    crank_radius_m: float,
    rod_length_m: float,
    alpha_rad_s2: ArrayLike = 0.0,
) -> FloatArray:
    """a = -rc w^2 [cos th + lambda (cos 2th + lambda^2 sin^4 th) / (1 - lambda^2 sin^2 th)^1.5]
    plus alpha * dy/dtheta when the crank speed varies [m/s^2]."""
    th, w = _arr(theta_rad), _arr(omega_rad_s)
    lam = crank_radius_m / rod_length_m
    s, c = np.sin(th), np.cos(th)
    root = 1.0 - (lam * s) ** 2
    centripetal = -crank_radius_m * w**2 * (c + lam * (np.cos(2 * th) + lam**2 * s**4) / root**1.5)
    dy_dtheta = -crank_radius_m * s * (1.0 + lam * c / np.sqrt(root))
    return centripetal + _arr(alpha_rad_s2) * dy_dtheta


def torque_from_pin_force_n_m(
    pin_force_n: ArrayLike, theta_rad: ArrayLike, crank_radius_m: float, rod_length_m: float
) -> FloatArray:
    """T = Fp rc sin(theta + phi) / cos(phi) [N m] (positive: drives the crank)."""
    th = _arr(theta_rad)
    phi = rod_angle_rad(th, crank_radius_m, rod_length_m)
    return _arr(pin_force_n) * crank_radius_m * np.sin(th + phi) / np.cos(phi)


def side_force_from_pin_force_n(
    pin_force_n: ArrayLike, theta_rad: ArrayLike, crank_radius_m: float, rod_length_m: float
) -> FloatArray:
    """FN = Fp tan(phi) [N] (lumped two-mass rod)."""
    phi = rod_angle_rad(theta_rad, crank_radius_m, rod_length_m)
    return _arr(pin_force_n) * np.tan(phi)


def pin_force_n(
    gas_force_n: ArrayLike,
    theta_rad: ArrayLike,
    omega_rad_s: ArrayLike,
    reciprocating_mass_kg: float,
    crank_radius_m: float,
    rod_length_m: float,
    alpha_rad_s2: ArrayLike = 0.0,
) -> FloatArray:
    """Fp = Fg + m_rec a [N]: rod compression from the gas force and the reciprocating inertia."""
    a = pin_acceleration_m_per_s2(theta_rad, omega_rad_s, crank_radius_m, rod_length_m, alpha_rad_s2)
    return _arr(gas_force_n) + reciprocating_mass_kg * a
