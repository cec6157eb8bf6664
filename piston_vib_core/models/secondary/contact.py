"""Greenwood-Tripp asperity contact of skirt and liner (docs/secondary.md, section 5).

lambda = h / sigma (raw film h); asperity pressure on the skirt, normal to it:
    p_c = K_GT E* F52(lambda),   K_GT = (16 sqrt(2) / 15) pi (eta beta sigma)^2 sqrt(sigma / beta),
(Hertz contacts of misaligned summit pairs of two identical Gaussian surfaces, pair radius beta/2, with
combined summit height sigma); F52(lambda) = (2 pi)^-1/2 int_lambda^inf (s - lambda)^(5/2) exp(-s^2/2) ds.
- `power_fit`: 4.4086e-5 (4 - lambda)^6.804 for lambda < 4, else 0;
- `exact`: the closed form through the parabolic cylinder function,
  F_n(lambda) = Gamma(n + 1) / sqrt(2 pi) exp(-lambda^2 / 4) D_{-n-1}(lambda) (scipy.special.pbdv),
  cut to 0 at lambda >= 4 like the fit (there p_c < 4e-6 of its lambda = 0 value).
F_c = -integral(p_c cos vt dA), M_c = -integral(p_c zeta cos vt dA), per pad loads, and the stiffness
d(F_c, M_c)/d(e_t, e_b) for the integrator.

The contact footprint can be narrower than a film cell (p_c vanishes within about 4 sigma / |beta| of a
skirt edge), so p_c is integrated with h evaluated analytically at 4 x 4 Gauss-Legendre points per cell
of its own grid (the film grid's arc cells, and at least 32 cells along the skirt). Only the z rows
where the film can be below 4 sigma are evaluated. The integration is one compiled kernel
(`contact_touch` finds the touching points and, for `power_fit`, their pressures; `contact_sums` integrates);
`exact`'s pressures come from scipy between the two.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import gamma, pbdv

from ..._jit import kernel
from .geometry import FilmGrid, SkirtGeometry
from .params import SecondaryParams

FloatArray = NDArray[np.float64]
LAMBDA_CUT = 4.0
POWER_FIT_COEFF = 4.4086e-5
POWER_FIT_EXPONENT = 6.804
GAUSS_POINTS = 4
MIN_AXIAL_CELLS = 32
F52_CODES = {"power_fit": 0, "exact": 1}
# the kernel's result vector: F_c, M_c, stiffness (4), load, load x cos, thrust load, anti load, max p_c
N_CONTACT_OUT = 11


def greenwood_tripp_constant(eta_beta_sigma: float, sigma_over_beta: float) -> float:
    """K_GT = (16 sqrt(2) / 15) pi (eta beta sigma)^2 sqrt(sigma / beta) [-]."""
    return 16.0 * math.sqrt(2.0) / 15.0 * math.pi * eta_beta_sigma**2 * math.sqrt(sigma_over_beta)


def f52_power_fit(lam: ArrayLike) -> FloatArray:
    x = np.maximum(LAMBDA_CUT - np.asarray(lam, dtype=float), 0.0)
    return np.asarray(POWER_FIT_COEFF * x**POWER_FIT_EXPONENT)


def f52_power_fit_derivative(lam: ArrayLike) -> FloatArray:
    x = np.maximum(LAMBDA_CUT - np.asarray(lam, dtype=float), 0.0)
    return np.asarray(-POWER_FIT_EXPONENT * POWER_FIT_COEFF * x ** (POWER_FIT_EXPONENT - 1.0))


def _f_n(order: float, lam: FloatArray) -> FloatArray:
    d, _ = pbdv(-order - 1.0, lam)
    return np.asarray(gamma(order + 1.0) / math.sqrt(2.0 * math.pi) * np.exp(-0.25 * lam * lam) * d)


def f52_exact(lam: ArrayLike) -> FloatArray:
    x = np.asarray(lam, dtype=float)
    inside = x < LAMBDA_CUT
    out = np.zeros_like(x)
    if np.any(inside):
        out[inside] = _f_n(2.5, x[inside])
    return out


def f52_exact_derivative(lam: ArrayLike) -> FloatArray:
    """dF52/dlambda = -(5/2) F32 (differentiating under the integral)."""
    x = np.asarray(lam, dtype=float)
    inside = x < LAMBDA_CUT
    out = np.zeros_like(x)
    if np.any(inside):
        out[inside] = -2.5 * _f_n(1.5, x[inside])
    return out


def f52(lam: ArrayLike, model: str = "power_fit") -> FloatArray:
    return f52_power_fit(lam) if model == "power_fit" else f52_exact(lam)


@dataclass
class ContactResult:
    """Contact at one state (SI): generalized force and moment about the pin, stiffness, loads."""

    force_n: float
    moment_n_m: float
    stiffness: tuple[float, float, float, float]  # dF/de_t, dF/de_b, dM/de_t, dM/de_b [N/m, N m/m]
    load_n: float  # integral p_c dA over both pads
    load_cos_n: float  # integral p_c cos vt dA
    load_thrust_n: float
    load_anti_n: float
    max_pressure_pa: float


class ContactModel:
    """Greenwood-Tripp contact on a Gauss grid of the skirt; `evaluate(e_t, e_b)` -> ContactResult or None."""

    def __init__(self, params: SecondaryParams, grid: FilmGrid):
        geom: SkirtGeometry = grid.geom
        self.geom = geom
        self.sigma = params.surface_roughness_m
        self.k_e = greenwood_tripp_constant(params.asperity_eta_beta_sigma, params.asperity_sigma_over_beta) * (
            params.composite_modulus_pa
        )
        self.model = params.asperity_f52
        self.h_cut = LAMBDA_CUT * self.sigma
        xg, wg = np.polynomial.legendre.leggauss(GAUSS_POINTS)
        # Arc points: the film grid's cells of one block (half pad, or [0, pi]), GAUSS_POINTS each.
        vt_nodes = grid.vt[(grid.block == 0) & (grid.j == 0)]
        a, b = vt_nodes[:-1], vt_nodes[1:]
        phi = (0.5 * (a + b)[:, None] + 0.5 * (b - a)[:, None] * xg[None, :]).ravel()
        wphi = (0.5 * (b - a)[:, None] * wg[None, :]).ravel()
        n_cz = max(MIN_AXIAL_CELLS, grid.nz - 1)
        edges = np.linspace(0.0, geom.length_m, n_cz + 1)
        zc, zh = 0.5 * (edges[1:] + edges[:-1]), 0.5 * np.diff(edges)
        self.z = (zc[:, None] + zh[:, None] * xg[None, :]).ravel()
        wz = (zh[:, None] * wg[None, :]).ravel()
        vts = [phi] if geom.full_circumference else [phi, math.pi + phi]
        self.vt = np.concatenate(vts)  # arc points of all blocks
        self.cos = np.cos(self.vt)
        self.ov = 0.25 * geom.ovality_m * (1.0 - np.cos(2.0 * self.vt))
        # Weights of the whole skirt (x 2 for the mirror half), per (z row, arc point).
        w_arc = np.concatenate([wphi] * len(vts)) * geom.radius_m * 2.0
        self.w = wz[:, None] * w_arc[None, :]
        self.thrust = np.where(self.cos > 0.0, 1.0, np.where(self.cos < 0.0, 0.0, 0.5))[None, :]
        self.base_z = geom.clearance_m + geom.profile.drop_m(self.z)
        self.w_b = self.z / geom.length_m
        self.w_t = 1.0 - self.w_b
        self.zeta = geom.top_from_pin_m - self.z
        self.ov_floor = min(0.0, 0.5 * geom.ovality_m)  # lowest the ovality term gets on the arc
        # what the kernels read, in their argument order; buf: their scratch (5 rows, one column per point)
        self.arrays = (self.base_z, self.w_t, self.w_b, self.zeta, self.cos, self.ov, self.w,
                       np.ascontiguousarray(self.thrust[0]), self.ov_floor)  # fmt: skip
        self._buf = np.empty((5, self.w.size))

    def possible(self, e_t: float, e_b: float) -> bool:
        """Cheap bound: can the film anywhere be below 4 sigma? (c - max|e| + the lowest ovality term)."""
        m = abs(e_t) if abs(e_t) > abs(e_b) else abs(e_b)
        return self.geom.clearance_m - m + self.ov_floor < self.h_cut

    def pressure_pa(self, h_m: FloatArray) -> FloatArray:
        lam = h_m / self.sigma
        return np.asarray(self.k_e * f52(lam, self.model))

    def pressure_slope_pa_per_m(self, h_m: FloatArray) -> FloatArray:
        lam = h_m / self.sigma
        d = f52_power_fit_derivative(lam) if self.model == "power_fit" else f52_exact_derivative(lam)
        return np.asarray(self.k_e * d / self.sigma)

    def evaluate(self, e_t: float, e_b: float) -> ContactResult | None:
        """Contact at skirt-end eccentricities (e_t, e_b) [m]; None when the film is >= 4 sigma everywhere."""
        out = np.empty(N_CONTACT_OUT)
        found = self.evaluate_into(e_t, e_b, out)
        if not found:
            return None
        k = (float(out[2]), float(out[3]), float(out[4]), float(out[5]))
        return ContactResult(float(out[0]), float(out[1]), k, *(float(x) for x in out[6:]))

    def evaluate_into(self, e_t: float, e_b: float, out: FloatArray) -> bool:
        """`evaluate` into the kernel's result vector (N_CONTACT_OUT); False when there is no contact."""
        a = self.arrays
        n = contact_touch(e_t, e_b, *a, self.h_cut, self.k_e, self.sigma, F52_CODES[self.model], self._buf)
        if n == 0:
            return False
        if self.model != "power_fit":
            h = self._buf[2, :n]
            self._buf[3, :n] = self.pressure_pa(h)
            self._buf[4, :n] = self.pressure_slope_pa_per_m(h)
        contact_sums(n, *a, self._buf, out)
        return True


