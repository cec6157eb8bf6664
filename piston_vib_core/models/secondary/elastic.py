"""The elastic skirt: the Reynolds film on a skirt that yields to it (docs/secondary.md, section 4.4).

The film pressure pushes the skirt away from the liner, so the film is

    h = h_rigid + delta,   delta = C p   (quasi-static: the skirt's own mass and damping left out),

C [m/Pa] the skirt's compliance on the film grid (`SkirtCompliance`): `winkler`, every point receding by
p R^2 / (E t), the membrane compliance of a ring of radius R and wall t under a uniform pressure (hoop
stress p R / t); or `file`, an FE tool's flexibility matrix (`compliance_file`) resampled onto the grid.
The squeeze term keeps the rigid skirt's dh/dt: the deformation's own rate is left out.

The coupled film r(p) = K(h(p)) p - f(h(p)) = 0 (h in the conductances and the wedge flux, at the
faces from the nodes' delta) is solved by a semismooth Newton method, J = K + (dr/dh) C on the free
nodes, the Swift-Stieber set updated after each step by the rigid film's rule; from p = 0 the first
Newton step is the rigid solution. The adjoint lambda = J^-T w gives the film's exact Jacobians the
rigid film gets from K^-1 w. C = 0 (`none`) never comes here: the rigid solver runs as it is.
"""

from __future__ import annotations

import contextlib
import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.interpolate import LinearNDInterpolator
from scipy.linalg import lu_factor, lu_solve, solve_banded

from ...params import ParameterError
from .compliance_file import read_compliance_csv
from .geometry import FilmGrid
from .params import SecondaryParams

if TYPE_CHECKING:
    from .reynolds import FilmSolution, ReynoldsSolver

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]
MAX_NEWTON_ITERATIONS = 100
MAX_HALVINGS = 30
NEWTON_STEP_TOLERANCE = 1e-10  # of the largest pressure: Newton converges quadratically, the next step is ~0


def winkler_compliance_m_per_pa(params: SecondaryParams) -> float:
    """R^2 / (E t) [m/Pa]: the radial give of a ring of radius R, wall t, modulus E under a uniform pressure."""
    return params.piston_radius_m**2 / (params.skirt_modulus_pa * params.skirt_wall_thickness_m)


class SkirtCompliance:
    """delta = C p on the film grid [m/Pa]: `diagonal` (n,) for winkler, or a full `matrix` (n, n)."""

    def __init__(self, diagonal: FloatArray | None = None, matrix: FloatArray | None = None):
        assert (diagonal is None) != (matrix is None)
        self.diagonal = diagonal
        self.matrix = matrix

    @classmethod
    def from_params(cls, params: SecondaryParams, grid: FilmGrid) -> SkirtCompliance | None:
        """None for `skirt_compliance: none` (the rigid skirt)."""
        if params.skirt_compliance == "none":
            return None
        if params.skirt_compliance == "winkler":
            return cls(diagonal=np.full(grid.n, winkler_compliance_m_per_pa(params)))
        assert params.skirt_compliance_file is not None  # SecondaryParams checks it
        return cls(matrix=resampled_matrix(params.skirt_compliance_file, grid))

    def deflection_m(self, p: FloatArray) -> FloatArray:
        if self.diagonal is not None:
            return np.asarray(self.diagonal * p)
        assert self.matrix is not None
        return np.asarray(self.matrix @ p)


def mirrored_vt_rad(vt_rad: FloatArray) -> FloatArray:
    """-vt read into [-pi/2, 3pi/2): where a half-domain node's mirror image lies on the skirt."""
    return np.asarray(np.mod(-vt_rad + 0.5 * math.pi, 2.0 * math.pi) - 0.5 * math.pi)


def resampled_matrix(path: str, grid: FilmGrid) -> FloatArray:
    """The FE flexibility matrix [m/N] of `path` as C [m/Pa] on the film grid's nodes.

    P (n x m) interpolates linearly from the FE nodes to the grid nodes (per pad, on a Delaunay mesh of
    that pad's FE nodes); the pressure of grid node i on its area A_i (the half domain's) and on the mirror
    half's loads the FE nodes around both images, so C_grid = P C_FE (P + P_mirror)^T diag(A).

    Raises
    ------
    ParameterError
        `skirt_compliance_file`, when a grid node (or its mirror image) lies outside its pad's FE nodes.
    """
    fe = read_compliance_csv(path)
    p_own = _interpolation(fe.vt_rad, fe.z_m, grid.vt, grid.z, grid, path)
    p_mirror = _interpolation(fe.vt_rad, fe.z_m, mirrored_vt_rad(grid.vt), grid.z, grid, path)
    return np.asarray(p_own @ fe.matrix_m_per_n @ (p_own + p_mirror).T * grid.area[None, :])


