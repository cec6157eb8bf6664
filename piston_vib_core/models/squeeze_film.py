"""Squeeze-film damping of the piston skirt in the liner (docs/models.md).

The skirt is a cylinder of radius R and length l in a bore of radial clearance c, moving
laterally (no tilt) with speed x'. Reynolds' equation for the film h = c (1 - e cos psi),
e = x / c, with p = 0 at both skirt ends, gives a force -C(e) x'.

Centred (e = 0), full film, exact for any length:
    C0 = 12 pi mu R^3 / c^3 [l - 2R tanh(l / 2R)]
with the long-bearing limit 12 pi mu R^3 l / c^3 (l/R -> inf) and the short-bearing limit
pi mu R l^3 / c^3 (l/R -> 0). For the source's skirt (l/R = 1.05) C0 is 0.90 of the short
limit and 0.084 of the long one.

Off centre C(e) = C0 f(e). The closed forms are the short-bearing (1 + 2e^2)/(1 - e^2)^(5/2)
and the long-bearing (1 - e^2)^(-3/2). Neither fits a piston skirt near the wall: the squeezed
zone narrows like R sqrt(1 - e) as the skirt nears the liner, so even a short skirt behaves
as a long bearing there. At l/R = 1.05 the short-bearing factor is 0.96x the exact one at
e = 0.3 but 2.4x at e = 0.9 and 3.9x at e = 0.95. So the default factor (`finite`) is the
exact one: Reynolds' equation solved numerically (finite volumes on a quarter of the film,
grid clustered where the film is thin, Richardson-extrapolated; 1e-4 relative) once per l/R,
tabulated against s = -ln(1 - |e|), in which ln f is smooth and asymptotically linear, and
cached. `short` selects the closed form instead.

Half (cavitated, pi) film: the oil cannot hold tension, so negative pressures are cut to zero
(Guembel condition). At e = 0 that gives C0 / 2. Off centre it depends on the direction: moving
towards the near wall the squeezed side is the thin one (more than half of the full-film value,
and nearly all of it close to the wall); moving away the positive pressure sits in the thick
film (far less than half). So the half-film factor is a function of e and of sign(x x').

Near the wall the film is bounded below by `film_min_thickness_m` (surface roughness: below it
the hydrodynamic film breaks down into mixed lubrication), so f(e) is held at its value for
|e| >= e_cap = 1 - h_min / c; that keeps C finite when the skirt touches the liner, where the
penalty contact of the `squeeze` model takes over.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import CubicSpline
from scipy.sparse import csc_matrix
from scipy.sparse.linalg import spsolve

from ..core_types import ECCENTRICITY_MODELS, FILM_MODELS

FloatArray = NDArray[np.float64]
# Tables reach e = 1 - 1e-3 at most: a film thinner than c / 1000 is held there.
S_MAX = math.log(1e3)
_CURVE_NODES = 33  # Reynolds solves per l/R for the `finite` factor (s = S_MAX u^1.5, u uniform)
_TABLE_CELLS = 2048  # cells of the fine table the streaming loop interpolates


def c0_n_s_per_m(radius_m: float, length_m: float, clearance_m: float, viscosity_pa_s: float) -> float:
    """Centred full-film damping 12 pi mu R^3 / c^3 [l - 2R tanh(l / 2R)] [N s/m]."""
    r, ln = radius_m, length_m
    z = ln / (2.0 * r)
    # l - 2R tanh(l/2R) cancels for short skirts: there use its series l^3/(12 R^2) (1 - z^2 2/5).
    bracket = ln**3 / (12.0 * r * r) * (1.0 - 0.4 * z * z) if z < 1e-3 else ln - 2.0 * r * math.tanh(z)
    return 12.0 * math.pi * viscosity_pa_s * r**3 / clearance_m**3 * bracket


def c0_long_bearing_n_s_per_m(radius_m: float, length_m: float, clearance_m: float, viscosity_pa_s: float) -> float:
    """Long-bearing limit 12 pi mu R^3 l / c^3 [N s/m]."""
    return 12.0 * math.pi * viscosity_pa_s * radius_m**3 * length_m / clearance_m**3


def c0_short_bearing_n_s_per_m(radius_m: float, length_m: float, clearance_m: float, viscosity_pa_s: float) -> float:
    """Short-bearing limit pi mu R l^3 / c^3 [N s/m]."""
    return math.pi * viscosity_pa_s * radius_m * length_m**3 / clearance_m**3


def short_bearing_factor(e: ArrayLike) -> FloatArray:
    """Full film, short bearing: (1 + 2 e^2) / (1 - e^2)^(5/2) (|e| < 1)."""
    e2 = np.asarray(e, dtype=float) ** 2
    return np.asarray((1.0 + 2.0 * e2) / (1.0 - e2) ** 2.5)


def long_bearing_factor(e: ArrayLike) -> FloatArray:
    """Full film, long bearing: (1 - e^2)^(-3/2) (|e| < 1)."""
    return np.asarray((1.0 - np.asarray(e, dtype=float) ** 2) ** -1.5)


def short_bearing_half_factor(e: float, approaching: bool) -> float:
    """Half film, short bearing: (1/pi) int cos^2 psi / (1 - e cos psi)^3 over the squeezed half.

    In a short bearing the pressure's sign is that of the squeeze rate -x' cos psi, so the
    squeezed half is |psi| < pi/2 (approaching the near wall) or the other half (receding).
    Gauss-Legendre quadrature on a grid clustered at psi = 0, exact to ~1e-12.
    """
    k = math.sqrt((1.0 - abs(e)) / (1.0 + abs(e)))
    nodes, weights = np.polynomial.legendre.leggauss(200)
    # psi = 2 atan(k tan w), w in (0, atan(1/k)), covers (0, pi/2) with nodes where the film is thin.
    w_max = math.atan(1.0 / k)
    wq = 0.5 * w_max * (nodes + 1.0)
    tq = np.tan(wq)
    psi = 2.0 * np.arctan(k * tq)
    dpsi_du = 0.5 * w_max * 2.0 * k * (1.0 + tq * tq) / (1.0 + (k * tq) ** 2)
    w = weights * dpsi_du
    if approaching:  # the near-wall half, |psi| < pi/2 around the thin film (e's sign only names the wall)
        cos = np.cos(psi)
    else:  # the far half: psi in (pi/2, 3pi/2), cos psi -> -cos psi'
        psi_far = 0.5 * math.pi + (0.5 * math.pi - psi)  # mirror so the nodes still cluster usefully
        cos = np.cos(psi_far)
    integrand = cos**2 / (1.0 - abs(e) * cos) ** 3
    return float(2.0 * np.sum(integrand * w) / math.pi)


def _fv_faces(n: int, mapping: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Face and centre coordinates of n finite volumes from face positions `mapping` (n + 1)."""
    return mapping, 0.5 * (mapping[1:] + mapping[:-1])


