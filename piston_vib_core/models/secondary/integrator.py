"""Time integration of the secondary motion: adaptive two-stage Rosenbrock-W (ROS2), one compiled kernel.

State y = (e_p, beta, e_p', beta'); e_p'' and beta'' from the 2x2 mass matrix (`dynamics`). Why this
scheme (docs/secondary.md, section 6): the film makes the system very stiff (m / C0 is about a
microsecond, steps are tens of microseconds) and strongly nonlinear, so it needs an L-stable implicit
method; ROS2 (Verwer et al. 1999, gamma = 1 + 1/sqrt(2)) is linearly implicit (one 2x2 solve per stage
in closed form, no Newton iteration), L-stable and second order as a W-method, i.e. with any Jacobian
approximation. The Jacobian used: the film's exact derivatives d(F_h, M_h)/d(e_p', beta') and d/d(e_p, beta) (at fixed
cavitation set, from the adjoint of the Reynolds solve, or the table's interpolant) and the contact
stiffness, and the pin friction's d/dbeta' (its tanh regularisation is stiff); the skirt friction's derivatives
are left out (small and not stiff). The film's position derivative
matters although its own mode is slow: without it the stiff velocity, which follows its quasi-static
value C^-1 F(q, t), would lag by O(h k v / C) in every step (first order). The explicit time derivative
of the right-hand side includes the drive's slope and the film's d(F_h, M_h)/dU U' (the wedge force
follows the piston speed), for the same reason.
Each stage costs one film evaluation. The embedded first-order solution y_n + h k1 gives the error
estimate h (k1 + k2) / 2, filtered through (I - gamma h J)^-1 (Shampine's stiff error filter, Hairer &
Wanner IV.8: it removes the part of the estimate in the stiff velocity mode that the step damps anyway).
The filtered estimate is controlled on all four states with absolute tolerances
atol = s (1e-4 c, 1e-4 c / l_s, 1e-4 c w, 1e-4 c w / l_s), w = max(|omega|, 100 rad/s), s the
`tolerance_scale`; step factor 0.9 err^-1/2 in [0.2, 4]. Steps end on every (virtual) sample; the forcing
is linear between samples (first-order hold, its slope in the stage right-hand sides).

The step loop is one kernel (`_jit.noalloc_kernel`: compiled with numba, without its runtime, as it allocates
nothing; interpreted without numba) on array state:
`run_points` integrates through the points with the table film or the compiled direct film, the contact and
the friction all inside it (`table_kernel.table_eval`, `reynolds_kernel.film_eval`, `contact.contact_touch` /
`contact_sums`, `friction`). What it cannot compute itself it asks Python for and is called again: a table
node not computed yet, the numpy direct film's solves (`film.DirectFilm` where the compiled one does not
apply), `exact` contact pressures, jfo's film-fraction update after an accepted step, the film
details at a recorded point. The state it keeps between calls (ys, ist, c1) is the state at the start of
the try in progress (a step's first try, or its retry with a smaller step), so a call that stops to ask
repeats that try with the answer in hand: the same arithmetic and the same sequence of film calls as one
uninterrupted run.

Skirt friction enters the forces (tan phi F_f and M_f) as evaluated at each stage; the pin friction moment
-mu_pin |F_pin| r_pin tanh(r_pin (beta' - phi') / U_r) enters the tilt's, with phi' and |F_pin| linear between
points like the drive. jfo's film fraction
moves once per accepted step (`DirectFilm.accept`, given the step's end state: the ends' eccentricities and U
there; the step is limited to a Couette CFL number of 0.5).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from ..._jit import inlined_kernel, kernel, noalloc_kernel
from .contact import F52_CODES, N_CONTACT_OUT, ContactModel, contact_sums, contact_touch
from .dynamics import MassProperties
from .friction import boundary_friction, friction_moment_n_m
from .reynolds_kernel import empty_kernel_film, film_eval
from .table_kernel import table_eval

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
GAMMA = 1.0 + 1.0 / math.sqrt(2.0)
OMEGA_FLOOR_RAD_S = 100.0
MIN_STEP_S = 1e-12
MAX_STEPS_PER_INTERVAL = 100_000


class FilmEvaluator(Protocol):
    """What the integrator needs from a film model (direct solver or table)."""

    def stage1(
        self, e_t: float, e_b: float, v_t: float, v_b: float, u: float
    ) -> tuple[float, float, float, float, float, float, float, float, float, float, float, float, float, float]: ...

    def stage2(self, e_t: float, e_b: float, v_t: float, v_b: float, u: float) -> tuple[float, float, float, float]: ...

    def accept(self, h_s: float, e_t: float, e_b: float, u: float) -> None: ...

    def reset(self) -> None: ...


# Per-sample record: e_p, beta, e_p', beta', e_p'', beta'', F_h, M_h, F_f viscous, M_f viscous,
# F_c, M_c, contact load, contact load x cos, F_f boundary, M_f boundary, steps, rejected steps
RECORD_FIELDS = (
    "e_p",
    "beta",
    "v_e",
    "v_b",
    "a_e",
    "a_b",
    "f_film",
    "m_film",
    "f_fric_visc",
    "m_fric_visc",
    "f_contact",
    "m_contact",
    "load_contact",
    "load_contact_cos",
    "f_fric_bound",
    "m_fric_bound",
    "steps",
    "rejected",
    "m_pin",
)
# `_forces`' scratch, by offset: the film's answer (14), the contact's, an ask's inputs (5)
S_FILM, S_CONTACT, S_ASK = 0, 14, 14 + N_CONTACT_OUT
N_SCRATCH = S_ASK + 5
N_FORCES = 23  # `_forces`' vector: F, M, Cv (4), Kq (4), then the record's parts (10), dF/dU, dM/dU, M_pin

# kc, the kernel's constants, by position. Contact mode: 0 none, 1 in the kernel (power fit), 2 asked of
# Python (exact); film mode: 0 the table in the kernel, 1 asked of Python (direct).
(C_M11, C_M21, C_M22, C_LOCKED, C_ZT, C_ZB, C_FEXT, C_MEXT, C_FRIC, C_MUB, C_UREG, C_RADIUS, C_PIN, C_ATE,
 C_ATB, C_CFL, C_CONTACT, C_FILM, C_CT_C, C_OVF, C_HCUT, C_KE, C_SIGMA, C_F52, C_MUPIN, C_RPIN) = range(26)  # fmt: skip
N_C = 26
# ys, the carried float state: the state, the suggested step, time into the interval, the step to try, the
# last accepted step
Y_E, Y_B, Y_VE, Y_VB, Y_HSUG, Y_S, Y_H, Y_HACC = range(8)
# ist, the carried int state: point, phase (0 interval start, 1 stepping, 2 record), stage-1 forces cached,
# steps and rejections since the last record, records written, forced steps, recoveries, the node asked for,
# steps and rejections recorded, ask after each accepted step, ask after each record, in a retry of a step
(I_K, I_PHASE, I_C1, I_STEPS, I_REJ, I_NREC, I_FORCED, I_RECOV, I_NODE, I_TSTEPS, I_TREJ, I_WANT_ACCEPT,
 I_WANT_DETAILS, I_RETRY) = range(14)  # fmt: skip
# what `run_points` returns: done, or what it needs before it is called again
ASK_DONE, ASK_NODE, ASK_FILM1, ASK_FILM2, ASK_CONTACT, ASK_ACCEPTED, ASK_RECORDED = range(7)
SLOT_FILM1, SLOT_FILM2, SLOT_CONTACT = range(3)
N_Y, N_IST, N_SLOT, N_SLOT_IN, N_SLOT_OUT = 8, 14, 3, 5, 14
# fs, the kernel's one float array: its state (ys, c1 the stage-1 forces, the slots' inputs and answers),
# then its work space (stage 2's forces, `_forces`' scratch): the kernel allocates nothing (`noalloc_kernel`)
F_YS = 0
F_C1 = F_YS + N_Y
F_SLOT_IN = F_C1 + N_FORCES
F_SLOT_OUT = F_SLOT_IN + N_SLOT * N_SLOT_IN
F_WORK_FORCES = F_SLOT_OUT + N_SLOT * N_SLOT_OUT
F_WORK_SCRATCH = F_WORK_FORCES + N_FORCES
N_FS = F_WORK_SCRATCH + N_SCRATCH
# pts, the points as one array, by row: t, fd, md, tp, u, m12, omega, phi', |F_pin|, record (1.0 or 0.0)
P_ROWS = 10


@dataclass
class IntegratorStats:
    steps: int = 0
    rejected: int = 0
    forced: int = 0  # steps accepted at the minimum step size
    recoveries: int = 0  # non-finite states replaced by a safe one


@kernel
def _same(a: float, b: float) -> bool:
    return a == b or (a != a and b != b)


@kernel
def _asked(slot: int, x: FloatArray, n: int, slot_in: FloatArray, slot_ok: IntArray) -> bool:
    """True when the slot holds Python's answer for inputs x[:n]; else the inputs are written to it."""
    if slot_ok[slot] != 0:
        same = True
        for i in range(n):
            if not _same(slot_in[slot, i], x[i]):
                same = False
        if same:
            return True
    for i in range(n):
        slot_in[slot, i] = x[i]
    slot_ok[slot] = 0
    return False


