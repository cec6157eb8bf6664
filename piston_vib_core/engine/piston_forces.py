"""Piston forces of the `squeeze` model: from cylinder pressure, or from crank torque.

Frame: y along the cylinder axis away from the crank, x lateral, positive towards the thrust
side (the liner side the piston is pushed against in the power stroke). Crank angle theta from
TDC, omega = dtheta/dt, alpha = domega/dt; lambda = rc / L, L sin(phi) = rc sin(theta). The
crank pin is at B = (-rc sin theta, rc cos theta), the piston pin at A = (0, y_pin),
e = (sin phi, cos phi) is the unit vector from B to A.

Signs (checked against kinematics.py, which we agree with): Newton along +y for the piston,
mp a = -Fg + Py, gives the axial force of the rod on the piston Py = Fg + mp a with a =
d2y/dt2 in +y (the form "Fg - m a" holds for a measured towards the crank). At TDC a < 0, so
inertia unloads the rod, as it must. Gas force Fg = (p - p_crankcase) A_piston, positive
pushing the piston towards the crank.

Two rod models, both exact for their own idealisation:
- `lumped` (the textbook two-mass rod): a massless link with j mr at the small end
  (reciprocating with the piston) and (1 - j) mr at the big end (rotating with the crank pin).
  Side force FN = Fp tan(phi), Fp = Fg + (mp + j mr) a; torque on the crank
  T = Fp D - (1 - j) mr rc^2 alpha, with the lever D = -dy/dtheta = rc sin(theta + phi) / cos(phi).
- `rigid_rod`: the rod as a rigid body of mass mr, centre of gravity at l_b = j L from the big
  end (the same first moment as the lumped rod) and moment of inertia I_G about it. Moments
  about the crank pin give FN = [L sin(phi) Py + I_G beta'' + mr l_b (e x a_G)] / (L cos phi),
  beta'' = -phi'' the rod's angular acceleration, and T = B x (-(mr a_G + P)). It differs from
  the lumped formula by (I_G - mr l_a l_b) beta'' / (L cos phi) only: the two agree when I_G
  equals the two-mass value mr l_a l_b = mr j (1 - j) L^2, which is the default (null
  `rod_inertia_cg_kg_m2`): a real rod is heavy at both eyes, so its I_G is close to that value,
  and mr, j and L fix nothing else. The rigid rod matters when a measured I_G is given. The
  uniform bar's mr L^2 / 12 (the old default) is 0.35x the two-mass value for the source's rod
  (j = 0.4), which made the rotary-inertia correction 139 N at 3000 rpm; a bar is no rod.

Masses: the piston assembly (piston + pin + rings, `mass_lateral_kg`) is the axial mass on the
pin (`piston_mass_kg` here), the same mass the lateral models move, so pin, rings and piston
count once each in both directions.

All quantities are affine in Fg: FN = FN0 + Fg tan(phi), T = T0 + Fg D, with FN0, T0 the
inertia-only values. Driven by torque instead of pressure:
- the side force is FN = FN0 + (T - T0) tan(phi) / D, and tan(phi) / D = lambda / (rc (cos phi +
  lambda cos theta)) is regular for every theta (lambda < 1): the textbook form
  (T/rc) sin(phi) / sin(theta + phi) has only a removable singularity at TDC and BDC;
- the axial force needs Fg = (T - T0) / D, which is truly singular at TDC/BDC (the torque says
  nothing about the axial load there). It is regularised as the least-squares estimate
  Fg = D (T - T0) / (D^2 + delta^2), delta = rc sin(dead_centre_window): exact where |D| >> delta,
  tending to 0 (no gas force known) at the dead centres, with the torque noise gain bounded by
  1 / (2 delta).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from piston_vib_core.core_types import SIDE_FORCE_MODELS
from piston_vib_core.params import PistonParams

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class CrankTrainModel:
    """Geometry, masses and options of the force computation (SI units)."""

    crank_radius_m: float
    rod_length_m: float
    piston_mass_kg: float  # the piston assembly (piston + pin + rings), the axial mass on the pin
    rod_mass_kg: float
    rod_mass_ratio: float  # j: CG distance from the big end / L = share of rod mass at the small end
    rod_inertia_cg_kg_m2: float  # I_G about the rod's CG
    piston_area_m2: float
    crankcase_pressure_pa: float = 0.0
    dead_centre_window_rad: float = 0.035
    side_force_model: str = "lumped"
    # d_p: the pin axis's distance from the cylinder axis, + towards thrust (L sin phi = rc sin theta + d_p).
    # The secondary model sets it (its `pin_offset_m`); the others run a centred pin (0, from_params).
    pin_offset_m: float = 0.0

    def __post_init__(self) -> None:
        if self.side_force_model not in SIDE_FORCE_MODELS:
            raise ValueError(f"side_force_model={self.side_force_model!r}: one of {', '.join(SIDE_FORCE_MODELS)}")
        if not 0 < self.crank_radius_m + abs(self.pin_offset_m) < self.rod_length_m:
            raise ValueError("need 0 < crank_radius_m + |pin_offset_m| < rod_length_m")

    @classmethod
    def from_params(cls, params: PistonParams) -> CrankTrainModel:
        return cls(
            crank_radius_m=params.crank_radius_m,
            rod_length_m=params.rod_length_m,
            piston_mass_kg=params.mass_lateral_kg,
            rod_mass_kg=params.rod_mass_kg,
            rod_mass_ratio=params.rod_mass_ratio,
            rod_inertia_cg_kg_m2=params.rod_inertia_kg_m2,
            piston_area_m2=params.piston_area_m2,
            crankcase_pressure_pa=params.crankcase_pressure_pa,
            dead_centre_window_rad=params.dead_centre_window_rad,
            side_force_model=params.side_force_model,
        )

    @property
    def lam(self) -> float:
        return self.crank_radius_m / self.rod_length_m

    @property
    def reciprocating_mass_kg(self) -> float:
        """m_piston + j mr: the lumped model's reciprocating mass."""
        return self.piston_mass_kg + self.rod_mass_ratio * self.rod_mass_kg

    @property
    def rotating_mass_kg(self) -> float:
        """(1 - j) mr: the lumped model's mass at the crank pin."""
        return (1.0 - self.rod_mass_ratio) * self.rod_mass_kg

    @property
    def two_mass_inertia_kg_m2(self) -> float:
        """mr l_a l_b: the CG inertia the lumped rod implies."""
        j, ln = self.rod_mass_ratio, self.rod_length_m
        return self.rod_mass_kg * (1.0 - j) * j * ln * ln


