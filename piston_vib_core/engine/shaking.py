"""What the engine block feels from its cylinders: shaking forces and moments, reaction torque, side forces.

In the engine frame of `cylinder_layout` (x along the crank axis, z along the cylinder axis of an
inline engine, the bisector of a V's or a boxer's banks), at every sample, from each cylinder's exact
slider-crank kinematics (`piston_forces.kinematics`, all orders, not the first two harmonics):

- the masses of the two-mass rod (`piston_forces.CrankTrainModel`): the reciprocating mass
  m_rec = piston assembly + j mr at the piston pin A_c = x_c e_x + d_p u_c + y_pin v_c, the rotating
  mass (1 - j) mr at the crank pin B_c = x_c e_x + rc (cos theta_c v_c - sin theta_c u_c), v_c the
  cylinder's axis, u_c its thrust side, d_p its pin offset (the secondary model's; 0 for the others);
- shaking force F = sum over cylinders of -m_rec a_A - m_rot a_B (the inertia forces the moving masses
  put on the block);
- shaking moment about the block point (x = 0 on the crank axis) M = sum of A_c x (-m_rec a_A) +
  B_c x (-m_rot a_B);
- reaction torque on the block T_reaction = -sum of the cylinders' crank torques T_c (gas and inertia,
  + driving the crank): what the block feels about the crank axis while the crank delivers them;
- F_side_sum = the sum of the cylinders' side forces, each + towards its own thrust side.

Not included (docs/engine.md): the crankshaft's own unbalance (its counterweights are taken to balance
its webs and pins only), balance shafts, the rod's rotary inertia beyond the two-mass rod, the
crankshaft's inertia torque under a speed variation.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from piston_vib_core.engine.cylinder_layout import CylinderLayout
from piston_vib_core.engine.piston_forces import CrankTrainModel, crank_pin_acceleration, kinematics

FloatArray = NDArray[np.float64]
T = TypeVar("T")

# engine.csv's columns, in order (t_s and theta_rad first).
ENGINE_COLUMNS: tuple[str, ...] = (
    "t_s",
    "theta_rad",
    "F_shake_x_N",
    "F_shake_y_N",
    "F_shake_z_N",
    "M_shake_x_N_m",
    "M_shake_y_N_m",
    "M_shake_z_N_m",
    "T_reaction_N_m",
    "F_side_sum_N",
)
OUTPUT_COLUMNS: tuple[str, ...] = ENGINE_COLUMNS[2:]
# What each output column is (module docstring; the frame is `cylinder_layout`'s).
OUTPUT_DESCRIPTIONS: dict[str, str] = {
    "F_shake_x_N": "shaking force on the block along the crank axis",
    "F_shake_y_N": "shaking force on the block across the cylinder axis (y completes x, z)",
    "F_shake_z_N": "shaking force on the block along the cylinder axis (V, boxer: the banks' bisector)",
    "M_shake_x_N_m": "shaking moment on the block about x, about the block point midway along the crank axis",
    "M_shake_y_N_m": "shaking moment on the block about y (rocking), about the block point",
    "M_shake_z_N_m": "shaking moment on the block about z (yawing), about the block point",
    "T_reaction_N_m": "reaction torque on the block: minus the sum of the cylinders' crank torques",
    "F_side_sum_N": "sum of the cylinders' side forces, each + towards its own thrust side",
}


def cylinder_crank_angle_rad(layout: CylinderLayout, c: int, theta_rad: ArrayLike) -> FloatArray:
    """theta_c: cylinder c's crank angle from its own top dead centre, at engine crank angle theta [rad]."""
    return np.asarray(theta_rad, dtype=float) + np.radians(layout.crank_offset_deg[c - 1])


def cylinder_cycle_angle_rad(layout: CylinderLayout, c: int, theta_rad: ArrayLike) -> FloatArray:
    """psi_c = theta - phi_c: cylinder c's cycle angle from its firing TDC (its pressure's angle) [rad]."""
    return np.asarray(theta_rad, dtype=float) - np.radians(layout.firing_phase_deg[c - 1])


def inertia_loads(
    layout: CylinderLayout,
    crank_trains: Sequence[CrankTrainModel],
    theta_rad: ArrayLike,
    omega_rad_s: ArrayLike,
    alpha_rad_s2: ArrayLike = 0.0,
) -> tuple[FloatArray, FloatArray]:
    """The shaking force and moment of the moving masses at each sample (module docstring).

    Parameters
    ----------
    layout : CylinderLayout
        Where the cylinders sit and how their cranks are phased.
    crank_trains : sequence of CrankTrainModel
        Each cylinder's geometry and masses, in cylinder order.
    theta_rad, omega_rad_s, alpha_rad_s2 : array_like
        The engine's crank angle [rad] (0 at the first firing's TDC), speed [rad/s], acceleration [rad/s^2].

    Returns
    -------
    (ndarray, ndarray)
        F [N] and M [N m] about the block point, each of shape (n, 3), x/y/z in the engine frame.
    """
    theta = np.asarray(theta_rad, dtype=float)
    force = np.zeros((theta.size, 3))
    moment = np.zeros((theta.size, 3))
    for crank, members in group_cylinders(crank_trains):  # cylinders of one crank train: one vectorised pass
        idx = np.array(members) - 1
        offset = np.radians(np.asarray(layout.crank_offset_deg)[idx])[:, None]
        k = kinematics(crank, theta[None, :] + offset, omega_rad_s, alpha_rad_s2)  # (members, n)
        v = np.array([layout.axis(c) for c in members])[:, None, :]  # (members, 1, 3)
        u = np.array([layout.lateral(c) for c in members])[:, None, :]
        along = np.zeros((len(members), 1, 3))
        along[:, 0, 0] = np.asarray(layout.x_m)[idx]
        pin = along + crank.pin_offset_m * u + k.y_pin_m[..., None] * v
        f_rec = -crank.reciprocating_mass_kg * k.a_pin_m_per_s2[..., None] * v
        abu, abv = crank_pin_acceleration(crank, k)  # in the cylinder's (lateral, axial) frame
        rc = crank.crank_radius_m
        big_end = along + rc * (k.cos_theta[..., None] * v - k.sin_theta[..., None] * u)
        f_rot = -crank.rotating_mass_kg * (abu[..., None] * u + abv[..., None] * v)
        force += (f_rec + f_rot).sum(axis=0)
        moment += (np.cross(pin, f_rec) + np.cross(big_end, f_rot)).sum(axis=0)
    return force, moment