@inlined_kernel
def _forces(
    e: float,
    b: float,
    ve: float,
    vb: float,
    u: float,
    tp: float,
    phr: float,
    fpn: float,
    jac: bool,
    kc: FloatArray,
    tab: tuple[FloatArray, FloatArray, FloatArray, IntArray, FloatArray],
    ct: tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray],
    fk: tuple[Any, ...],
    cbuf: FloatArray,
    slot_in: FloatArray,
    slot_out: FloatArray,
    slot_ok: IntArray,
    ist: IntArray,
    scratch: FloatArray,
    out: FloatArray,
) -> int:
    """The generalized forces (F, M) at one state, with jac their Jacobians (the stage matrices' Cv and Kq in
    (e_p, beta) coordinates), and the record's parts, into out (N_FORCES); returns 0, or what to ask for.
    scratch (N_SCRATCH): the film's and the contact's answers (the caller's, so a call allocates nothing)."""
    zt, zb = kc[C_ZT], kc[C_ZB]
    et = e + zt * b
    eb = e + zb * b
    vt = ve + zt * vb
    vbb = ve + zb * vb
    fo = scratch[S_FILM:S_CONTACT]
    if kc[C_FILM] == 0.0:
        tkc, rbl, cou, index, values = tab
        miss = table_eval(et, eb, vt, vbb, u, jac, tkc, rbl, cou, index, values, fo)
        if miss >= 0:
            ist[I_NODE] = miss
            return ASK_NODE
    elif kc[C_FILM] == 2.0:
        film_eval(fk, et, eb, vt, vbb, u, jac, fo)
    else:
        slot = SLOT_FILM1 if jac else SLOT_FILM2
        x = scratch[S_ASK:]
        x[0], x[1], x[2], x[3], x[4] = et, eb, vt, vbb, u
        if not _asked(slot, x, 5, slot_in, slot_ok):
            return ASK_FILM1 if jac else ASK_FILM2
        for i in range(14):
            fo[i] = slot_out[slot, i]
    if jac:
        fh, mh, jft, jfb, jmt, jmb, ffv, mfv = fo[0], fo[1], fo[2], fo[3], fo[4], fo[5], fo[6], fo[7]
        jfu, jmu, kft, kfb, kmt, kmb = fo[8], fo[9], fo[10], fo[11], fo[12], fo[13]
    else:
        fh, mh, ffv, mfv = fo[0], fo[1], fo[2], fo[3]
        jft = jfb = jmt = jmb = jfu = jmu = kft = kfb = kmt = kmb = 0.0
    fc = mc = lc = lcc = ffb = mfb = 0.0
    mode = kc[C_CONTACT]
    if mode != 0.0:
        mm = abs(et) if abs(et) > abs(eb) else abs(eb)
        if kc[C_CT_C] - mm + kc[C_OVF] < kc[C_HCUT]:  # contact possible (`ContactModel.possible`)
            co = scratch[S_CONTACT:S_ASK]  # written whole by contact_sums or from the slot before it is read
            found = False
            if mode == 1.0:
                base_z, w_t, w_b, zeta, cosv, ov, w, thrust = ct
                n = contact_touch(et, eb, base_z, w_t, w_b, zeta, cosv, ov, w, thrust, kc[C_OVF], kc[C_HCUT],
                                  kc[C_KE], kc[C_SIGMA], int(kc[C_F52]), cbuf)  # fmt: skip
                if n > 0:
                    contact_sums(n, base_z, w_t, w_b, zeta, cosv, ov, w, thrust, kc[C_OVF], cbuf, co)
                    found = True
            else:
                x = scratch[S_ASK:]
                x[0], x[1] = et, eb
                if not _asked(SLOT_CONTACT, x, 2, slot_in, slot_ok):
                    return ASK_CONTACT
                found = slot_ok[SLOT_CONTACT] == 1
                for i in range(N_CONTACT_OUT):
                    co[i] = slot_out[SLOT_CONTACT, i]
            if found:
                fc, mc = co[0], co[1]
                kft += co[2]
                kfb += co[3]
                kmt += co[4]
                kmb += co[5]
                lc, lcc = co[6], co[7]
                ffb, cfb = boundary_friction(kc[C_MUB], kc[C_UREG], u, lc, lcc)
                mfb = friction_moment_n_m(kc[C_RADIUS], kc[C_PIN], ffb, cfb)
    if kc[C_FILM] == 1.0:  # the answers are used: the next ask of the same inputs is a new call
        slot_ok[SLOT_FILM1 if jac else SLOT_FILM2] = 0
    if mode == 2.0:
        slot_ok[SLOT_CONTACT] = 0
    fr = kc[C_FRIC]
    out[0] = fh + fc + kc[C_FEXT] - tp * (ffv + ffb) * fr
    out[1] = mh + mc + kc[C_MEXT] + (mfv + mfb) * fr
    # Jacobians in (e_p, beta) coordinates: d/de_p = d/de_t + d/de_b, d/dbeta = zt d/de_t + zb d/de_b.
    out[2], out[3], out[4], out[5] = jft + jfb, zt * jft + zb * jfb, jmt + jmb, zt * jmt + zb * jmb
    m_pin = 0.0
    if kc[C_MUPIN] != 0.0:  # pin friction: against the piston's rotation relative to the rod, regularised
        arm = kc[C_RPIN]
        th = math.tanh(arm * (vb - phr) / kc[C_UREG])
        cap = kc[C_MUPIN] * fpn * arm
        m_pin = -cap * th
        out[1] = out[1] + m_pin
        out[5] = out[5] - cap * (1.0 - th * th) * arm / kc[C_UREG]
    out[22] = m_pin
    out[6], out[7], out[8], out[9] = kft + kfb, zt * kft + zb * kfb, kmt + kmb, zt * kmt + zb * kmb
    out[10], out[11], out[12], out[13], out[14], out[15] = fh, mh, ffv, mfv, fc, mc
    out[16], out[17], out[18], out[19], out[20], out[21] = lc, lcc, ffb, mfb, jfu, jmu
    return 0


