"""Skirt friction (docs/secondary.md, section 4.3).

Shear of the film on the skirt in +z: tau_z = q_c mu U / h_f - (h_f / 2) dp/dz (Couette + Poiseuille), q_c the
share of the gap filled with oil (`cavitated_shear`): 1 everywhere (full), or in cavitated nodes the film
fraction: jfo's own state, and for reynolds and gumbel the fraction the flow leaving the rupture fills, q_c =
min(1, h_r / h) with h_r the film at the last full node upstream (at a Swift-Stieber rupture p = dp/dn = 0, so
the flux leaving it is Couette only, U h_r / 2, and carried on as striations; gumbel has no such boundary: the
same estimate is an approximation there). `model` (the default) is jfo's film fraction and full film for the
others. Boundary shear of the asperities in +y: tau_b = -mu_b p_c tanh(U / U_r). Axial stress on the skirt in
+y: tau_y = -tau_z + tau_b. Friction force F_f = integral(tau_y dA) [N] (+ y) and its moment about the pin M_f
= -integral(tau_y (R cos vt - d_p) dA) = -R C_f + d_p F_f [N m], with C_f = integral(tau_y cos vt dA).
Friction power P_f = -F_f U [W] (> 0 dissipating).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..._jit import kernel
from .geometry import FilmGrid
from .reynolds import FilmSolution

FloatArray = NDArray[np.float64]


def viscous_friction(
    grid: FilmGrid, sol: FilmSolution, viscosity_pa_s: float, u_m_s: float, q_c: float | FloatArray = 1.0
) -> tuple[float, float]:
    """(F_f, C_f) of the film [N]: Couette on every node's control volume (times the oil share q_c: 1, or
    one per node), Poiseuille face by face."""
    couette = viscosity_pa_s * u_m_s * q_c / sol.h_f_m
    f = -float(np.dot(grid.weight, couette))
    c = -float(np.dot(grid.weight * grid.cos, couette))
    p = sol.pressure_pa
    # (h_f / 2) dp/dz over the face's control area (dz x width), both mirror halves: h_f dp width.
    pois = sol.h_zf_m * (p[grid.zf_q] - p[grid.zf_p]) * grid.zf_width
    f += float(pois.sum())
    c += float(np.dot(pois, grid.zf_cos))
    return f, c


def rupture_film_fraction(grid: FilmGrid, sol: FilmSolution, u_m_s: float) -> FloatArray:
    """q_c per node [1]: 1 where the film is full, min(1, h_r / h_f) in a cavitated node (p <= 0, not an
    edge) with h_r the film at the last full node upstream along z (the liner's flow: +z for U >= 0)."""
    shape = (grid.n_blocks, grid.nz, grid.nv)
    h = sol.h_f_m.reshape(shape)
    cavitated = ((sol.pressure_pa <= 0.0) & ~grid.fixed).reshape(shape)
    if u_m_s < 0.0:  # march against z: flip, march, flip back
        h, cavitated = h[:, ::-1], cavitated[:, ::-1]
    rows = np.arange(grid.nz).reshape(1, -1, 1)
    last_full = np.maximum.accumulate(np.where(cavitated, -1, rows), axis=1)
    h_r = np.take_along_axis(h, np.maximum(last_full, 0), axis=1)
    q = np.where(cavitated & (last_full >= 0), np.minimum(1.0, h_r / h), 1.0)
    if u_m_s < 0.0:
        q = q[:, ::-1]
    return np.ascontiguousarray(q).reshape(-1)


@kernel
def boundary_friction(
    mu_b: float, reg_speed_m_s: float, u_m_s: float, load_n: float, load_cos_n: float
) -> tuple[float, float]:
    """(F_f, C_f) of the asperities [N]: tau_b = -mu_b p_c tanh(U/U_r) over the contact load and its cos moment."""
    k = -mu_b * math.tanh(u_m_s / reg_speed_m_s)
    return k * load_n, k * load_cos_n


@kernel
def friction_moment_n_m(radius_m: float, pin_offset_m: float, f_n: float, c_n: float) -> float:
    """M_f = -R C_f + d_p F_f [N m]."""
    return -radius_m * c_n + pin_offset_m * f_n