def reynolds_factors(l_over_r: float, e: float, n_psi: int = 96, n_z: int = 24) -> tuple[float, float, float]:
    """(full, half approaching, half receding) damping of the finite skirt relative to C0.

    Dimensionless Reynolds' equation d/dpsi(H^3 dP/dpsi) + d/dzeta(H^3 dP/dzeta) = -cos psi,
    H = 1 - e cos psi, zeta = z / R, P = 0 at zeta = +-l/2R, for a unit squeeze speed towards
    psi = 0. Finite volumes on psi in [0, pi], zeta in [0, l/2R] (the film is symmetric in both),
    faces clustered where H is small (psi = 2 atan(k tan(pi s/2)), k^2 = (1 - e)/(1 + e)) and
    towards the skirt ends (zeta = zmax sin(pi s / 2)). Second order; one grid of (n_psi, n_z).
    Half films: the positive part of the pressure of either direction (Guembel).
    """
    if not (0.0 <= e < 1.0):
        raise ValueError(f"eccentricity {e!r}: must lie in [0, 1)")
    k = math.sqrt((1.0 - e) / (1.0 + e))
    s = np.arange(n_psi + 1) / n_psi
    psi_f = np.empty(n_psi + 1)
    psi_f[:-1] = 2.0 * np.arctan(k * np.tan(0.5 * math.pi * s[:-1]))
    psi_f[-1] = math.pi
    # 30 % of the faces' spacing uniform, so the thick side (where a receding half film carries its
    # pressure) stays resolved too.
    psi_f, psi_c = _fv_faces(n_psi, 0.7 * psi_f + 0.3 * math.pi * s)
    zmax = 0.5 * l_over_r
    z_f, z_c = _fv_faces(n_z, zmax * np.sin(0.5 * math.pi * np.arange(n_z + 1) / n_z))
    dpsi, dz = np.diff(psi_f), np.diff(z_f)
    h3_f = (1.0 - e * np.cos(psi_f)) ** 3
    h3_c = (1.0 - e * np.cos(psi_c)) ** 3
    # Conductances between neighbouring cells (per unit of the other coordinate's width).
    g_psi = h3_f[1:-1] / np.diff(psi_c)  # faces 1..n_psi-1
    i2, j2 = np.meshgrid(np.arange(n_psi), np.arange(n_z), indexing="ij")
    i, j = i2.ravel(), j2.ravel()
    cell = i * n_z + j
    rows, cols, vals = [], [], []
    diag = np.zeros(cell.size)
    east = i < n_psi - 1
    ce = g_psi[i[east]] * dz[j[east]]
    rows += [cell[east], cell[east] + n_z]
    cols += [cell[east] + n_z, cell[east]]
    vals += [ce, ce]
    np.add.at(diag, cell[east], -ce)
    np.add.at(diag, cell[east] + n_z, -ce)
    north = j < n_z - 1
    g_z = h3_c[i[north]] / (z_c[j[north] + 1] - z_c[j[north]]) * dpsi[i[north]]
    rows += [cell[north], cell[north] + 1]
    cols += [cell[north] + 1, cell[north]]
    vals += [g_z, g_z]
    np.add.at(diag, cell[north], -g_z)
    np.add.at(diag, cell[north] + 1, -g_z)
    end = j == n_z - 1  # P = 0 on the skirt end, half a cell away
    diag[end] -= h3_c[i[end]] / (z_f[-1] - z_c[-1]) * dpsi[i[end]]
    rows.append(cell)
    cols.append(cell)
    vals.append(diag)
    n = n_psi * n_z
    a = csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
    area = dpsi[i] * dz[j]
    p = spsolve(a, -np.cos(psi_c[i]) * area)
    weight = 4.0 * np.cos(psi_c[i]) * area  # four quarters; C = int P cos psi dA
    c0 = math.pi * (l_over_r - 2.0 * math.tanh(0.5 * l_over_r)) if l_over_r > 2e-3 else math.pi * l_over_r**3 / 12
    full = float(np.dot(p, weight))
    approach = float(np.dot(np.maximum(p, 0.0), weight))
    recede = float(np.dot(np.minimum(p, 0.0), weight))
    return full / c0, approach / c0, recede / c0