@kernel
def _accel(fx: float, mx: float, m11: float, m12: float, m21: float, m22: float, locked: bool) -> tuple[float, float]:
    """(e_p'', beta'') = M^-1 (F, M); the tilt held at 0 when locked."""
    if locked:
        return fx / m11, 0.0
    det = m11 * m22 - m12 * m21
    return (m22 * fx - m12 * mx) / det, (m11 * mx - m21 * fx) / det


@kernel
def _stage_solve(
    s11: float,
    s12: float,
    s21: float,
    s22: float,
    det: float,
    m11: float,
    m12: float,
    m21: float,
    m22: float,
    gh: float,
    kq11: float,
    kq12: float,
    kq21: float,
    kq22: float,
    rqe: float,
    rqb: float,
    rve: float,
    rvb: float,
    locked: bool,
) -> tuple[float, float, float, float]:
    """(I - gh J) k = r with J = [[0, I], [M^-1 Kq, M^-1 Cv]]: S k_v = M r_v + gh Kq r_q, k_q = r_q + gh k_v,
    S = M - gh Cv - g^2 h^2 Kq (det its determinant). Returns (k_qe, k_qb, k_ve, k_vb)."""
    if locked:
        kve = (m11 * rve + gh * kq11 * rqe) / s11
        return rqe + gh * kve, 0.0, kve, 0.0
    r1 = m11 * rve + m12 * rvb + gh * (kq11 * rqe + kq12 * rqb)
    r2 = m21 * rve + m22 * rvb + gh * (kq21 * rqe + kq22 * rqb)
    kve = (s22 * r1 - s12 * r2) / det
    kvb = (s11 * r2 - s21 * r1) / det
    return rqe + gh * kve, rqb + gh * kvb, kve, kvb


