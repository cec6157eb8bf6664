"""The drive terms of single points in plain floats: `SecondaryStream.step`'s twin of the vectorised path.

`process` computes the primary kinematics (`piston_forces.kinematics`, `rod_cg_acceleration`), the
torque inversion (`piston_forces.forces_from_torque`) and the forcing (`dynamics.drive_terms`) on whole
arrays; on the 1 to 5 points of one live sample those numpy calls cost about 60 us (about 1 us of call
overhead each), the same arithmetic in floats about 15 us. `PointDrive` repeats that arithmetic
operation by operation, in the same order, so its results are the same bits (IEEE double arithmetic
and sqrt are correctly rounded in numpy and in Python alike; sin and cos come from the caller, numpy's,
as in `process`). test_secondary_dynamics checks the equality on random points, with and without a pin
offset.
"""

from __future__ import annotations

import math

from ...piston_forces import CrankTrainModel
from .dynamics import MassProperties
from .params import SecondaryParams


class PointDrive:
    """Per-point drive terms of one parameter set: `drive` (with the pin offset) and `gas_from_torque`
    (the torque inversion of a centred pin, as `forces_from_torque`)."""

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
        self.mp = mass.m_p
        self.xg = mass.xi_g
        self.zg = mass.zeta_g
        self.dp = params.pin_offset_m
        self.rod_inertia = params.rod_inertia_kg_m2
        self.rod_mass_lb = params.rod_mass_kg * (params.rod_mass_ratio * params.rod_length_m)
        self.rod_length = params.rod_length_m
        self.delta = torque_crank.crank_radius_m * math.sin(torque_crank.dead_centre_window_rad)

    @staticmethod
    def _kinematics(
        model: CrankTrainModel, s: float, c: float, w: float, al: float
    ) -> tuple[float, float, float, float, float, float, float, float]:
        """`piston_forces.kinematics` of one point: (sin phi, cos phi, y, v, a, lever, phi', phi'')."""
        rc, lam = model.crank_radius_m, model.lam
        if model.pin_offset_m != 0.0:
            ln = model.rod_length_m
            sp = (rc * s + model.pin_offset_m) / ln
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
        y = rc * c + model.rod_length_m * cp
        s2 = s * s
        centripetal = -rc * w * w * (c + lam * ((c * c - s2) + lam * lam * (s2 * s2)) / (cp * cp * cp))
        a = centripetal - lever * al
        phi_dot = lam * c * w / cp
        phi_ddot = (lam * (c * al - s * w * w) + sp * phi_dot * phi_dot) / cp
        return sp, cp, y, -lever * w, a, lever, phi_dot, phi_ddot

    @staticmethod
    def _rod_cg(model: CrankTrainModel, s: float, c: float, w: float, al: float, a_pin: float) -> tuple[float, float]:
        """`piston_forces.rod_cg_acceleration` of one point."""
        rc, j = model.crank_radius_m, model.rod_mass_ratio
        w2 = w * w
        abx = -rc * (c * al - s * w2)
        aby = -rc * (s * al + c * w2)
        return (1.0 - j) * abx, (1.0 - j) * aby + j * a_pin

    def gas_from_torque(self, s: float, c: float, w: float, al: float, torque: float) -> float:
        """`forces_from_torque(...).gas_force_n` of one point [N] (sin, cos of its crank angle)."""
        model = self.torque
        sp, cp, _, _, a, lever, _, phi_ddot = self._kinematics(model, s, c, w, al)
        # `_inertia_only` (rigid rod): the crank torque with no gas force
        rc, j, mr = model.crank_radius_m, model.rod_mass_ratio, model.rod_mass_kg
        agx, agy = self._rod_cg(model, s, c, w, al, a)
        py0 = model.piston_mass_kg * a
        ln = model.rod_length_m
        e_cross_ag = sp * agy - cp * agx
        beta_ddot = -phi_ddot
        px0 = (ln * sp * py0 + model.rod_inertia_cg_kg_m2 * beta_ddot + mr * j * ln * e_cross_ag) / (ln * cp)
        bfx = mr * agx + px0
        bfy = mr * agy + py0
        bx, by = -rc * s, rc * c
        t0 = -(bx * bfy - by * bfx)
        excess = torque - t0
        delta = self.delta
        return lever * excess / (lever * lever + delta * delta)

    def drive(
        self, s: float, c: float, w: float, al: float, gas: float
    ) -> tuple[float, float, float, float, float, float, float, float]:
        """`drive_terms` of one point: (force [N], moment [N m], tan phi, U [m/s], m12 [kg m], a_pin [m/s^2],
        Q_r [N], y_pin [m])."""
        model = self.kin
        sp, cp, y, v, a, _, _, phi_ddot = self._kinematics(model, s, c, w, al)
        arx, ary = self._rod_cg(model, s, c, w, al, a)
        tp = sp / cp
        num = self.rod_inertia * phi_ddot - self.rod_mass_lb * (sp * ary - cp * arx)
        qr = num / (self.rod_length * cp)
        mp = self.mp
        force = tp * (gas + mp * a) - qr
        moment = -gas * self.dp + mp * self.xg * a
        return force, moment, tp, v, mp * (self.zg + self.xg * tp), a, qr, y
