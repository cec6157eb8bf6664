"""The direct film's solve of one state as a compiled kernel: `film_stage` (docs/secondary.md, section 6.3).

The same arithmetic as `reynolds.ReynoldsSolver.solve` with the adjoint weights of `film.FilmIntegrals`,
`film.adjoint_jacobian` and `friction.viscous_friction` (full-film Couette), which stay the numpy
reference: test/core/models/secondary/test_reynolds_kernel.py holds the kernel to them (and to itself
interpreted). For cavitation reynolds, gumbel and none on a rigid skirt; jfo, the elastic skirt and the
rupture's film fraction take the numpy path.

Why by hand: LAPACK's banded Cholesky through scipy (`pbsv`) takes longer on its own than this kernel's whole
call, and the numpy solver around it adds the band's assembly and masking: 104-121 us for `pbsv` alone, 253-338
us a numpy call, 52-66 us a compiled one, 0.16-0.21 of the numpy call's time in the same run
(`bench/secondary_throughput.py`'s film_call_us, lu2018, 17 x 25 nodes per pad, bandwidth 9; the compiled band
leaves the fixed nodes out, bandwidth 8).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..._jit import inlined_kernel, kernel
from .friction import friction_moment_n_m
from .reynolds import MAX_ACTIVE_SET_ITERATIONS

if TYPE_CHECKING:
    from .geometry import FilmGrid
    from .reynolds import ReynoldsSolver

FloatArray = NDArray[np.float64]
CAV_NONE, CAV_GUMBEL, CAV_REYNOLDS = 0, 1, 2
# res: F_h, M_h, the 10 Jacobian entries of film.adjoint_jacobian, F_f, C_f, solves, converged, and whether
# every output and pressure is finite
N_RES = 17
R_FF, R_CF, R_SOLVES, R_CONVERGED, R_FINITE = 12, 13, 14, 15, 16
# book, the bookkeeping `film_eval` keeps beside its arrays: the last good stage-1 output (14, film.FilmStage's
# order), counts (calls, solves, active sets not settled, lost definiteness, non-finite results), whether the
# stage-1 solution arrays hold one, its friction (F_f, C_f), solves and convergence, a test's fault
# injection (every k-th call fails as a lost definiteness would; 0: never), and the stage-1 solution's details
# (film.FilmDetails: pad loads, max pressure, the share of the area at h_floor, each pad's F_h and M_h)
(B_CALLS, B_SOLVES, B_NOT_CONVERGED, B_LINALG, B_NON_FINITE, B_HAS1, B_FF1, B_CF1, B_SOLVES1, B_CONVERGED1,
 B_FAIL_EVERY, B_LOAD_THRUST, B_LOAD_ANTI, B_P_MAX, B_FLOOR_SHARE, B_PAD_F_THRUST, B_PAD_F_ANTI, B_PAD_M_THRUST,
 B_PAD_M_ANTI) = range(14, 33)  # fmt: skip
N_BOOK = 33
# consts: h_floor, mu, the warm flag (1: warm_cav holds the last set), skirt radius, pin offset; ints: nv, the
# compact band's width, the cavitation model, the wedge term (1 on)


@kernel
def band_factor(diag: FloatArray, sub1: FloatArray, subw: FloatArray, w: int, lb: FloatArray) -> bool:
    """L D L^T (L unit lower triangular) of the symmetric band matrix with diagonal `diag`, first subdiagonal
    `sub1` and w-th `subw` (A[j+1, j], A[j+w, j]; entries reaching past the matrix must be 0), bandwidth
    w >= 2, by columns: lb[j, d] = L[j + d, j] for d >= 1 and lb[j, 0] = 1 / D[j]. lb has n + w rows: the
    last w stay 0, so that no loop needs a bound at the matrix's end (fixed trip counts, measured 20 %
    faster). False if not positive definite (a pivot D[j] <= 0).

    Right-looking: each column, once final, updates the band below it, along contiguous rows of lb. Why
    L D L^T and the reciprocal pivot (decision, measured on 368 rows of bandwidth 8, machine B): the factor
    and the substitutions are bound by their chains of dependent operations; without the square root a
    column waits for one division instead of a square root and a division (10.3 against 12.5 us), and the
    substitutions multiply (a third of a division's latency) and, with a unit diagonal, go forward with no
    product on their chain (one column 4.6 us, against 6.2 us for L L^T with reciprocal pivots and 7.5 us
    with divisions; three columns together 6.8 against 7.8 us for L L^T)."""
    n = diag.size
    if lb.shape[0] < n + w or lb.shape[1] < w + 1:  # the loops below do not check their bounds
        raise ValueError("band_factor: lb needs n + w rows and w + 1 columns")
    for j in range(n + w):
        for d in range(w + 1):
            lb[j, d] = 0.0
    for j in range(n):
        lb[j, 0] = diag[j]
        lb[j, 1] = sub1[j]
        lb[j, w] = subw[j]
    for j in range(n):
        piv = lb[j, 0]
        if not piv > 0.0:
            return False
        r = 1.0 / piv
        lb[j, 0] = r
        for d2 in range(1, w + 1):  # A[k, i] -= A[k, j] A[i, j] / D[j] below the pivot
            a = lb[j, d2]
            if a != 0.0:
                l_kj = a * r
                k = j + d2
                for d1 in range(d2, w + 1):
                    lb[k, d1 - d2] -= lb[j, d1] * l_kj
        for d in range(1, w + 1):
            lb[j, d] *= r
    return True


@inlined_kernel
def _sweep1(lb: FloatArray, w: int, b: FloatArray, c: int, v: FloatArray) -> None:
    """Column c of b <- (L D L^T)^-1 b[:, c] (`band_solve`), one column: its forward sweep along contiguous
    rows of lb, its backward sweep a contiguous dot; v[:, 0] (n + w rows) the work vector."""
    n = b.shape[0]
    nonzero = False
    for i in range(n):
        v[i, 0] = b[i, c]
        nonzero = nonzero or v[i, 0] != 0.0
    if not nonzero:  # x = 0 (gumbel's adjoint columns on its first solve)
        return
    for j in range(n):  # L y = b (unit diagonal; rows past n take the padding's zeros)
        yj = v[j, 0]
        if yj != 0.0:
            for d in range(1, w + 1):
                v[j + d, 0] -= lb[j, d] * yj
    for i in range(n, n + w):
        v[i, 0] = 0.0
    for j in range(n - 1, -1, -1):  # L^T x = D^-1 y; the row just solved (d = 1) last, off the sum's chain
        s = 0.0
        for d in range(w, 1, -1):
            s += lb[j, d] * v[j + d, 0]
        v[j, 0] = v[j, 0] * lb[j, 0] - s - lb[j, 1] * v[j + 1, 0]
    for i in range(n):
        b[i, c] = v[i, 0]


@inlined_kernel
def _sweep3(lb: FloatArray, w: int, b: FloatArray, c: int, v: FloatArray) -> None:
    """Columns c, c + 1, c + 2 of b solved together: `_sweep1`'s operations on each column in the same order
    (the same bits), the three columns' chains interleaved. A sweep is bound by its dependency chain (the
    update the next row waits for), so three chains side by side cost far less than three apart (6.8 us for
    368 rows of bandwidth 8, where one column takes 4.6 us; 12.3 against 23.3 us when the chains held
    divisions; machine B)."""
    n = b.shape[0]
    for i in range(n):
        v[i, 0], v[i, 1], v[i, 2] = b[i, c], b[i, c + 1], b[i, c + 2]
    for j in range(n):  # L y = b
        y0, y1, y2 = v[j, 0], v[j, 1], v[j, 2]
        for d in range(1, w + 1):
            ld = lb[j, d]
            v[j + d, 0] -= ld * y0
            v[j + d, 1] -= ld * y1
            v[j + d, 2] -= ld * y2
    for i in range(n, n + w):
        v[i, 0], v[i, 1], v[i, 2] = 0.0, 0.0, 0.0
    for j in range(n - 1, -1, -1):  # L^T x = D^-1 y
        s0 = s1 = s2 = 0.0
        for d in range(w, 1, -1):
            ld = lb[j, d]
            s0 += ld * v[j + d, 0]
            s1 += ld * v[j + d, 1]
            s2 += ld * v[j + d, 2]
        r, l1 = lb[j, 0], lb[j, 1]
        v[j, 0] = v[j, 0] * r - s0 - l1 * v[j + 1, 0]
        v[j, 1] = v[j, 1] * r - s1 - l1 * v[j + 1, 1]
        v[j, 2] = v[j, 2] * r - s2 - l1 * v[j + 1, 2]
    for i in range(n):
        b[i, c], b[i, c + 1], b[i, c + 2] = v[i, 0], v[i, 1], v[i, 2]


@kernel
def band_solve(lb: FloatArray, w: int, b: FloatArray, v: FloatArray) -> None:
    """Solve L D L^T x = b in place (b: one right-hand side per column), L and 1 / D by columns as
    `band_factor` leaves them (n + w rows, the last w zero). Three columns at a time where none of them is
    zero (`_sweep3`), else one at a time (`_sweep1`, which skips a zero column): the same result bit for bit.
    v: work space of (n + w, 3) values."""
    n, m = b.shape
    if v.shape[0] < n + w or v.shape[1] < 3:  # the loops below do not check their bounds
        raise ValueError("band_solve: v needs (n + w, 3) values")
    c = 0
    while c < m:
        together = c + 3 <= m
        for k in range(c, min(c + 3, m)):
            nonzero = False
            for i in range(n):
                if b[i, k] != 0.0:
                    nonzero = True
                    break
            together = together and nonzero
        if together:
            _sweep3(lb, w, b, c, v)
            c += 3
        else:
            _sweep1(lb, w, b, c, v)
            c += 1


@kernel
def _load_rhs(f0: FloatArray, node: FloatArray, adjoint: bool, rhs: FloatArray) -> None:
    """rhs[:, 0] = f0 and, where rhs has them, the adjoint columns: the force and moment weights (or 0)."""
    for i in range(f0.size):
        rhs[i, 0] = f0[i]
        for c in range(1, rhs.shape[1]):
            rhs[i, c] = node[1 + c, i] if adjoint else 0.0


@kernel
def _solve_mapped(
    lb: FloatArray, wc: int, comp: NDArray[np.int64], free: NDArray[np.bool_], rhs: FloatArray, bc: FloatArray,
    v: FloatArray,
) -> None:  # fmt: skip
    """rhs <- K^-1 rhs on the nodes `free` the factor in lb was made for (0 elsewhere), lb in the compact
    numbering comp; bc (nc, rhs' columns) and v (nc + wc, 3): work space."""
    m = rhs.shape[1]
    for i in range(bc.shape[0]):
        for c in range(m):
            bc[i, c] = 0.0
    for i in range(comp.size):
        if comp[i] >= 0 and free[i]:
            for c in range(m):
                bc[comp[i], c] = rhs[i, c]
    band_solve(lb, wc, bc, v)
    for i in range(comp.size):
        for c in range(m):
            rhs[i, c] = bc[comp[i], c] if comp[i] >= 0 and free[i] else 0.0


@kernel
def _solve_free(
    diag: FloatArray, gv: FloatArray, gz: FloatArray, vtf_p: NDArray[np.int64], zf_p: NDArray[np.int64],
    nv: int, comp: NDArray[np.int64], wc: int, free: NDArray[np.bool_], rhs: FloatArray, lb: FloatArray,
    sub1: FloatArray, subw: FloatArray, dd: FloatArray, bc: FloatArray, v: FloatArray,
) -> bool:  # fmt: skip
    """K x = rhs on the free nodes (x = 0 elsewhere), in place in rhs. The band holds only the nodes that can
    be free (comp[i] >= 0: the compact numbering without the boundary nodes, bandwidth wc, neighbours along
    the arc at +1 and along z at +wc); a cavitated node is an identity row. dd (nc), bc, v: work space."""
    nc = sub1.size
    for i in range(nc):
        dd[i] = 1.0
        sub1[i] = 0.0
        subw[i] = 0.0
    for i in range(comp.size):
        if comp[i] >= 0 and free[i]:
            dd[comp[i]] = diag[i]
    for f in range(vtf_p.size):
        a = vtf_p[f]
        if free[a] and free[a + 1]:
            sub1[comp[a]] = -gv[f]
    for f in range(zf_p.size):
        a = zf_p[f]
        if free[a] and free[a + nv]:
            subw[comp[a]] = -gz[f]
    if not band_factor(dd, sub1, subw, wc, lb):
        return False
    _solve_mapped(lb, wc, comp, free, rhs, bc, v)
    return True


@kernel
def _apply(
    p: FloatArray, diag: FloatArray, gv: FloatArray, gz: FloatArray, vtf_p: NDArray[np.int64],
    vtf_q: NDArray[np.int64], zf_p: NDArray[np.int64], zf_q: NDArray[np.int64], out: FloatArray,
) -> None:  # fmt: skip
    """out = K p (the full matrix)."""
    for i in range(p.size):
        out[i] = diag[i] * p[i]
    for f in range(vtf_p.size):
        a, b = vtf_p[f], vtf_q[f]
        out[a] -= gv[f] * p[b]
        out[b] -= gv[f] * p[a]
    for f in range(zf_p.size):
        a, b = zf_p[f], zf_q[f]
        out[a] -= gz[f] * p[b]
        out[b] -= gz[f] * p[a]


@inlined_kernel
def _face_slopes(geo: FloatArray, h: float, f: int, floor: float, dp: float) -> tuple[float, float, float]:
    """A face's conductance g = geo[3] h^3 differentiated in e_t and e_b (h = base - e_t cw_t - e_b cw_b, zero
    where the film is at its floor), times the pressure difference dp across it; and whether h is above the
    floor (1.0 or 0.0). The position Jacobian's term of each face (`film_stage`)."""
    live = 1.0 if h > floor else 0.0
    dgt = 3.0 * geo[3, f] * h * h * (-geo[1, f] * live)
    dgb = 3.0 * geo[3, f] * h * h * (-geo[2, f] * live)
    return dgt * dp, dgb * dp, live


@kernel
def _work_offsets(
    n: int, nzf: int, nvf: int, nc: int, wc: int
) -> tuple[int, int, int, int, int, int, int, int, int, int, int, int, int, int, int, int, int, int]:
    """Where `film_stage`'s work arrays start in its float work space (the last entry: its size): gz, hv,
    gv; diag, f_u, f0, kp, the unclipped solution, a copy of p (n each); rhs and x (3 n each); the band
    factor (nc + wc rows of wc + 1); sub1, subw, the diagonal (nc each); the compact right-hand sides (3 nc);
    the band solve's vectors (nc + wc rows of 3)."""
    o0 = 0
    o1 = o0 + nzf
    o2 = o1 + nvf
    o3 = o2 + nvf
    o4 = o3 + n
    o5 = o4 + n
    o6 = o5 + n
    o7 = o6 + n
    o8 = o7 + n
    o9 = o8 + n
    o10 = o9 + 3 * n
    o11 = o10 + 3 * n
    o12 = o11 + (nc + wc) * (wc + 1)
    o13 = o12 + nc
    o14 = o13 + nc
    o15 = o14 + nc
    o16 = o15 + 3 * nc
    o17 = o16 + 3 * (nc + wc)
    return o0, o1, o2, o3, o4, o5, o6, o7, o8, o9, o10, o11, o12, o13, o14, o15, o16, o17


def work_sizes(n: int, nzf: int, nvf: int, comp: NDArray[np.int64], wc: int) -> tuple[int, int]:
    """(floats, booleans) of `film_stage`'s work space for a grid of n nodes, nzf z and nvf vt faces."""
    return int(_work_offsets(n, nzf, nvf, int(comp.max()) + 1, wc)[-1]), 2 * n


@kernel
def film_stage(
    geo_n: FloatArray, geo_z: FloatArray, geo_v: FloatArray, zf_p: NDArray[np.int64], zf_q: NDArray[np.int64],
    vtf_p: NDArray[np.int64], vtf_q: NDArray[np.int64], node: FloatArray, fixed: NDArray[np.bool_], nv: int,
    comp: NDArray[np.int64], wc: int, consts: FloatArray, cav_model: int, wedge: bool, state: FloatArray, jac: bool,
    warm_cav: NDArray[np.bool_], p_out: FloatArray, free_out: NDArray[np.bool_], hn_out: FloatArray,
    hz_out: FloatArray, res: FloatArray, work: FloatArray, bwork: NDArray[np.bool_],
) -> bool:  # fmt: skip
    """One film evaluation of the direct solver at state = (e_t, e_b, v_t, v_b, U) [m, m/s].

    geo_n (5, n): base film, cos w_t, cos w_b at the nodes, then the node's weight and cos vt; geo_z (7, nf):
    base, cw_t, cw_b, geometric conductance, width, cos of the z faces, 0; geo_v (5, nv_faces): base, cw_t,
    cw_b, conductance factor, 0 of the vt faces; node (4, n): b_t, b_b (f per unit e_t', e_b'), w_force,
    w_moment; comp, wc: the band's compact numbering of the non-fixed nodes (-1 for a fixed one) and its
    bandwidth (`compact_numbering`); consts: h_floor, mu, warm flag (1: warm_cav holds the last set). Writes
    p, the free set, the clipped films at the nodes and z faces, and res (N_RES; its Jacobian entries 0
    unless jac). False if the matrix lost definiteness. work and bwork: its work space (`work_sizes`), so that
    it allocates nothing (it runs inside the integrator's step loop, `_jit.noalloc_kernel`).
    """
    n = fixed.size
    nzf, nvf = zf_p.size, vtf_p.size
    floor, mu = consts[0], consts[1]
    e_t, e_b, v_t, v_b, u = state[0], state[1], state[2], state[3], state[4]
    hz = hz_out
    nc = 0
    for i in range(n):
        nc = max(nc, comp[i] + 1)
    ncol = 3 if jac else 1
    o = _work_offsets(n, nzf, nvf, nc, wc)
    if work.size < o[17] or bwork.size < 2 * n:  # the loops below do not check their bounds
        raise ValueError("film_stage: its work space is smaller than work_sizes gives")
    gz = work[o[0] : o[1]]
    hv = work[o[1] : o[2]]
    gv = work[o[2] : o[3]]
    diag = work[o[3] : o[4]]
    f_u = work[o[4] : o[5]]
    f0 = work[o[5] : o[6]]
    kp = work[o[6] : o[7]]
    unconstrained = work[o[7] : o[8]]
    p_copy = work[o[8] : o[9]]
    rhs = work[o[9] : o[9] + n * ncol].reshape((n, ncol))
    x = work[o[10] : o[10] + n * ncol].reshape((n, ncol))
    lb = work[o[11] : o[12]].reshape((nc + wc, wc + 1))
    sub1 = work[o[12] : o[13]]
    subw = work[o[13] : o[14]]
    dd = work[o[14] : o[15]]
    bc = work[o[15] : o[15] + nc * ncol].reshape((nc, ncol))
    v = work[o[16] : o[17]].reshape((nc + wc, 3))
    cav = bwork[:n]
    not_fixed = bwork[n : 2 * n]
    for i in range(n):
        hn_out[i] = max(geo_n[0, i] - e_t * geo_n[1, i] - e_b * geo_n[2, i], floor)
    for f in range(nzf):
        h = max(geo_z[0, f] - e_t * geo_z[1, f] - e_b * geo_z[2, f], floor)
        hz[f] = h
        gz[f] = geo_z[3, f] * h * h * h
    for f in range(nvf):
        h = max(geo_v[0, f] - e_t * geo_v[1, f] - e_b * geo_v[2, f], floor)
        hv[f] = h
        gv[f] = geo_v[3, f] * h * h * h
    for i in range(n):
        diag[i] = 0.0
        f_u[i] = 0.0
        unconstrained[i] = 0.0
        for c in range(ncol):
            x[i, c] = 0.0
    for f in range(nvf):
        diag[vtf_p[f]] += gv[f]
        diag[vtf_q[f]] += gv[f]
    for f in range(nzf):
        diag[zf_p[f]] += gz[f]
        diag[zf_q[f]] += gz[f]
    if wedge:
        for f in range(nzf):
            flux = 6.0 * mu * geo_z[4, f] * hz[f]
            f_u[zf_q[f]] += flux
            f_u[zf_p[f]] -= flux
    for i in range(n):
        f0[i] = v_t * node[0, i] + v_b * node[1, i] + u * f_u[i]
    free = free_out
    solves = 0
    converged = True
    if cav_model != CAV_REYNOLDS:
        for i in range(n):
            free[i] = not fixed[i]
        # gumbel's adjoint weights are masked by the solution's p > 0: solved after it, on the same factor
        _load_rhs(f0, node, cav_model == CAV_NONE, rhs)
        if not _solve_free(diag, gv, gz, vtf_p, zf_p, nv, comp, wc, free, rhs, lb, sub1, subw, dd, bc, v):
            return False
        solves = 1
        for i in range(n):
            unconstrained[i] = rhs[i, 0]
            x[i, 0] = rhs[i, 0]
        if cav_model == CAV_GUMBEL:
            for i in range(n):
                free[i] = rhs[i, 0] > 0.0
                x[i, 0] = rhs[i, 0] if free[i] else 0.0
            if jac:  # the adjoint on the unclipped matrix (its factor in lb), the weights masked by p > 0
                for i in range(n):
                    rhs[i, 0] = 0.0
                    rhs[i, 1] = node[2, i] if free[i] else 0.0
                    rhs[i, 2] = node[3, i] if free[i] else 0.0
                for i in range(n):
                    not_fixed[i] = not fixed[i]
                _solve_mapped(lb, wc, comp, not_fixed, rhs, bc, v)
                solves += 1
        if jac:
            for i in range(n):
                x[i, 1] = rhs[i, 1]
                x[i, 2] = rhs[i, 2]
    else:
        for i in range(n):
            cav[i] = consts[2] != 0.0 and warm_cav[i] and not fixed[i]
        scale_f = 0.0
        for i in range(n):
            scale_f = max(scale_f, abs(f0[i]))
        if scale_f == 0.0:
            scale_f = 1.0
        converged = False
        for _ in range(MAX_ACTIVE_SET_ITERATIONS):
            for i in range(n):
                free[i] = not (fixed[i] or cav[i])
            _load_rhs(f0, node, True, rhs)
            if not _solve_free(diag, gv, gz, vtf_p, zf_p, nv, comp, wc, free, rhs, lb, sub1, subw, dd, bc, v):
                return False
            solves += 1
            scale_p = 0.0
            for i in range(n):
                for c in range(ncol):
                    x[i, c] = rhs[i, c]
                scale_p = max(scale_p, abs(rhs[i, 0]))
            if scale_p == 0.0:
                scale_p = 1.0
            for i in range(n):
                p_copy[i] = x[i, 0]
            _apply(p_copy, diag, gv, gz, vtf_p, vtf_q, zf_p, zf_q, kp)
            same = True
            for i in range(n):
                new = False
                if not fixed[i]:
                    mult = kp[i] - f0[i]
                    new = (cav[i] and mult >= -1e-11 * scale_f) or ((not cav[i]) and x[i, 0] < -1e-13 * scale_p)
                if new != cav[i]:
                    same = False
                kp[i] = 1.0 if new else 0.0  # the new set, kept here until the loop is over
            if same:
                converged = True
                break
            for i in range(n):
                cav[i] = kp[i] != 0.0
        for i in range(n):
            free[i] = not (fixed[i] or cav[i])
            warm_cav[i] = cav[i]
            x[i, 0] = max(x[i, 0], 0.0) if free[i] else 0.0
            unconstrained[i] = x[i, 0]
            if jac and not free[i]:
                x[i, 1] = 0.0
                x[i, 2] = 0.0
        consts[2] = 1.0
    # forces, full-film Couette friction
    fh = 0.0
    mh = 0.0
    ff = 0.0
    cf = 0.0
    for i in range(n):
        p_out[i] = x[i, 0]
        fh += node[2, i] * x[i, 0]
        mh += node[3, i] * x[i, 0]
        couette = mu * u / hn_out[i]
        ff -= geo_n[3, i] * couette
        cf -= geo_n[3, i] * geo_n[4, i] * couette
    for f in range(nzf):
        pois = hz[f] * (x[zf_q[f], 0] - x[zf_p[f], 0]) * geo_z[4, f]
        ff += pois
        cf += pois * geo_z[5, f]
    res[0], res[1] = fh, mh
    for k in range(2, R_FF):
        res[k] = 0.0
    res[R_FF], res[R_CF] = ff, cf
    res[R_SOLVES] = solves
    res[R_CONVERGED] = 1.0 if converged else 0.0
    if jac:
        # film.adjoint_jacobian: lambda . (b_t, b_b, f_u, position_rhs)
        # the force's (lam_f = x[:, 1]) and the moment's (lam_m = x[:, 2]) sums in one pass: each sum takes the
        # same terms in the same order as a pass of its own (the face terms do not depend on lambda)
        pr = unconstrained  # reynolds.position_rhs reads the unclipped solution (gumbel), else p
        jt_f = jb_f = ju_f = jt_m = jb_m = ju_m = 0.0
        for i in range(n):
            lf, lm = x[i, 1], x[i, 2]
            jt_f += lf * node[0, i]
            jb_f += lf * node[1, i]
            ju_f += lf * f_u[i]
            jt_m += lm * node[0, i]
            jb_m += lm * node[1, i]
            ju_m += lm * f_u[i]
        pt_f = pb_f = pt_m = pb_m = 0.0
        for f in range(nzf):
            a, b = zf_p[f], zf_q[f]
            rt, rb, live = _face_slopes(geo_z, hz[f], f, floor, pr[a] - pr[b])
            if wedge and u != 0.0:
                rt -= u * 6.0 * mu * geo_z[4, f] * geo_z[1, f] * live
                rb -= u * 6.0 * mu * geo_z[4, f] * geo_z[2, f] * live
            dl_f, dl_m = x[b, 1] - x[a, 1], x[b, 2] - x[a, 2]
            pt_f += rt * dl_f
            pb_f += rb * dl_f
            pt_m += rt * dl_m
            pb_m += rb * dl_m
        for f in range(nvf):
            a, b = vtf_p[f], vtf_q[f]
            st, sb, _ = _face_slopes(geo_v, hv[f], f, floor, pr[a] - pr[b])
            dl_f, dl_m = x[a, 1] - x[b, 1], x[a, 2] - x[b, 2]
            pt_f -= st * dl_f
            pb_f -= sb * dl_f
            pt_m -= st * dl_m
            pb_m -= sb * dl_m
        res[2], res[3], res[6], res[8], res[9] = jt_f, jb_f, ju_f, pt_f, pb_f
        res[4], res[5], res[7], res[10], res[11] = jt_m, jb_m, ju_m, pt_m, pb_m
    finite = True
    for i in range(n):
        if not math.isfinite(p_out[i]):
            finite = False
    for k in range(R_SOLVES):
        if not math.isfinite(res[k]):
            finite = False
    res[R_FINITE] = 1.0 if finite else 0.0
    return True


@kernel
def film_eval(
    fk: tuple[Any, ...], e_t: float, e_b: float, v_t: float, v_b: float, u: float, jac: bool, out: FloatArray
) -> bool:
    """One film call as the integrator asks for it, compiled end to end: `film_stage` on the arrays of fk
    (`CompiledFilmStage.arrays`), its counts in book, and out = the stage-1 tuple (14, film.FilmStage) with
    jac or (F_h, M_h, F_f, M_f) without. A failed call (lost definiteness, a non-finite result) gives the last
    good stage-1 output and is counted; returns whether the call succeeded."""
    (geo_n, geo_z, geo_v, node, zf_p, zf_q, vtf_p, vtf_q, comp, ints, fixed, warm_cav, free, free1, consts,
     state, p, hn, hz, res, book, p1, hn1, hz1, wdet, work, bwork) = fk  # fmt: skip
    state[0], state[1], state[2], state[3], state[4] = e_t, e_b, v_t, v_b, u
    book[B_CALLS] += 1.0
    every = book[B_FAIL_EVERY]
    ok = False
    if not (every > 0.0 and book[B_CALLS] % every == 0.0):
        ok = film_stage(geo_n, geo_z, geo_v, zf_p, zf_q, vtf_p, vtf_q, node, fixed, ints[0], comp, ints[1], consts,
                        ints[2], ints[3] != 0, state, jac, warm_cav, p, free, hn, hz, res, work, bwork)  # fmt: skip
    if not ok:
        book[B_LINALG] += 1.0
    else:
        book[B_SOLVES] += res[R_SOLVES]
        if res[R_CONVERGED] == 0.0:
            book[B_NOT_CONVERGED] += 1.0
        if res[R_FINITE] == 0.0:
            book[B_NON_FINITE] += 1.0
            ok = False
    if not ok:
        if jac:
            for k in range(14):
                out[k] = book[k]
        else:
            out[0], out[1], out[2], out[3] = book[0], book[1], book[6], book[7]
        return False
    mf = friction_moment_n_m(consts[3], consts[4], res[R_FF], res[R_CF])
    if not jac:
        out[0], out[1], out[2], out[3] = res[0], res[1], res[R_FF], mf
        return True
    for k in range(6):
        out[k] = res[k]
    out[6], out[7] = res[R_FF], mf
    for k in range(6):
        out[8 + k] = res[6 + k]
    for k in range(14):
        book[k] = out[k]
    for i in range(p.size):
        p1[i] = p[i]
        free1[i] = free[i]
        hn1[i] = hn[i]
    for f in range(hz.size):
        hz1[f] = hz[f]
    book[B_HAS1] = 1.0
    book[B_FF1], book[B_CF1] = res[R_FF], res[R_CF]
    book[B_SOLVES1], book[B_CONVERGED1] = res[R_SOLVES], res[R_CONVERGED]
    # the details (film.DirectFilm.details): wdet's rows are the weights of the pad loads and of each pad's part
    # of F_h and M_h
    sums = work[:6]  # film_stage's work space, free again
    for r in range(6):
        sums[r] = 0.0
    p_max = -math.inf
    floor_w = 0.0
    total_w = 0.0
    for i in range(p.size):
        for r in range(6):
            sums[r] += wdet[r, i] * p[i]
        p_max = max(p_max, p[i])
        total_w += geo_n[3, i]
        if hn[i] <= consts[0]:
            floor_w += geo_n[3, i]
    book[B_LOAD_THRUST], book[B_LOAD_ANTI], book[B_P_MAX] = sums[0], sums[1], p_max
    book[B_FLOOR_SHARE] = floor_w / total_w
    book[B_PAD_F_THRUST], book[B_PAD_F_ANTI], book[B_PAD_M_THRUST], book[B_PAD_M_ANTI] = (
        sums[2],
        sums[3],
        sums[4],
        sums[5],
    )
    return True


def compact_numbering(grid: FilmGrid) -> tuple[NDArray[np.int64], int]:
    """The band's numbering of the nodes that can be free (-1 for a fixed node) and its bandwidth: the fixed
    edge nodes left out of the band (on a pad of 17 x 25 nodes, 368 of 450 rows and bandwidth 8 instead of 9:
    the factorisation about 35 % cheaper). Where leaving them out would not keep the arc neighbours at +1 and
    the axial ones at one constant offset, every node stays (identity rows, bandwidth nv)."""
    g = grid
    live = ~g.fixed
    comp = np.where(live, np.cumsum(live) - 1, -1).astype(np.int64)
    both_z = live[g.zf_p] & live[g.zf_q]
    both_v = live[g.vtf_p] & live[g.vtf_q]
    offsets_z = np.unique(comp[g.zf_q[both_z]] - comp[g.zf_p[both_z]])
    if offsets_z.size == 1 and np.all(comp[g.vtf_q[both_v]] - comp[g.vtf_p[both_v]] == 1) and offsets_z[0] >= 2:
        return comp, int(offsets_z[0])
    return np.arange(g.n, dtype=np.int64), int(g.bandwidth)


class CompiledFilmStage:
    """`film_eval` bound to one solver's grid and weights: its arrays packed once into one tuple (`arrays`, what
    the integrator's kernel calls it with), its outputs reused."""

    def __init__(self, solver: ReynoldsSolver, w_force: FloatArray, w_moment: FloatArray, w_details: FloatArray,
                 radius_m: float, pin_offset_m: float):  # fmt: skip
        g = solver.grid
        f64 = np.float64
        nzf = g.zf_p.size
        geo_n = np.ascontiguousarray(np.vstack([g.base, g.cw_t, g.cw_b, g.weight, g.cos]), dtype=f64)
        geo_z = np.ascontiguousarray(
            np.vstack([g.zf_base, g.zf_cw_t, g.zf_cw_b, g.zf_geo, g.zf_width, g.zf_cos, np.zeros(nzf)]), dtype=f64
        )
        geo_v = np.ascontiguousarray(
            np.vstack([g.vtf_base, g.vtf_cw_t, g.vtf_cw_b, g.vtf_geo, np.zeros(g.vtf_p.size)]).reshape(5, -1),
            dtype=f64,
        )
        node = np.ascontiguousarray(np.vstack([solver._bt, solver._bb, w_force, w_moment]), dtype=f64)
        comp, wc = compact_numbering(g)
        cav = {"none": CAV_NONE, "gumbel": CAV_GUMBEL, "reynolds": CAV_REYNOLDS}[solver.cavitation]
        ints = np.array([g.bandwidth, wc, cav, 1 if solver.wedge else 0], dtype=np.int64)
        n = g.n
        self.consts = np.array([solver.h_floor, solver.mu, 0.0, radius_m, pin_offset_m])
        self.book = np.zeros(N_BOOK)
        # the last good stage-1 solution (what `DirectFilm._sol1` reads); the rest of the tuple is work space
        self.p1, self.hn1, self.hz1 = np.zeros(n), np.zeros(n), np.zeros(nzf)
        self.free1 = np.zeros(n, dtype=np.bool_)
        i64, b1 = np.int64, np.bool_
        n_work, n_bwork = work_sizes(n, nzf, g.vtf_p.size, comp, wc)
        self.arrays = (
            geo_n, geo_z, geo_v, node, g.zf_p.astype(i64), g.zf_q.astype(i64), g.vtf_p.astype(i64),
            g.vtf_q.astype(i64), comp, ints, np.ascontiguousarray(g.fixed, dtype=b1), np.zeros(n, dtype=b1),
            np.zeros(n, dtype=b1), self.free1, self.consts, np.zeros(5), np.zeros(n), np.zeros(n), np.zeros(nzf),
            np.zeros(N_RES), self.book, self.p1, self.hn1, self.hz1, np.ascontiguousarray(w_details, dtype=f64),
            np.zeros(n_work), np.zeros(n_bwork, dtype=b1),
        )  # fmt: skip
        self._out = np.zeros(14)

    def reset(self) -> None:
        """No warm cavitation set, no stage-1 solution, no last good output; the counts stay."""
        self.consts[2] = 0.0
        self.book[:14] = 0.0
        self.book[B_HAS1] = 0.0

    def fail_every(self, k: int) -> None:
        """Fault injection for tests: every k-th call from now on fails as a lost definiteness (0: never)."""
        self.book[B_FAIL_EVERY] = float(k)

    def evaluate(self, e_t: float, e_b: float, v_t: float, v_b: float, u: float, jac: bool) -> list[float]:
        """`film_eval` at one state: the stage-1 tuple's 14 values with jac, else (F_h, M_h, F_f, M_f)."""
        out = self._out
        film_eval(self.arrays, e_t, e_b, v_t, v_b, u, jac, out)
        return out.tolist() if jac else out[:4].tolist()


def empty_kernel_film() -> tuple[Any, ...]:
    """An `arrays` tuple of the right types and no content: what the integrator passes where no compiled
    direct film is used (its kernel is compiled once for one argument type)."""
    f, i, b = np.zeros((1, 1)), np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.bool_)
    return (f, f, f, f, i, i, i, i, i, i, b, b, b, b, *(np.zeros(1) for _ in range(10)), f, np.zeros(1), b)
