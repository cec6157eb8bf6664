"""Slap events, crossings and per-cycle outputs of the `secondary` model (docs/secondary.md, section 7).

Crossings, for each skirt end k (top: zeta_t, bottom: zeta_b) with eccentricity e_k and speed v_k: a
crossing starts at t0 (the first sample where e_k has changed sign towards side s = +1 thrust, -1
anti-thrust) and ends at t1, the first sample from t0 on with s v_k <= 0. Per crossing: its crank angle,
end, side, the peak of s v_k and of K_s over its samples, and the approach dissipation D = integral over
[t0, t1] of the film's power on the lateral motion from the pad on side s, -(F_s e_p' + M_s beta')
(trapezoid between samples). It impacts if the end's film on side s (the pad's minimum over the axial
band within 10 % of the skirt length from end k) falls to g_s c or below within [t0, t1]; the impact
instant t_i is the first such time, found inside the sample interval on the cubic Hermite of the film
through its values and rates at the interval's samples; reported there: the crank angle (linear in time,
as the input is), v_imp = s v_k(t_i) (the Hermite of v_k through its values and accelerations), the film,
and K_imp = 1/2 m_eq v_imp^2 with m_eq = 1 / (g^T M_s^-1 g), g = (1, zeta_k).

Slap events, by `slap_metric`: `impact` (default): the impacts; `traverse_peak`: a crossing whose film on
side s at t1, over the part of the skirt between the pin and end k, is <= g_s c, reported at the sample of
its peak s v_k with v_imp = that peak. Resolution of traverse_peak: the input samples.

Cycles are 720 deg of the cycle angle from -360 deg (th = 0 at firing TDC); the angle is the first
sample's theta reduced to [-360, 360) deg, then accumulated from the wrapped sample-to-sample changes
(so theta may be given wrapped to 720 deg or unwrapped). Per cycle: the events (each in the cycle of its
instant), the crossings (each in the cycle of its start), TKE = sum of K_imp, max K_s, friction loss
W_f = integral P_f dt (viscous, boundary, pin; trapezoid between samples, each interval counted in the
cycle of its first sample), FMEP contribution W_f / V_d, mean friction power, min film and max contact pressure
with crank angle and place, max |eps_t|, |eps_b|, |beta|. A cycle is reported when it has ended and no
crossing begun before its end is still open; `complete` says whether the stream covered it from its start
(its first sample at -360 deg, or an earlier one), `final_t_s` is the time of the sample that made it
final (the next cycle's first sample, or the end of the last crossing begun before the cycle's end).
`update` (arrays of a chunk) and `update_one` (one sample) run the crossings sample by sample through the
same code, so any chunking gives the same blocks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
FOUR_PI = 4.0 * math.pi
TWO_PI = 2.0 * math.pi
ENDS = ("top", "bottom")


@dataclass
class CycleInputs:
    """Per-sample arrays one chunk gives the tracker (SI)."""

    t_s: FloatArray
    cycle_angle_rad: FloatArray  # accumulated, not wrapped
    e_end_m: tuple[FloatArray, FloatArray]  # top, bottom
    v_end_m_per_s: tuple[FloatArray, FloatArray]
    # min film on side s (0: thrust, 1: anti) over the part pin..end k (0: top, 1: bottom): [k][s]
    part_min_film_m: tuple[tuple[FloatArray, FloatArray], tuple[FloatArray, FloatArray]]
    friction_power_viscous_w: FloatArray
    friction_power_boundary_w: FloatArray
    kinetic_energy_j: FloatArray
    h_min_m: FloatArray
    h_min_side: FloatArray
    h_min_vt_rad: FloatArray
    h_min_z_m: FloatArray
    contact_pressure_max_pa: FloatArray
    eps_top: FloatArray
    eps_bottom: FloatArray
    tilt_rad: FloatArray
    a_end_m_per_s2: tuple[FloatArray, FloatArray]  # top, bottom: the ends' accelerations
    # the end's film on side s (0: thrust, 1: anti) over the band within 10 % of l_s from end k: [k][s]
    band_film_m: tuple[tuple[FloatArray, FloatArray], tuple[FloatArray, FloatArray]]
    band_film_rate_m_per_s: tuple[tuple[FloatArray, FloatArray], tuple[FloatArray, FloatArray]]
    pad_film_power_w: tuple[FloatArray, FloatArray]  # -(F_s e_p' + M_s beta') of the thrust, anti pad
    friction_power_pin_w: FloatArray  # -M_pin (beta' - phi'), >= 0


def _at_cycle_start(angle_rad: float, index: int) -> bool:
    """Whether a stream's first sample is at the start of its cycle (-360 deg): the cycle is seen whole."""
    return abs(angle_rad - (index * FOUR_PI - TWO_PI)) <= 1e-9


