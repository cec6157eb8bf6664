"""Time integration of the secondary motion: adaptive two-stage Rosenbrock-W (ROS2) in plain floats.

State y = (e_p, beta, e_p', beta'); e_p'' and beta'' from the 2x2 mass matrix (`dynamics`). Why this
scheme (docs/secondary.md, section 6): the film makes the system very stiff (m / C0 is about a
microsecond, steps are tens of microseconds) and strongly nonlinear, so it needs an L-stable implicit
method; ROS2 (Verwer et al. 1999, gamma = 1 + 1/sqrt(2)) is linearly implicit (one 2x2 solve per stage
in closed form, no Newton iteration), L-stable and second order as a W-method, i.e. with any Jacobian
approximation. The Jacobian used: the film's exact derivatives d(F_h, M_h)/d(e_p', beta') and d/d(e_p, beta) (at fixed
cavitation set, from the adjoint of the Reynolds solve, or the table's interpolant) and the contact
stiffness; the friction's derivatives are left out (small and not stiff). The film's position derivative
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

Skirt friction enters the forces (tan phi F_f and M_f) as evaluated at each stage. jfo's film fraction
advances once per accepted step (explicit, from the stage-1 solution; the step is limited to a Couette
CFL number of 0.5).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

from .contact import ContactModel
from .dynamics import MassProperties
from .friction import boundary_friction, friction_moment_n_m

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

    def accept(self, h_s: float) -> None: ...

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
)


@dataclass
class IntegratorStats:
    steps: int = 0
    rejected: int = 0
    forced: int = 0  # steps accepted at the minimum step size
    recoveries: int = 0  # non-finite states replaced by a safe one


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
    ):
        self.film = film
        self.contact = contact
        self.mass = mass
        self.zt = top_from_pin_m
        self.zb = top_from_pin_m - skirt_length_m
        self.radius = radius_m
        self.pin_offset = pin_offset_m
        self.mu_b = boundary_friction_coeff
        self.u_reg = friction_reg_speed_m_s
        self.fric_on = 1.0 if friction_in_dynamics else 0.0
        self.f_ext = external_force_n
        self.m_ext = external_moment_n_m
        self.atol_e = 1e-4 * clearance_m * tolerance_scale
        self.atol_b = self.atol_e / skirt_length_m
        self.clearance = clearance_m
        self.cfl_length = cfl_length_m
        self.stats = IntegratorStats()
        self.reset()

    def reset(self) -> None:
        self.e = self.b = self.ve = self.vb = 0.0
        self.h_suggest = 0.0
        self.stage1_cache: tuple[float, ...] | None = None
        self.stats = IntegratorStats()
        self.film.reset()

    # --- forces at one state ----------------------------------------------------------------------
    def forces(self, e: float, b: float, ve: float, vb: float, u: float, tp: float, stage: int) -> tuple[float, ...]:
        """Generalized forces (F, M) and their parts; stage 1 adds the Jacobians (see `_stage_matrix`)."""
        zt, zb = self.zt, self.zb
        et = e + zt * b
        eb = e + zb * b
        vt = ve + zt * vb
        vbb = ve + zb * vb
        if stage == 1:
            fh, mh, jft, jfb, jmt, jmb, ffv, mfv, jfu, jmu, kft, kfb, kmt, kmb = self.film.stage1(et, eb, vt, vbb, u)
        else:
            fh, mh, ffv, mfv = self.film.stage2(et, eb, vt, vbb, u)
            jft = jfb = jmt = jmb = jfu = jmu = kft = kfb = kmt = kmb = 0.0
        fc = mc = lc = lcc = ffb = mfb = 0.0
        ct = self.contact
        if ct is not None and ct.possible(et, eb):
            res = ct.evaluate(et, eb)
            if res is not None:
                fc, mc = res.force_n, res.moment_n_m
                kft += res.stiffness[0]
                kfb += res.stiffness[1]
                kmt += res.stiffness[2]
                kmb += res.stiffness[3]
                lc, lcc = res.load_n, res.load_cos_n
                ffb, cfb = boundary_friction(self.mu_b, self.u_reg, u, lc, lcc)
                mfb = friction_moment_n_m(self.radius, self.pin_offset, ffb, cfb)
        fr = self.fric_on
        f = fh + fc + self.f_ext - tp * (ffv + ffb) * fr
        m = mh + mc + self.m_ext + (mfv + mfb) * fr
        # Jacobians in (e_p, beta) coordinates: d/de_p = d/de_t + d/de_b, d/dbeta = zt d/de_t + zb d/de_b.
        return (
            f,
            m,
            jft + jfb,
            zt * jft + zb * jfb,
            jmt + jmb,
            zt * jmt + zb * jmb,
            kft + kfb,
            zt * kft + zb * kfb,
            kmt + kmb,
            zt * kmt + zb * kmb,
            fh,
            mh,
            ffv,
            mfv,
            fc,
            mc,
            lc,
            lcc,
            ffb,
            mfb,
            jfu,
            jmu,
        )

    # --- one interval -----------------------------------------------------------------------------
    def run(
        self,
        t: list[float],
        fd: list[float],
        md: list[float],
        tp: list[float],
        u: list[float],
        m12: list[float],
        omega: list[float],
        record: list[bool],
        start: tuple[float, float, float, float, float, float, float] | None,
        details: object = None,
    ) -> tuple[list[tuple[float, ...]], list[object]]:
        """Integrate through the points t[0..n-1], the previous point being `start`
        (t, fd, md, tp, u, m12, omega) or None at the stream's first sample. Returns one record
        (`RECORD_FIELDS`) per point with record[k] true, and `details()` of the film there if given."""
        recs: list[tuple[float, ...]] = []
        dets: list[object] = []
        mass = self.mass
        m11, m21, m22 = mass.m11, mass.m21, mass.m22
        locked = mass.tilt_locked
        g = GAMMA
        e, b, ve, vb = self.e, self.b, self.ve, self.vb
        stats = self.stats
        film = self.film
        k0 = 0
        if start is None:
            # First sample: the state at rest, centred; evaluate there.
            f1 = self.forces(e, b, ve, vb, u[0], tp[0], 1)
            self.stage1_cache = f1
            ae, ab = self._accel(f1[0] + fd[0], f1[1] + md[0], m12[0], locked)
            if record[0]:
                recs.append(self._record(e, b, ve, vb, ae, ab, f1, 0, 0))
                if details is not None:
                    dets.append(details())  # type: ignore[operator]
            start = (t[0], fd[0], md[0], tp[0], u[0], m12[0], omega[0])
            k0 = 1
        tl, fdl, mdl, tpl, ul, m12l, wl = start
        steps = rejected = 0  # since the last recorded point (virtual points in between)
        for k in range(k0, len(t)):
            tk = t[k]
            hh = tk - tl
            if hh > 0.0:
                dfd = (fd[k] - fdl) / hh
                dmd = (md[k] - mdl) / hh
                dtp = (tp[k] - tpl) / hh
                du = (u[k] - ul) / hh
                dm12 = (m12[k] - m12l) / hh
                w = abs(wl) if abs(wl) > abs(omega[k]) else abs(omega[k])
                if w < OMEGA_FLOOR_RAD_S:
                    w = OMEGA_FLOOR_RAD_S
                ate, atb = self.atol_e, self.atol_b
                atve, atvb = ate * w, atb * w
                s = 0.0  # time since tl
                h = self.h_suggest if self.h_suggest > 0.0 else hh
                while s < hh:
                    rem = hh - s
                    truncated = False
                    if h >= rem * (1.0 - 1e-9):
                        h = rem
                        truncated = True
                    elif h > 0.5 * rem:
                        h = 0.5 * rem
                        truncated = True
                    if self.cfl_length is not None:
                        umax = abs(ul + du * s) if abs(ul + du * s) > abs(u[k]) else abs(u[k])
                        if umax > 0.0 and h * 0.5 * umax > 0.5 * self.cfl_length:
                            h = self.cfl_length / umax
                            truncated = False
                    # stage 1 at (tl + s, y)
                    cached = self.stage1_cache
                    f1 = cached if cached is not None else self.forces(e, b, ve, vb, ul + du * s, tpl + dtp * s, 1)
                    self.stage1_cache = f1
                    m12s = m12l + dm12 * s
                    fx1 = f1[0] + fdl + dfd * s
                    mx1 = f1[1] + mdl + dmd * s
                    ae1, ab1 = self._accel(fx1, mx1, m12s, locked)
                    det_m = m11 * m22 - m12s * m21
                    # explicit time derivative of the forces, as accelerations: M^-1 (dfd + dF/dU U', ...).
                    # The film's part (the wedge force follows U(t)) matters: without it the stiff
                    # velocity's error estimate would be first order in h.
                    ftt = dfd + f1[20] * du
                    mtt = dmd + f1[21] * du
                    if locked:
                        aet, abt = ftt / m11, 0.0
                    else:
                        aet = (m22 * ftt - m12s * mtt) / det_m
                        abt = (m11 * mtt - m21 * ftt) / det_m
                    while True:
                        gh = g * h
                        g2h2 = gh * gh
                        # S = M - gh Cv - g^2 h^2 Kq (Cv = f1[2:6], Kq = f1[6:10])
                        s11 = m11 - gh * f1[2] - g2h2 * f1[6]
                        s12 = m12s - gh * f1[3] - g2h2 * f1[7]
                        s21 = m21 - gh * f1[4] - g2h2 * f1[8]
                        s22 = m22 - gh * f1[5] - g2h2 * f1[9]
                        # stage 1: r_q = v, r_v = a + gh a_t
                        rqe, rqb = ve, vb
                        rve, rvb = ae1 + gh * aet, ab1 + gh * abt
                        k1qe, k1qb, k1ve, k1vb = self._stage_solve(
                            s11, s12, s21, s22, m11, m12s, m21, m22, f1, gh, rqe, rqb, rve, rvb, locked
                        )
                        # stage 2 at (tl + s + h, y + h k1)
                        e2 = e + h * k1qe
                        b2 = b + h * k1qb
                        ve2 = ve + h * k1ve
                        vb2 = vb + h * k1vb
                        sh = s + h
                        f2 = self.forces(e2, b2, ve2, vb2, ul + du * sh, tpl + dtp * sh, 2)
                        ae2, ab2 = self._accel(f2[0] + fdl + dfd * sh, f2[1] + mdl + dmd * sh, m12l + dm12 * sh, locked)
                        rqe, rqb = ve2 - 2.0 * k1qe, vb2 - 2.0 * k1qb
                        rve, rvb = ae2 - 2.0 * k1ve - gh * aet, ab2 - 2.0 * k1vb - gh * abt
                        k2qe, k2qb, k2ve, k2vb = self._stage_solve(
                            s11, s12, s21, s22, m11, m12s, m21, m22, f1, gh, rqe, rqb, rve, rvb, locked
                        )
                        # error estimate h (k1 + k2) / 2, filtered through (I - gh J)^-1 (see the docstring)
                        hh2 = 0.5 * h
                        dqe, dqb, dve, dvb = self._stage_solve(
                            s11, s12, s21, s22, m11, m12s, m21, m22, f1, gh,
                            hh2 * (k1qe + k2qe), hh2 * (k1qb + k2qb),
                            hh2 * (k1ve + k2ve),
                            hh2 * (k1vb + k2vb), locked,
                        )  # fmt: skip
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
                                stats.forced += 1
                            break
                        rejected += 1
                        h *= fac
                        truncated = False
                        if h < MIN_STEP_S:
                            h = MIN_STEP_S
                    en = e + h * (1.5 * k1qe + 0.5 * k2qe)
                    bn = b + h * (1.5 * k1qb + 0.5 * k2qb)
                    ven = ve + h * (1.5 * k1ve + 0.5 * k2ve)
                    vbn = vb + h * (1.5 * k1vb + 0.5 * k2vb)
                    if not (math.isfinite(en) and math.isfinite(bn) and math.isfinite(ven) and math.isfinite(vbn)):
                        stats.recoveries += 1
                        en, bn, ven, vbn = e, b, 0.0, 0.0
                    film.accept(h)
                    e, b, ve, vb = en, bn, ven, vbn
                    if locked:
                        b = vb = 0.0
                    self.stage1_cache = None
                    steps += 1
                    s += h
                    h_next = h * fac
                    if truncated and h_next < self.h_suggest:
                        h_next = self.h_suggest
                    self.h_suggest = h_next
                    h = h_next
                    if steps > MAX_STEPS_PER_INTERVAL:
                        break
            tl, fdl, mdl, tpl, ul, m12l, wl = tk, fd[k], md[k], tp[k], u[k], m12[k], omega[k]
            self.e, self.b, self.ve, self.vb = e, b, ve, vb
            if record[k]:
                cached = self.stage1_cache
                f1 = cached if cached is not None else self.forces(e, b, ve, vb, ul, tpl, 1)
                self.stage1_cache = f1
                ae, ab = self._accel(f1[0] + fdl, f1[1] + mdl, m12l, locked)
                recs.append(self._record(e, b, ve, vb, ae, ab, f1, steps, rejected))
                if details is not None:
                    dets.append(details())  # type: ignore[operator]
                stats.steps += steps
                stats.rejected += rejected
                steps = rejected = 0
        stats.steps += steps
        stats.rejected += rejected
        self.e, self.b, self.ve, self.vb = e, b, ve, vb
        self.last_point = (tl, fdl, mdl, tpl, ul, m12l, wl)
        return recs, dets

    def _accel(self, fx: float, mx: float, m12: float, locked: bool) -> tuple[float, float]:
        mass = self.mass
        if locked:
            return fx / mass.m11, 0.0
        det = mass.m11 * mass.m22 - m12 * mass.m21
        return (mass.m22 * fx - m12 * mx) / det, (mass.m11 * mx - mass.m21 * fx) / det

    @staticmethod
    def _stage_solve(
        s11: float,
        s12: float,
        s21: float,
        s22: float,
        m11: float,
        m12: float,
        m21: float,
        m22: float,
        f1: tuple[float, ...],
        gh: float,
        rqe: float,
        rqb: float,
        rve: float,
        rvb: float,
        locked: bool,
    ) -> tuple[float, float, float, float]:
        """(I - gh J) k = r with J = [[0, I], [M^-1 Kq, M^-1 Cv]]: S k_v = M r_v + gh Kq r_q, k_q = r_q + gh k_v."""
        if locked:
            kv = (m11 * rve + gh * f1[6] * rqe) / s11
            return rqe + gh * kv, 0.0, kv, 0.0
        b1 = m11 * rve + m12 * rvb + gh * (f1[6] * rqe + f1[7] * rqb)
        b2 = m21 * rve + m22 * rvb + gh * (f1[8] * rqe + f1[9] * rqb)
        det = s11 * s22 - s12 * s21
        kve = (s22 * b1 - s12 * b2) / det
        kvb = (s11 * b2 - s21 * b1) / det
        return rqe + gh * kve, rqb + gh * kvb, kve, kvb

    @staticmethod
    def _record(
        e: float, b: float, ve: float, vb: float, ae: float, ab: float, f1: tuple[float, ...], steps: int, rej: int
    ) -> tuple[float, ...]:
        return (e, b, ve, vb, ae, ab, f1[10], f1[11], f1[12], f1[13], f1[14], f1[15], f1[16], f1[17], f1[18], f1[19],
                float(steps), float(rej))  # fmt: skip
