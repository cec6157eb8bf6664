"""The source's linear 2-DOF piston model (`seed`), eqs (1)-(32), typos fixed (README.md).

- Rod angle, eq 23: L sin(phi) = rc sin(theta). (Eq 24 prints the ratio upside down.)
- Stiffness, eq 4-6: k = R F / y^2 with R = rc, F = F0, y = a reference displacement;
  ky = k cos(alpha), kx = k sin(alpha). Not a physical restoring force: the source's choice.
- Damping, eq 21: Cx = 3 (pi r - d) pi^2 r^2 l mu / d^3; eq 22: Cy = pi r l mu / d.
- Forces from crank torque, eq 25-31: R = (T / rc) sin(theta), Fx = R sin(phi),
  Fy = -Fg + R cos(phi), Fg = p * pi r^2 (0 without cylinder pressure). As published; they are
  wrong away from theta = 90 deg (the `squeeze` model has the exact ones).
- Step excitation (s. 6, 10): R = F0 for the first half of each period tau, 0 for the second;
  theta = 2 pi t / tau. `step_forces` gives it exactly, as piecewise-harmonic forces: on the
  first half Fx = F0 lambda sin(theta) (sin phi = lambda sin theta) and Fy = F0 cos(phi) =
  F0 sum_k c_k cos(2 k theta) (`cos_phi_series`, summed to rounding); both are 0 on the second
  half, and Fy jumps at both edges.
- Eq 32: M x'' + Cx x' + kx x = Fx and mp y'' + Cy y' + ky y = Fy, uncoupled.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from piston_vib_core.linear.harmonic_response import HarmonicPiece, PiecewiseHarmonicForce
from piston_vib_core.linear.linear_sdof import SecondOrderSystem, StreamingSolver

from ..core_types import StepResult, StreamInput, StreamOutput
from ..docstrings import stream_process_doc
from ..params import PistonParams

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class SeedCoefficients:
    """Derived coefficients of eq 32 for one parameter set."""

    viscosity_pa_s: float
    stiffness_n_per_m: float
    kx_n_per_m: float
    ky_n_per_m: float
    cx_n_s_per_m: float
    cy_n_s_per_m: float
    mass_x_kg: float
    mass_y_kg: float

    @property
    def system_x(self) -> SecondOrderSystem:
        return SecondOrderSystem(self.mass_x_kg, self.cx_n_s_per_m, self.kx_n_per_m)

    @property
    def system_y(self) -> SecondOrderSystem:
        return SecondOrderSystem(self.mass_y_kg, self.cy_n_s_per_m, self.ky_n_per_m)

    def summary(self) -> dict[str, float]:
        sx, sy = self.system_x, self.system_y
        return {
            "viscosity_pa_s": self.viscosity_pa_s,
            "stiffness_n_per_m": self.stiffness_n_per_m,
            "kx_n_per_m": self.kx_n_per_m,
            "ky_n_per_m": self.ky_n_per_m,
            "cx_n_s_per_m": self.cx_n_s_per_m,
            "cy_n_s_per_m": self.cy_n_s_per_m,
            "natural_frequency_x_rad_s": sx.natural_frequency_rad_s,
            "natural_frequency_y_rad_s": sy.natural_frequency_rad_s,
            "damping_ratio_x": sx.damping_ratio,
            "damping_ratio_y": sy.damping_ratio,
        }


def damping_lateral_n_s_per_m(
    radius_m: float, skirt_length_m: float, clearance_m: float, viscosity_pa_s: float
) -> float:
    """Eq 21: Cx = 3 (pi r - d) pi^2 r^2 l mu / d^3 [N s/m]."""
    r, d = radius_m, clearance_m
    return 3.0 * (math.pi * r - d) * math.pi**2 * r**2 * skirt_length_m * viscosity_pa_s / d**3


def damping_axial_n_s_per_m(radius_m: float, skirt_length_m: float, clearance_m: float, viscosity_pa_s: float) -> float:
    """Eq 22 with eq 18's area A = pi r l: Cy = A mu / d [N s/m] (Couette shear)."""
    return math.pi * radius_m * skirt_length_m * viscosity_pa_s / clearance_m


def seed_coefficients(params: PistonParams) -> SeedCoefficients:
    """Stiffness (eq 4-6, or the overrides), damping (eq 21-22) and masses of eq 32."""
    mu = params.viscosity
    k = params.crank_radius_m * params.step_force_n / params.stiffness_ref_displacement_m**2
    k = abs(k)  # a negative step amplitude does not make a negative spring
    kx = params.stiffness_x_n_per_m
    ky = params.stiffness_y_n_per_m
    return SeedCoefficients(
        viscosity_pa_s=mu,
        stiffness_n_per_m=k,
        kx_n_per_m=k * math.sin(params.stiffness_angle_rad) if kx is None else kx,
        ky_n_per_m=k * math.cos(params.stiffness_angle_rad) if ky is None else ky,
        cx_n_s_per_m=damping_lateral_n_s_per_m(params.piston_radius_m, params.skirt_length_m, params.clearance_m, mu),
        cy_n_s_per_m=damping_axial_n_s_per_m(params.piston_radius_m, params.skirt_length_m, params.clearance_m, mu),
        mass_x_kg=params.mass_lateral_kg,
        mass_y_kg=params.mass_reciprocating_kg,
    )


