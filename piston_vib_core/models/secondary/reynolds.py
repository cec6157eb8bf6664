"""Finite-volume Reynolds solver of the skirt film, with cavitation (docs/secondary.md, section 4.2).

    d/dx(h_f^3 dp/dx) + d/dz(h_f^3 dp/dz) = 6 mu U dh_f/dz + 12 mu dh/dt,   x = R vt,

p gauge to the crankcase, U the liner's speed in +z relative to the skirt, dh/dt = -(e_t' w_t + e_b' w_b)
cos vt. Discretised on `FilmGrid` (vertex-centred control volumes, h_f^3 at the face midpoints from the
analytic h, the wedge term as a face difference of h_f): K p = f, K symmetric positive definite, an
M-matrix, banded (bandwidth = nodes per block row). The right-hand side is linear in the velocity vector
v = (e_t', e_b', U): f = sum v_k f_k, so every solve also returns the responses to the three basis
vectors on the same free set, which give the exact Jacobian dF/dv of the film force at fixed cavitation
set and, by Euler's identity F = (dF/dv) v, the homogeneity the film table uses.

Cavitation:
- `none`: K p = f.
- `gumbel`: the same, then p <- max(p, 0).
- `reynolds` (Swift-Stieber): the linear complementarity problem p >= 0, mu = K p - f >= 0, p mu = 0,
  by a primal-dual active set iteration (free nodes solve K p = f, the rest hold p = 0; a free node with
  p < 0 joins the cavitated set, a cavitated one with mu < 0 leaves it). Finite and monotone for
  M-matrices; warm-started from the last call's set (usually 1-3 banded solves).
- `jfo` (Elrod-Adams): film fraction theta per node, a state. Nodes with theta < 1 hold p = 0; the rest
  solve the Swift-Stieber problem above with the Couette flux (U/2) h_f theta taken upwind. Over a step
  the state moves by `fill_step` (theta and p solved together at the step's end: the mass-conserving
  complementarity problem) or by `theta_rate` (the explicit balance of each control volume, clipped by the
  caller); at the inlet edge theta = min(1, h_oil / h).

Every banded solve is one LAPACK call on the whole grid (pbsv; gbsv for `fill_step` and wide bands):
cavitated and boundary nodes become identity rows, so the band never changes shape.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.linalg.lapack import dgbsv, dpbsv

from .elastic import SkirtCompliance, solve_elastic
from .geometry import FilmGrid, SkirtGeometry
from .params import SecondaryParams

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
MAX_ACTIVE_SET_ITERATIONS = 60
# Above this bandwidth the banded Cholesky (pbsv) goes through OpenBLAS's threaded kernels, which on a
# busy machine cost 10x more than the banded LU (gbsv, measured 0.7 ms against 0.15 ms at bandwidth 17).
CHOLESKY_MAX_BANDWIDTH = 12


@dataclass
class FilmSolution:
    """One film solve: pressure [Pa] per node, its responses to the basis velocities, and the free set."""

    pressure_pa: FloatArray
    basis_pa: FloatArray  # (n, 3): dp/de_t', dp/de_b' [Pa s/m], dp/dU [Pa s/m] on the final free set
    free: BoolArray
    h_f_m: FloatArray  # clipped film at the nodes
    h_zf_m: FloatArray  # clipped film at the z faces
    solves: int = 1
    converged: bool = True
    theta: FloatArray | None = None  # jfo film fraction used (None: full film, q_c = 1)
    diag: FloatArray | None = None  # assembly, kept for the jfo mass balance and the adjoint
    g_vt: FloatArray | None = None
    g_z: FloatArray | None = None
    adjoint_pa: FloatArray | None = None  # K^-1 w for the requested weights (on the free set)
    unconstrained_pa: FloatArray | None = None  # gumbel: the solution before clipping
    f_u: FloatArray | None = None  # the wedge right-hand side per unit U
    h_vf_m: FloatArray | None = None  # clipped film at the vt faces
    deflection_m: FloatArray | None = None  # elastic skirt: delta = C p per node (None: rigid)


@dataclass
class FillStep:
    """One step of the mass-conserving film fraction (`ReynoldsSolver.fill_step`) and its oil balance [m^3]."""

    theta: FloatArray  # the film fraction at the step's end, per node
    pressure_pa: FloatArray  # the backward-Euler pressure that goes with it
    storage_m3: float  # change of the oil held by the free nodes over the step
    inflow_m3: float  # net oil into the free nodes across their boundary over the step
    throughput_m3: float  # the oil that crossed that boundary, either way
    solves: int
    converged: bool
    negative: int  # nodes whose fraction came out below 0 (clipped)


class ReynoldsSolver:
    """The film equation of one skirt on one grid; `solve(e_t, e_b, v_t, v_b, U)` per state."""

    def __init__(self, params: SecondaryParams, grid: FilmGrid | None = None):
        self.params = params
        self.geom = SkirtGeometry.from_params(params) if grid is None else grid.geom
        self.grid = grid or FilmGrid(self.geom, params.grid_circumferential, params.grid_axial, params.film_flow)
        self.mu = params.viscosity
        self.h_floor = params.film_min_thickness_m
        self.cavitation = params.cavitation_model
        self.wedge = params.film_wedge and params.film_flow != "circumferential_only"
        g = self.grid
        self._bt = 12.0 * self.mu * g.area * g.cw_t  # f per unit e_t' [N/m per (m/s)]: 12 mu cos w_t A
        self._bb = 12.0 * self.mu * g.area * g.cw_b
        self._warm_cav: BoolArray | None = None
        self.h_oil = params.oil_film_inlet_m
        # jfo: inlet at z = 0 (U >= 0) or z = l_s (U < 0)
        self._top_edge = g.j == 0
        self._bottom_edge = g.j == g.nz - 1
        self.stats = {"solves": 0, "calls": 0, "not_converged": 0}
        self.compliance = SkirtCompliance.from_params(params, self.grid)  # None: the rigid skirt
        self.warm_elastic: tuple[FloatArray | None, BoolArray | None] = (None, None)
        self._fill_patterns: dict[bool, tuple[NDArray[np.int64], ...]] = {}

    # --- assembly ---------------------------------------------------------------------------------
    def conductances(self, e_t: float, e_b: float) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """(h_f at nodes, at z faces, at vt faces, conductance g of the vt faces, of the z faces)."""
        g = self.grid
        floor = self.h_floor
        hn = np.maximum(g.film_at_nodes(e_t, e_b), floor)
        hz = np.maximum(g.film_at_z_faces(e_t, e_b), floor)
        hv = np.maximum(g.film_at_vt_faces(e_t, e_b), floor)
        return hn, hz, hv, g.vtf_geo * hv * hv * hv, g.zf_geo * hz * hz * hz

    def wedge_basis(self, h_zf: FloatArray, theta: FloatArray | None = None, upwind_sign: float = 1.0) -> FloatArray:
        """f per unit U [N/m per (m/s)]: -6 mu (h_f theta_up(n) - h_f theta_up(s)) R dvt, face by face."""
        g = self.grid
        if not self.wedge:
            return np.zeros(g.n)
        flux = 6.0 * self.mu * g.zf_width * h_zf
        if theta is not None:
            flux = flux * (theta[g.zf_p] if upwind_sign >= 0.0 else theta[g.zf_q])
        return np.asarray(
            np.bincount(g.zf_q, flux, minlength=g.n) - np.bincount(g.zf_p, flux, minlength=g.n), dtype=float
        )

    def diagonal(self, gv: FloatArray, gz: FloatArray) -> FloatArray:
        """The diagonal of K from the face conductances gv (circumferential) and gz (axial)."""
        g = self.grid
        n = g.n
        return np.asarray(
            np.bincount(g.vtf_p, gv, minlength=n)
            + np.bincount(g.vtf_q, gv, minlength=n)
            + np.bincount(g.zf_p, gz, minlength=n)
            + np.bincount(g.zf_q, gz, minlength=n)
        )

    def apply(self, p: FloatArray, diag: FloatArray, gv: FloatArray, gz: FloatArray) -> FloatArray:
        """K p with the full matrix (no nodes held)."""
        g = self.grid
        n = g.n
        out = diag * p
        out -= np.bincount(g.vtf_p, gv * p[g.vtf_q], minlength=n)
        out -= np.bincount(g.vtf_q, gv * p[g.vtf_p], minlength=n)
        out -= np.bincount(g.zf_p, gz * p[g.zf_q], minlength=n)
        out -= np.bincount(g.zf_q, gz * p[g.zf_p], minlength=n)
        return out

    def _band(self, diag: FloatArray, gv: FloatArray, gz: FloatArray, free: BoolArray) -> FloatArray:
        """Upper band storage (LAPACK) of K with the non-free nodes as identity rows."""
        g = self.grid
        u = g.bandwidth
        ab = np.zeros((u + 1, g.n))
        ab[u] = np.where(free, diag, 1.0)
        ab[u - 1, g.vtf_q] = -gv * (free[g.vtf_p] & free[g.vtf_q])
        ab[0, g.zf_q] = -gz * (free[g.zf_p] & free[g.zf_q])
        return ab

    def solve_free(
        self, diag: FloatArray, gv: FloatArray, gz: FloatArray, free: BoolArray, rhs: FloatArray
    ) -> FloatArray:
        """K x = rhs on the free nodes (x = 0 elsewhere): one LAPACK pbsv call (banded Cholesky)."""
        ab = self._band(diag, gv, gz, free)
        b = np.where(free[:, None], rhs, 0.0)
        u = self.grid.bandwidth
        if u <= CHOLESKY_MAX_BANDWIDTH:
            _, x, info = dpbsv(ab, b, lower=0, overwrite_ab=1, overwrite_b=1)
        else:
            n = self.grid.n
            abg = np.zeros((3 * u + 1, n))
            abg[u : 2 * u + 1] = ab  # upper part and diagonal
            for d in range(1, u + 1):  # the symmetric lower part
                abg[2 * u + d, : n - d] = ab[u - d, d:]
            _, _, x, info = dgbsv(u, u, abg, b, overwrite_ab=1, overwrite_b=1)
        if info != 0:
            raise np.linalg.LinAlgError(f"film matrix singular or not positive definite (LAPACK info {info})")
        return np.asarray(x)

    # --- one state --------------------------------------------------------------------------------
    def solve(
        self,
        e_t: float,
        e_b: float,
        v_t: float,
        v_b: float,
        u: float,
        theta: FloatArray | None = None,
        warm: bool = True,
        adjoint: FloatArray | None = None,
        basis: bool = True,
    ) -> FilmSolution:
        """The film at skirt-end eccentricities (e_t, e_b) [m], their rates (v_t, v_b) [m/s], sliding U [m/s].

        `theta` (jfo only): the film fraction state per node. `adjoint` (n, k): weight vectors w whose
        K^-1 w (on the final free set, for gumbel masked by p > 0) the solution returns in `adjoint_pa`,
        from which d(w . p)/d(anything in f or K) follows without another solve. `basis`: also return
        the responses to the basis velocities. Never raises on non-convergence: the last iterate is
        returned with converged = False (and counted in `stats`).
        """
        self.stats["calls"] += 1
        if self.compliance is not None:
            if basis or theta is not None:
                raise ValueError("the elastic skirt's film has no basis responses (not linear in v) and no jfo state")
            return solve_elastic(self, e_t, e_b, v_t, v_b, u, warm, adjoint)
        g = self.grid
        hn, hz, hv, gv, gz = self.conductances(e_t, e_b)
        diag = self.diagonal(gv, gz)
        jfo = self.cavitation == "jfo"
        f_u = self.wedge_basis(hz, theta if jfo else None, 1.0 if u >= 0.0 else -1.0)
        cols = [v_t * self._bt + v_b * self._bb + u * f_u]
        if basis:
            cols += [self._bt, self._bb, f_u]
        n_adj = 0 if adjoint is None else adjoint.shape[1]
        fixed = g.fixed

        def made(p: FloatArray, bas: FloatArray, free: BoolArray, **kw: object) -> FilmSolution:
            return FilmSolution(p, bas, free, hn, hz, diag=diag, g_vt=gv, g_z=gz, h_vf_m=hv, f_u=f_u, **kw)  # type: ignore[arg-type]

        if self.cavitation in ("none", "gumbel"):
            if self.cavitation == "none" and adjoint is not None:
                cols += [adjoint[:, k] for k in range(n_adj)]
            x = self.solve_free(diag, gv, gz, ~fixed, np.column_stack(cols))
            self.stats["solves"] += 1
            nb = 3 if basis else 0
            bas = x[:, 1 : 1 + nb] if basis else np.zeros((g.n, 0))
            if self.cavitation == "none":
                adj = x[:, 1 + nb :] if adjoint is not None else None
                return made(x[:, 0], bas, ~fixed, adjoint_pa=adj)
            pos = x[:, 0] > 0.0
            adj = None
            if adjoint is not None:
                adj = self.solve_free(diag, gv, gz, ~fixed, np.where(pos[:, None], adjoint, 0.0))
                self.stats["solves"] += 1
            p = np.where(pos, x[:, 0], 0.0)
            return made(
                p, np.where(pos[:, None], bas, 0.0), pos, solves=1 + (adjoint is not None), adjoint_pa=adj,
                unconstrained_pa=x[:, 0],
            )  # fmt: skip
        if adjoint is not None:
            cols += [adjoint[:, k] for k in range(n_adj)]
        rhs = np.column_stack(cols)
        forced = fixed.copy()
        if jfo and theta is not None:
            forced |= theta < 1.0 - 1e-12
        cav = self._warm_cav & ~forced if warm and self._warm_cav is not None else np.zeros(g.n, dtype=bool)
        solves = 0
        converged = False
        x = np.zeros((g.n, rhs.shape[1]))
        f0 = rhs[:, 0]
        scale_f = float(np.abs(f0).max()) or 1.0
        for _ in range(MAX_ACTIVE_SET_ITERATIONS):
            free = ~(forced | cav)
            x = self.solve_free(diag, gv, gz, free, rhs)
            solves += 1
            p = x[:, 0]
            scale_p = float(np.abs(p).max()) or 1.0
            mult = self.apply(p, diag, gv, gz) - f0
            new_cav = ~forced & ((cav & (mult >= -1e-11 * scale_f)) | (~cav & (p < -1e-13 * scale_p)))
            if np.array_equal(new_cav, cav):
                converged = True
                break
            cav = new_cav
        self.stats["solves"] += solves
        if not converged:
            self.stats["not_converged"] += 1
        free = ~(forced | cav)
        self._warm_cav = cav
        p = np.where(free, np.maximum(x[:, 0], 0.0), 0.0)
        nb = 3 if basis else 0
        bas = np.where(free[:, None], x[:, 1 : 1 + nb], 0.0) if basis else np.zeros((g.n, 0))
        adj = np.where(free[:, None], x[:, 1 + nb :], 0.0) if adjoint is not None else None
        return made(p, bas, free, solves=solves, converged=converged, theta=theta, adjoint_pa=adj)

    def position_rhs(self, sol: FilmSolution, u: float) -> FloatArray:
        """(n, 2): d f/d(e_t, e_b) - d K/d(e_t, e_b) p at fixed free set (theta held), for the adjoint.

        With lambda = K^-1 w, d(w . p)/de = lambda . this. h_f^3 and h_f change only where h > h_floor.
        """
        g = self.grid
        p = sol.pressure_pa if sol.unconstrained_pa is None else sol.unconstrained_pa
        assert sol.g_vt is not None and sol.g_z is not None
        floor = self.h_floor
        out = np.zeros((g.n, 2))
        # faces of the z direction: conductance and wedge flux depend on h at the face
        hz = sol.h_zf_m
        live_z = hz > floor
        dpz = p[g.zf_p] - p[g.zf_q]
        theta = sol.theta
        for col, cw in enumerate((g.zf_cw_t, g.zf_cw_b)):
            dh = -cw * live_z  # dh_f/de at each z face
            dg = 3.0 * g.zf_geo * hz * hz * dh
            r = np.asarray(
                np.bincount(g.zf_q, dg * dpz, minlength=g.n) - np.bincount(g.zf_p, dg * dpz, minlength=g.n), dtype=float
            )
            if self.wedge and u != 0.0:
                flux = 6.0 * self.mu * g.zf_width * dh
                if theta is not None:
                    flux = flux * (theta[g.zf_p] if u >= 0.0 else theta[g.zf_q])
                r += u * (np.bincount(g.zf_q, flux, minlength=g.n) - np.bincount(g.zf_p, flux, minlength=g.n))
            out[:, col] = r
        if g.vtf_p.size:
            assert sol.h_vf_m is not None
            hvt = sol.h_vf_m
            live_v = hvt > floor
            dpv = p[g.vtf_p] - p[g.vtf_q]
            for col, cw in enumerate((g.vtf_cw_t, g.vtf_cw_b)):
                dg = 3.0 * g.vtf_geo * hvt * hvt * (-cw * live_v)
                out[:, col] -= np.bincount(g.vtf_p, dg * dpv, minlength=g.n) - np.bincount(
                    g.vtf_q, dg * dpv, minlength=g.n
                )
        return out

    def reset(self) -> None:
        self._warm_cav = None
        self.warm_elastic = (None, None)

    # --- jfo state --------------------------------------------------------------------------------
    def inlet_theta(self, h_f: FloatArray, u: float) -> FloatArray:
        """Film fraction the inlet edge meets: min(1, h_oil / h) (1 when flooded)."""
        if self.h_oil is None:
            return np.ones_like(h_f)
        return np.minimum(1.0, self.h_oil / h_f)

    def initial_theta(self) -> FloatArray:
        return np.ones(self.grid.n)

    def theta_rate(self, sol: FilmSolution, e_t_rate: float, e_b_rate: float, u: float) -> FloatArray:
        """d theta/dt [1/s] per node: (net inflow / A - theta dh/dt) / h_f, Couette upwind, 0 on fixed nodes."""
        g = self.grid
        theta = sol.theta if sol.theta is not None else np.ones(g.n)
        assert sol.diag is not None and sol.g_vt is not None and sol.g_z is not None
        kp = self.apply(sol.pressure_pa, sol.diag, sol.g_vt, sol.g_z)
        f_u = self.wedge_basis(sol.h_zf_m, theta, 1.0 if u >= 0.0 else -1.0)
        inflow = (-kp + u * f_u) / (12.0 * self.mu)  # [m^3/s] into each control volume
        dhdt = -(e_t_rate * g.w_t + e_b_rate * g.w_b) * g.cos
        rate = (inflow / g.area - theta * dhdt) / sol.h_f_m
        return np.asarray(np.where(g.fixed, 0.0, rate))

    def fill_step(
        self, theta_start: FloatArray, h_start_m: FloatArray, e_t: float, e_b: float, u: float, dt_s: float
    ) -> FillStep:
        """The film fraction and pressure at the end of a step of dt_s [s], solved together (backward Euler).

        Per free control volume i (area A_i), on the end state's geometry (e_t, e_b [m], U [m/s]):
            12 mu A_i (theta_i h_i - theta0_i h0_i) / dt = -(K p)_i + U F_u(theta)_i,
            p >= 0,  theta <= 1,  p (1 - theta) = 0,
        theta0, h0 the fraction and node film at the step's start, F_u the Couette flux with theta upwind.
        A full node (theta = 1) solves for its pressure, a cavitated one (p = 0) for its fraction: each row's
        unknown is one or the other, so the system stays one banded matrix (columns of K for full nodes, of
        12 mu A h / dt - U dF_u/dtheta for cavitated ones), LU-factorised (upwinding makes it non-symmetric).
        The active set starts from theta0 (full where theta0 = 1) and moves a full node with p < 0 to the
        cavitated set and a cavitated one with theta > 1 to the full set, until it settles (Giacopini et al.
        2010's complementarity, by active set). The inlet edge holds theta = min(1, h_oil / h). Summed over
        the free nodes the rows telescope: storage change = dt (boundary inflow), which `FillStep` reports.
        """
        g = self.grid
        n = g.n
        hn, hz, _, gv, gz = self.conductances(e_t, e_b)
        diag = self.diagonal(gv, gz)
        twelve_mu = 12.0 * self.mu
        d_end = twelve_mu * g.area * hn / dt_s
        d_start = twelve_mu * g.area * h_start_m / dt_s
        fixed = g.fixed
        known = self.boundary_theta(np.where(fixed, 1.0, 0.0), hn, u)  # theta of the fixed nodes
        known[~fixed] = 0.0
        # Couette flux per unit theta of the upwind node, face by face (F_u's operator), times U
        cu = u * 6.0 * self.mu * g.zf_width * hz if self.wedge else np.zeros(g.zf_p.size)
        # B = D - U dF_u/dtheta: diag D, and per face: row p += cu, row q -= cu in the upwind column
        k_rows, k_cols, b_rows, b_cols = self._fill_pattern(u >= 0.0)
        b_vals = np.concatenate((d_end, cu, -cu))
        k_vals = np.concatenate((diag, -gv, -gv, -gz, -gz))
        bw = g.bandwidth
        rows_band = 3 * bw + 1

        def b_times(x: FloatArray) -> FloatArray:
            return np.asarray(np.bincount(b_rows, b_vals * x[b_cols], minlength=n))

        full = ~fixed & (theta_start >= 1.0 - 1e-12)
        iterations, converged = 0, False
        p = np.zeros(n)
        theta = known.copy()
        for iterations in range(1, MAX_ACTIVE_SET_ITERATIONS + 1):  # noqa: B007 - the count is reported
            cav = ~fixed & ~full
            # the known part: full nodes' theta = 1 and the fixed nodes' theta, moved to the right-hand side
            theta_known = np.where(full, 1.0, known)
            rhs = np.where(fixed, 0.0, d_start * theta_start - b_times(theta_known))
            keep_k = full[k_cols] & ~fixed[k_rows]
            keep_b = cav[b_cols] & ~fixed[b_rows]
            rows = np.concatenate((k_rows[keep_k], b_rows[keep_b], np.flatnonzero(fixed)))
            cols = np.concatenate((k_cols[keep_k], b_cols[keep_b], np.flatnonzero(fixed)))
            vals = np.concatenate((k_vals[keep_k], b_vals[keep_b], np.ones(int(fixed.sum()))))
            ab = np.bincount((2 * bw + rows - cols) * n + cols, vals, minlength=rows_band * n).reshape(rows_band, n)
            _, _, x, info = dgbsv(bw, bw, ab, rhs, overwrite_ab=1, overwrite_b=1)
            self.stats["solves"] += 1
            if info != 0:
                raise np.linalg.LinAlgError(f"film fill-fraction matrix singular (LAPACK info {info})")
            p = np.where(full, x, 0.0)
            theta = np.where(full, 1.0, np.where(cav, x, known))
            p_scale = float(np.abs(p).max()) or 1.0
            new_full = ~fixed & ((full & (p >= -1e-13 * p_scale)) | (cav & (theta > 1.0 + 1e-12)))
            if np.array_equal(new_full, full):
                converged = True
                break
            full = new_full
        if not converged:
            self.stats["not_converged"] += 1
        negative = int(np.count_nonzero(theta < 0.0))
        p = np.maximum(p, 0.0)
        theta = np.clip(theta, 0.0, 1.0)
        inflow, throughput = self.boundary_flow(p, theta, hz, gv, gz, u)
        return FillStep(
            theta, p, self.oil_held_m3(theta, hn) - self.oil_held_m3(theta_start, h_start_m), dt_s * inflow,
            dt_s * throughput, iterations, converged, negative,
        )  # fmt: skip

    def _fill_pattern(self, forward: bool) -> tuple[NDArray[np.int64], ...]:
        """(rows, columns) of K's entries and of B's (`fill_step`), B's upwind column by the sign of U; made
        once per sign."""
        if forward not in self._fill_patterns:
            g = self.grid
            nodes = np.arange(g.n)
            up = g.zf_p if forward else g.zf_q
            self._fill_patterns[forward] = (
                np.concatenate((nodes, g.vtf_p, g.vtf_q, g.zf_p, g.zf_q)),
                np.concatenate((nodes, g.vtf_q, g.vtf_p, g.zf_q, g.zf_p)),
                np.concatenate((nodes, g.zf_p, g.zf_q)),
                np.concatenate((nodes, up, up)),
            )
        return self._fill_patterns[forward]

    def oil_held_m3(self, theta: FloatArray, h_f_m: FloatArray) -> float:
        """The oil in the free nodes' control volumes, sum of A theta h_f [m^3] (the half domain solved)."""
        g = self.grid
        return float(np.dot(np.where(g.fixed, 0.0, g.area), theta * h_f_m))

    def boundary_flow(
        self, p: FloatArray, theta: FloatArray, h_zf: FloatArray, g_vt: FloatArray, g_z: FloatArray, u: float
    ) -> tuple[float, float]:
        """(net oil flow into the free nodes, the flow across their boundary either way) [m^3/s], face by face:
        Poiseuille g (p_a - p_b) / (12 mu) on every face and the Couette U w h_f theta_up / 2 on the z faces,
        counted where a face joins a free node to a fixed one."""
        g = self.grid
        fixed = g.fixed
        if self.wedge:
            couette = 0.5 * u * g.zf_width * h_zf * (theta[g.zf_p] if u >= 0.0 else theta[g.zf_q])
        else:
            couette = np.zeros(g.zf_p.size)
        twelve_mu = 12.0 * self.mu
        inflow = throughput = 0.0
        for flux, a, b in (
            (g_z * (p[g.zf_p] - p[g.zf_q]) / twelve_mu + couette, g.zf_p, g.zf_q),  # from a to b
            (g_vt * (p[g.vtf_p] - p[g.vtf_q]) / twelve_mu, g.vtf_p, g.vtf_q),
        ):
            into_free = np.where(fixed[a] & ~fixed[b], flux, 0.0) - np.where(~fixed[a] & fixed[b], flux, 0.0)
            inflow += float(into_free.sum())
            throughput += float(np.abs(into_free).sum())
        return inflow, throughput

    def boundary_theta(self, theta: FloatArray, h_f: FloatArray, u: float) -> FloatArray:
        """theta with the inlet edge (z = 0 for U >= 0, z = l_s for U < 0) set to min(1, h_oil / h_f)."""
        inlet = self._top_edge if u >= 0.0 else self._bottom_edge
        out = theta.copy()
        out[inlet] = self.inlet_theta(h_f[inlet], u)
        return out


def squeeze_c0_n_s_per_m(radius_m: float, length_m: float, clearance_m: float, viscosity_pa_s: float) -> float:
    """Closed form of the centred full-film squeeze damping, 12 pi mu R^3 / c^3 [l - 2R tanh(l/2R)]."""
    return (
        12.0
        * math.pi
        * viscosity_pa_s
        * radius_m**3
        / clearance_m**3
        * (length_m - 2.0 * radius_m * math.tanh(length_m / (2.0 * radius_m)))
    )
