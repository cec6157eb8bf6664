"""Skirt geometry and the film grid of the `secondary` model (docs/secondary.md, sections 1 and 4.1).

Piston frame: zeta axial from the pin axis (+ towards the crown); skirt coordinate z = zeta_t - zeta
from the skirt top edge (z = 0) to the bottom edge (z = l_s); skirt angle vt from the thrust axis.
Lateral displacement of the piston axis at z: e(z) = e_t (1 - z/l_s) + e_b z/l_s. Film thickness
    h(vt, z) = c - e(z) cos vt + f_p(z) + (D_ov / 4)(1 - cos 2 vt),
f_p the radial drop of the skirt profile (barrel: two parabolas meeting at the crown s_c; table:
monotone PCHIP through the given points, held beyond them; none: 0). h may be negative (asperity
interference of the mean planes); the film equations use h_f = max(h, h_floor).

The film grid (`FilmGrid`) is vertex-centred: nodes on the pad edges and skirt edges, control volumes
around them, faces midway. h is symmetric in vt -> -vt, so each pad is solved on its half with a
symmetry line at its centre; the anti-thrust pad uses vt = pi + phi. With `skirt_arc_rad` = pi/2 the
film is one domain vt in [0, pi] (symmetry lines at both ends). Nodes are numbered block by block,
then by z, with vt fastest: the film matrix is banded with bandwidth = nodes per block row.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import PchipInterpolator

from .params import SecondaryParams

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


class SkirtProfile:
    """Radial drop f_p(z) [m] of the skirt below its largest radius, z from the top edge."""

    def __init__(self, params: SecondaryParams):
        self.kind = params.skirt_profile
        self.length_m = params.skirt_length_m
        self.crown_m = params.skirt_barrel_crown_from_top_m
        self.drop_top_m = params.skirt_barrel_drop_top_m
        self.drop_bottom_m = params.skirt_barrel_drop_bottom_m
        # thermal_profile linear: the hot skirt's radius grows by R a_p (T(z) - T_p), T linear in z
        self.thermal_top_m, self.thermal_bottom_m = thermal_drop_ends_m(params)
        self._pchip: PchipInterpolator | None = None
        self._table_ends: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
        if self.kind == "table":
            table = params.skirt_profile_table
            assert table is not None  # checked by SecondaryParams
            z = np.array([p[0] for p in table])
            d = np.array([p[1] for p in table])
            self._pchip = PchipInterpolator(z, d, extrapolate=False)
            self._table_ends = (float(z[0]), float(z[-1]), float(d[0]), float(d[-1]))

    def drop_m(self, z_m: ArrayLike) -> FloatArray:
        """The cold profile's drop plus the thermal one (0 unless thermal_profile is linear)."""
        z = np.asarray(z_m, dtype=float)
        cold = self._cold_drop_m(z)
        if self.thermal_top_m == self.thermal_bottom_m == 0.0:
            return cold
        w_b = z / self.length_m
        return np.asarray(cold + self.thermal_top_m * (1.0 - w_b) + self.thermal_bottom_m * w_b)

    def _cold_drop_m(self, z: FloatArray) -> FloatArray:
        if self.kind == "none":
            return np.zeros_like(z)
        if self.kind == "barrel":
            sc, ls = self.crown_m, self.length_m
            top = self.drop_top_m * ((sc - z) / sc) ** 2 if sc > 0 else np.zeros_like(z)
            bottom = self.drop_bottom_m * ((z - sc) / (ls - sc)) ** 2 if ls > sc else np.zeros_like(z)
            return np.asarray(np.where(z <= sc, top, bottom))
        assert self._pchip is not None
        z0, z1, d0, d1 = self._table_ends
        inside = np.nan_to_num(self._pchip(np.clip(z, z0, z1)))
        return np.asarray(np.where(z < z0, d0, np.where(z > z1, d1, inside)))


def thermal_drop_ends_m(params: SecondaryParams) -> tuple[float, float]:
    """The hot skirt's extra drop at its top and bottom edges [m]: R a_p (T_p - T_edge), 0 when off.

    A skirt edge hotter than piston_temperature_c (where clearance_m holds) has grown more: a
    negative drop, a thinner film there.
    """
    if params.thermal_profile == "off":
        return 0.0, 0.0
    k = params.piston_radius_m * params.piston_expansion_per_k
    t_p = params.piston_temperature_c
    return k * (t_p - params.piston_temperature_top_c), k * (t_p - params.piston_temperature_bottom_c)