def _pad_of(vt_rad: FloatArray, full: bool) -> FloatArray:
    """0 thrust (|vt| < pi/2), 1 anti-thrust; one domain on a full circumference."""
    if full:
        return np.zeros(vt_rad.size, dtype=int)
    return np.asarray((vt_rad >= 0.5 * math.pi).astype(int))


def _interpolation(
    fe_vt: FloatArray, fe_z: FloatArray, vt: FloatArray, z: FloatArray, grid: FilmGrid, path: str
) -> FloatArray:
    full = grid.geom.full_circumference
    fe_pad, pad = _pad_of(fe_vt, full), _pad_of(vt, full)
    r = grid.geom.radius_m
    out = np.zeros((vt.size, fe_vt.size))
    for k in np.unique(pad):
        cols = np.flatnonzero(fe_pad == k)
        rows = np.flatnonzero(pad == k)
        name = "thrust" if k == 0 and not full else ("anti-thrust" if k == 1 else "skirt")
        if cols.size < 3:
            raise ParameterError(
                "skirt_compliance_file", path, f"has {cols.size} nodes on the {name} pad: at least 3 are needed there"
            )
        pts = np.column_stack([r * fe_vt[cols], fe_z[cols]])  # arc length, so that the mesh is not skewed
        try:
            interp = LinearNDInterpolator(pts, np.eye(cols.size))
        except Exception as exc:  # scipy's Qhull error: all nodes on a line, say
            raise ParameterError(
                "skirt_compliance_file", path, f"its {name} pad's nodes do not span an area ({type(exc).__name__})"
            ) from None
        w = interp(np.column_stack([r * vt[rows], z[rows]]))
        outside = np.isnan(w).any(axis=1)
        if outside.any():
            i = rows[int(np.argmax(outside))]
            raise ParameterError(
                "skirt_compliance_file",
                path,
                f"does not cover the film grid: {int(outside.sum())} grid points of the {name} pad lie outside its FE "
                f"nodes, e.g. vt = {math.degrees(vt[i]):.2f} deg, z = {z[i] * 1e3:.3f} mm",
            )
        out[np.ix_(rows, cols)] = w
    return out


# --- the coupled solve ------------------------------------------------------------------------------
def _films(
    solver: ReynoldsSolver, rigid: tuple[FloatArray, FloatArray, FloatArray], delta: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, BoolArray, BoolArray]:
    """(h at nodes, z faces, vt faces, clipped at h_floor; live z faces, live vt faces) of the deformed skirt."""
    g = solver.grid
    floor = solver.h_floor
    hn0, hz0, hv0 = rigid
    hz_raw = hz0 + 0.5 * (delta[g.zf_p] + delta[g.zf_q])
    hv_raw = hv0 + 0.5 * (delta[g.vtf_p] + delta[g.vtf_q])
    return (
        np.maximum(hn0 + delta, floor),
        np.maximum(hz_raw, floor),
        np.maximum(hv_raw, floor),
        hz_raw > floor,
        hv_raw > floor,
    )


class _State(NamedTuple):
    """The coupled film at one pressure p: its residual r = K(h) p - f(h) and what it was made of."""

    r: FloatArray
    f: FloatArray
    hz: FloatArray  # films at the z faces and vt faces (deformed, clipped) and where they are above h_floor
    hv: FloatArray
    live_z: BoolArray
    live_v: BoolArray
    diag: FloatArray  # K's diagonal and face conductances
    gv: FloatArray
    gz: FloatArray


def _state(
    solver: ReynoldsSolver, comp: SkirtCompliance, rigid: tuple[FloatArray, FloatArray, FloatArray], p: FloatArray,
    v_t: float, v_b: float, u: float,
) -> _State:  # fmt: skip
    g = solver.grid
    _, hz, hv, live_z, live_v = _films(solver, rigid, comp.deflection_m(p))
    gv, gz = g.vtf_geo * hv**3, g.zf_geo * hz**3
    diag = solver.diagonal(gv, gz)
    f = v_t * solver._bt + v_b * solver._bb + u * solver.wedge_basis(hz)
    return _State(solver.apply(p, diag, gv, gz) - f, f, hz, hv, live_z, live_v, diag, gv, gz)