@dataclass
class Kinematics:
    """Exact slider-crank state per sample (arrays)."""

    sin_theta: FloatArray
    cos_theta: FloatArray
    sin_phi: FloatArray
    cos_phi: FloatArray
    y_pin_m: FloatArray
    v_pin_m_per_s: FloatArray
    a_pin_m_per_s2: FloatArray
    lever_m: FloatArray  # D = -dy/dtheta = rc sin(theta + phi) / cos(phi)
    phi_dot_rad_s: FloatArray
    phi_ddot_rad_s2: FloatArray
    omega_rad_s: FloatArray
    alpha_rad_s2: FloatArray

    @property
    def tan_phi(self) -> FloatArray:
        return np.asarray(self.sin_phi / self.cos_phi)


def kinematics(
    model: CrankTrainModel, theta_rad: ArrayLike, omega_rad_s: ArrayLike, alpha_rad_s2: ArrayLike = 0.0
) -> Kinematics:
    """Pin position, velocity, acceleration, lever and rod angular rates at each sample.

    With a pin offset d_p (L sin phi = rc sin theta + d_p) the general forms: phi' = rc w cos th /
    (L cos phi), phi'' = [rc (alpha cos th - w^2 sin th) + L phi'^2 sin phi] / (L cos phi),
    D = rc sin(theta + phi) / cos(phi), a = -rc (w^2 cos th + alpha sin th) - L (phi'' sin phi +
    phi'^2 cos phi); without one, the closed forms below (the same values).

    Three plain floats give scalars (numpy float64: the same operations one sample at a time, without an
    array's set-up; a single-sample path's cost), anything else arrays of theta's shape.
    """
    if type(theta_rad) is float and type(omega_rad_s) is float and type(alpha_rad_s2) is float:
        th: Any = theta_rad
        w: Any = omega_rad_s
        al: Any = alpha_rad_s2
    else:
        th = np.asarray(theta_rad, dtype=float)
        w = np.broadcast_to(np.asarray(omega_rad_s, dtype=float), th.shape)
        al = np.broadcast_to(np.asarray(alpha_rad_s2, dtype=float), th.shape)
    rc, lam = model.crank_radius_m, model.lam
    s, c = np.sin(th), np.cos(th)
    if model.pin_offset_m != 0.0:
        return _offset_kinematics(model, s, c, w, al)
    sp = lam * s
    cp = np.sqrt(1.0 - sp * sp)
    lever = rc * s * (cp + lam * c) / cp
    y = rc * c + model.rod_length_m * cp
    v = -lever * w
    s2 = s * s
    centripetal = -rc * w * w * (c + lam * ((c * c - s2) + lam * lam * (s2 * s2)) / (cp * cp * cp))
    a = centripetal - lever * al
    phi_dot = lam * c * w / cp
    phi_ddot = (lam * (c * al - s * w * w) + sp * phi_dot * phi_dot) / cp
    return Kinematics(s, c, sp, cp, y, v, a, lever, phi_dot, phi_ddot, w, al)


