"""The real-time film of `film_solver: table` (docs/secondary.md, section 6).

At fixed skirt-end eccentricities the film pressure is positively homogeneous of degree one in the
velocity vector v = (e_t', e_b', U) (the right-hand side is linear in v; clipping and the
complementarity problem keep p(k v) = k p(v) for k > 0), so every film output X (force, moment,
Poiseuille friction and its cos moment, pad loads) is X(v) = |v_s|_inf X^(eps, v_s / |v_s|_inf), with
v_s = (e_t', e_b', U c / l_s) the velocity scaled so its parts are alike. The table holds X^:

- eccentricities in polar coordinates of the (eps_t, eps_b) plane, the radius normalised by the boundary
  of the reachable region (where the min film is zero), rho = r / r_b(psi); nodes uniform in
  u = ln(1 - rho / (1 + d)) / ln(d / (1 + d)), d = h_floor / c (geometric in the distance to the wall)
  up to rho = 1 + d/2; psi in [0, pi] (the other half by the thrust/anti-thrust mirror symmetry);
- directions on the gnomonic cube map of v_s (6 faces, (a, b) uniform in [-1, 1]): on a face X^ is
  exactly piecewise linear in (a, b) (the solution is piecewise linear in v), so linear interpolation
  errs only where the cavitation boundary sweeps the skirt;
- 4-D simplex (Kuhn) interpolation, 5 nodes per lookup (`table_kernel.table_eval`, compiled); the
  interpolant's gradient gives the velocity Jacobian (Euler's identity on the face) and the position
  Jacobian for the integrator.
Couette shear needs no pressure solve: integral(1/h_f dA) and integral(cos vt / h_f dA) are tabulated over
(u, psi) in full (2-D, bilinear); contact is computed directly (`contact`). A state beyond the table
(rho > 1 + d/2: film below -h_floor/2 at the wall, deep in asperity contact) is evaluated at its edge.

Nodes are filled lazily: the first lookup that needs a node computes it exactly with the direct
solver's equations and grid (gumbel from the state's three basis responses, reynolds by the active set
method, compiled where numba is: `NodeStore`), so only the part of the 4-D space a run visits is ever
computed (about 3000 nodes for the cycles of either preset; the full grid would be 1.5 million). Nodes are
cached on disk in `secondary_film_<key hash>.npz` under the cache directory, with the full key (everything the film
depends on, see `table_key`) stored inside and compared on load; a file whose key, shapes or values do
not match, or that cannot be read, is ignored and replaced, never trusted. Saving merges with what the
file holds at that moment (atomic rename), so concurrent runs only add nodes.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ... import _jit
from . import table_kernel as tk
from .geometry import FilmGrid, thermal_drop_ends_m
from .params import SecondaryParams
from .reynolds import MAX_ACTIVE_SET_ITERATIONS, ReynoldsSolver
from .reynolds_kernel import R_FINITE, R_SOLVES, CompiledFilmStage, film_stage

FloatArray = NDArray[np.float64]
TABLE_VERSION = 1
N_OUT = 6  # F_h, M_h, Poiseuille F_f, Poiseuille C_f, W_thrust, W_anti


@dataclass(frozen=True)
class TableResolution:
    """Nodes of the table: radial u intervals, psi intervals over [0, pi], cells per cube-face edge."""

    n_u: int = 48
    n_psi: int = 32
    n_face: int = 32


def default_cache_dir() -> Path:
    """$XDG_CACHE_HOME/piston_vib (default ~/.cache/piston_vib)."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "piston_vib"


