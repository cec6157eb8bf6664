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
    def forces(self, e: float, b: float, ve: float, vb: float, u: float, tp: float) -> tuple[float, ...]:
        """Stage 1's generalized forces (F, M), their Jacobians (the stage matrices' Cv and Kq in (e_p, beta)
        coordinates) and parts (the record's); stage 2 needs only (F, M), computed inline in `run`."""
        zt, zb = self.zt, self.zb
        et = e + zt * b
        eb = e + zb * b
        fh, mh, jft, jfb, jmt, jmb, ffv, mfv, jfu, jmu, kft, kfb, kmt, kmb = self.film.stage1(
            et, eb, ve + zt * vb, ve + zb * vb, u
        )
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
        return (f, m, jft + jfb, zt * jft + zb * jfb, jmt + jmb, zt * jmt + zb * jmb, kft + kfb, zt * kft + zb * kfb,
                kmt + kmb, zt * kmt + zb * kmb, fh, mh, ffv, mfv, fc, mc, lc, lcc, ffb, mfb, jfu, jmu)  # fmt: skip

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
        (`RECORD_FIELDS`) per point with record[k] true, and `details()` of the film there if given.

        One plain-float loop: the stage solves, the accelerations and stage 2's forces are written out
        inline (a Python call costs about as much as the arithmetic it would hold), the same arithmetic as
        `_accel` and `_stage_solve` term by term; the 2x2 determinant is shared by an attempt's three solves.
        """
        recs: list[tuple[float, ...]] = []
        dets: list[object] = []
        mass = self.mass
        m11, m21, m22 = mass.m11, mass.m21, mass.m22
        locked = mass.tilt_locked
        g = GAMMA
        e, b, ve, vb = self.e, self.b, self.ve, self.vb
        stats = self.stats
        film = self.film
        stage2 = film.stage2
        accept = film.accept
        forces = self.forces
        ct = self.contact
        ct_c, ct_ovf, ct_hcut = (ct.geom.clearance_m, ct.ov_floor, ct.h_cut) if ct is not None else (0.0, 0.0, 0.0)
        zt, zb = self.zt, self.zb
        f_ext, m_ext, fr_on = self.f_ext, self.m_ext, self.fric_on
        mu_b, u_reg, radius, pin_offset = self.mu_b, self.u_reg, self.radius, self.pin_offset
        ate, atb = self.atol_e, self.atol_b
        cfl = self.cfl_length
        isfinite = math.isfinite
        sqrt = math.sqrt
        h_sug = self.h_suggest
        cache1 = self.stage1_cache
        k0 = 0
        if start is None:
            # First sample: the state at rest, centred; evaluate there.
            f1 = forces(e, b, ve, vb, u[0], tp[0])
            cache1 = f1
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
                uk = u[k]
                w = abs(wl) if abs(wl) > abs(omega[k]) else abs(omega[k])
                if w < OMEGA_FLOOR_RAD_S:
                    w = OMEGA_FLOOR_RAD_S
                atve, atvb = ate * w, atb * w
                s = 0.0  # time since tl
                h = h_sug if h_sug > 0.0 else hh
                while s < hh:
                    rem = hh - s
                    truncated = False
                    if h >= rem * (1.0 - 1e-9):
                        h = rem
                        truncated = True
                    elif h > 0.5 * rem:
                        h = 0.5 * rem
                        truncated = True
                    if cfl is not None:
                        umax = abs(ul + du * s) if abs(ul + du * s) > abs(uk) else abs(uk)
                        if umax > 0.0 and h * 0.5 * umax > 0.5 * cfl:
                            h = cfl / umax
                            truncated = False
                    # stage 1 at (tl + s, y)
                    f1 = cache1 if cache1 is not None else forces(e, b, ve, vb, ul + du * s, tpl + dtp * s)
                    cache1 = f1
                    cv11, cv12, cv21, cv22, kq11, kq12, kq21, kq22 = f1[2:10]
                    m12s = m12l + dm12 * s
                    fx1 = f1[0] + fdl + dfd * s
                    mx1 = f1[1] + mdl + dmd * s
                    det_m = m11 * m22 - m12s * m21
                    if locked:
                        ae1, ab1 = fx1 / m11, 0.0
                    else:
                        ae1, ab1 = (m22 * fx1 - m12s * mx1) / det_m, (m11 * mx1 - m21 * fx1) / det_m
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
                        # S = M - gh Cv - g^2 h^2 Kq; (I - gh J) k = r with J = [[0, I], [M^-1 Kq, M^-1 Cv]]:
                        # S k_v = M r_v + gh Kq r_q, k_q = r_q + gh k_v (three solves with this S)
                        s11 = m11 - gh * cv11 - g2h2 * kq11
                        s12 = m12s - gh * cv12 - g2h2 * kq12
                        s21 = m21 - gh * cv21 - g2h2 * kq21
                        s22 = m22 - gh * cv22 - g2h2 * kq22
                        det = s11 * s22 - s12 * s21
                        # stage 1: r_q = v, r_v = a + gh a_t
                        rqe, rqb = ve, vb
                        rve, rvb = ae1 + gh * aet, ab1 + gh * abt
                        if locked:
                            k1ve = (m11 * rve + gh * kq11 * rqe) / s11
                            k1qe, k1qb, k1vb = rqe + gh * k1ve, 0.0, 0.0
                        else:
                            r1 = m11 * rve + m12s * rvb + gh * (kq11 * rqe + kq12 * rqb)
                            r2 = m21 * rve + m22 * rvb + gh * (kq21 * rqe + kq22 * rqb)
                            k1ve = (s22 * r1 - s12 * r2) / det
                            k1vb = (s11 * r2 - s21 * r1) / det
                            k1qe, k1qb = rqe + gh * k1ve, rqb + gh * k1vb
                        # stage 2 at (tl + s + h, y + h k1): the forces as `forces` has them, F and M only
                        e2 = e + h * k1qe
                        be2 = b + h * k1qb
                        ve2 = ve + h * k1ve
                        vb2 = vb + h * k1vb
                        sh = s + h
                        u2 = ul + du * sh
                        tp2 = tpl + dtp * sh
                        et2 = e2 + zt * be2
                        eb2 = e2 + zb * be2
                        fh, mh, ffv, mfv = stage2(et2, eb2, ve2 + zt * vb2, ve2 + zb * vb2, u2)
                        fc = mc = ffb = mfb = 0.0
                        # ct.possible(et2, eb2), inline
                        mm = abs(et2) if abs(et2) > abs(eb2) else abs(eb2)
                        if ct is not None and ct_c - mm + ct_ovf < ct_hcut:
                            res = ct.evaluate(et2, eb2)
                            if res is not None:
                                fc, mc = res.force_n, res.moment_n_m
                                ffb, cfb = boundary_friction(mu_b, u_reg, u2, res.load_n, res.load_cos_n)
                                mfb = friction_moment_n_m(radius, pin_offset, ffb, cfb)
                        fx2 = fh + fc + f_ext - tp2 * (ffv + ffb) * fr_on + fdl + dfd * sh
                        mx2 = mh + mc + m_ext + (mfv + mfb) * fr_on + mdl + dmd * sh
                        if locked:
                            ae2, ab2 = fx2 / m11, 0.0
                        else:
                            m12h = m12l + dm12 * sh
                            det2 = m11 * m22 - m12h * m21
                            ae2, ab2 = (m22 * fx2 - m12h * mx2) / det2, (m11 * mx2 - m21 * fx2) / det2
                        rqe, rqb = ve2 - 2.0 * k1qe, vb2 - 2.0 * k1qb
                        rve, rvb = ae2 - 2.0 * k1ve - gh * aet, ab2 - 2.0 * k1vb - gh * abt
                        if locked:
                            k2ve = (m11 * rve + gh * kq11 * rqe) / s11
                            k2qe, k2qb, k2vb = rqe + gh * k2ve, 0.0, 0.0
                        else:
                            r1 = m11 * rve + m12s * rvb + gh * (kq11 * rqe + kq12 * rqb)
                            r2 = m21 * rve + m22 * rvb + gh * (kq21 * rqe + kq22 * rqb)
                            k2ve = (s22 * r1 - s12 * r2) / det
                            k2vb = (s11 * r2 - s21 * r1) / det
                            k2qe, k2qb = rqe + gh * k2ve, rqb + gh * k2vb
                        # error estimate h (k1 + k2) / 2, filtered through (I - gh J)^-1 (see the docstring)
                        hh2 = 0.5 * h
                        rqe, rqb = hh2 * (k1qe + k2qe), hh2 * (k1qb + k2qb)
                        rve, rvb = hh2 * (k1ve + k2ve), hh2 * (k1vb + k2vb)
                        if locked:
                            dve = (m11 * rve + gh * kq11 * rqe) / s11
                            err = abs(rqe + gh * dve) / ate
                            x = abs(dve) / atve
                            if x > err:
                                err = x
                        else:
                            r1 = m11 * rve + m12s * rvb + gh * (kq11 * rqe + kq12 * rqb)
                            r2 = m21 * rve + m22 * rvb + gh * (kq21 * rqe + kq22 * rqb)
                            dve = (s22 * r1 - s12 * r2) / det
                            dvb = (s11 * r2 - s21 * r1) / det
                            err = abs(rqe + gh * dve) / ate
                            x = abs(dve) / atve
                            if x > err:
                                err = x
                            x = abs(rqb + gh * dvb) / atb
                            if x > err:
                                err = x
                            x = abs(dvb) / atvb
                            if x > err:
                                err = x
                        if not (err <= 1e300):  # NaN or overflow: retry much smaller
                            err = 1e300
                        fac = 0.9 / sqrt(err) if err > 1e-12 else 4.0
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
                    if not (isfinite(en) and isfinite(bn) and isfinite(ven) and isfinite(vbn)):
                        stats.recoveries += 1
                        en, bn, ven, vbn = e, b, 0.0, 0.0
                    accept(h)
                    e, b, ve, vb = en, bn, ven, vbn
                    if locked:
                        b = vb = 0.0
                    cache1 = None
                    steps += 1
                    s += h
                    h_next = h * fac
                    if truncated and h_next < h_sug:
                        h_next = h_sug
                    h_sug = h_next
                    h = h_next
                    if steps > MAX_STEPS_PER_INTERVAL:
                        break
            tl, fdl, mdl, tpl, ul, m12l, wl = tk, fd[k], md[k], tp[k], u[k], m12[k], omega[k]
            self.e, self.b, self.ve, self.vb = e, b, ve, vb
            self.h_suggest = h_sug
            if record[k]:
                f1 = cache1 if cache1 is not None else forces(e, b, ve, vb, ul, tpl)
                cache1 = f1
                ae, ab = self._accel(f1[0] + fdl, f1[1] + mdl, m12l, locked)
                recs.append(self._record(e, b, ve, vb, ae, ab, f1, steps, rejected))
                if details is not None:
                    dets.append(details())  # type: ignore[operator]
                stats.steps += steps
                stats.rejected += rejected
                steps = rejected = 0
            self.stage1_cache = cache1
        stats.steps += steps
        stats.rejected += rejected
        self.e, self.b, self.ve, self.vb = e, b, ve, vb
        self.h_suggest = h_sug
        self.stage1_cache = cache1
        self.last_point = (tl, fdl, mdl, tpl, ul, m12l, wl)
        return recs, dets

    def _accel(self, fx: float, mx: float, m12: float, locked: bool) -> tuple[float, float]:
        mass = self.mass
        if locked:
            return fx / mass.m11, 0.0
        det = mass.m11 * mass.m22 - m12 * mass.m21
        return (mass.m22 * fx - m12 * mx) / det, (mass.m11 * mx - mass.m21 * fx) / det

    @staticmethod
    def _record(
        e: float, b: float, ve: float, vb: float, ae: float, ab: float, f1: tuple[float, ...], steps: int, rej: int
    ) -> tuple[float, ...]:
        return (e, b, ve, vb, ae, ab, f1[10], f1[11], f1[12], f1[13], f1[14], f1[15], f1[16], f1[17], f1[18], f1[19],
                float(steps), float(rej))  # fmt: skip