def _offset_kinematics(
    model: CrankTrainModel, s: FloatArray, c: FloatArray, w: FloatArray, al: FloatArray
) -> Kinematics:
    rc, ln = model.crank_radius_m, model.rod_length_m
    sp = (rc * s + model.pin_offset_m) / ln
    cp = np.sqrt(1.0 - sp * sp)
    phi_dot = rc * w * c / (ln * cp)
    phi_ddot = (rc * (al * c - w * w * s) + ln * phi_dot * phi_dot * sp) / (ln * cp)
    lever = rc * (s * cp + c * sp) / cp
    y = rc * c + ln * cp
    a = -rc * (w * w * c + al * s) - ln * (phi_ddot * sp + phi_dot * phi_dot * cp)
    return Kinematics(s, c, sp, cp, y, -lever * w, a, lever, phi_dot, phi_ddot, w, al)


def crank_pin_acceleration(model: CrankTrainModel, k: Kinematics) -> tuple[FloatArray, FloatArray]:
    """(x, y) acceleration of the crank pin B = (-rc sin theta, rc cos theta) [m/s^2]."""
    rc = model.crank_radius_m
    s, c = k.sin_theta, k.cos_theta
    w2 = k.omega_rad_s * k.omega_rad_s
    alpha = k.alpha_rad_s2
    return -rc * (c * alpha - s * w2), -rc * (s * alpha + c * w2)


def rod_cg_acceleration(model: CrankTrainModel, k: Kinematics) -> tuple[FloatArray, FloatArray]:
    """(x, y) acceleration of the rod's CG [m/s^2]: G = (1 - j) B + j A on the rigid rod, so
    a_G = (1 - j) a_B + j a_A with the crank pin's a_B and the piston pin's a_A = (0, a)."""
    j = model.rod_mass_ratio
    abx, aby = crank_pin_acceleration(model, k)
    return (1.0 - j) * abx, (1.0 - j) * aby + j * k.a_pin_m_per_s2


def _inertia_only(model: CrankTrainModel, k: Kinematics) -> tuple[FloatArray, FloatArray]:
    """(FN0, T0) [N, N m]: side force and crank torque with no gas force."""
    rc, j, mr = model.crank_radius_m, model.rod_mass_ratio, model.rod_mass_kg
    alpha = k.alpha_rad_s2
    tan_phi = k.sin_phi / k.cos_phi  # (the property's asarray would make a scalar an array)
    if model.side_force_model == "lumped":
        fp0 = model.reciprocating_mass_kg * k.a_pin_m_per_s2
        return fp0 * tan_phi, fp0 * k.lever_m - (1.0 - j) * mr * rc * rc * alpha
    # Rigid rod: accelerations of the CG G = (1 - j) B + j A.
    s, c = k.sin_theta, k.cos_theta
    agx, agy = rod_cg_acceleration(model, k)
    py0 = model.piston_mass_kg * k.a_pin_m_per_s2
    ln = model.rod_length_m
    e_cross_ag = k.sin_phi * agy - k.cos_phi * agx
    beta_ddot = -k.phi_ddot_rad_s2
    px0 = (ln * k.sin_phi * py0 + model.rod_inertia_cg_kg_m2 * beta_ddot + mr * j * ln * e_cross_ag) / (ln * k.cos_phi)
    # Force of the crank pin on the rod, Bf = mr aG + P; torque on the crank T = B x (-Bf).
    bfx = mr * agx + px0
    bfy = mr * agy + py0
    bx, by = -rc * s, rc * c
    t0 = -(bx * bfy - by * bfx)
    return px0, t0


@dataclass
class PistonForces:
    """Per-sample forces [N] and torque [N m]."""

    side_force_n: FloatArray  # FN on the piston, + towards the thrust side
    pin_force_n: FloatArray  # Py: axial force of the rod on the piston, + = rod in compression
    gas_force_n: FloatArray  # Fg: (p - p_crankcase) A, + towards the crank (estimated from torque)
    torque_n_m: FloatArray  # crank torque from the rod, + drives the crank
    kin: Kinematics