def table_key(params: SecondaryParams, res: TableResolution) -> dict[str, Any]:
    """Everything the table depends on (the film equations, its grid, the table's own resolution)."""
    p = params
    key = {
        "version": TABLE_VERSION,
        "piston_radius_m": p.piston_radius_m,
        "skirt_length_m": p.skirt_length_m,
        "clearance_m": p.clearance_m,
        "skirt_top_from_pin_m": p.skirt_top_from_pin_m,
        "skirt_profile": p.skirt_profile,
        "skirt_barrel": [p.skirt_barrel_crown_from_top_m, p.skirt_barrel_drop_top_m, p.skirt_barrel_drop_bottom_m]
        if p.skirt_profile == "barrel"
        else None,
        "skirt_profile_table": [list(x) for x in p.skirt_profile_table]
        if p.skirt_profile == "table" and p.skirt_profile_table is not None
        else None,
        "skirt_ovality_m": p.running_ovality_m,  # the cold one unless thermal_profile is linear
        "skirt_arc_rad": p.skirt_arc_rad,
        "film_min_thickness_m": p.film_min_thickness_m,
        "viscosity_pa_s": p.viscosity,
        "cavitation_model": p.cavitation_model,
        "film_flow": p.film_flow,
        "film_wedge": p.film_wedge,
        "grid": [p.grid_circumferential, p.grid_axial],
        "resolution": [res.n_u, res.n_psi, res.n_face],
    }
    if p.thermal_profile != "off":  # only then: the keys of every cold table stay what they were
        key["thermal_drop_m"] = list(thermal_drop_ends_m(p))
    return key


def key_hash(key: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:20]


# --- coordinates ------------------------------------------------------------------------------------
class TableCoordinates:
    """Maps (eps_t, eps_b) to (u, psi) and back; r_b(psi) tabulated finely for the runtime."""

    N_RB = 2048

    def __init__(self, params: SecondaryParams, grid: FilmGrid):
        geom = grid.geom
        c = geom.clearance_m
        z = np.linspace(0.0, geom.length_m, 4001)
        a = (c + geom.profile.drop_m(z) + min(0.0, 0.5 * geom.ovality_m)) / c
        self.psi_rb = np.linspace(0.0, math.pi, self.N_RB + 1)
        wb = z / geom.length_m
        rb = np.empty(self.psi_rb.size)
        for i, ps in enumerate(self.psi_rb):
            d = np.abs(math.cos(ps) * (1.0 - wb) + math.sin(ps) * wb)
            rb[i] = float(np.min(np.where(d > 1e-12, a / np.maximum(d, 1e-300), np.inf)))
        self.rb = rb
        self.d = params.film_min_thickness_m / c
        self.log_ratio = math.log(self.d / (1.0 + self.d))  # u = ln(1 - rho/(1+d)) / log_ratio
        self.rho_max = 1.0 + 0.5 * self.d
        self.u_max = math.log1p(-self.rho_max / (1.0 + self.d)) / self.log_ratio

    def rho_of_u(self, u: FloatArray) -> FloatArray:
        return np.asarray((1.0 + self.d) * (1.0 - np.exp(u * self.log_ratio)))

    def r_b(self, psi: FloatArray) -> FloatArray:
        return np.asarray(np.interp(psi, self.psi_rb, self.rb))

    def eps_of(self, u: FloatArray, psi: FloatArray) -> tuple[FloatArray, FloatArray]:
        r = self.rho_of_u(u) * self.r_b(psi)
        return np.asarray(r * np.cos(psi)), np.asarray(r * np.sin(psi))