@kernel
def f52_power_fit_scalar(lam: float) -> tuple[float, float]:
    """(F52, dF52/dlambda) of the power fit at one lambda (`f52_power_fit` and its derivative)."""
    x = LAMBDA_CUT - lam
    if x <= 0.0:
        return 0.0, 0.0
    return POWER_FIT_COEFF * x**POWER_FIT_EXPONENT, -POWER_FIT_EXPONENT * POWER_FIT_COEFF * x ** (
        POWER_FIT_EXPONENT - 1.0
    )


@kernel
def contact_touch(
    e_t: float,
    e_b: float,
    base_z: FloatArray,
    w_t: FloatArray,
    w_b: FloatArray,
    zeta: FloatArray,
    cos: FloatArray,
    ov: FloatArray,
    w: FloatArray,
    thrust: FloatArray,
    ov_floor: float,
    h_cut: float,
    k_e: float,
    sigma: float,
    model: int,
    buf: FloatArray,
) -> int:
    """The points where the film is below 4 sigma: buf rows (z row, arc point, h, p_c, dp_c/dh) of the
    first n columns; p_c and its slope filled for the power fit (model 0), left to the caller otherwise."""
    n = 0
    for i in range(base_z.size):
        e = e_t * w_t[i] + e_b * w_b[i]
        if base_z[i] - abs(e) + ov_floor >= h_cut:
            continue
        for j in range(cos.size):
            h = base_z[i] - e * cos[j] + ov[j]
            if h < h_cut:
                buf[0, n] = i
                buf[1, n] = j
                buf[2, n] = h
                if model == 0:
                    f, d = f52_power_fit_scalar(h / sigma)
                    buf[3, n] = k_e * f
                    buf[4, n] = k_e * d / sigma
                n += 1
    return n


