"""Skirt friction (docs/secondary.md, section 4.3).

Shear of the film on the skirt in +z: tau_z = q_c mu U / h_f - (h_f / 2) dp/dz (Couette + Poiseuille),
q_c = 1 (reynolds, gumbel, none: full-film shear everywhere, an upper bound in cavitated zones) or the
film fraction (jfo). Boundary shear of the asperities in +y: tau_b = -mu_b p_c tanh(U / U_r). Axial stress
on the skirt in +y: tau_y = -tau_z + tau_b. Friction force F_f = integral(tau_y dA) [N] (+ y) and its
moment about the pin M_f = -integral(tau_y (R cos vt - d_p) dA) = -R C_f + d_p F_f [N m], with
C_f = integral(tau_y cos vt dA). Friction power P_f = -F_f U [W] (> 0 dissipating).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..._jit import kernel
from .geometry import FilmGrid
from .reynolds import FilmSolution

FloatArray = NDArray[np.float64]


def viscous_friction(grid: FilmGrid, sol: FilmSolution, viscosity_pa_s: float, u_m_s: float) -> tuple[float, float]:
    """(F_f, C_f) of the film [N]: Couette on every node's control volume, Poiseuille face by face."""
    q_c = 1.0 if sol.theta is None else sol.theta
    couette = viscosity_pa_s * u_m_s * q_c / sol.h_f_m
    f = -float(np.dot(grid.weight, couette))
    c = -float(np.dot(grid.weight * grid.cos, couette))
    p = sol.pressure_pa
    # (h_f / 2) dp/dz over the face's control area (dz x width), both mirror halves: h_f dp width.
    pois = sol.h_zf_m * (p[grid.zf_q] - p[grid.zf_p]) * grid.zf_width
    f += float(pois.sum())
    c += float(np.dot(pois, grid.zf_cos))
    return f, c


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