# --- nodes ------------------------------------------------------------------------------------------
class NodeStore:
    """Table nodes computed on first use with the direct solver's equations, kept in memory and on disk.

    A node is one (u, psi) state and one cube-map direction; its values are the six outputs at the
    unit-max-norm direction (F^ = X(v_s) for |v_s|_inf = 1). gumbel: the three basis responses of the
    state (one banded solve, cached per state) give every direction as w . max(X v, 0); reynolds: the
    active set method from that direction's gumbel set (a subset of the Swift-Stieber free set).
    """

    MAX_STATES = 256  # assembled states kept (bounded LRU)

    def __init__(self, params: SecondaryParams, res: TableResolution, grid: FilmGrid, coords: TableCoordinates,
                 compiled: bool | None = None):  # fmt: skip
        self.params = params
        self.res = res
        self.grid = grid
        self.coords = coords
        self.solver = ReynoldsSolver(params, grid)
        g = grid
        zt = g.geom.top_from_pin_m
        self._w_static = np.stack([-g.weight * g.cos, -g.weight * g.cos * (zt - g.z), g.weight * g.thrust_share,
                                   g.weight * (1.0 - g.thrust_share)])  # fmt: skip
        self.values: dict[int, tuple[float, ...]] = {}
        self.fresh: list[int] = []  # nodes computed since the last save
        self.solves = 0
        self._states: dict[int, tuple[Any, ...]] = {}
        nf = res.n_face + 1
        self._per_state = 6 * nf * nf
        self._scale_u = g.geom.clearance_m / g.geom.length_m
        self.u_nodes = np.linspace(0.0, coords.u_max, res.n_u + 1)
        self.psi_nodes = np.linspace(0.0, math.pi, res.n_psi + 1)
        # reynolds' active set compiled (reynolds_kernel.film_stage, from the same start) where numba compiles
        # it; the numpy loop of `compute` is its reference and the path without numba
        use = (_jit.COMPILED if compiled is None else compiled) and self.solver.cavitation == "reynolds"
        self._fk = (
            CompiledFilmStage(self.solver, self._w_static[0], self._w_static[1], np.zeros((6, g.n)), 0.0, 0.0).arrays
            if use and self.solver.compliance is None
            else None
        )

    def direction(self, d: int) -> FloatArray:
        """Physical (e_t', e_b', U) of cube-map direction d (face, ia, ib)."""
        nf = self.res.n_face
        face, rest = divmod(d, (nf + 1) ** 2)
        ia, ib = divmod(rest, nf + 1)
        a, b = -1.0 + 2.0 * ia / nf, -1.0 + 2.0 * ib / nf
        k, sign = divmod(face, 2)
        v = [a, b]
        v.insert(k, -1.0 if sign else 1.0)
        return np.array([v[0], v[1], v[2] / self._scale_u])

    def _state(self, si: int) -> tuple[Any, ...]:
        st = self._states.get(si)
        if st is not None:
            return st
        iu, ip = divmod(si, self.res.n_psi + 1)
        c = self.grid.geom.clearance_m
        et, eb = self.coords.eps_of(np.array(self.u_nodes[iu]), np.array(self.psi_nodes[ip]))
        ends = (float(et) * c, float(eb) * c)  # (e_t, e_b) [m]
        solver, g = self.solver, self.grid
        _, hz, _, gv, gz = solver.conductances(*ends)
        diag = solver.diagonal(gv, gz)
        f_u = solver.wedge_basis(hz)
        rhs = np.column_stack([solver._bt, solver._bb, f_u])
        cf = hz * g.zf_width
        wf = np.bincount(g.zf_q, cf, minlength=g.n) - np.bincount(g.zf_p, cf, minlength=g.n)
        cc = cf * g.zf_cos
        wc = np.bincount(g.zf_q, cc, minlength=g.n) - np.bincount(g.zf_p, cc, minlength=g.n)
        ws = self._w_static
        w = np.stack([ws[0], ws[1], wf, wc, ws[2], ws[3]])
        x = solver.solve_free(diag, gv, gz, ~g.fixed, rhs)
        self.solves += 1
        st = (diag, gv, gz, rhs, w, x, ends)
        if len(self._states) >= self.MAX_STATES:
            self._states.pop(next(iter(self._states)))
        self._states[si] = st
        return st

    def compute(self, node: int) -> tuple[float, ...]:
        si, d = divmod(node, self._per_state)
        iu = si // (self.res.n_psi + 1)
        if iu == 0 and si != 0:  # rho = 0: the same state for every psi
            out = self.get(d)
            self.values[node] = out
            return out
        diag, gv, gz, rhs, w, x, ends = self._state(si)
        v = self.direction(d)
        p = x @ v
        solver = self.solver
        p_comp = self._compiled_pressure(ends, v, ~self.grid.fixed & ~(p > 0.0)) if self._fk is not None else None
        if p_comp is not None:
            vals = w @ p_comp
        elif solver.cavitation == "none":
            vals = w @ p
        elif solver.cavitation == "gumbel":
            vals = w @ np.maximum(p, 0.0)
        else:
            fixed = self.grid.fixed
            f0 = rhs @ v
            tol_f = 1e-11 * (float(np.abs(f0).max()) or 1.0)
            cav = ~fixed & ~(p > 0.0)
            for _ in range(MAX_ACTIVE_SET_ITERATIONS):
                free = ~(fixed | cav)
                pp = solver.solve_free(diag, gv, gz, free, f0[:, None])[:, 0]
                self.solves += 1
                mult = solver.apply(pp, diag, gv, gz) - f0
                tol_p = 1e-13 * (float(np.abs(pp).max()) or 1.0)
                new = ~fixed & ((cav & (mult >= -tol_f)) | (~cav & (pp < -tol_p)))
                if np.array_equal(new, cav):
                    break
                cav = new
            vals = w @ np.where(free, np.maximum(pp, 0.0), 0.0)
        out = tuple(float(x_) for x_ in vals)
        self.values[node] = out
        self.fresh.append(node)
        return out

    def warm_up(self) -> None:
        """Load (numba: compile, or read from its cache) the compiled active set now, on the centred state: a
        live run's first node fill must not wait for it."""
        if self._fk is not None:
            x, ends = self._state(0)[5:]
            v = self.direction(0)
            self._compiled_pressure(ends, v, ~self.grid.fixed & ~(x @ v > 0.0))

    def _compiled_pressure(
        self, ends: tuple[float, float], v: FloatArray, cav0: NDArray[np.bool_]
    ) -> FloatArray | None:
        """reynolds' clipped pressure at the state's (e_t, e_b) [m] and velocity v by `film_stage`, its active
        set started from cav0 (gumbel's cavitated nodes, as the numpy loop starts); None where it failed (the
        numpy loop then)."""
        (geo_n, geo_z, geo_v, node, zf_p, zf_q, vtf_p, vtf_q, comp, ints, fixed, warm_cav, free, _, consts, state,
         p, hn, hz, res, *_, work, bwork) = self._fk  # type: ignore[misc]  # fmt: skip
        state[:] = (ends[0], ends[1], v[0], v[1], v[2])
        warm_cav[:] = cav0
        consts[2] = 1.0
        ok = film_stage(geo_n, geo_z, geo_v, zf_p, zf_q, vtf_p, vtf_q, node, fixed, ints[0], comp, ints[1], consts,
                        ints[2], ints[3] != 0, state, False, warm_cav, p, free, hn, hz, res, work, bwork)  # fmt: skip
        if not ok or res[R_FINITE] == 0.0:
            return None
        self.solves += int(res[R_SOLVES])
        return np.asarray(p)

    @property
    def new(self) -> int:
        """Nodes computed since the last save."""
        return len(self.fresh)

    def get(self, node: int) -> tuple[float, ...]:
        got = self.values.get(node)
        return got if got is not None else self.compute(node)