def _reynolds_factors_extrapolated(l_over_r: float, e: float) -> tuple[float, float, float]:
    """Richardson extrapolation of two grids (error ~ h^2): about 1e-4 relative."""
    coarse = reynolds_factors(l_over_r, e, 48, 12)
    fine = reynolds_factors(l_over_r, e, 96, 24)
    return (
        (4.0 * fine[0] - coarse[0]) / 3.0,
        (4.0 * fine[1] - coarse[1]) / 3.0,
        (4.0 * fine[2] - coarse[2]) / 3.0,
    )


@dataclass(frozen=True)
class FactorCurve:
    """ln f against s = -ln(1 - |e|) at nodes `s` for full, half-approaching, half-receding films."""

    s: FloatArray
    ln_full: FloatArray
    ln_approach: FloatArray
    ln_recede: FloatArray

    def factor(self, e: ArrayLike, film: str = "full", approaching: ArrayLike = True) -> FloatArray:
        """f(e) by cubic interpolation of the nodes (|e| <= 1 - 1e-3; beyond, held)."""
        ae = np.minimum(np.abs(np.asarray(e, dtype=float)), 1.0 - math.exp(-S_MAX))
        s = -np.log1p(-ae)
        if film == "full":
            return np.asarray(np.exp(CubicSpline(self.s, self.ln_full)(s)))
        app = np.exp(CubicSpline(self.s, self.ln_approach)(s))
        rec = np.exp(CubicSpline(self.s, self.ln_recede)(s))
        return np.asarray(np.where(np.asarray(approaching, dtype=bool), app, rec))


@functools.lru_cache(maxsize=16)
def _finite_curve(l_over_r_key: float) -> FactorCurve:
    s = S_MAX * np.linspace(0.0, 1.0, _CURVE_NODES) ** 1.5  # denser where ln f bends (small e)
    e = -np.expm1(-s)
    vals = np.array([_reynolds_factors_extrapolated(l_over_r_key, float(ei)) for ei in e])
    # Normalise by the grid's own centred value, so f(0) = 1 and half(0) = 1/2 to rounding.
    vals /= vals[0, 0]
    return FactorCurve(s, np.log(vals[:, 0]), np.log(vals[:, 1]), np.log(vals[:, 2]))


def finite_factor_curve(l_over_r: float) -> FactorCurve:
    """The exact finite-length factor curve of a skirt with l/R (computed once, ~0.3 s, cached)."""
    if not (math.isfinite(l_over_r) and 1e-3 <= l_over_r <= 1e3):
        raise ValueError(f"l/R = {l_over_r!r}: the film tables cover 1e-3 .. 1e3")
    return _finite_curve(float(f"{l_over_r:.12g}"))