@noalloc_kernel
def run_points(
    pts: FloatArray,
    kc: FloatArray,
    tab: tuple[FloatArray, FloatArray, FloatArray, IntArray, FloatArray],
    ct: tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray],
    fk: tuple[Any, ...],
    cbuf: FloatArray,
    fs: FloatArray,
    ist_all: IntArray,
    recs: FloatArray,
) -> int:
    """Integrate through the points pts[:, 1..n-1] from the state at pts[:, 0] (the forcing linear between
    points), recording (`RECORD_FIELDS`) into recs at the points with rec set (the first point too, at a
    stream's first sample). pts' rows: `P_ROWS`; fs, the carried float state (`F_...` offsets); ist_all,
    the carried int state (`ist`, then `slot_ok`). Few arguments: each call (a re-entry after an ask)
    unboxes every one of them. Returns ASK_DONE, or what it needs before it is called again (see the
    module docstring)."""
    t, fd, md, tp, u, m12, om, rec = pts[0], pts[1], pts[2], pts[3], pts[4], pts[5], pts[6], pts[9]
    phr, fpn = pts[7], pts[8]
    ys, c1 = fs[F_YS : F_YS + N_Y], fs[F_C1 : F_C1 + N_FORCES]
    slot_in = fs[F_SLOT_IN : F_SLOT_IN + N_SLOT * N_SLOT_IN].reshape((N_SLOT, N_SLOT_IN))
    slot_out = fs[F_SLOT_OUT : F_SLOT_OUT + N_SLOT * N_SLOT_OUT].reshape((N_SLOT, N_SLOT_OUT))
    ist, slot_ok = ist_all[:N_IST], ist_all[N_IST : N_IST + N_SLOT]
    n = t.size
    m11, m21, m22 = kc[C_M11], kc[C_M21], kc[C_M22]
    locked = kc[C_LOCKED] != 0.0
    g = GAMMA
    ate, atb = kc[C_ATE], kc[C_ATB]
    cfl = kc[C_CFL]
    f = fs[F_WORK_FORCES : F_WORK_FORCES + N_FORCES]
    scratch = fs[F_WORK_SCRATCH : F_WORK_SCRATCH + N_SCRATCH]
    while ist[I_K] < n:
        k = ist[I_K]
        if ist[I_PHASE] == 0:
            ist[I_PHASE] = 2
            if k > 0 and t[k] - t[k - 1] > 0.0:
                ys[Y_S] = 0.0
                ys[Y_H] = ys[Y_HSUG] if ys[Y_HSUG] > 0.0 else t[k] - t[k - 1]
                ist[I_PHASE] = 1
        if ist[I_PHASE] == 1:
            tl = t[k - 1]
            hh = t[k] - tl
            fdl, mdl, tpl, ul, m12l = fd[k - 1], md[k - 1], tp[k - 1], u[k - 1], m12[k - 1]
            dfd = (fd[k] - fdl) / hh
            dmd = (md[k] - mdl) / hh
            dtp = (tp[k] - tpl) / hh
            du = (u[k] - ul) / hh
            dm12 = (m12[k] - m12l) / hh
            phrl, fpnl = phr[k - 1], fpn[k - 1]
            dphr = (phr[k] - phrl) / hh
            dfpn = (fpn[k] - fpnl) / hh
            uk = u[k]
            w = abs(om[k - 1]) if abs(om[k - 1]) > abs(om[k]) else abs(om[k])
            if w < OMEGA_FLOOR_RAD_S:
                w = OMEGA_FLOOR_RAD_S
            atve, atvb = ate * w, atb * w
            # the checkpoint: the state at the start of the step in progress
            e, b, ve, vb = ys[Y_E], ys[Y_B], ys[Y_VE], ys[Y_VB]
            h_sug, s, h = ys[Y_HSUG], ys[Y_S], ys[Y_H]
            steps, rejected = ist[I_STEPS], ist[I_REJ]
            while s < hh:
                rem = hh - s
                truncated = False
                if ist[I_RETRY] != 0:  # resumed in a retry of this step: its h as it was
                    pass
                elif h >= rem * (1.0 - 1e-9):
                    h = rem
                    truncated = True
                elif h > 0.5 * rem:
                    h = 0.5 * rem
                    truncated = True
                if cfl > 0.0 and ist[I_RETRY] == 0:
                    umax = abs(ul + du * s) if abs(ul + du * s) > abs(uk) else abs(uk)
                    if umax > 0.0 and h * 0.5 * umax > 0.5 * cfl:
                        h = cfl / umax
                        truncated = False
                # stage 1 at (tl + s, y)
                if ist[I_C1] == 0:
                    ask = _forces(e, b, ve, vb, ul + du * s, tpl + dtp * s, phrl + dphr * s, fpnl + dfpn * s, True,
                                  kc, tab, ct, fk, cbuf, slot_in, slot_out, slot_ok, ist, scratch, c1)  # fmt: skip
                    if ask != 0:
                        return ask
                    ist[I_C1] = 1
                cv11, cv12, cv21, cv22, kq11, kq12, kq21, kq22 = c1[2], c1[3], c1[4], c1[5], c1[6], c1[7], c1[8], c1[9]
                m12s = m12l + dm12 * s
                ae1, ab1 = _accel(c1[0] + fdl + dfd * s, c1[1] + mdl + dmd * s, m11, m12s, m21, m22, locked)
                # explicit time derivative of the forces, as accelerations: M^-1 (dfd + dF/dU U', ...).
                # The film's part (the wedge force follows U(t)) matters: without it the stiff
                # velocity's error estimate would be first order in h.
                aet, abt = _accel(dfd + c1[20] * du, dmd + c1[21] * du, m11, m12s, m21, m22, locked)
                forced = 0
                while True:
                    gh = g * h
                    g2h2 = gh * gh
                    s11 = m11 - gh * cv11 - g2h2 * kq11
                    s12 = m12s - gh * cv12 - g2h2 * kq12
                    s21 = m21 - gh * cv21 - g2h2 * kq21
                    s22 = m22 - gh * cv22 - g2h2 * kq22
                    det = s11 * s22 - s12 * s21
                    # stage 1: r_q = v, r_v = a + gh a_t
                    k1qe, k1qb, k1ve, k1vb = _stage_solve(s11, s12, s21, s22, det, m11, m12s, m21, m22, gh, kq11,
                                                          kq12, kq21, kq22, ve, vb, ae1 + gh * aet, ab1 + gh * abt,
                                                          locked)  # fmt: skip
                    # stage 2 at (tl + s + h, y + h k1)
                    e2 = e + h * k1qe
                    be2 = b + h * k1qb
                    ve2 = ve + h * k1ve
                    vb2 = vb + h * k1vb
                    sh = s + h
                    ask = _forces(e2, be2, ve2, vb2, ul + du * sh, tpl + dtp * sh, phrl + dphr * sh,
                                  fpnl + dfpn * sh, False, kc, tab, ct, fk, cbuf, slot_in, slot_out, slot_ok, ist,
                                  scratch, f)  # fmt: skip
                    if ask != 0:
                        return ask
                    ae2, ab2 = _accel(f[0] + fdl + dfd * sh, f[1] + mdl + dmd * sh, m11, m12l + dm12 * sh, m21,
                                      m22, locked)  # fmt: skip
                    k2qe, k2qb, k2ve, k2vb = _stage_solve(s11, s12, s21, s22, det, m11, m12s, m21, m22, gh, kq11,
                                                          kq12, kq21, kq22, ve2 - 2.0 * k1qe, vb2 - 2.0 * k1qb,
                                                          ae2 - 2.0 * k1ve - gh * aet, ab2 - 2.0 * k1vb - gh * abt,
                                                          locked)  # fmt: skip
                    # error estimate h (k1 + k2) / 2, filtered through (I - gh J)^-1 (see the docstring)
                    hh2 = 0.5 * h
                    dqe, dqb, dve, dvb = _stage_solve(s11, s12, s21, s22, det, m11, m12s, m21, m22, gh, kq11, kq12,
                                                      kq21, kq22, hh2 * (k1qe + k2qe), hh2 * (k1qb + k2qb),
                                                      hh2 * (k1ve + k2ve), hh2 * (k1vb + k2vb), locked)  # fmt: skip
                    err = abs(dqe) / ate
                    x = abs(dve) / atve
                    if x > err:
                        err = x
                    if not locked:
                        x = abs(dqb) / atb
                        if x > err:
                            err = x
                        x = abs(dvb) / atvb
                        if x > err:
                            err = x
                    if not (err <= 1e300):  # NaN or overflow: retry much smaller
                        err = 1e300
                    fac = 0.9 / math.sqrt(err) if err > 1e-12 else 4.0
                    if fac > 4.0:
                        fac = 4.0
                    elif fac < 0.2:
                        fac = 0.2
                    if err <= 1.0 or h <= MIN_STEP_S:
                        if err > 1.0:
                            forced = 1
                        break
                    rejected += 1
                    h *= fac
                    truncated = False
                    if h < MIN_STEP_S:
                        h = MIN_STEP_S
                    # the checkpoint moves to this retry (an ask in it resumes here, not at the first try)
                    ys[Y_H] = h
                    ist[I_REJ] = rejected
                    ist[I_RETRY] = 1
                en = e + h * (1.5 * k1qe + 0.5 * k2qe)
                bn = b + h * (1.5 * k1qb + 0.5 * k2qb)
                ven = ve + h * (1.5 * k1ve + 0.5 * k2ve)
                vbn = vb + h * (1.5 * k1vb + 0.5 * k2vb)
                if not (math.isfinite(en) and math.isfinite(bn) and math.isfinite(ven) and math.isfinite(vbn)):
                    ist[I_RECOV] += 1
                    en, bn, ven, vbn = e, b, 0.0, 0.0
                ist[I_FORCED] += forced
                ys[Y_HACC] = h
                e, b, ve, vb = en, bn, ven, vbn
                if locked:
                    b = vb = 0.0
                ist[I_C1] = 0
                steps += 1
                s += h
                h_next = h * fac
                if truncated and h_next < h_sug:
                    h_next = h_sug
                h_sug = h_next
                h = h_next
                # commit: the new checkpoint
                ys[Y_E], ys[Y_B], ys[Y_VE], ys[Y_VB] = e, b, ve, vb
                ys[Y_HSUG], ys[Y_S], ys[Y_H] = h_sug, s, h
                ist[I_STEPS], ist[I_REJ] = steps, rejected
                ist[I_RETRY] = 0
                if steps > MAX_STEPS_PER_INTERVAL:
                    ist[I_PHASE] = 2
                if ist[I_WANT_ACCEPT] != 0:
                    return ASK_ACCEPTED
                if steps > MAX_STEPS_PER_INTERVAL:
                    break
            ist[I_PHASE] = 2
        # the point reached: record it
        if rec[k] != 0.0:
            if ist[I_C1] == 0:
                ask = _forces(ys[Y_E], ys[Y_B], ys[Y_VE], ys[Y_VB], u[k], tp[k], phr[k], fpn[k], True, kc, tab, ct,
                              fk, cbuf, slot_in, slot_out, slot_ok, ist, scratch, c1)  # fmt: skip
                if ask != 0:
                    return ask
                ist[I_C1] = 1
            ae, ab = _accel(c1[0] + fd[k], c1[1] + md[k], m11, m12[k], m21, m22, locked)
            j = ist[I_NREC]
            recs[j, 0], recs[j, 1], recs[j, 2], recs[j, 3] = ys[Y_E], ys[Y_B], ys[Y_VE], ys[Y_VB]
            recs[j, 4], recs[j, 5] = ae, ab
            for q in range(10):
                recs[j, 6 + q] = c1[10 + q]
            recs[j, 16], recs[j, 17] = float(ist[I_STEPS]), float(ist[I_REJ])
            recs[j, 18] = c1[22]
            ist[I_NREC] = j + 1
            ist[I_TSTEPS] += ist[I_STEPS]
            ist[I_TREJ] += ist[I_REJ]
            ist[I_STEPS] = ist[I_REJ] = 0
        ist[I_K] = k + 1
        ist[I_PHASE] = 0
        if rec[k] != 0.0 and ist[I_WANT_DETAILS] != 0:
            return ASK_RECORDED
    return ASK_DONE


