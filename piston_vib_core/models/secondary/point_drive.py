"""The drive terms of single points, compiled: `SecondaryStream.step`'s twin of the vectorised path.

`process` computes the primary kinematics (`piston_forces.kinematics`, `rod_cg_acceleration`), the
torque inversion (`piston_forces.forces_from_torque`) and the forcing (`dynamics.drive_terms`) on whole
arrays; on the points of one live sample (37 at 18 deg per sample) those numpy calls cost about 1 us of
call overhead each. `PointDrive` repeats that arithmetic point by point in kernels (`_jit.kernel`),
operation by operation in the same order, so its results are the same bits (IEEE double arithmetic and
sqrt are correctly rounded in numpy and in compiled or interpreted code alike; sin and cos come from the
caller, numpy's, as in `process`). test_secondary_dynamics checks the equality on random points, with and without a pin
offset.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from piston_vib_core.engine.piston_forces import CrankTrainModel

from ..._jit import kernel
from .dynamics import MassProperties
from .params import SecondaryParams

# kc of `drive_points`, by position: the kinematics model's crank radius, lambda, rod length, pin offset, rod
# mass ratio; the piston's mass, xi_g, zeta_g, the pin offset; the rod's inertia, mass x l_B, length
(D_RC, D_LAM, D_LN, D_PIN_KIN, D_J, D_MP, D_XG, D_ZG, D_DP, D_ROD_I, D_ROD_MLB, D_ROD_L) = range(12)


@kernel
def kinematics_point(
    rc: float, lam: float, ln: float, pin: float, s: float, c: float, w: float, al: float
) -> tuple[float, float, float, float, float, float, float, float]:
    """`piston_forces.kinematics` of one point: (sin phi, cos phi, y, v, a, lever, phi', phi'')."""
    if pin != 0.0:
        sp = (rc * s + pin) / ln
        cp = math.sqrt(1.0 - sp * sp)
        phi_dot = rc * w * c / (ln * cp)
        phi_ddot = (rc * (al * c - w * w * s) + ln * phi_dot * phi_dot * sp) / (ln * cp)
        lever = rc * (s * cp + c * sp) / cp
        y = rc * c + ln * cp
        a = -rc * (w * w * c + al * s) - ln * (phi_ddot * sp + phi_dot * phi_dot * cp)
        return sp, cp, y, -lever * w, a, lever, phi_dot, phi_ddot
    sp = lam * s
    cp = math.sqrt(1.0 - sp * sp)
    lever = rc * s * (cp + lam * c) / cp
    y = rc * c + ln * cp
    s2 = s * s
    centripetal = -rc * w * w * (c + lam * ((c * c - s2) + lam * lam * (s2 * s2)) / (cp * cp * cp))
    a = centripetal - lever * al
    phi_dot = lam * c * w / cp
    phi_ddot = (lam * (c * al - s * w * w) + sp * phi_dot * phi_dot) / cp
    return sp, cp, y, -lever * w, a, lever, phi_dot, phi_ddot


@kernel
def rod_cg_point(rc: float, j: float, s: float, c: float, w: float, al: float, a_pin: float) -> tuple[float, float]:
    """`piston_forces.rod_cg_acceleration` of one point."""
    w2 = w * w
    abx = -rc * (c * al - s * w2)
    aby = -rc * (s * al + c * w2)
    return (1.0 - j) * abx, (1.0 - j) * aby + j * a_pin


@kernel
def drive_point(
    kc: NDArray[np.float64], s: float, c: float, w: float, al: float, gas: float
) -> tuple[float, float, float, float, float, float, float, float, float]:
    """`drive_terms` of one point: (force [N], moment [N m], tan phi, U [m/s], m12 [kg m], a_pin [m/s^2],
    Q_r [N], y_pin [m], phi' [rad/s])."""
    sp, cp, y, v, a, _, phi_dot, phi_ddot = kinematics_point(kc[D_RC], kc[D_LAM], kc[D_LN], kc[D_PIN_KIN], s, c, w, al)
    arx, ary = rod_cg_point(kc[D_RC], kc[D_J], s, c, w, al, a)
    tp = sp / cp
    num = kc[D_ROD_I] * phi_ddot - kc[D_ROD_MLB] * (sp * ary - cp * arx)
    qr = num / (kc[D_ROD_L] * cp)
    mp = kc[D_MP]
    force = tp * (gas + mp * a) - qr
    moment = -gas * kc[D_DP] + mp * kc[D_XG] * a
    return force, moment, tp, v, mp * (kc[D_ZG] + kc[D_XG] * tp), a, qr, y, phi_dot


@kernel
def drive_points(
    kc: NDArray[np.float64],
    sn: NDArray[np.float64],
    cs: NDArray[np.float64],
    ws: NDArray[np.float64],
    als: NDArray[np.float64],
    gases: NDArray[np.float64],
    out: NDArray[np.float64],
) -> None:
    """`drive_point` of every point into the rows of out (9, n)."""
    for i in range(sn.size):
        r = drive_point(kc, sn[i], cs[i], ws[i], als[i], gases[i])
        for q in range(9):
            out[q, i] = r[q]


class PointDrive:
    """Per-point drive terms of one parameter set: `drive` / `drive_all` (with the pin offset) and
    `gas_from_torque` (the torque inversion of a centred pin, as `forces_from_torque`)."""

    def __init__(
        self, params: SecondaryParams, mass: MassProperties, kin_crank: CrankTrainModel, torque_crank: CrankTrainModel
    ):
        for model in (kin_crank, torque_crank):
            if model.side_force_model != "rigid_rod":
                raise ValueError("PointDrive: the secondary model's crank train is a rigid rod")
        if torque_crank.pin_offset_m != 0.0:
            raise ValueError("forces_from_torque: the torque inversion assumes a centred pin (pin_offset_m = 0)")
        self.kin = kin_crank
        self.torque = torque_crank
        k = kin_crank
        kc = np.zeros(12)
        kc[D_RC], kc[D_LAM], kc[D_LN], kc[D_PIN_KIN] = k.crank_radius_m, k.lam, k.rod_length_m, k.pin_offset_m
        kc[D_J], kc[D_MP], kc[D_XG], kc[D_ZG] = k.rod_mass_ratio, mass.m_p, mass.xi_g, mass.zeta_g
        kc[D_DP], kc[D_ROD_I] = params.pin_offset_m, params.rod_inertia_kg_m2
        kc[D_ROD_MLB] = params.rod_mass_kg * (params.rod_mass_ratio * params.rod_length_m)
        kc[D_ROD_L] = params.rod_length_m
        self._kc = kc
        self.delta = torque_crank.crank_radius_m * math.sin(torque_crank.dead_centre_window_rad)

    def gas_from_torque(self, s: float, c: float, w: float, al: float, torque: float) -> float:
        """`forces_from_torque(...).gas_force_n` of one point [N] (sin, cos of its crank angle)."""
        model = self.torque
        rc, j, mr = model.crank_radius_m, model.rod_mass_ratio, model.rod_mass_kg
        ln = model.rod_length_m
        sp, cp, _, _, a, lever, _, phi_ddot = kinematics_point(rc, model.lam, ln, model.pin_offset_m, s, c, w, al)
        # `_inertia_only` (rigid rod): the crank torque with no gas force
        agx, agy = rod_cg_point(rc, j, s, c, w, al, a)
        py0 = model.piston_mass_kg * a
        e_cross_ag = sp * agy - cp * agx
        beta_ddot = -phi_ddot
        px0 = (ln * sp * py0 + model.rod_inertia_cg_kg_m2 * beta_ddot + mr * j * ln * e_cross_ag) / (ln * cp)
        bfx = mr * agx + px0
        bfy = mr * agy + py0
        bx, by = -rc * s, rc * c
        t0 = -(bx * bfy - by * bfx)
        excess = torque - t0
        delta = self.delta
        return float(lever * excess / (lever * lever + delta * delta))

    def drive(
        self, s: float, c: float, w: float, al: float, gas: float
    ) -> tuple[float, float, float, float, float, float, float, float]:
        """`drive_terms` of one point: (force [N], moment [N m], tan phi, U [m/s], m12 [kg m], a_pin [m/s^2],
        Q_r [N], y_pin [m])."""
        r = drive_point(self._kc, s, c, w, al, gas)
        return r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7]

    def drive_all(
        self,
        sn: NDArray[np.float64],
        cs: NDArray[np.float64],
        ws: NDArray[np.float64],
        als: NDArray[np.float64],
        gases: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """`drive` of every point: rows (force, moment, tan phi, U, m12, a_pin, Q_r, y_pin, phi'), one column each."""
        out = np.empty((9, sn.size))
        drive_points(self._kc, sn, cs, ws, als, gases, out)
        return out
