"""Primary kinematics with pin offset, rod terms and the 2x2 Newton-Euler of the secondary motion.

docs/secondary.md, section 3. Cylinder frame: y along the bore axis away from the crank, x towards the
thrust side; crank pin B = (-rc sin th, rc cos th); pin offset d_p (+ thrust); rod angle
L sin(phi) = rc sin(th) + d_p. With omega = dth/dt and alpha = domega/dt:
    y_P = rc cos th + L cos phi,   phi' = rc omega cos th / (L cos phi),
    phi'' = [rc (alpha cos th - omega^2 sin th) + L phi'^2 sin phi] / (L cos phi),
    U = dy_P/dt = -rc omega sin th - L phi' sin phi,
    a_P = -rc (omega^2 cos th + alpha sin th) - L (phi'' sin phi + phi'^2 cos phi).
The primary kinematics are the core's (`piston_forces.kinematics`, which takes the pin offset), as is
the rod CG's acceleration (`piston_forces.rod_cg_acceleration`).
Rod (rigid: mass m_r, inertia I_r about its CG at l_b = j L from the big end):
    Q_r = [I_r phi'' - m_r l_b (sin phi a_ry - cos phi a_rx)] / (L cos phi),
    m_rl = (I_r + m_r l_b^2) / L^2 (its added lateral mass at the pin; 0 if `rod_lateral_inertia` is false).
Equations, q = (e_p, beta):
    [ m_p + m_rl   m_p (zeta_g + xi_g tan phi) ] q'' = [ F_x ]
    [ m_p zeta_g   I_p + m_p (zeta_g^2 + xi_g^2) ]     [ M_b ]
    F_x = tan phi (p_g A + m_p a_P - F_f) - Q_r + F_h + F_c + F_ext
    M_b = M_h + M_c + M_f - p_g A d_p + m_p xi_g a_P + M_ext.
Outputs: F_side = tan phi (p_g A + m_p a_P - m_p xi_g beta'' - F_f) - Q_r - m_rl e_p'';
pin force (+ rod in compression) -P_y = m_p (a_P - xi_g beta'') + p_g A - F_f.
The secondary displacements do not feed back on the primary kinematics (e <= 1e-3 L).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from piston_vib_core.engine.piston_forces import CrankTrainModel, kinematics, rod_cg_acceleration

from .params import SecondaryParams

FloatArray = NDArray[np.float64]


@dataclass
class PrimaryKinematics:
    """Slider-crank state with pin offset, per sample (arrays, SI)."""

    sin_phi: FloatArray
    cos_phi: FloatArray
    y_pin_m: FloatArray
    u_m_per_s: FloatArray  # dy_P/dt: the piston's axial speed, = the liner's speed in +z seen from the skirt
    a_pin_m_per_s2: FloatArray
    phi_dot_rad_s: FloatArray
    phi_ddot_rad_s2: FloatArray
    rod_cg_ax_m_per_s2: FloatArray
    rod_cg_ay_m_per_s2: FloatArray

    @property
    def tan_phi(self) -> FloatArray:
        return np.asarray(self.sin_phi / self.cos_phi)


def crank_train(params: SecondaryParams, pin_offset: bool = True) -> CrankTrainModel:
    """The core's crank train of these parameters (rigid rod, the piston assembly's mass, the rod's
    resolved inertia; with the pin offset unless `pin_offset` is false)."""
    return CrankTrainModel(
        crank_radius_m=params.crank_radius_m,
        rod_length_m=params.rod_length_m,
        piston_mass_kg=params.mass_lateral_kg,
        rod_mass_kg=params.rod_mass_kg,
        rod_mass_ratio=params.rod_mass_ratio,
        rod_inertia_cg_kg_m2=params.rod_inertia_kg_m2,
        piston_area_m2=params.piston_area_m2,
        crankcase_pressure_pa=params.crankcase_pressure_pa,
        dead_centre_window_rad=params.dead_centre_window_rad,
        side_force_model="rigid_rod",
        pin_offset_m=params.pin_offset_m if pin_offset else 0.0,
    )


def primary_kinematics(
    params: SecondaryParams,
    theta_rad: ArrayLike,
    omega_rad_s: ArrayLike,
    alpha_rad_s2: ArrayLike = 0.0,
    crank: CrankTrainModel | None = None,
) -> PrimaryKinematics:
    """The core's slider-crank kinematics (`piston_forces.kinematics`, with the pin offset) and rod CG
    acceleration (`piston_forces.rod_cg_acceleration`) at each sample."""
    model = crank or crank_train(params)
    k = kinematics(model, theta_rad, omega_rad_s, alpha_rad_s2)
    arx, ary = rod_cg_acceleration(model, k)
    return PrimaryKinematics(
        k.sin_phi,
        k.cos_phi,
        k.y_pin_m,
        k.v_pin_m_per_s,
        k.a_pin_m_per_s2,
        k.phi_dot_rad_s,
        k.phi_ddot_rad_s2,
        np.asarray(arx),
        np.asarray(ary),
    )


def rod_side_force_n(params: SecondaryParams, k: PrimaryKinematics) -> FloatArray:
    """Q_r [N]: the rod's inertia share of the pin's lateral force."""
    lb = params.rod_mass_ratio * params.rod_length_m
    num = params.rod_inertia_kg_m2 * k.phi_ddot_rad_s2 - params.rod_mass_kg * lb * (
        k.sin_phi * k.rod_cg_ay_m_per_s2 - k.cos_phi * k.rod_cg_ax_m_per_s2
    )
    return np.asarray(num / (params.rod_length_m * k.cos_phi))


def rod_lateral_mass_kg(params: SecondaryParams) -> float:
    """m_rl = I_B / L^2, I_B = I_r + m_r l_b^2 (0 when rod_lateral_inertia is false)."""
    if not params.rod_lateral_inertia:
        return 0.0
    lb = params.rod_mass_ratio * params.rod_length_m
    return (params.rod_inertia_kg_m2 + params.rod_mass_kg * lb * lb) / params.rod_length_m**2


@dataclass(frozen=True)
class MassProperties:
    """Constant parts of the 2x2 mass matrix (SI)."""

    m11: float  # m_p + m_rl
    m21: float  # m_p zeta_g
    m22: float  # I_p + m_p (zeta_g^2 + xi_g^2)
    m_p: float
    zeta_g: float
    xi_g: float
    tilt_locked: bool

    @classmethod
    def from_params(cls, params: SecondaryParams) -> MassProperties:
        mp = params.mass_lateral_kg
        zg, xg = params.cg_offset_axial_m, params.cg_lateral_from_pin_m
        return cls(
            mp + rod_lateral_mass_kg(params),
            mp * zg,
            params.piston_inertia_kg_m2 + mp * (zg * zg + xg * xg),
            mp,
            zg,
            xg,
            params.tilt_locked,
        )

    def m12(self, tan_phi: ArrayLike) -> FloatArray:
        return np.asarray(self.m_p * (self.zeta_g + self.xi_g * np.asarray(tan_phi)))

    def symmetric(self) -> NDArray[np.float64]:
        """M_s = [[m_p + m_rl, m_p zeta_g], [m_p zeta_g, I_p + m_p (zeta_g^2 + xi_g^2)]] (kinetic energy)."""
        return np.array([[self.m11, self.m21], [self.m21, self.m22]])

    def impact_mass_kg(self, zeta_end_m: float) -> float:
        """m_eq = 1 / (g^T M_s^-1 g), g = (1, zeta_k): the mass an impulse at that skirt end meets."""
        if self.tilt_locked:
            return self.m11
        g = np.array([1.0, zeta_end_m])
        return float(1.0 / (g @ np.linalg.solve(self.symmetric(), g)))


@dataclass
class DriveTerms:
    """Per-sample forcing of the secondary motion that does not depend on its state (SI)."""

    force_n: FloatArray  # tan phi (p_g A + m_p a_P) - Q_r
    moment_n_m: FloatArray  # -p_g A d_p + m_p xi_g a_P
    tan_phi: FloatArray
    u_m_per_s: FloatArray
    m12_kg_m: FloatArray
    gas_force_n: FloatArray
    rod_side_force_n: FloatArray
    kin: PrimaryKinematics


def drive_terms(
    params: SecondaryParams, mass: MassProperties, kin: PrimaryKinematics, gas_force_n: ArrayLike
) -> DriveTerms:
    fg = np.asarray(gas_force_n, dtype=float)
    tp = kin.tan_phi
    qr = rod_side_force_n(params, kin)
    force = tp * (fg + mass.m_p * kin.a_pin_m_per_s2) - qr
    moment = -fg * params.pin_offset_m + mass.m_p * mass.xi_g * kin.a_pin_m_per_s2
    return DriveTerms(np.asarray(force), np.asarray(moment), tp, kin.u_m_per_s, mass.m12(tp), fg, qr, kin)