class SecondaryIntegrator:
    """Advance the secondary state over sample intervals; see the module docstring."""

    def __init__(
        self,
        film: FilmEvaluator,
        contact: ContactModel | None,
        mass: MassProperties,
        *,
        clearance_m: float,
        skirt_length_m: float,
        top_from_pin_m: float,
        radius_m: float,
        pin_offset_m: float,
        boundary_friction_coeff: float,
        friction_reg_speed_m_s: float,
        friction_in_dynamics: bool,
        external_force_n: float,
        external_moment_n_m: float,
        tolerance_scale: float = 1.0,
        cfl_length_m: float | None = None,
        pin_friction_coefficient: float = 0.0,
        pin_radius_m: float = 0.0,
    ):
        self.film = film
        self.contact = contact
        self.mass = mass
        kc = np.zeros(N_C)
        kc[C_M11], kc[C_M21], kc[C_M22] = mass.m11, mass.m21, mass.m22
        kc[C_LOCKED] = 1.0 if mass.tilt_locked else 0.0
        kc[C_ZT], kc[C_ZB] = top_from_pin_m, top_from_pin_m - skirt_length_m
        kc[C_FEXT], kc[C_MEXT] = external_force_n, external_moment_n_m
        kc[C_FRIC] = 1.0 if friction_in_dynamics else 0.0
        kc[C_MUB], kc[C_UREG] = boundary_friction_coeff, friction_reg_speed_m_s
        kc[C_RADIUS], kc[C_PIN] = radius_m, pin_offset_m
        kc[C_ATE] = 1e-4 * clearance_m * tolerance_scale
        kc[C_ATB] = kc[C_ATE] / skirt_length_m
        kc[C_CFL] = cfl_length_m if cfl_length_m is not None else 0.0
        kc[C_MUPIN], kc[C_RPIN] = pin_friction_coefficient, pin_radius_m
        self._tab_of: Any = getattr(film, "kernel_table", None)  # the table film's arrays, or None (direct)
        fk = film.kernel_film() if hasattr(film, "kernel_film") else None  # the compiled direct film's arrays
        # film mode: 0 the table, 2 the compiled direct film, both in the kernel; 1 the direct film asked of Python
        kc[C_FILM] = 0.0 if self._tab_of is not None else (2.0 if fk is not None else 1.0)
        self._fk = fk if fk is not None else empty_kernel_film()
        if contact is not None:
            kc[C_CONTACT] = 1.0 if contact.model == "power_fit" else 2.0
            kc[C_CT_C], kc[C_OVF], kc[C_HCUT] = contact.geom.clearance_m, contact.ov_floor, contact.h_cut
            kc[C_KE], kc[C_SIGMA], kc[C_F52] = contact.k_e, contact.sigma, float(F52_CODES[contact.model])
            self._ct: tuple[Any, ...] = contact.arrays[:8]
            self._cbuf = contact._buf
        else:
            self._ct = (*(np.zeros(1) for _ in range(6)), np.zeros((1, 1)), np.zeros(1))
            self._cbuf = np.zeros((5, 1))
        self._kc = kc
        self._no_tab: Any = (np.zeros(1), np.zeros(2), np.zeros(4), np.zeros(1, dtype=np.int64), np.zeros((1, 1, 4)))
        self.stats = IntegratorStats()
        self.reset()

    def reset(self) -> None:
        # the kernel's state in two arrays (`run_points`' fs and ist_all), and views of their parts
        self._fs = np.zeros(N_FS)
        self._ist_all = np.zeros(N_IST + N_SLOT, dtype=np.int64)
        fs = self._fs
        self._ys = fs[F_YS : F_YS + N_Y]
        self._c1 = fs[F_C1 : F_C1 + N_FORCES]
        self._slot_in = fs[F_SLOT_IN : F_SLOT_IN + N_SLOT * N_SLOT_IN].reshape(N_SLOT, N_SLOT_IN)
        self._slot_out = fs[F_SLOT_OUT : F_SLOT_OUT + N_SLOT * N_SLOT_OUT].reshape(N_SLOT, N_SLOT_OUT)
        self._ist = self._ist_all[:N_IST]
        self._slot_ok = self._ist_all[N_IST:]
        self.stats = IntegratorStats()
        self.film.reset()  # jfo's film fraction advances after each accepted step: ask for that
        self._ist[I_WANT_ACCEPT] = 1 if getattr(self.film, "theta", None) is not None else 0

    @property
    def state(self) -> tuple[float, float, float, float]:
        """(e_p [m], beta [rad], e_p' [m/s], beta' [rad/s]) now."""
        ys = self._ys
        return float(ys[Y_E]), float(ys[Y_B]), float(ys[Y_VE]), float(ys[Y_VB])

    def run(
        self,
        t: Any,
        fd: Any,
        md: Any,
        tp: Any,
        u: Any,
        m12: Any,
        omega: Any,
        record: Any,
        start: tuple[float, ...] | None,
        details: Any = None,
        phi_rate: Any = None,
        pin_force: Any = None,
    ) -> tuple[FloatArray, list[object]]:
        """Integrate through the points t[0..n-1], the previous point being `start`
        (t, fd, md, tp, u, m12, omega, phi', |F_pin|) or None at the stream's first sample. Returns one record
        row (`RECORD_FIELDS`) per point with record[k] true, and `details()` of the film there if given.
        phi_rate [rad/s] and pin_force [N] (the pin friction's inputs) default to 0."""
        n = len(t)
        first = 0 if start is None else 1
        pts = np.empty((P_ROWS, n + first))
        for row, c in enumerate((t, fd, md, tp, u, m12, omega)):
            pts[row, first:] = c
        for row, c in ((7, phi_rate), (8, pin_force)):
            pts[row, first:] = 0.0 if c is None else c
        pts[P_ROWS - 1, first:] = record
        if start is not None:
            pts[: P_ROWS - 1, 0] = start
            pts[P_ROWS - 1, 0] = 0.0
        rec = pts[P_ROWS - 1] != 0.0
        recs = np.empty((int(rec.sum()), len(RECORD_FIELDS)))
        dets: list[object] = []
        ist, ys = self._ist, self._ys
        ist[I_K] = ist[I_PHASE] = ist[I_NREC] = 0
        ist[I_WANT_DETAILS] = 1 if details is not None else 0
        film, contact = self.film, self.contact
        slot_in, slot_out, slot_ok = self._slot_in, self._slot_out, self._slot_ok
        kc, ct, cbuf, fs, ist_all, fk = self._kc, self._ct, self._cbuf, self._fs, self._ist_all, self._fk
        tab = self._tab_of() if self._tab_of is not None else self._no_tab
        # the direct film's slots, bound once: its two solves per step are the asks of a run
        stage1, stage2 = getattr(film, "stage1", None), getattr(film, "stage2", None)
        in1, out1, in2, out2 = slot_in[SLOT_FILM1], slot_out[SLOT_FILM1], slot_in[SLOT_FILM2], slot_out[SLOT_FILM2, :4]
        while True:
            ask = run_points(pts, kc, tab, ct, fk, cbuf, fs, ist_all, recs)
            if ask == ASK_FILM1:
                out1[:] = stage1(*in1.tolist())  # type: ignore[misc]
                slot_ok[SLOT_FILM1] = 1
            elif ask == ASK_FILM2:
                out2[:] = stage2(*in2.tolist())  # type: ignore[misc]
                slot_ok[SLOT_FILM2] = 1
            elif ask == ASK_DONE:
                break
            elif ask == ASK_NODE:
                film.fill(int(ist[I_NODE]))  # type: ignore[attr-defined]
                tab = self._tab_of()  # the blocks may have grown
            elif ask == ASK_CONTACT:
                assert contact is not None
                found = contact.evaluate_into(float(slot_in[SLOT_CONTACT, 0]), float(slot_in[SLOT_CONTACT, 1]),
                                              slot_out[SLOT_CONTACT, :N_CONTACT_OUT])  # fmt: skip
                slot_ok[SLOT_CONTACT] = 1 if found else 2
            elif ask == ASK_ACCEPTED:  # the step's end state: the ends' eccentricities, U linear in time
                k = int(ist[I_K])
                frac = float(ys[Y_S]) / float(pts[0, k] - pts[0, k - 1])
                u_end = float(pts[4, k - 1] + (pts[4, k] - pts[4, k - 1]) * frac)
                e_end, b_end = float(ys[Y_E]), float(ys[Y_B])
                film.accept(float(ys[Y_HACC]), e_end + kc[C_ZT] * b_end, e_end + kc[C_ZB] * b_end, u_end)
            elif ask == ASK_RECORDED:
                dets.append(details())
        ist[I_TSTEPS] += ist[I_STEPS]
        ist[I_TREJ] += ist[I_REJ]
        ist[I_STEPS] = ist[I_REJ] = 0
        sync = getattr(film, "sync", None)
        if sync is not None:  # the compiled film's counts, kept in its arrays during the run
            sync()
        st = self.stats
        st.steps, st.rejected = int(ist[I_TSTEPS]), int(ist[I_TREJ])
        st.forced, st.recoveries = int(ist[I_FORCED]), int(ist[I_RECOV])
        self.last_point = tuple(pts[: P_ROWS - 1, -1].tolist())
        return recs, dets