def _face_terms(
    solver: ReynoldsSolver, p: FloatArray, st: _State, u: float
) -> list[tuple[IntArray, IntArray, FloatArray, FloatArray, FloatArray]]:
    """Per face type (z faces, vt faces): (P, Q, conductance g, a_P, a_Q), a = dr/dh at the face x dh/d(delta)
    of either node (1/2 where the face's film is above h_floor, else 0)."""
    g = solver.grid
    out = []
    for fp, fq, geo, h, cond, live, wedge in (
        (g.zf_p, g.zf_q, g.zf_geo, st.hz, st.gz, st.live_z, solver.wedge),
        (g.vtf_p, g.vtf_q, g.vtf_geo, st.hv, st.gv, st.live_v, False),
    ):
        if fp.size == 0:
            continue
        dg = 3.0 * geo * h * h * (p[fp] - p[fq])  # d(g (p_P - p_Q))/dh
        a_p, a_q = dg, -dg
        if wedge and u != 0.0:  # r = K p - U f_u: f_u gains 6 mu w h at Q and loses it at P
            flux = 6.0 * solver.mu * g.zf_width * u
            a_p, a_q = a_p + flux, a_q - flux
        half = 0.5 * live
        out.append((fp, fq, cond, a_p * half, a_q * half))
    return out


def _one_blas_thread() -> contextlib.AbstractContextManager[object]:
    """BLAS on one thread for the dense LU of a few hundred unknowns: OpenBLAS's threads made it 10x slower
    on a busy 2-core machine (60 ms against 5 ms for 225 free nodes, measured). threadpoolctl where it is
    installed (the virtualenv pins it); without it the LU runs as BLAS decides, with the same results."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return contextlib.nullcontext()
    return threadpool_limits(limits=1, user_api="blas")


class _Jacobian:
    """J = K + (dr/d delta) C on the free nodes (fixed and cavitated nodes as identity rows), factored.

    A diagonal C (winkler) keeps K's band (bandwidth = nodes per block row): LAPACK's banded LU
    (`solve_banded`). A full C (file) makes J dense: LAPACK's LU."""

    def __init__(self, solver: ReynoldsSolver, comp: SkirtCompliance, st: _State, p: FloatArray, u: float,
                 free: BoolArray, picard: bool = False):  # fmt: skip
        g = solver.grid
        n, bw = g.n, g.bandwidth
        terms = _face_terms(solver, p, st, u)
        self.free = free
        self.bw = bw
        self._lu: tuple[FloatArray, IntArray] | None = None
        self._idx = np.flatnonzero(free)
        if comp.diagonal is not None or picard:
            c = np.zeros(n) if picard or comp.diagonal is None else comp.diagonal
            ab = np.zeros((2 * bw + 1, n))  # ab[bw + i - j, j] = J[i, j]
            ab[bw] = st.diag
            for fp, fq, cond, a_p, a_q in terms:
                d = int(fq[0] - fp[0])  # 1 (vt faces) or nodes per block row (z faces)
                ab[bw - d, fq] += a_p * c[fq] - cond  # J[P, Q]
                ab[bw + d, fp] += a_q * c[fp] - cond  # J[Q, P]
                ab[bw] += np.bincount(fp, a_p * c[fp], minlength=n) + np.bincount(fq, a_q * c[fq], minlength=n)
            rows = np.arange(n)[None, :] + np.arange(-bw, bw + 1)[:, None]
            keep = (rows >= 0) & (rows < n)
            keep &= free[np.clip(rows, 0, n - 1)] & free[None, :]
            ab = np.where(keep, ab, 0.0)
            ab[bw, ~free] = 1.0
            self._band = ab
        else:
            assert comp.matrix is not None
            j = np.zeros((n, n))
            j[np.arange(n), np.arange(n)] = st.diag
            d_rows: list[IntArray] = []
            d_cols: list[IntArray] = []
            d_vals: list[FloatArray] = []
            for fp, fq, cond, a_p, a_q in terms:
                j[fp, fq] -= cond  # no face twice within a type: plain fancy indexing
                j[fq, fp] -= cond
                d_rows += [fp, fp, fq, fq]
                d_cols += [fp, fq, fp, fq]
                d_vals += [a_p, a_p, a_q, a_q]
            d = sp.csr_matrix((np.concatenate(d_vals), (np.concatenate(d_rows), np.concatenate(d_cols))), shape=(n, n))
            j += d @ comp.matrix  # D is sparse (4 entries per face): D C costs nnz(D) n, not n^3
            with _one_blas_thread():
                self._lu = lu_factor(j[np.ix_(self._idx, self._idx)], check_finite=False)

    def solve(self, b: FloatArray, transpose: bool = False) -> FloatArray:
        """J x = b (J^T x = b) on the free nodes, x = 0 elsewhere; b (n,) or (n, k)."""
        b = np.where(self.free if b.ndim == 1 else self.free[:, None], b, 0.0)
        if self._lu is not None:
            out = np.zeros_like(b)
            out[self._idx] = lu_solve(self._lu, b[self._idx], trans=1 if transpose else 0, check_finite=False)
            return out
        ab, bw = self._band, self.bw
        if transpose:  # J^T[i, j] = J[j, i]: row k of its band is row 2 bw - k of J's, shifted by k - bw
            abt = np.zeros_like(ab)
            n = ab.shape[1]
            for k in range(2 * bw + 1):
                s = k - bw
                if s >= 0:
                    abt[k, : n - s] = ab[2 * bw - k, s:]
                else:
                    abt[k, -s:] = ab[2 * bw - k, : n + s]
            ab = abt
        return np.asarray(solve_banded((bw, bw), ab, b, check_finite=False))