@kernel
def contact_sums(
    n: int,
    base_z: FloatArray,
    w_t: FloatArray,
    w_b: FloatArray,
    zeta: FloatArray,
    cos: FloatArray,
    ov: FloatArray,
    w: FloatArray,
    thrust: FloatArray,
    ov_floor: float,
    buf: FloatArray,
    out: FloatArray,
) -> None:
    """F_c, M_c, the stiffness d(F_c, M_c)/d(e_t, e_b), the loads and max p_c of the n touching points."""
    for q in range(N_CONTACT_OUT):
        out[q] = 0.0
    for q in range(n):
        i, j = int(buf[0, q]), int(buf[1, q])
        pc, slope = buf[3, q], buf[4, q]
        wq, cq = w[i, j], cos[j]
        wc = wq * cq
        out[0] -= wc * pc
        out[1] -= wc * pc * zeta[i]
        # dh/de_t = -w_t cos, so dF/de_t = sum w slope w_t cos^2 (slope < 0: a restoring stiffness).
        s2 = wq * slope * cq * cq
        out[2] += s2 * w_t[i]
        out[3] += s2 * w_b[i]
        out[4] += s2 * w_t[i] * zeta[i]
        out[5] += s2 * w_b[i] * zeta[i]
        wp = wq * pc
        out[6] += wp
        out[7] += wp * cq
        out[8] += wp * thrust[j]
        if pc > out[10]:
            out[10] = pc
    out[9] = out[6] - out[8]