def couette_table(
    params: SecondaryParams, res: TableResolution, grid: FilmGrid, coords: TableCoordinates
) -> FloatArray:
    """(n_u + 1, n_psi + 1, 3): integral(1/h_f dA), integral(cos vt / h_f dA), floor share, per state."""
    g = grid
    c = g.geom.clearance_m
    u = np.linspace(0.0, coords.u_max, res.n_u + 1)
    psi = np.linspace(0.0, math.pi, res.n_psi + 1)
    uu, pp = np.meshgrid(u, psi, indexing="ij")
    et, eb = coords.eps_of(uu.ravel(), pp.ravel())
    h = g.base[None, :] - (et * c)[:, None] * g.cw_t[None, :] - (eb * c)[:, None] * g.cw_b[None, :]
    floor = params.film_min_thickness_m
    hf = np.maximum(h, floor)
    out = np.stack(
        [(g.weight / hf).sum(1), (g.weight * g.cos / hf).sum(1), ((h <= floor) * g.weight).sum(1) / g.weight.sum()], 1
    )
    return np.asarray(out.reshape(res.n_u + 1, res.n_psi + 1, 3))


# --- cache ------------------------------------------------------------------------------------------
def cache_path(params: SecondaryParams, res: TableResolution, cache_dir: str | Path | None) -> Path:
    folder = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    return folder / f"secondary_film_{key_hash(table_key(params, res))}.npz"