def cycle_angle_deg(angle_rad: float) -> float:
    """Accumulated cycle angle -> [-360, 360) deg."""
    return float((math.degrees(angle_rad) + 360.0) % 720.0 - 360.0)


@dataclass
class _Open:
    index: int
    start_t: float
    complete: bool
    w_visc: float = 0.0
    w_bound: float = 0.0
    w_pin: float = 0.0
    end_t: float = 0.0
    final_t: float = 0.0
    max_ks: float = 0.0
    min_film: float = math.inf
    min_film_deg: float = 0.0
    min_film_side: float = 0.0
    min_film_vt: float = 0.0
    min_film_z: float = 0.0
    max_pc: float = 0.0
    max_pc_deg: float = 0.0
    max_eps_t: float = 0.0
    max_eps_b: float = 0.0
    max_tilt: float = 0.0
    samples: int = 0
    events: list[dict[str, Any]] = field(default_factory=list)
    crossings: list[dict[str, Any]] = field(default_factory=list)


@dataclass
class _Crossing:
    side: float
    t0: float
    best_v: float
    best_t: float
    best_angle: float
    cycle_start: int
    angle0: float = 0.0
    max_ks: float = -math.inf
    dissipation: float = 0.0
    impact: tuple[float, float, float, float] | None = None  # t_i, cycle angle, v_imp, film


# (t, cycle angle, v, a, band film (thrust, anti), its rate, pad power (thrust, anti)) of an end's last sample
_EndSample = tuple[float, float, float, float, tuple[float, float], tuple[float, float], tuple[float, float]]


def hermite(y0: float, y1: float, m0: float, m1: float, tau: float) -> float:
    """Cubic Hermite on [0, 1] through y0, y1 with slopes m0, m1 (per unit tau)."""
    t2, t3 = tau * tau, tau * tau * tau
    return (2 * t3 - 3 * t2 + 1) * y0 + (t3 - 2 * t2 + tau) * m0 + (3 * t2 - 2 * t3) * y1 + (t3 - t2) * m1


def first_at_or_below(y0: float, y1: float, m0: float, m1: float, level: float) -> float | None:
    """The smallest tau in (0, 1] where the cubic Hermite (y0, y1, m0, m1) reaches `level` from above
    (y0 > level), or None if it stays above: exact on the monotone pieces between its turning points,
    then bisection to 1e-13 of the interval."""
    # H'(tau) = 3 A tau^2 + 2 B tau + m0
    a3 = 2.0 * (y0 - y1) + m0 + m1
    b2 = 3.0 * (y1 - y0) - 2.0 * m0 - m1
    qa, qb, qc = 3.0 * a3, 2.0 * b2, m0
    turns: list[float] = []
    if abs(qa) > 1e-300:
        disc = qb * qb - 4.0 * qa * qc
        if disc >= 0.0:
            r = math.sqrt(disc)
            turns = sorted(x for x in ((-qb - r) / (2.0 * qa), (-qb + r) / (2.0 * qa)) if 0.0 < x < 1.0)
    elif abs(qb) > 1e-300 and 0.0 < -qc / qb < 1.0:
        turns = [-qc / qb]
    lo = 0.0
    for hi in [*turns, 1.0]:
        if hermite(y0, y1, m0, m1, hi) <= level:
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                if hermite(y0, y1, m0, m1, mid) <= level:
                    hi = mid
                else:
                    lo = mid
                if hi - lo <= 1e-13:
                    break
            return hi
        lo = hi
    return None