def inertia_loads_one(
    layout: CylinderLayout,
    crank_trains: Sequence[CrankTrainModel],
    theta_rad: float,
    omega_rad_s: float,
    alpha_rad_s2: float = 0.0,
) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """`inertia_loads` of one sample in plain floats: (F, M) as (x, y, z) tuples [N, N m].

    The live node's single-sample path: the same arithmetic per cylinder on the scalar crank train
    (`piston_forces.kinematics` given floats), without setting up arrays (about 20 times cheaper for one
    sample). test/core/engine/test_shaking_one.py holds it to the array path.
    """
    fx = fy = fz = mx = my = mz = 0.0
    for c, crank in enumerate(crank_trains, start=1):
        k = kinematics(crank, theta_rad + math.radians(layout.crank_offset_deg[c - 1]), omega_rad_s, alpha_rad_s2)
        b = math.radians(layout.bank_deg[c - 1])
        v1, v2 = -math.sin(b), math.cos(b)  # layout.axis(c) = (0, v1, v2), layout.lateral(c) = (0, u1, u2)
        u1, u2 = math.cos(b), math.sin(b)
        x, d, y = layout.x_m[c - 1], crank.pin_offset_m, float(k.y_pin_m)
        pin = (x, d * u1 + y * v1, d * u2 + y * v2)
        a = -crank.reciprocating_mass_kg * float(k.a_pin_m_per_s2)
        f_rec = (0.0, a * v1, a * v2)
        abu, abv = (float(a_b) for a_b in crank_pin_acceleration(crank, k))
        rc, cos_t, sin_t = crank.crank_radius_m, float(k.cos_theta), float(k.sin_theta)
        end = (x, rc * (cos_t * v1 - sin_t * u1), rc * (cos_t * v2 - sin_t * u2))
        m = -crank.rotating_mass_kg
        f_rot = (0.0, m * (abu * u1 + abv * v1), m * (abu * u2 + abv * v2))
        fy += f_rec[1] + f_rot[1]
        fz += f_rec[2] + f_rot[2]
        mx += (pin[1] * f_rec[2] - pin[2] * f_rec[1]) + (end[1] * f_rot[2] - end[2] * f_rot[1])
        my += (-pin[0] * f_rec[2]) + (-end[0] * f_rot[2])
        mz += (pin[0] * f_rec[1]) + (end[0] * f_rot[1])
    return (fx, fy, fz), (mx, my, mz)


def group_cylinders(per_cylinder: Sequence[T]) -> list[tuple[T, list[int]]]:
    """The distinct values (crank trains, pressure models: hashable) with their cylinders (1-based), in
    order of first appearance: what one vectorised pass can take together."""
    groups: dict[T, list[int]] = {}
    for c, value in enumerate(per_cylinder, start=1):
        groups.setdefault(value, []).append(c)
    return list(groups.items())


def engine_outputs(
    layout: CylinderLayout,
    crank_trains: Sequence[CrankTrainModel],
    t_s: ArrayLike,
    theta_rad: ArrayLike,
    omega_rad_s: ArrayLike,
    torques_n_m: Sequence[ArrayLike],
    side_forces_n: Sequence[ArrayLike],
) -> dict[str, FloatArray]:
    """engine.csv's columns (`ENGINE_COLUMNS`) at the engine's samples; `torques_n_m` and `side_forces_n`
    hold each cylinder's crank torque and side force at those samples."""
    force, moment = inertia_loads(layout, crank_trains, theta_rad, omega_rad_s)
    out: dict[str, FloatArray] = {
        "t_s": np.asarray(t_s, dtype=float),
        "theta_rad": np.asarray(theta_rad, dtype=float),
    }
    for i, axis in enumerate("xyz"):
        out[f"F_shake_{axis}_N"] = np.ascontiguousarray(force[:, i])
    for i, axis in enumerate("xyz"):
        out[f"M_shake_{axis}_N_m"] = np.ascontiguousarray(moment[:, i])
    out["T_reaction_N_m"] = -np.sum([np.asarray(t, dtype=float) for t in torques_n_m], axis=0)
    out["F_side_sum_N"] = np.sum([np.asarray(f, dtype=float) for f in side_forces_n], axis=0)
    return out