def forces_from_pressure(
    model: CrankTrainModel,
    theta_rad: ArrayLike,
    omega_rad_s: ArrayLike,
    pressure_pa: ArrayLike,
    alpha_rad_s2: ArrayLike = 0.0,
) -> PistonForces:
    """Forces and crank torque from cylinder pressure [Pa, absolute] and crank motion (plain floats:
    scalars, as `kinematics` gives them)."""
    k = kinematics(model, theta_rad, omega_rad_s, alpha_rad_s2)
    one = type(pressure_pa) is float and not isinstance(k.sin_theta, np.ndarray)
    p: Any = pressure_pa if one else np.asarray(pressure_pa, dtype=float)
    fg = (p - model.crankcase_pressure_pa) * model.piston_area_m2
    fn0, t0 = _inertia_only(model, k)
    fn = fn0 + fg * (k.sin_phi / k.cos_phi)  # tan(phi), as the property gives it, without its asarray
    torque = t0 + fg * k.lever_m
    py = fg + model.piston_mass_kg * k.a_pin_m_per_s2
    if one:
        return PistonForces(fn, py, fg, torque, k)
    return PistonForces(np.asarray(fn), np.asarray(py), np.asarray(fg), np.asarray(torque), k)


def forces_from_torque(
    model: CrankTrainModel,
    theta_rad: ArrayLike,
    omega_rad_s: ArrayLike,
    torque_n_m: ArrayLike,
    alpha_rad_s2: ArrayLike = 0.0,
) -> PistonForces:
    """Forces from the crank torque the rod delivers [N m] (gas + piston and rod inertia).

    Side force exact and regular everywhere; the axial pin force regularised at TDC/BDC. A centred
    pin only (with an offset the dead centres move off TDC/BDC and the gain below is another).
    """
    if model.pin_offset_m != 0.0:
        raise ValueError("forces_from_torque: the torque inversion assumes a centred pin (pin_offset_m = 0)")
    k = kinematics(model, theta_rad, omega_rad_s, alpha_rad_s2)
    one = type(torque_n_m) is float and not isinstance(k.sin_theta, np.ndarray)  # scalars, as `kinematics`
    torque: Any = torque_n_m if one else np.asarray(torque_n_m, dtype=float)
    fn0, t0 = _inertia_only(model, k)
    rc, lam = model.crank_radius_m, model.lam
    gain = lam / (rc * (k.cos_phi + lam * k.cos_theta))  # tan(phi) / D, never singular
    excess = torque - t0  # = Fg D
    fn = fn0 + excess * gain
    delta = rc * math.sin(model.dead_centre_window_rad)
    fg = k.lever_m * excess / (k.lever_m * k.lever_m + delta * delta)
    py = fg + model.piston_mass_kg * k.a_pin_m_per_s2
    if one:
        return PistonForces(fn, py, fg, torque, k)
    return PistonForces(np.asarray(fn), np.asarray(py), np.asarray(fg), np.asarray(torque), k)


def torque_for_side_force(
    model: CrankTrainModel,
    theta_rad: ArrayLike,
    omega_rad_s: ArrayLike,
    side_force_n: ArrayLike,
    alpha_rad_s2: ArrayLike = 0.0,
) -> FloatArray:
    """The crank torque [N m] whose side force (`forces_from_torque`) is `side_force_n` [N]:
    T = T0 + (FN - FN0) / gain, finite everywhere (the gain is never 0)."""
    k = kinematics(model, theta_rad, omega_rad_s, alpha_rad_s2)
    fn0, t0 = _inertia_only(model, k)
    rc, lam = model.crank_radius_m, model.lam
    gain = lam / (rc * (k.cos_phi + lam * k.cos_theta))
    return np.asarray(t0 + (np.asarray(side_force_n, dtype=float) - fn0) / gain)


def torque_from_pressure(
    model: CrankTrainModel,
    theta_rad: ArrayLike,
    omega_rad_s: ArrayLike,
    pressure_pa: ArrayLike,
    alpha_rad_s2: ArrayLike = 0.0,
) -> FloatArray:
    """The crank torque [N m] a cylinder pressure produces (what a bench would measure at the
    crank, less the crankshaft's own inertia and friction)."""
    return forces_from_pressure(model, theta_rad, omega_rad_s, pressure_pa, alpha_rad_s2).torque_n_m


def max_rotary_inertia_correction_n(model: CrankTrainModel, omega_rad_s: float, samples: int = 3601) -> float:
    """max over a revolution of |FN_rigid_rod - FN_lumped| at constant speed, pressure-driven [N]."""
    theta = np.linspace(0.0, 2.0 * math.pi, samples)
    k = kinematics(model, theta, omega_rad_s)
    delta_i = model.rod_inertia_cg_kg_m2 - model.two_mass_inertia_kg_m2
    return float(np.abs(delta_i * (-k.phi_ddot_rad_s2) / (model.rod_length_m * k.cos_phi)).max())