def rod_angle_rad(theta_rad: ArrayLike, crank_radius_m: float, rod_length_m: float) -> FloatArray:
    """Eq 23: phi = asin((rc / L) sin theta) [rad]."""
    return np.arcsin((crank_radius_m / rod_length_m) * np.sin(np.asarray(theta_rad, dtype=float)))


def seed_forces(
    theta_rad: ArrayLike,
    torque_n_m: ArrayLike,
    params: PistonParams,
    pressure_pa: ArrayLike | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Eq 25-31: (Fx, Fy) [N] on the piston from crank angle [rad], torque [N m], pressure [Pa]."""
    theta = np.asarray(theta_rad, dtype=float)
    phi = rod_angle_rad(theta, params.crank_radius_m, params.rod_length_m)
    reaction = np.asarray(torque_n_m, dtype=float) / params.crank_radius_m * np.sin(theta)
    fx = reaction * np.sin(phi)
    fy = reaction * np.cos(phi)
    if pressure_pa is not None:
        fy = fy - np.asarray(pressure_pa, dtype=float) * params.piston_area_m2
    return fx, fy


def step_reaction_n(t_s: ArrayLike, params: PistonParams) -> FloatArray:
    """The source's step: F0 in the first half of each period, 0 in the second [N]."""
    phase = np.mod(np.asarray(t_s, dtype=float), params.step_period_s) / params.step_period_s
    return np.where(phase < 0.5, params.step_force_n, 0.0)


def step_excitation(t_s: ArrayLike, params: PistonParams) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(theta [rad], Fx [N], Fy [N]) of the step excitation at times `t_s`."""
    t = np.asarray(t_s, dtype=float)
    theta = 2.0 * math.pi * t / params.step_period_s
    phi = rod_angle_rad(theta, params.crank_radius_m, params.rod_length_m)
    reaction = step_reaction_n(t, params)
    return theta, reaction * np.sin(phi), reaction * np.cos(phi)


def cos_phi_series(lam: float) -> FloatArray:
    """c_k with cos(phi) = sqrt(1 - lam^2 sin^2 theta) = sum_k c_k cos(2 k theta), to rounding.

    The function is analytic and even; its singularities at sin(theta) = 1/lam lie
    acosh(1/lam) off the real axis, so c_k falls like q^k, q = (lam / (1 + sqrt(1 - lam^2)))^2
    (0.007 for the source's lam = 1/6). We keep the K terms down to 1e-18 c_0 and take them
    from an FFT of one revolution with at least 8 K points (aliasing below rounding).
    """
    if not 0.0 <= lam < 1.0:
        raise ValueError(f"lam={lam!r}: must be in [0, 1)")
    if lam == 0.0:
        return np.array([1.0])
    q = (lam / (1.0 + math.sqrt(1.0 - lam * lam))) ** 2
    terms = min(1 << 17, max(2, math.ceil(math.log(1e-18) / math.log(q)) + 1))
    n = max(64, 1 << math.ceil(math.log2(8 * terms)))
    theta = 2.0 * math.pi * np.arange(n) / n
    spec = np.fft.rfft(np.sqrt(1.0 - (lam * np.sin(theta)) ** 2)).real / n
    coeff = 2.0 * spec[0 : 2 * terms : 2]  # even harmonics 2k, k = 0 .. K - 1
    coeff[0] = spec[0]
    return np.asarray(coeff)


def step_forces(params: PistonParams) -> tuple[PiecewiseHarmonicForce, PiecewiseHarmonicForce]:
    """(Fx, Fy) of the step excitation as exact piecewise-harmonic forces over one period [N]."""
    tau, f0 = params.step_period_s, params.step_force_n
    lam = params.crank_radius_m / params.rod_length_m
    w = 2.0 * math.pi / tau
    half = 0.5 * tau
    off = HarmonicPiece(half, tau, (0.0,))
    fx_on = HarmonicPiece(0.0, half, (0.0, 0.0), (0.0, f0 * lam))
    c = cos_phi_series(lam)
    cos_terms = np.zeros(2 * c.size - 1)
    cos_terms[0::2] = f0 * c  # cos(2 k w t): harmonic 2k of w
    fy_on = HarmonicPiece(0.0, half, tuple(float(v) for v in cos_terms))
    return PiecewiseHarmonicForce(tau, w, (fx_on, off)), PiecewiseHarmonicForce(tau, w, (fy_on, off))


def equivalent_torque_n_m(theta_rad: ArrayLike, reaction_n: ArrayLike, crank_radius_m: float) -> FloatArray:
    """Inverse of eq 25: the torque T giving reaction R at theta (NaN where sin theta = 0)."""
    s = np.sin(np.asarray(theta_rad, dtype=float))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.asarray(reaction_n, dtype=float) * crank_radius_m / s


def step_samples(params: PistonParams, samples_per_period: int, periods: int = 1) -> dict[str, FloatArray]:
    """The step excitation on a uniform grid, plus zero-length steps at its jumps.

    Returns t_s, theta_rad, fx_n, fy_n (with the extra points) and `grid`, the indices of the
    uniform grid points in those arrays.
    """
    if samples_per_period < 4 or samples_per_period % 2:
        raise ValueError("samples_per_period must be an even number >= 4")
    tau = params.step_period_s
    n = samples_per_period * periods
    t_grid = np.arange(n) * (tau / samples_per_period)
    # Before each switch at k tau/2 (k >= 1) insert the left limit at the same time.
    switch = np.arange(samples_per_period // 2, n, samples_per_period // 2)
    t = np.insert(t_grid, switch, t_grid[switch])
    is_left = np.zeros(t.size, dtype=bool)
    is_left[switch + np.arange(switch.size)] = True
    theta, fx, fy = step_excitation(t, params)
    # Left limits: the force of the half period that is ending.
    phase_half = np.floor(np.round(t[is_left] / (tau / 2))).astype(int)  # index of the switch
    on_before = (phase_half - 1) % 2 == 0
    phi = np.arcsin((params.crank_radius_m / params.rod_length_m) * np.sin(theta[is_left]))
    r = np.where(on_before, params.step_force_n, 0.0)
    fx[is_left] = r * np.sin(phi)
    fy[is_left] = r * np.cos(phi)
    return {"t_s": t, "theta_rad": theta, "fx_n": fx, "fy_n": fy, "grid": np.flatnonzero(~is_left)}


class SeedStream:
    """Streaming `seed` model: eq 25-31 forces from torque (and pressure), exact eq 32 response.

    `hold` says how the force is taken between samples: "foh" (linear, the default for
    sampled measurements) or "zoh" (held).
    """

    model = "seed"

    def __init__(self, params: PistonParams, hold: str = "foh"):
        self.params = params
        self.hold = hold
        self.coefficients: SeedCoefficients = seed_coefficients(params)
        self._sx = StreamingSolver(self.coefficients.system_x, hold)
        self._sy = StreamingSolver(self.coefficients.system_y, hold)

    @property
    def last_time_s(self) -> float | None:
        return self._sx.t_last

    def reset(self) -> None:
        self._sx.reset()
        self._sy.reset()

    def process(
        self,
        t_s: ArrayLike,
        theta_rad: ArrayLike,
        torque_n_m: ArrayLike,
        omega_rad_s: ArrayLike | None = None,
        pressure_pa: ArrayLike | None = None,
    ) -> StreamOutput:
        inp = StreamInput.from_arrays(t_s, theta_rad, torque_n_m, omega_rad_s, pressure_pa)
        t = inp.t_s
        # Times going backwards: the x solver raises before any state changes, so y is untouched.
        fx, fy = seed_forces(inp.theta_rad, inp.torque_n_m, self.params, inp.pressure_pa)
        x, vx = self._sx.process(t, fx)
        y, vy = self._sy.process(t, fy)
        return StreamOutput(t, fx, fy, x, y, vx, vy)

    process.__doc__ = stream_process_doc(
        "The seed model's response: eq 25-31 forces from the torque (and pressure), eq 32 solved exactly.",
        "none (`omega_rad_s` is not used: the seed's forces do not depend on the speed).",
    )

    def step(
        self,
        t_s: float,
        theta_rad: float,
        torque_n_m: float,
        omega_rad_s: float | None = None,
        pressure_pa: float | None = None,
    ) -> StepResult:
        """One sample in plain floats (eq 25-31 with math, then each DOF's scalar step)."""
        values = (t_s, theta_rad, torque_n_m) if pressure_pa is None else (t_s, theta_rad, torque_n_m, pressure_pa)
        if not all(math.isfinite(v) for v in values):
            raise ValueError("sample holds NaN or Inf")
        p = self.params
        sin_theta = math.sin(theta_rad)
        phi = math.asin(p.crank_radius_m / p.rod_length_m * sin_theta)
        reaction = torque_n_m / p.crank_radius_m * sin_theta
        fx = reaction * math.sin(phi)
        fy = reaction * math.cos(phi)
        if pressure_pa is not None:
            fy -= pressure_pa * p.piston_area_m2
        x, vx = self._sx.step(t_s, fx)
        y, vy = self._sy.step(t_s, fy)
        return fx, fy, x, y, vx, vy