@dataclass(frozen=True)
class SkirtGeometry:
    """Radius, length, clearance, pin position, profile and ovality of the skirt (SI)."""

    radius_m: float
    length_m: float
    clearance_m: float
    top_from_pin_m: float  # zeta_t
    ovality_m: float
    arc_rad: float
    film_floor_m: float
    profile: SkirtProfile

    @classmethod
    def from_params(cls, params: SecondaryParams) -> SkirtGeometry:
        return cls(
            params.piston_radius_m,
            params.skirt_length_m,
            params.clearance_m,
            params.skirt_top_from_pin_m,
            params.running_ovality_m,  # the hot one with thermal_profile linear
            params.skirt_arc_rad,
            params.film_min_thickness_m,
            SkirtProfile(params),
        )

    @property
    def full_circumference(self) -> bool:
        return self.arc_rad >= math.pi / 2 - 1e-12

    def base_m(self, vt_rad: ArrayLike, z_m: ArrayLike) -> FloatArray:
        """c + f_p(z) + (D_ov/4)(1 - cos 2 vt): the film thickness of the centred skirt."""
        vt = np.asarray(vt_rad, dtype=float)
        return np.asarray(
            self.clearance_m + self.profile.drop_m(z_m) + 0.25 * self.ovality_m * (1.0 - np.cos(2.0 * vt))
        )

    def film_m(self, vt_rad: ArrayLike, z_m: ArrayLike, e_top_m: ArrayLike, e_bottom_m: ArrayLike) -> FloatArray:
        """Raw film thickness h [m] (broadcasting)."""
        z = np.asarray(z_m, dtype=float)
        return self.film_on_base_m(self.base_m(vt_rad, z), vt_rad, z, e_top_m, e_bottom_m)

    def film_on_base_m(
        self, base_m: ArrayLike, vt_rad: ArrayLike, z_m: ArrayLike, e_top_m: ArrayLike, e_bottom_m: ArrayLike
    ) -> FloatArray:
        """`film_m` given the centred skirt's film `base_m(vt_rad, z_m)` (for callers that keep it for fixed
        points)."""
        w_b = np.asarray(z_m, dtype=float) / self.length_m
        e = np.asarray(e_top_m) * (1.0 - w_b) + np.asarray(e_bottom_m) * w_b
        return np.asarray(np.asarray(base_m) - e * np.cos(vt_rad))