def read_cache_arrays(
    path: Path, key: dict[str, Any], n_nodes: int
) -> tuple[NDArray[np.int64], FloatArray, str | None]:
    """(node indices, (N, N_OUT) values, None) of a cache file, or empty arrays and the reason it is not
    used (missing: None; foreign, damaged or mismatched: the reason)."""
    empty = (np.zeros(0, dtype=np.int64), np.zeros((0, N_OUT)))
    if not path.is_file():
        return *empty, None
    try:
        with np.load(path, allow_pickle=False) as z:
            stored = json.loads(str(z["key"]))
            idx = np.array(z["nodes"])
            val = np.array(z["values"])
    except Exception as exc:  # truncated, foreign or corrupt: rebuild, never trust
        return *empty, f"unreadable ({type(exc).__name__})"
    if stored != key:
        return *empty, "key mismatch"
    if idx.ndim != 1 or val.shape != (idx.size, N_OUT) or idx.dtype.kind != "i":
        return *empty, "shape mismatch"
    if idx.size and (idx.min() < 0 or idx.max() >= n_nodes or not np.all(np.isfinite(val))):
        return *empty, "values out of range"
    return idx.astype(np.int64, copy=False), val, None


def read_cache(path: Path, key: dict[str, Any], n_nodes: int) -> tuple[dict[int, tuple[float, ...]], str | None]:
    """Node values of a cache file by node, or ({}, reason) when it is missing, foreign, damaged or mismatched."""
    idx, val, reason = read_cache_arrays(path, key, n_nodes)
    return dict(zip(idx.tolist(), map(tuple, val.tolist()), strict=True)), reason


def write_cache(path: Path, key: dict[str, Any], values: dict[int, tuple[float, ...]], n_nodes: int,
                fresh: list[int] | None = None) -> None:  # fmt: skip
    """Merge `values` with what the file holds now (another process may have added nodes), atomically.

    With `fresh` (the nodes computed since the last save) and a file that reads back, only those are
    merged into the file's arrays: the rest of `values` came from the file, which writers only add to. A
    save of one node into a 175 840-node file then takes 35-39 ms, against 202-212 ms rebuilt from every
    value (bench/secondary_throughput.py's table_save_ms, table_save_full_ms). A file that does not read
    back gets all of `values`."""
    old_idx, old_val, reason = read_cache_arrays(path, key, n_nodes)
    new = list(values) if fresh is None or reason is not None or not old_idx.size else fresh
    new_idx = np.fromiter(new, dtype=np.int64, count=len(new))
    new_val = np.array([values[k] for k in new], dtype=float).reshape(-1, N_OUT)
    keep = ~np.isin(old_idx, new_idx)
    idx = np.concatenate((old_idx[keep], new_idx))
    val = np.concatenate((old_val[keep], new_val))
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.stem, suffix=".tmp.npz", dir=path.parent)
    os.close(fd)
    try:
        np.savez(tmp, key=json.dumps(key, sort_keys=True), nodes=idx, values=val)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