def solve_elastic(
    solver: ReynoldsSolver,
    e_t: float,
    e_b: float,
    v_t: float,
    v_b: float,
    u: float,
    warm: bool,
    adjoint: FloatArray | None,
) -> FilmSolution:
    """The film on the elastic skirt at one state (`ReynoldsSolver.solve` with a compliance comes here).

    Warm-started from the last call's pressure and cavitated set. Never raises on non-convergence: the last
    iterate comes back with converged = False.
    """
    from .reynolds import FilmSolution

    g = solver.grid
    comp = solver.compliance
    assert comp is not None
    rigid = (g.film_at_nodes(e_t, e_b), g.film_at_z_faces(e_t, e_b), g.film_at_vt_faces(e_t, e_b))
    fixed = g.fixed
    none = solver.cavitation == "none"
    warm_p, warm_cav = solver.warm_elastic if warm else (None, None)
    cav = np.zeros(g.n, dtype=bool) if warm_cav is None or none else warm_cav.copy()
    free = ~(fixed | cav)
    p = np.zeros(g.n) if warm_p is None else np.where(free, warm_p, 0.0)
    st = _state(solver, comp, rigid, p, v_t, v_b, u)
    solves = 0
    converged = False
    # Semismooth Newton: one linearised solve per iteration on the current free set, then the set is
    # updated as in the rigid film's active set (a free node below 0 cavitates, a cavitated one whose
    # multiplier r turned negative refills); done when the set holds and the step is ~0.
    for _ in range(MAX_NEWTON_ITERATIONS):
        rhs = -np.where(free, st.r, 0.0)
        try:
            step = _Jacobian(solver, comp, st, p, u, free).solve(rhs)
            if not np.all(np.isfinite(step)):
                raise np.linalg.LinAlgError("singular")
        except (ValueError, np.linalg.LinAlgError):  # J singular far from the solution: a Picard step
            step = _Jacobian(solver, comp, st, p, u, free, picard=True).solve(rhs)
        solves += 1
        # damped: halve the step while it raises the free nodes' residual (far from the solution only)
        r_norm = float(np.abs(rhs).max())
        for _ in range(MAX_HALVINGS):
            trial = _state(solver, comp, rigid, p + step, v_t, v_b, u)
            if float(np.abs(np.where(free, trial.r, 0.0)).max()) <= r_norm:
                break
            step = 0.5 * step
        else:  # no halving helped: take the last, smallest step, with its own state
            trial = _state(solver, comp, rigid, p + step, v_t, v_b, u)
        p, st = p + step, trial
        small = np.abs(step).max() <= NEWTON_STEP_TOLERANCE * (np.abs(p).max() or 1.0)
        if none:
            if small:
                converged = True
                break
            continue
        # a cavitated node's multiplier is its residual (its p is held at 0)
        scale_f = float(np.abs(st.f).max()) or 1.0
        scale_p = float(np.abs(p).max()) or 1.0
        new_cav = ~fixed & ((cav & (st.r >= -1e-11 * scale_f)) | (~cav & (p < -1e-13 * scale_p)))
        if small and np.array_equal(new_cav, cav):
            converged = True
            break
        if not np.array_equal(new_cav, cav):
            cav = new_cav
            free = ~(fixed | cav)
            p = np.where(free, p, 0.0)
            st = _state(solver, comp, rigid, p, v_t, v_b, u)
    solver.stats["solves"] += solves
    if not converged:
        solver.stats["not_converged"] += 1
    free = ~(fixed | cav)
    p = np.where(free, p if none else np.maximum(p, 0.0), 0.0)
    solver.warm_elastic = (p.copy(), cav.copy())
    delta = comp.deflection_m(p)
    hn = _films(solver, rigid, delta)[0]
    st = _state(solver, comp, rigid, p, v_t, v_b, u)
    f_u = solver.wedge_basis(st.hz)
    adj = None
    if adjoint is not None:
        adj = _Jacobian(solver, comp, st, p, u, free).solve(adjoint, transpose=True)
        solves += 1
    return FilmSolution(
        p, np.zeros((g.n, 0)), free, hn, st.hz, solves=solves, converged=converged, diag=st.diag, g_vt=st.gv,
        g_z=st.gz, adjoint_pa=adj, f_u=f_u, h_vf_m=st.hv, deflection_m=delta,
    )  # fmt: skip