@functools.lru_cache(maxsize=4)
def _short_curve() -> FactorCurve:
    s = np.linspace(0.0, S_MAX, 4 * _CURVE_NODES)
    e = -np.expm1(-s)
    full = short_bearing_factor(e)
    app = np.array([short_bearing_half_factor(float(v), True) for v in e])
    rec = np.array([short_bearing_half_factor(float(v), False) for v in e])
    return FactorCurve(s, np.log(full), np.log(app), np.log(rec))


class FilmDamping:
    """C(e, direction) = C0 f(e) of one skirt, with the tables the streaming loop reads.

    `table_approach` / `table_recede` hold f at s_k = k ds, k = 0..N, ds = s_cap / N, with
    s_cap = -ln(1 - e_cap); the loop interpolates linearly in s (ln f changes < 1 % a cell).
    For the full film both tables are the same list.
    """

    def __init__(
        self,
        radius_m: float,
        length_m: float,
        clearance_m: float,
        viscosity_pa_s: float,
        film_model: str = "full",
        eccentricity_model: str = "finite",
        min_thickness_m: float = 1e-6,
    ):
        if film_model not in FILM_MODELS:
            raise ValueError(f"film_model={film_model!r}: must be one of {', '.join(FILM_MODELS)}")
        if eccentricity_model not in ECCENTRICITY_MODELS:
            raise ValueError(f"eccentricity_model={eccentricity_model!r}: one of {', '.join(ECCENTRICITY_MODELS)}")
        if not 0 < min_thickness_m < clearance_m:
            raise ValueError(f"min_thickness_m={min_thickness_m!r}: must lie in (0, clearance {clearance_m!r})")
        self.clearance_m = clearance_m
        self.film_model = film_model
        self.eccentricity_model = eccentricity_model
        self.c0_n_s_per_m = c0_n_s_per_m(radius_m, length_m, clearance_m, viscosity_pa_s)
        self.curve = finite_factor_curve(length_m / radius_m) if eccentricity_model == "finite" else _short_curve()
        self.s_cap = min(-math.log(min_thickness_m / clearance_m), S_MAX)
        self.e_cap = -math.expm1(-self.s_cap)
        s = np.linspace(0.0, self.s_cap, _TABLE_CELLS + 1)
        self.ds = self.s_cap / _TABLE_CELLS
        if film_model == "full":
            full = np.exp(CubicSpline(self.curve.s, self.curve.ln_full)(s))
            full[0] = 1.0
            self.table_approach = self.table_recede = [float(v) for v in full]
        else:
            app = np.exp(CubicSpline(self.curve.s, self.curve.ln_approach)(s))
            rec = np.exp(CubicSpline(self.curve.s, self.curve.ln_recede)(s))
            app[0] = rec[0] = 0.5
            self.table_approach = [float(v) for v in app]
            self.table_recede = [float(v) for v in rec]
        # numpy copies for the vectorised evaluation (np.interp would convert the lists on every call)
        self._grid = np.arange(_TABLE_CELLS + 1) * self.ds
        self._approach = np.array(self.table_approach)
        self._recede = np.array(self.table_recede)

    def __deepcopy__(self, memo: dict[int, object]) -> FilmDamping:
        """Nothing here changes after construction, so a copy (a stream's snapshot, replay/pipeline.py)
        shares it: copying the two 2049-entry tables took 3 ms of a 3.5 ms snapshot."""
        return self

    def factor(self, e: ArrayLike, v: ArrayLike | None = None) -> FloatArray:
        """f at eccentricity e (held beyond e_cap), for the direction of velocity v (half film).

        The same piecewise-linear table the streaming loop uses, vectorised.
        """
        ae = np.minimum(np.abs(np.asarray(e, dtype=float)), self.e_cap)
        s = -np.log1p(-ae)
        app = np.interp(s, self._grid, self._approach)
        if self.film_model == "full":
            return np.asarray(app)
        rec = np.interp(s, self._grid, self._recede)
        ea = np.asarray(e, dtype=float)
        ev = ea * (np.zeros_like(ea) if v is None else np.asarray(v, dtype=float))
        return np.asarray(np.where(ev >= 0.0, app, rec))

    def damping_n_s_per_m(self, e: ArrayLike, v: ArrayLike | None = None) -> FloatArray:
        """C(e) = C0 f(e) [N s/m]."""
        return self.c0_n_s_per_m * self.factor(e, v)