# --- evaluation -------------------------------------------------------------------------------------
class FilmTable:
    """The table of one geometry: coordinates, lazily filled nodes, Couette integrals; `outputs` vectorised."""

    def __init__(self, params: SecondaryParams, res: TableResolution, grid: FilmGrid, cache_dir: str | Path | None):
        self.params = params
        self.res = res
        self.grid = grid
        self.coords = TableCoordinates(params, grid)
        self.store = NodeStore(params, res, grid, self.coords)
        self.couette = couette_table(params, res, grid, self.coords)
        self.key = table_key(params, res)
        self.path = cache_path(params, res, cache_dir)
        nf = res.n_face + 1
        self.strides = ((res.n_psi + 1) * 6 * nf * nf, 6 * nf * nf, nf, 1)  # u, psi, a, b
        self.face_stride = nf * nf
        self.n_nodes = (res.n_u + 1) * (res.n_psi + 1) * 6 * nf * nf
        values, self.rejected = read_cache(self.path, self.key, self.n_nodes)
        self.store.values.update(values)
        self.loaded = len(values)
        self.write_error: str | None = None

    def save(self) -> None:
        """Merge the nodes computed since the last save into the cache file (a read-only cache is not an error)."""
        store = self.store
        if not store.fresh:
            return
        try:
            write_cache(self.path, self.key, store.values, self.n_nodes, store.fresh)
            store.fresh = []
        except OSError as exc:
            self.write_error = str(exc)

    def _coords(
        self, e_t: FloatArray, e_b: FloatArray, v: FloatArray
    ) -> tuple[FloatArray, NDArray[np.int64], NDArray[np.bool_], FloatArray, FloatArray]:
        """(x (N, 4) grid coordinates u, psi, a, b; face; mirrored; v in the table frame; |v_s|_inf)."""
        co, res = self.coords, self.res
        c = self.params.clearance_m
        et, eb = e_t / c, e_b / c
        mir = np.arctan2(eb, et) < 0.0
        et = np.where(mir, -et, et)
        eb = np.where(mir, -eb, eb)
        vp = v.copy()
        vp[mir, 0] *= -1.0
        vp[mir, 1] *= -1.0
        r = np.hypot(et, eb)
        psi = np.arctan2(eb, et)
        rho = np.minimum(r / co.r_b(psi), co.rho_max)
        u = np.log1p(-rho / (1.0 + co.d)) / co.log_ratio
        xu = np.clip(u / co.u_max * res.n_u, 0.0, res.n_u)
        xp = np.clip(psi / math.pi * res.n_psi, 0.0, res.n_psi)
        vs = vp * np.array([1.0, 1.0, self.store._scale_u])
        av = np.abs(vs)
        rows = np.arange(av.shape[0])
        ax = np.argmax(av, axis=1)
        m = av[rows, ax]
        face = 2 * ax + (vs[rows, ax] < 0.0)
        oth = np.array([[1, 2], [0, 2], [0, 1]])[ax]
        safe = np.where(m > 0.0, m, 1.0)
        a = vs[rows, oth[:, 0]] / safe
        b = vs[rows, oth[:, 1]] / safe
        half = 0.5 * res.n_face
        x = np.stack([xu, xp, (a + 1.0) * half, (b + 1.0) * half], axis=1)
        return x, face, mir, vp, m

    def lookup(
        self, e_t: FloatArray, e_b: FloatArray, v_phys: FloatArray
    ) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
        """(outputs (N, N_OUT) in the table frame, Couette integrals (N, 3), mirrored) at N states."""
        x, face, mir, _, m = self._coords(np.asarray(e_t, float), np.asarray(e_b, float), v_phys)
        res = self.res
        top = np.array([res.n_u, res.n_psi, res.n_face, res.n_face])
        base = np.minimum(np.floor(x).astype(np.int64), top - 1)
        frac = x - base
        order = np.argsort(-frac, axis=1, kind="stable")
        strides = np.array(self.strides)
        node = base @ strides + face * self.face_stride
        fs = np.take_along_axis(frac, order, axis=1)
        w = np.concatenate([1.0 - fs[:, :1], fs[:, :3] - fs[:, 1:], fs[:, 3:]], axis=1)
        nodes = [node]
        step = strides[order]
        for k in range(4):
            nodes.append(nodes[-1] + step[:, k])
        allnodes = np.stack(nodes, 1)
        get = self.store.get
        uniq, inv = np.unique(allnodes, return_inverse=True)
        vals = np.array([get(int(q)) for q in uniq.tolist()]).reshape(-1, N_OUT)[inv.reshape(allnodes.shape)]
        out = np.einsum("nk,nkj->nj", w, vals) * m[:, None]
        cu = self.couette
        iu, ip = base[:, 0], base[:, 1]
        fu, fp = frac[:, 0:1], frac[:, 1:2]
        cou = (
            (1 - fu) * (1 - fp) * cu[iu, ip]
            + fu * (1 - fp) * cu[iu + 1, ip]
            + (1 - fu) * fp * cu[iu, ip + 1]
            + (fu * fp * cu[iu + 1, ip + 1])
        )
        return out, cou, mir

    def outputs(
        self, e_t: FloatArray, e_b: FloatArray, v_t: FloatArray, v_b: FloatArray, u: FloatArray
    ) -> dict[str, FloatArray]:
        """F_h, M_h, viscous F_f and M_f, pad loads and the floor share at N states (vectorised)."""
        uu = np.asarray(u, float)
        v = np.column_stack([np.asarray(v_t, float), np.asarray(v_b, float), uu])
        vals, cou, mir = self.lookup(np.asarray(e_t, float), np.asarray(e_b, float), v)
        s = np.where(mir, -1.0, 1.0)
        mu = self.params.viscosity
        f_f = vals[:, 2] - mu * uu * cou[:, 0]
        c_f = s * (vals[:, 3] - mu * uu * cou[:, 1])
        p = self.params
        return {
            "F_film_N": s * vals[:, 0],
            "M_film_N_m": s * vals[:, 1],
            "F_friction_viscous_N": f_f,
            "M_friction_viscous_N_m": -p.piston_radius_m * c_f + p.pin_offset_m * f_f,
            "W_thrust_N": np.where(mir, vals[:, 5], vals[:, 4]),
            "W_anti_N": np.where(mir, vals[:, 4], vals[:, 5]),
            "floor_share": cou[:, 2],
        }


