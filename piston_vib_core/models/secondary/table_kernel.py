"""The film table's lookup as a compiled kernel (`_jit.kernel`), and the node blocks it reads.

`table_eval` is the lookup of `table.TableFilm` (docs/secondary.md section 6.4): the boundary radius, the
(u, psi) coordinates, the gnomonic cube map of the velocity, the 4-D simplex (Kuhn) interpolation with its
gradient (the Jacobians), the Couette integrals. It reads the node values from `NodeBlocks`: one block per
(state, cube face) of (n_face + 1)^2 nodes x 4 outputs, NaN where a node is not yet computed, allocated
when the first node of that block is. A lookup that meets a missing node returns its index (and writes
nothing else); Python computes it with the direct solver's equations (`table.NodeStore.get`), puts it in
the blocks and repeats the lookup, so the table is filled lazily as before and its values are the same.
`table_pads` is the same lookup, at many states, of what only the outputs read: the pad loads (the nodes'
other two outputs, in blocks of their own) and the floor share (bilinear in (u, psi)); the vectorised
`table.FilmTable.outputs` is its reference (test/core/models/secondary/test_secondary_table.py holds them
together).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..._jit import inlined_kernel, kernel

FloatArray = NDArray[np.float64]
N_KERNEL_OUT = 4  # the node outputs a lookup interpolates: F_h^, M_h^, Poiseuille F_f^ and C_f^
N_PAD_OUT = 2  # the node outputs only `table_pads` reads: W_thrust^, W_anti^
# kc, the lookup's constants (`TableFilm._constants`), by position
(K_C, K_NRB, K_ONE_D, K_LR, K_RHO_MAX, K_U_MAX, K_NU_PER_UMAX, K_SCALE_U, K_NU, K_NPSI, K_NF, K_HALF,
 K_ST0, K_ST1, K_ST2, K_ST3, K_FACE_STRIDE, K_COU_SU, K_MU, K_RADIUS, K_PIN, K_NPSI_PER_PI) = range(22)  # fmt: skip
N_K = 22


class NodeBlocks:
    """The table's node values in the dense blocks the kernel reads (see the module docstring)."""

    def __init__(self, n_nodes: int, face_stride: int):
        self.face_stride = face_stride
        self.index = np.full(n_nodes // face_stride, -1, dtype=np.int64)  # block of (state, face), or -1
        self.values = np.full((16, face_stride, N_KERNEL_OUT), np.nan)
        self.pads = np.full((16, face_stride, N_PAD_OUT), np.nan)  # the same blocks' pad loads
        self.used = 0

    def put(self, node: int, vals: tuple[float, ...]) -> None:
        key, j = divmod(node, self.face_stride)
        blk = int(self.index[key])
        if blk < 0:
            if self.used == self.values.shape[0]:
                self.values = self._grown(self.values)
                self.pads = self._grown(self.pads)
            blk = self.used
            self.used += 1
            self.index[key] = blk
        self.values[blk, j, :] = vals[:N_KERNEL_OUT]
        self.pads[blk, j, :] = vals[N_KERNEL_OUT : N_KERNEL_OUT + N_PAD_OUT]

    def _grown(self, blocks: FloatArray) -> FloatArray:
        grown = np.full((2 * self.used, *blocks.shape[1:]), np.nan)
        grown[: self.used] = blocks
        return grown


# The helpers below return tuples, not arrays: a lookup allocates nothing (measured: the four small arrays a
# lookup used to allocate were a third of its time).
@kernel
def _node(index: NDArray[np.int64], values: FloatArray, node: int, fs: int) -> tuple[bool, float, float, float, float]:
    """(computed, the node's four outputs); computed False when it is not computed yet."""
    blk = index[node // fs]
    if blk < 0:
        return False, 0.0, 0.0, 0.0, 0.0
    j = node % fs
    v0 = values[blk, j, 0]
    if v0 != v0:  # NaN: not computed
        return False, 0.0, 0.0, 0.0, 0.0
    return True, v0, values[blk, j, 1], values[blk, j, 2], values[blk, j, 3]


@kernel
def _ordered(q: tuple[float, float, float, float], a: int, b: int) -> tuple[int, int]:
    """Dimensions a, b in the Kuhn walk's order: the larger fraction first, a tie to the higher dimension."""
    if q[b] > q[a] or (q[b] == q[a] and b > a):
        return b, a
    return a, b


@kernel
def _order(qu: float, qp: float, qa: float, qb: float) -> tuple[int, int, int, int]:
    """The Kuhn walk's dimension order: the fractions sorted descending, ties to the higher dimension. The
    order is strict, so the six compare-exchanges of a bubble sort give the one sorted order."""
    q = (qu, qp, qa, qb)
    o0, o1 = _ordered(q, 0, 1)
    o1, o2 = _ordered(q, o1, 2)
    o2, o3 = _ordered(q, o2, 3)
    o0, o1 = _ordered(q, o0, o1)
    o1, o2 = _ordered(q, o1, o2)
    o0, o1 = _ordered(q, o0, o1)
    return o0, o1, o2, o3


@inlined_kernel
def _cell(
    e_t: float, e_b: float, v_t: float, v_b: float, u: float, kc: FloatArray, rbl: FloatArray
) -> tuple[float, float, float, float, float, float, float, float, float, bool, int, int, float, float,
           tuple[float, float, float, float], tuple[int, int, int, int], int, int, int]:  # fmt: skip
    """Where a state falls in the table: (s the mirror's sign, e_t / c and e_b / c mirrored, r, r_b(psi),
    r_b's step in its fine table, m = |v_s|_inf, (a, b) on the cube face, radial_live (rho below rho_max),
    the (u, psi) cell iu, ip and fractions qu, qp, the four fractions, the Kuhn walk's order, the base node,
    the cube axis k, the face)."""
    c = kc[K_C]
    nrb = int(kc[K_NRB])
    nrb_f = kc[K_NRB]
    one_d, lr, rho_max, u_max = kc[K_ONE_D], kc[K_LR], kc[K_RHO_MAX], kc[K_U_MAX]
    scale_u = kc[K_SCALE_U]
    nu, npsi, nf = int(kc[K_NU]), int(kc[K_NPSI]), int(kc[K_NF])
    nu_f, npsi_f = kc[K_NU], kc[K_NPSI]
    half = kc[K_HALF]
    st0, st1, st2, st3 = int(kc[K_ST0]), int(kc[K_ST1]), int(kc[K_ST2]), int(kc[K_ST3])
    face_stride = int(kc[K_FACE_STRIDE])
    et = e_t / c
    eb = e_b / c
    psi = math.atan2(eb, et)
    s = 1.0
    if psi < 0.0:
        s = -1.0
        et, eb, v_t, v_b = -et, -eb, -v_t, -v_b
        psi = math.atan2(eb, et)
    r = math.sqrt(et * et + eb * eb)
    # boundary radius r_b(psi), linear in the fine table
    xr = psi * nrb_f / math.pi
    ir = int(xr)
    if ir >= nrb:
        ir = nrb - 1
    rb0 = rbl[ir]
    drb = rbl[ir + 1] - rb0
    rb = rb0 + (xr - ir) * drb
    rho = r / rb
    radial_live = True
    if rho >= rho_max:
        rho = rho_max
        radial_live = False
    xu = math.log1p(-rho / one_d) / lr * nu_f / u_max
    if xu > nu_f:
        xu = nu_f
    xp = psi * npsi_f / math.pi
    # direction on the gnomonic cube map of v_s = (v_t, v_b, U c / l_s)
    w3 = u * scale_u
    ax, ay, az = abs(v_t), abs(v_b), abs(w3)
    if ax >= ay and ax >= az:
        m, k, a, b = ax, 0, v_b, w3
        face = 0 if v_t >= 0.0 else 1
    elif ay >= az:
        m, k, a, b = ay, 1, v_t, w3
        face = 2 if v_b >= 0.0 else 3
    else:
        m, k, a, b = az, 2, v_t, v_b
        face = 4 if w3 >= 0.0 else 5
    if m > 0.0:
        a /= m
        b /= m
    xa = (a + 1.0) * half
    xb = (b + 1.0) * half
    # base cell, fractions and the simplex (Kuhn) walk's order
    iu = int(xu)
    if iu >= nu:
        iu = nu - 1
    ip = int(xp)
    if ip >= npsi:
        ip = npsi - 1
    ia = int(xa)
    if ia >= nf:
        ia = nf - 1
    ib = int(xb)
    if ib >= nf:
        ib = nf - 1
    qu = xu - iu
    qp = xp - ip
    qa = xa - ia
    qb = xb - ib
    order = _order(qu, qp, qa, qb)
    node = iu * st0 + ip * st1 + face * face_stride + ia * st2 + ib * st3
    return s, et, eb, r, rb, drb, m, a, b, radial_live, iu, ip, qu, qp, (qu, qp, qa, qb), order, node, k, face


@inlined_kernel
def _missing(index: NDArray[np.int64], values: FloatArray, node: int, order: tuple[int, int, int, int],
             st: tuple[int, int, int, int], fs: int) -> int:  # fmt: skip
    """-1 when every node of the simplex from `node` along `order` is computed, else the first missing one."""
    walk = node
    if not _node(index, values, walk, fs)[0]:
        return walk
    for i in range(4):
        walk += st[order[i]]
        if not _node(index, values, walk, fs)[0]:
            return walk
    return -1


@kernel
def table_eval(
    e_t: float,
    e_b: float,
    v_t: float,
    v_b: float,
    u: float,
    jac: bool,
    kc: FloatArray,
    rbl: FloatArray,
    cou: FloatArray,
    index: NDArray[np.int64],
    values: FloatArray,
    out: FloatArray,
) -> int:
    """The table's film at one state into out: with jac, (F_h, M_h, their velocity Jacobian (4), F_f, M_f
    viscous, d(F_h, M_h)/dU, their position Jacobian (4)); else (F_h, M_h, F_f, M_f). Returns -1, or the
    index of a node not yet computed (out then holds nothing)."""
    s, et, eb, r, rb, drb, m, a, b, radial_live, iu, ip, qu, qp, fr, order, node, k, face = _cell(
        e_t, e_b, v_t, v_b, u, kc, rbl
    )
    c = kc[K_C]
    nrb_f = kc[K_NRB]
    one_d, lr = kc[K_ONE_D], kc[K_LR]
    nu_per_umax, scale_u = kc[K_NU_PER_UMAX], kc[K_SCALE_U]
    half = kc[K_HALF]
    st = (int(kc[K_ST0]), int(kc[K_ST1]), int(kc[K_ST2]), int(kc[K_ST3]))
    fs = int(kc[K_FACE_STRIDE])
    cou_su = int(kc[K_COU_SU])
    mu, radius, dp, npsi_per_pi = kc[K_MU], kc[K_RADIUS], kc[K_PIN], kc[K_NPSI_PER_PI]
    # every node of the simplex first: a missing one is reported before any arithmetic
    miss = _missing(index, values, node, order, st, fs)
    if miss >= 0:
        return miss
    _, f0, f1, f2, f3 = _node(index, values, node, fs)
    wprev = 1.0
    acc0 = acc1 = acc2 = acc3 = 0.0
    # d F^/d x_dim and d M^/d x_dim, dim = u, psi, a, b
    g0u = g0p = g0a = g0b = g1u = g1p = g1a = g1b = 0.0
    for i in range(4):
        dim = order[i]
        frac = fr[dim]
        wj = wprev - frac
        acc0 += wj * f0
        acc1 += wj * f1
        acc2 += wj * f2
        acc3 += wj * f3
        wprev = frac
        node += st[dim]
        _, n0, n1, n2, n3 = _node(index, values, node, fs)
        if dim == 0:
            g0u, g1u = n0 - f0, n1 - f1
        elif dim == 1:
            g0p, g1p = n0 - f0, n1 - f1
        elif dim == 2:
            g0a, g1a = n0 - f0, n1 - f1
        else:
            g0b, g1b = n0 - f0, n1 - f1
        f0, f1, f2, f3 = n0, n1, n2, n3
    acc0 += wprev * f0
    acc1 += wprev * f1
    acc2 += wprev * f2
    acc3 += wprev * f3
    # Couette integrals, bilinear in (u, psi)
    j0 = iu * cou_su + ip * 2
    j1 = j0 + cou_su
    i1 = (1.0 - qu) * ((1.0 - qp) * cou[j0] + qp * cou[j0 + 2]) + qu * ((1.0 - qp) * cou[j1] + qp * cou[j1 + 2])
    i2 = (1.0 - qu) * ((1.0 - qp) * cou[j0 + 1] + qp * cou[j0 + 3]) + qu * ((1.0 - qp) * cou[j1 + 1] + qp * cou[j1 + 3])
    mu_u = mu * u
    fh = s * m * acc0
    mh = s * m * acc1
    ff = m * acc2 - mu_u * i1
    cf = s * (m * acc3 - mu_u * i2)
    mf = -radius * cf + dp * ff
    if not jac:
        out[0], out[1], out[2], out[3] = fh, mh, ff, mf
        return -1
    # velocity Jacobian of F = m F^(a, b) on the face (Euler's identity for the main axis)
    fa, fb = g0a * half, g0b * half
    ma, mb = g1a * half, g1b * half
    fk = acc0 - a * fa - b * fb
    mk = acc1 - a * ma - b * mb
    sgn = 1.0 if face % 2 == 0 else -1.0
    if k == 0:
        dft, dfb, dfw = sgn * fk, fa, fb
        dmt, dmb, dmw = sgn * mk, ma, mb
    elif k == 1:
        dft, dfb, dfw = fa, sgn * fk, fb
        dmt, dmb, dmw = ma, sgn * mk, mb
    else:
        dft, dfb, dfw = fa, fb, sgn * fk
        dmt, dmb, dmw = ma, mb, sgn * mk
    # mirror: F = s F'(v'), v'_t,b = s v_t,b -> dF/dv_t,b unchanged, dF/dU times s
    dfu = s * dfw * scale_u
    dmu = s * dmw * scale_u
    # position Jacobian through (u, psi)
    pft = pfb = pmt = pmb = 0.0
    if r > 1e-9:
        r2 = r * r
        dpsi_t, dpsi_b = -eb / r2, et / r2
        gfu, gmu = g0u * m, g1u * m
        gfp, gmp = g0p * m * npsi_per_pi, g1p * m * npsi_per_pi
        pft = gfp * dpsi_t
        pfb = gfp * dpsi_b
        pmt = gmp * dpsi_t
        pmb = gmp * dpsi_b
        if radial_live:  # rho = r / r_b below rho_max
            rho = r / rb
            drb_dpsi = drb * nrb_f / math.pi
            drho_t = (et / r) / rb - rho * drb_dpsi / rb * dpsi_t
            drho_b = (eb / r) / rb - rho * drb_dpsi / rb * dpsi_b
            dxu = nu_per_umax * (-1.0 / ((one_d - rho) * lr))
            pft += gfu * dxu * drho_t
            pfb += gfu * dxu * drho_b
            pmt += gmu * dxu * drho_t
            pmb += gmu * dxu * drho_b
        pft /= c
        pfb /= c
        pmt /= c
        pmb /= c
    out[0], out[1], out[2], out[3], out[4], out[5], out[6] = fh, mh, dft, dfb, dmt, dmb, ff
    out[7], out[8], out[9], out[10], out[11], out[12], out[13] = mf, dfu, dmu, pft, pfb, pmt, pmb
    return -1


@kernel
def table_pads(
    e_t: FloatArray,
    e_b: FloatArray,
    v_t: FloatArray,
    v_b: FloatArray,
    u: FloatArray,
    kc: FloatArray,
    rbl: FloatArray,
    floor: FloatArray,
    index: NDArray[np.int64],
    values: FloatArray,
    pads: FloatArray,
    at: NDArray[np.int64],
    out: FloatArray,
) -> int:
    """out[i] = (W_thrust [N], W_anti [N], floor share) for the states i = at[0], ... (arrays of n): the
    lookup of `table_eval` on the pad loads, and the floor share bilinear in (u, psi) (floor: its (n_u + 1)
    x (n_psi + 1) values, flat). Returns -1 when done, or the index of a node not yet computed (at[0] is
    then the state that met it: fill the node and call again)."""
    st = (int(kc[K_ST0]), int(kc[K_ST1]), int(kc[K_ST2]), int(kc[K_ST3]))
    fs = int(kc[K_FACE_STRIDE])
    n_psi1 = int(kc[K_COU_SU]) // 2
    for i in range(at[0], e_t.size):
        s, _, _, _, _, _, m, _, _, _, iu, ip, qu, qp, fr, order, node, _, _ = _cell(
            e_t[i], e_b[i], v_t[i], v_b[i], u[i], kc, rbl
        )
        miss = _missing(index, values, node, order, st, fs)
        if miss >= 0:
            at[0] = i
            return miss
        blk = index[node // fs]
        w0, w1 = pads[blk, node % fs, 0], pads[blk, node % fs, 1]
        wprev = 1.0
        acc0 = acc1 = 0.0
        for j in range(4):
            dim = order[j]
            wj = wprev - fr[dim]
            acc0 += wj * w0
            acc1 += wj * w1
            wprev = fr[dim]
            node += st[dim]
            blk = index[node // fs]
            w0, w1 = pads[blk, node % fs, 0], pads[blk, node % fs, 1]
        acc0 = (acc0 + wprev * w0) * m
        acc1 = (acc1 + wprev * w1) * m
        j0 = iu * n_psi1 + ip
        j1 = j0 + n_psi1
        out[i, 0], out[i, 1] = (acc1, acc0) if s < 0.0 else (acc0, acc1)
        out[i, 2] = (1.0 - qu) * (1.0 - qp) * floor[j0] + qu * (1.0 - qp) * floor[j1] + (1.0 - qu) * qp * floor[
            j0 + 1] + qu * qp * floor[j1 + 1]  # fmt: skip
    at[0] = e_t.size
    return -1