class FilmGrid:
    """Vertex-centred grid of both pads (or the full circumference), flattened block / z / vt.

    Per node: vt, cos vt, z, w_t = 1 - z/l_s, w_b = z/l_s, control-volume area `area` of the half
    domain [m^2], `weight` = its share of the whole skirt (2 area: the mirror half), pad shares
    `thrust_share` (1, 0 or 1/2 on the pad boundary of a full circumference), base thickness.
    Faces: `vt_faces` (P, Q = P + 1) and `z_faces` (P, Q = P + nv), each with its position, base
    thickness, geometric conductance factor and width.
    """

    def __init__(self, geom: SkirtGeometry, n_circumferential: int, n_axial: int, flow: str = "both"):
        if n_circumferential < 3 or n_circumferential % 2 == 0 or n_axial < 3:
            raise ValueError("need an odd n_circumferential >= 3 and n_axial >= 3")
        self.geom = geom
        self.flow = flow
        r, ls = geom.radius_m, geom.length_m
        m = (n_circumferential - 1) // 2
        if geom.full_circumference:
            dvt = (0.5 * math.pi) / m
            blocks = [np.arange(2 * m + 1) * dvt]
            neumann_end = True
        else:
            dvt = geom.arc_rad / m
            phi = np.arange(m + 1) * dvt
            blocks = [phi, math.pi + phi]
            neumann_end = False
        self.n_blocks = len(blocks)
        nv = blocks[0].size
        nz = n_axial
        self.nv, self.nz, self.dvt_rad = nv, nz, dvt
        self.dz_m = ls / (nz - 1)
        z = np.arange(nz) * self.dz_m
        # Control-volume widths in vt on the half domain: half at the ends of each block.
        wvt = np.full(nv, dvt)
        wvt[0] = 0.5 * dvt
        wvt[-1] = 0.5 * dvt
        wz = np.full(nz, self.dz_m)
        wz[0] = wz[-1] = 0.5 * self.dz_m
        vt_all, z_all, wvt_all, wz_all, i_all, j_all, b_all = [], [], [], [], [], [], []
        for b, vt in enumerate(blocks):
            jj, ii = np.meshgrid(np.arange(nz), np.arange(nv), indexing="ij")
            vt_all.append(vt[ii.ravel()])
            z_all.append(z[jj.ravel()])
            wvt_all.append(wvt[ii.ravel()])
            wz_all.append(wz[jj.ravel()])
            i_all.append(ii.ravel())
            j_all.append(jj.ravel())
            b_all.append(np.full(ii.size, b))
        self.vt = np.concatenate(vt_all)
        self.z = np.concatenate(z_all)
        self.i = np.concatenate(i_all)
        self.j = np.concatenate(j_all)
        self.block = np.concatenate(b_all)
        self.n = self.vt.size
        self.cos = np.cos(self.vt)
        self.w_b = self.z / ls
        self.w_t = 1.0 - self.w_b
        self.cw_t = self.cos * self.w_t
        self.cw_b = self.cos * self.w_b
        self.width_m = r * np.concatenate(wvt_all)  # arc width of the CV (half domain)
        self.area = self.width_m * np.concatenate(wz_all)
        self.weight = 2.0 * self.area
        self.base = geom.base_m(self.vt, self.z)
        if geom.full_circumference:
            self.thrust_share = np.where(self.vt < 0.5 * math.pi - 1e-12, 1.0, 0.0)
            self.thrust_share[np.abs(self.vt - 0.5 * math.pi) <= 1e-12] = 0.5
        else:
            self.thrust_share = (self.block == 0).astype(float)
        # Dirichlet nodes (p = 0): skirt edges unless the axial flux is off; pad arc edges unless the
        # circumferential flux is off (none on a full circumference).
        dirichlet = np.zeros(self.n, dtype=bool)
        if flow != "circumferential_only":
            dirichlet |= (self.j == 0) | (self.j == nz - 1)
        if flow != "axial_only" and not neumann_end:
            dirichlet |= self.i == nv - 1
        self.dirichlet = dirichlet
        self.pinned = np.zeros(self.n, dtype=bool)
        if flow == "circumferential_only" and neumann_end:
            # Each z line is a pure Neumann problem: fix its additive constant at vt = 0.
            self.pinned = self.i == 0
        self.fixed = dirichlet | self.pinned
        idx = np.arange(self.n)
        # vt faces: P -> P + 1 within a block row.
        vt_p = idx[self.i < nv - 1] if flow != "axial_only" else idx[:0]
        self.vtf_p, self.vtf_q = vt_p, vt_p + 1
        self.vtf_vt = self.vt[vt_p] + 0.5 * dvt
        self.vtf_z = self.z[vt_p]
        self.vtf_geo = np.concatenate(wz_all)[vt_p] / (r * dvt)  # dz / dx
        # z faces: P -> P + nv within a block.
        z_p = idx[self.j < nz - 1]
        self.zf_p, self.zf_q = z_p, z_p + nv
        self.zf_vt = self.vt[z_p]
        self.zf_z = self.z[z_p] + 0.5 * self.dz_m
        self.zf_width = self.width_m[z_p]
        self.zf_geo = self.zf_width / self.dz_m if flow != "circumferential_only" else np.zeros(z_p.size)
        self.zf_cos = self.cos[z_p]
        self.vtf_base = geom.base_m(self.vtf_vt, self.vtf_z)
        self.vtf_cw_t = np.cos(self.vtf_vt) * (1.0 - self.vtf_z / ls)
        self.vtf_cw_b = np.cos(self.vtf_vt) * (self.vtf_z / ls)
        self.zf_base = geom.base_m(self.zf_vt, self.zf_z)
        self.zf_cw_t = self.zf_cos * (1.0 - self.zf_z / ls)
        self.zf_cw_b = self.zf_cos * (self.zf_z / ls)
        self.bandwidth = nv

    def film_at_nodes(self, e_top_m: float, e_bottom_m: float) -> FloatArray:
        return np.asarray(self.base - e_top_m * self.cw_t - e_bottom_m * self.cw_b)

    def film_at_vt_faces(self, e_top_m: float, e_bottom_m: float) -> FloatArray:
        return np.asarray(self.vtf_base - e_top_m * self.vtf_cw_t - e_bottom_m * self.vtf_cw_b)

    def film_at_z_faces(self, e_top_m: float, e_bottom_m: float) -> FloatArray:
        return np.asarray(self.zf_base - e_top_m * self.zf_cw_t - e_bottom_m * self.zf_cw_b)