class TableFilm:
    """`film_solver: table`: the integrator's film evaluator from the table (`table_kernel.table_eval`).

    Same interface as `film.DirectFilm` (stage1 with Jacobians, stage2, accept, reset, failures), and
    `pad_loads_and_floor` (`table_kernel.table_pads`, at many states) for the outputs the dynamics does not
    need. The integrator's kernel reads the arrays of `kernel_table()` itself; a node it needs for the first
    time is computed by `fill` (the direct solver's equations; a reynolds node 0.10 ms compiled, 0.34 ms by
    numpy: bench/secondary_throughput.py's node_fill_ms) and saved by `save()`.
    """

    def __init__(
        self, params: SecondaryParams, cache_dir: str | Path | None = None, resolution: TableResolution | None = None
    ):
        self.params = params
        self.res = resolution or TableResolution()
        self.grid = FilmGrid(
            ReynoldsSolver(params).geom, params.grid_circumferential, params.grid_axial, params.film_flow
        )
        self.table = FilmTable(params, self.res, self.grid, cache_dir)
        t = self.table
        co = t.coords
        r = self.res
        # the lookup's constants (table_kernel.K_*): the same values as the vectorised `FilmTable.lookup`'s
        kc = np.zeros(tk.N_K)
        kc[tk.K_C], kc[tk.K_NRB] = params.clearance_m, TableCoordinates.N_RB
        kc[tk.K_ONE_D], kc[tk.K_LR] = 1.0 + co.d, co.log_ratio
        kc[tk.K_RHO_MAX], kc[tk.K_U_MAX], kc[tk.K_NU_PER_UMAX] = co.rho_max, co.u_max, r.n_u / co.u_max
        kc[tk.K_SCALE_U] = params.clearance_m / params.skirt_length_m
        kc[tk.K_NU], kc[tk.K_NPSI], kc[tk.K_NF], kc[tk.K_HALF] = r.n_u, r.n_psi, r.n_face, 0.5 * r.n_face
        kc[tk.K_ST0], kc[tk.K_ST1], kc[tk.K_ST2], kc[tk.K_ST3] = t.strides
        kc[tk.K_FACE_STRIDE], kc[tk.K_COU_SU] = t.face_stride, (r.n_psi + 1) * 2
        kc[tk.K_MU], kc[tk.K_RADIUS], kc[tk.K_PIN] = params.viscosity, params.piston_radius_m, params.pin_offset_m
        kc[tk.K_NPSI_PER_PI] = r.n_psi / math.pi
        self._kc = kc
        self._rb = np.ascontiguousarray(co.rb)
        self._cou = np.ascontiguousarray(t.couette[..., :2].reshape(-1))
        self._floor = np.ascontiguousarray(t.couette[..., 2].reshape(-1))
        self.blocks = tk.NodeBlocks(t.n_nodes, t.face_stride)
        for node, vals in t.store.values.items():
            self.blocks.put(node, vals)
        self._out = np.empty(14)
        self.failures: dict[str, int] = {}

    @property
    def cache_info(self) -> dict[str, Any]:
        t = self.table
        return {"path": str(t.path), "loaded_nodes": t.loaded, "nodes": len(t.store.values),
                "unsaved_nodes": t.store.new, "rejected": t.rejected, "write_error": t.write_error}  # fmt: skip

    def save(self) -> None:
        self.table.save()

    def warm_up(self) -> None:
        """The node fills' compiled solve loaded now (`NodeStore.warm_up`)."""
        self.table.store.warm_up()

    def reset(self) -> None:
        return None

    def accept(self, h_s: float, e_t: float, e_b: float, u: float) -> None:
        return None

    def kernel_table(self) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.int64], FloatArray]:
        """What `table_eval` reads after its (u, v) arguments: constants, r_b, Couette integrals, node blocks."""
        return self._kc, self._rb, self._cou, self.blocks.index, self.blocks.values

    def fill(self, node: int) -> None:
        """Compute a node the kernel asked for (or take it from the store) and put it in the blocks."""
        self.blocks.put(node, self.table.store.get(node))

    def _eval(self, e_t: float, e_b: float, v_t: float, v_b: float, u: float, jac: bool) -> tuple[float, ...]:
        out = self._out
        while (miss := tk.table_eval(e_t, e_b, v_t, v_b, u, jac, *self.kernel_table(), out)) >= 0:
            self.fill(miss)
        return tuple(out[: 14 if jac else 4].tolist())

    def stage1(
        self, e_t: float, e_b: float, v_t: float, v_b: float, u: float
    ) -> tuple[float, float, float, float, float, float, float, float, float, float, float, float, float, float]:
        """(F_h, M_h, their velocity Jacobian (4), F_f, M_f viscous, d(F_h, M_h)/dU, their position Jacobian (4))."""
        return self._eval(e_t, e_b, v_t, v_b, u, True)  # type: ignore[return-value]

    def stage2(self, e_t: float, e_b: float, v_t: float, v_b: float, u: float) -> tuple[float, float, float, float]:
        """(F_h, M_h, F_f, M_f viscous)."""
        return self._eval(e_t, e_b, v_t, v_b, u, False)  # type: ignore[return-value]

    def pad_loads_and_floor(
        self, e_t: FloatArray, e_b: FloatArray, v_t: FloatArray, v_b: FloatArray, u: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(W_thrust [N], W_anti [N], floor share) at N states (`table_kernel.table_pads`; the vectorised
        `FilmTable.outputs` is its reference)."""
        et, eb, vt, vb, uu = (np.ascontiguousarray(x, dtype=float) for x in (e_t, e_b, v_t, v_b, u))
        out = np.empty((et.size, 3))
        at = np.zeros(1, dtype=np.int64)
        b = self.blocks
        while (
            miss := tk.table_pads(
                et, eb, vt, vb, uu, self._kc, self._rb, self._floor, b.index, b.values, b.pads, at, out
            )
        ) >= 0:
            self.fill(miss)
        return out[:, 0], out[:, 1], out[:, 2]