class CycleTracker:
    """Accumulates slap events and cycle blocks across chunks (chunk-invariant)."""

    def __init__(
        self,
        clearance_m: float,
        gap_ratio: float,
        impact_masses_kg: tuple[float, float],
        displacement_m3: float,
        metric: str = "impact",
        min_centred_gap_m: float | None = None,
    ):
        if metric not in ("impact", "traverse_peak"):
            raise ValueError(f"slap metric {metric!r}: impact or traverse_peak")
        self.metric = metric
        self.clearance = clearance_m
        self.min_centred_gap = clearance_m if min_centred_gap_m is None else min_centred_gap_m
        self.gap = gap_ratio * clearance_m
        self.m_eq = impact_masses_kg
        self.v_d = displacement_m3
        self.reset()

    def reset(self) -> None:
        self._open: _Open | None = None
        self._closed: list[_Open] = []
        self._done: list[dict[str, Any]] = []
        self._events: list[dict[str, Any]] = []
        self._cross: list[_Crossing | None] = [None, None]
        self._prev_sign = [0.0, 0.0]
        self._prev: tuple[float, float, float, float, int] | None = None  # t, P visc, P bound, P pin, cycle index
        self._pending: list[tuple[str, dict[str, Any], int]] = []  # (list, item, cycle) whose cycle is not open
        self._prev_end: list[_EndSample | None] = [None, None]
        self._resolved: list[tuple[float, float]] = []  # (t0, t1) of crossings ended, for final_t

    def update(self, c: CycleInputs) -> None:
        n = c.t_s.size
        if n == 0:
            return
        idx = np.floor((c.cycle_angle_rad + TWO_PI) / FOUR_PI).astype(np.int64)
        t = c.t_s
        # friction work per interval, attributed to the cycle of the interval's first sample
        pv, pb, pp = c.friction_power_viscous_w, c.friction_power_boundary_w, c.friction_power_pin_w
        if self._prev is None:
            t_prev = np.concatenate(([t[0]], t[:-1]))
            pv_prev = np.concatenate(([pv[0]], pv[:-1]))
            pb_prev = np.concatenate(([pb[0]], pb[:-1]))
            pp_prev = np.concatenate(([pp[0]], pp[:-1]))
            idx_prev = np.concatenate(([idx[0]], idx[:-1]))
        else:
            tp_, pvp, pbp, ppp, ip = self._prev
            t_prev = np.concatenate(([tp_], t[:-1]))
            pv_prev = np.concatenate(([pvp], pv[:-1]))
            pb_prev = np.concatenate(([pbp], pb[:-1]))
            pp_prev = np.concatenate(([ppp], pp[:-1]))
            idx_prev = np.concatenate(([ip], idx[:-1]))
        dt = t - t_prev
        dwv = 0.5 * (pv + pv_prev) * dt
        dwb = 0.5 * (pb + pb_prev) * dt
        dwp = 0.5 * (pp + pp_prev) * dt
        self._prev = (float(t[-1]), float(pv[-1]), float(pb[-1]), float(pp[-1]), int(idx[-1]))
        # samples by cycle (contiguous runs; idx is non-decreasing for forward rotation)
        bounds = np.flatnonzero(np.diff(idx)) + 1
        starts = np.concatenate(([0], bounds))
        ends = np.concatenate((bounds, [n]))
        # crossings and events first (they need the cycle of their instant), sample by sample
        self._crossings(c, idx)
        for a, b in zip(starts.tolist(), ends.tolist(), strict=True):
            ci = int(idx[a])
            if self._open is None:
                self._open = _Open(ci, float(t[a]), complete=_at_cycle_start(float(c.cycle_angle_rad[a]), ci))
            elif self._open.index != ci:
                self._open.end_t = float(t[a])
                self._closed.append(self._open)
                self._open = _Open(ci, float(t[a]), complete=True)
            self._accumulate(self._open, c, a, b)
        # interval work: by idx_prev
        for ci in np.unique(idx_prev).tolist():
            sel = idx_prev == ci
            target = self._find(int(ci))
            if target is not None:
                target.w_visc += float(dwv[sel].sum())
                target.w_bound += float(dwb[sel].sum())
                target.w_pin += float(dwp[sel].sum())
        self._flush()

    def update_one(
        self,
        t: float,
        angle: float,
        e_end: tuple[float, float],
        v_end: tuple[float, float],
        part_min_film: tuple[tuple[float, float], tuple[float, float]],
        friction_power_viscous_w: float,
        friction_power_boundary_w: float,
        kinetic_energy_j: float,
        h_min: tuple[float, float, float, float],  # h [m], side (+1 / -1), vt [rad], z [m]
        contact_pressure_max_pa: float,
        eps: tuple[float, float, float],  # eps_top, eps_bottom, tilt [rad]
        a_end: tuple[float, float],
        band_film: tuple[tuple[float, float], tuple[float, float]],
        band_film_rate: tuple[tuple[float, float], tuple[float, float]],
        pad_film_power: tuple[float, float],
        friction_power_pin_w: float = 0.0,
    ) -> None:
        """`update` of one sample in plain floats (the stream's `step`): the same rules, the same blocks."""
        idx = math.floor((angle + TWO_PI) / FOUR_PI)
        pv, pb, pp = friction_power_viscous_w, friction_power_boundary_w, friction_power_pin_w
        if self._prev is None:
            t_prev, pv_prev, pb_prev, pp_prev, idx_prev = t, pv, pb, pp, idx
        else:
            t_prev, pv_prev, pb_prev, pp_prev, idx_prev = self._prev
        dt = t - t_prev
        dwv = 0.5 * (pv + pv_prev) * dt
        dwb = 0.5 * (pb + pb_prev) * dt
        dwp = 0.5 * (pp + pp_prev) * dt
        self._prev = (t, pv, pb, pp, idx)
        for k in range(2):
            self._end_sample(
                k, t, angle, e_end[k], v_end[k], a_end[k], part_min_film[k], band_film[k], band_film_rate[k],
                pad_film_power, kinetic_energy_j, idx,
            )  # fmt: skip
        if self._open is None:
            self._open = _Open(idx, t, complete=_at_cycle_start(angle, idx))
        elif self._open.index != idx:
            self._open.end_t = t
            self._closed.append(self._open)
            self._open = _Open(idx, t, complete=True)
        o = self._open
        o.samples += 1
        if kinetic_energy_j > o.max_ks:
            o.max_ks = kinetic_energy_j
        if h_min[0] < o.min_film:
            o.min_film = h_min[0]
            o.min_film_deg = cycle_angle_deg(angle)
            o.min_film_side, o.min_film_vt, o.min_film_z = h_min[1], h_min[2], h_min[3]
        if contact_pressure_max_pa > o.max_pc:
            o.max_pc = contact_pressure_max_pa
            o.max_pc_deg = cycle_angle_deg(angle)
        o.max_eps_t = max(o.max_eps_t, abs(eps[0]))
        o.max_eps_b = max(o.max_eps_b, abs(eps[1]))
        o.max_tilt = max(o.max_tilt, abs(eps[2]))
        target = self._find(idx_prev)
        if target is not None:
            target.w_visc += dwv
            target.w_bound += dwb
            target.w_pin += dwp
        self._flush()

    def _end_sample(
        self,
        k: int,
        t: float,
        angle: float,
        e: float,
        v: float,
        acc: float,
        part: tuple[float, float],
        band: tuple[float, float],
        rate: tuple[float, float],
        power: tuple[float, float],
        ks: float,
        idx: int,
    ) -> None:
        """One sample of end k: start, advance or end its crossing."""
        prev = self._prev_end[k]
        self._prev_end[k] = (t, angle, v, acc, band, rate, power)
        sign = 1.0 if e > 0.0 else (-1.0 if e < 0.0 else 0.0)
        crossed = sign != 0.0 and sign != self._prev_sign[k]
        if sign != 0.0:
            self._prev_sign[k] = sign
        cur = self._cross[k]
        if cur is None:
            if not crossed:
                return
            cur = _Crossing(sign, t, -math.inf, t, 0.0, idx, angle0=angle)
            self._cross[k] = cur
            si = 0 if sign > 0 else 1
            if band[si] <= self.gap:
                cur.impact = (t, angle, cur.side * v, band[si])
        else:
            assert prev is not None  # a crossing is open only after a sample
            si = 0 if cur.side > 0 else 1
            tp, ap, vp, accp, bandp, ratep, powerp = prev
            dt = t - tp
            cur.dissipation += 0.5 * (powerp[si] + power[si]) * dt
            if cur.impact is None:
                tau = first_at_or_below(bandp[si], band[si], ratep[si] * dt, rate[si] * dt, self.gap)
                if tau is not None:
                    v_i = hermite(vp, v, accp * dt, acc * dt, tau)
                    h_i = hermite(bandp[si], band[si], ratep[si] * dt, rate[si] * dt, tau)
                    cur.impact = (tp + tau * dt, ap + tau * (angle - ap), cur.side * v_i, h_i)
        sv = cur.side * v
        if sv > cur.best_v:
            cur.best_v, cur.best_t, cur.best_angle = sv, t, angle
        if ks > cur.max_ks:
            cur.max_ks = ks
        if sv > 0.0:
            return  # still open
        self._end_crossing(k, cur, t, part[0 if cur.side > 0 else 1])

    def _place(self, kind: str, item: dict[str, Any], cyc: int) -> None:
        """Put an event or crossing in its cycle's list, or hold it until that cycle opens."""
        target = self._find(cyc)
        if target is not None:
            getattr(target, kind).append(item)
        elif self._open is None or cyc > self._open.index:
            self._pending.append((kind, item, cyc))

    def _end_crossing(self, k: int, cur: _Crossing, t_end: float, film: float) -> None:
        """A crossing of end k ended at t_end with `film` on its side between the pin and the end."""
        self._resolved.append((cur.t0, t_end))
        s = cur.side
        side = "thrust" if s > 0 else "anti-thrust"
        crossing = {
            "crank_deg": cycle_angle_deg(cur.angle0),
            "t_s": cur.t0,
            "end_t_s": t_end,
            "end": ENDS[k],
            "side": side,
            "peak_velocity_m_per_s": cur.best_v,
            "peak_kinetic_energy_j": cur.max_ks,
            "approach_dissipation_j": cur.dissipation,
            "impact": cur.impact is not None,
            "impact_crank_deg": None if cur.impact is None else cycle_angle_deg(cur.impact[1]),
        }
        self._place("crossings", crossing, cur.cycle_start)
        ev: dict[str, Any] | None = None
        if self.metric == "traverse_peak":
            if film <= self.gap and cur.best_v > 0.0:
                ev = {
                    "crank_deg": cycle_angle_deg(cur.best_angle),
                    "t_s": cur.best_t,
                    "end": ENDS[k],
                    "side": side,
                    "impact_velocity_m_per_s": cur.best_v,
                    "kinetic_energy_j": 0.5 * self.m_eq[k] * cur.best_v**2,
                    "film_at_arrival_m": film,
                    "cycle": math.floor((cur.best_angle + TWO_PI) / FOUR_PI),
                }
        elif cur.impact is not None:
            t_i, a_i, v_i, h_i = cur.impact
            ev = {
                "crank_deg": cycle_angle_deg(a_i),
                "t_s": t_i,
                "end": ENDS[k],
                "side": side,
                "impact_velocity_m_per_s": v_i,
                "kinetic_energy_j": 0.5 * self.m_eq[k] * v_i**2,
                "film_at_arrival_m": h_i,
                "cycle": math.floor((a_i + TWO_PI) / FOUR_PI),
                "crossing_crank_deg": crossing["crank_deg"],
                "peak_velocity_m_per_s": cur.best_v,
                "peak_kinetic_energy_j": cur.max_ks,
                "approach_dissipation_j": cur.dissipation,
            }
        if ev is not None:
            self._events.append(ev)
            self._place("events", ev, ev["cycle"])
        self._cross[k] = None

    def _find(self, index: int) -> _Open | None:
        if self._open is not None and self._open.index == index:
            return self._open
        for cyc in self._closed:
            if cyc.index == index:
                return cyc
        return None

    def _accumulate(self, o: _Open, c: CycleInputs, a: int, b: int) -> None:
        o.samples += b - a
        ks = float(c.kinetic_energy_j[a:b].max())
        o.max_ks = max(o.max_ks, ks)
        j = int(np.argmin(c.h_min_m[a:b])) + a
        if c.h_min_m[j] < o.min_film:
            o.min_film = float(c.h_min_m[j])
            o.min_film_deg = cycle_angle_deg(float(c.cycle_angle_rad[j]))
            o.min_film_side = float(c.h_min_side[j])
            o.min_film_vt = float(c.h_min_vt_rad[j])
            o.min_film_z = float(c.h_min_z_m[j])
        j = int(np.argmax(c.contact_pressure_max_pa[a:b])) + a
        if c.contact_pressure_max_pa[j] > o.max_pc:
            o.max_pc = float(c.contact_pressure_max_pa[j])
            o.max_pc_deg = cycle_angle_deg(float(c.cycle_angle_rad[j]))
        o.max_eps_t = max(o.max_eps_t, float(np.abs(c.eps_top[a:b]).max()))
        o.max_eps_b = max(o.max_eps_b, float(np.abs(c.eps_bottom[a:b]).max()))
        o.max_tilt = max(o.max_tilt, float(np.abs(c.tilt_rad[a:b]).max()))

    def _crossings(self, c: CycleInputs, idx: NDArray[np.int64]) -> None:
        """The chunk's samples through `_end_sample`, both ends (update_one's order: top, then bottom)."""
        cols = [
            c.t_s, c.cycle_angle_rad, *c.e_end_m, *c.v_end_m_per_s, *c.a_end_m_per_s2,
            *c.part_min_film_m[0], *c.part_min_film_m[1], *c.band_film_m[0], *c.band_film_m[1],
            *c.band_film_rate_m_per_s[0], *c.band_film_rate_m_per_s[1], *c.pad_film_power_w, c.kinetic_energy_j,
        ]  # fmt: skip
        lists = [np.asarray(x, dtype=float).tolist() for x in cols]
        for i, ci in enumerate(idx.tolist()):
            (t, ang, et, eb, vt, vb, at, ab, pt0, pt1, pb0, pb1, bt0, bt1, bb0, bb1, rt0, rt1, rb0, rb1, pw0, pw1,
             ks) = (x[i] for x in lists)  # fmt: skip
            self._end_sample(0, t, ang, et, vt, at, (pt0, pt1), (bt0, bt1), (rt0, rt1), (pw0, pw1), ks, ci)
            self._end_sample(1, t, ang, eb, vb, ab, (pb0, pb1), (bb0, bb1), (rb0, rb1), (pw0, pw1), ks, ci)

    def _flush(self) -> None:
        still = []
        for kind, item, cyc_index in self._pending:
            target = self._find(cyc_index)
            if target is not None:
                getattr(target, kind).append(item)
            else:
                still.append((kind, item, cyc_index))
        self._pending = still
        # a closed cycle is final once no crossing begun before its end is still open
        open_t0 = min((x.t0 for x in self._cross if x is not None), default=math.inf)
        keep = []
        for cyc in self._closed:
            if open_t0 >= cyc.end_t:
                ends = [t1 for t0, t1 in self._resolved if t0 < cyc.end_t]
                cyc.final_t = max([cyc.end_t, *ends])
                self._done.append(self._summary(cyc))
            else:
                keep.append(cyc)
        self._closed = keep
        # crossings that ended before every cycle still to be finalised began can no longer matter
        oldest = min([c.end_t for c in self._closed] + ([self._open.start_t] if self._open is not None else []),
                     default=math.inf)  # fmt: skip
        self._resolved = [(t0, t1) for t0, t1 in self._resolved if t1 >= oldest]

    def _summary(self, o: _Open) -> dict[str, Any]:
        events = sorted(o.events, key=lambda ev: ev["t_s"])
        w = o.w_visc + o.w_bound + o.w_pin
        duration = o.end_t - o.start_t
        return {
            "cycle": o.index,
            "complete": o.complete,
            "start_t_s": o.start_t,
            "end_t_s": o.end_t,
            "final_t_s": o.final_t,
            "samples": o.samples,
            "slap_events": events,
            "crossings": sorted(o.crossings, key=lambda x: x["t_s"]),
            "transverse_kinetic_energy_j": float(sum(ev["kinetic_energy_j"] for ev in events)),
            "max_kinetic_energy_j": o.max_ks,
            "friction_loss_j": w,
            "friction_loss_viscous_j": o.w_visc,
            "friction_loss_boundary_j": o.w_bound,
            "friction_loss_pin_j": o.w_pin,
            "fmep_pa": w / self.v_d,
            "mean_friction_power_w": w / duration if duration > 0 else 0.0,
            "min_film_m": o.min_film,
            "min_film_crank_deg": o.min_film_deg,
            "min_film_side": "thrust" if o.min_film_side > 0 else "anti-thrust",
            "min_film_vt_rad": o.min_film_vt,
            "min_film_z_m": o.min_film_z,
            "max_contact_pressure_pa": o.max_pc,
            "max_contact_pressure_crank_deg": o.max_pc_deg,
            "max_abs_eps_top": o.max_eps_t,
            "max_abs_eps_bottom": o.max_eps_b,
            "max_tilt_rad": o.max_tilt,
            "running_clearance_m": self.clearance,  # the thermal clearance's result, as in the coefficients
            "min_centred_gap_m": self.min_centred_gap,  # the (hot) profile's narrowest gap along the skirt
            "cycles_used": None,
            "final_change_ratio": None,
        }

    def pop_events(self) -> list[dict[str, Any]]:
        out, self._events = self._events, []
        return out

    def pop_cycle_summaries(self) -> list[dict[str, Any]]:
        out, self._done = self._done, []
        return out