def min_film_on_pad(
    geom: SkirtGeometry, z_m: FloatArray, e_top_m: ArrayLike, e_bottom_m: ArrayLike, side: int
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(h_min [m], vt [rad] of it, z [m] of it) over a pad and the z samples, per state (vectorised; the
    numpy reference of the compiled `film_views.film_views`, which the stream runs).

    Along a z line h(vt) = a - s e cos(phi) + (D_ov/2) sin^2(phi), phi = vt - (0 | pi): its minimum
    over |phi| <= arc is at phi = 0 unless the ovality is negative and |e| < |D_ov| (then at
    cos phi = s e / |D_ov|, clipped to the arc); exact per line, sampled in z.
    """
    w_b = z_m / geom.length_m
    e = np.asarray(e_top_m, dtype=float)[..., None] * (1.0 - w_b) + np.asarray(e_bottom_m, dtype=float)[..., None] * w_b
    a = geom.clearance_m + geom.profile.drop_m(z_m)
    se = side * e
    dov = geom.ovality_m
    cphi = np.ones_like(se)
    if dov < 0.0:
        cphi = np.clip(se / (-dov), math.cos(geom.arc_rad), 1.0)
    h = a - se * cphi + 0.5 * dov * (1.0 - cphi * cphi)
    k = np.argmin(h, axis=-1)
    hmin = np.take_along_axis(h, k[..., None], axis=-1)[..., 0]
    phi = np.arccos(np.clip(np.take_along_axis(cphi, k[..., None], axis=-1)[..., 0], -1.0, 1.0))
    vt = phi if side > 0 else math.pi + phi
    return np.asarray(hmin), np.asarray(vt), np.asarray(z_m[k])


def end_band_film(
    geom: SkirtGeometry,
    rest_m: FloatArray,
    w_bottom: FloatArray,
    e_top_m: ArrayLike,
    e_bottom_m: ArrayLike,
    v_top_m_per_s: ArrayLike,
    v_bottom_m_per_s: ArrayLike,
    side: int,
) -> tuple[FloatArray, FloatArray]:
    """(h_min [m], dh_min/dt [m/s]) over a pad (side +1 thrust, -1 anti-thrust) and an axial band of z
    samples, per state (vectorised: any leading shape; the numpy reference of `film_views.film_views`).

    rest_m = c + f_p(z) and w_bottom = z / l_s at the band's z samples. The film's rate at the minimum is
    the rate at its place (the minimum moves, but h is stationary there along the band and the arc):
    dh/dt = -s (e_t' (1 - w) + e_b' w) cos(phi).
    """
    e_t = np.asarray(e_top_m, dtype=float)[..., None]
    e_b = np.asarray(e_bottom_m, dtype=float)[..., None]
    se = side * (e_t * (1.0 - w_bottom) + e_b * w_bottom)
    dov = geom.ovality_m
    if dov < 0.0:
        cphi = np.clip(se / (-dov), math.cos(geom.arc_rad), 1.0)
        h = rest_m - se * cphi + 0.5 * dov * (1.0 - cphi * cphi)
    else:
        cphi = np.ones_like(se)
        h = rest_m - se
    k = np.argmin(h, axis=-1)[..., None]
    w = w_bottom[k[..., 0]]
    v = np.asarray(v_top_m_per_s, dtype=float) * (1.0 - w) + np.asarray(v_bottom_m_per_s, dtype=float) * w
    c_k = np.take_along_axis(cphi, k, axis=-1)[..., 0]
    return np.take_along_axis(h, k, axis=-1)[..., 0], -side * v * c_k
