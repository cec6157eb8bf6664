"""Slap events, crossings and per-cycle outputs of the `secondary` model (docs/secondary.md, section 7).

The tracker reads the integrator's points, not only the input samples: the stream inserts virtual points
so that no step exceeds integrator_max_step_deg (0.5 deg by default), and every point is a row of
`CycleInputs`. So events, crossings, min film and max contact pressure are resolved to a fraction of
0.5 deg whatever the bench's sample rate (18 deg per sample at 1 kHz and 3000 rpm).

Crossings, for each skirt end k (top: zeta_t, bottom: zeta_b) with eccentricity e_k and speed v_k: a
crossing starts at t0 (the first point where e_k has changed sign towards side s = +1 thrust, -1
anti-thrust) and ends at t1, the first point from t0 on with s v_k <= 0. Per crossing: its crank angle,
end, side, the peak of s v_k and of K_s over its points, and the approach dissipation D = integral over
[t0, t1] of the film's power on the lateral motion from the pad on side s, -(F_s e_p' + M_s beta')
(trapezoid between points). It impacts if the end's film on side s (the pad's minimum over the axial
band within 10 % of the skirt length from end k) falls to g_s c or below within [t0, t1]; the impact
instant t_i is the first such time, found inside the interval between points on the cubic Hermite of the
film through its values and rates there; reported there: the crank angle (linear in time, as the input
is), v_imp = s v_k(t_i) (the Hermite of v_k through its values and accelerations), the film, and
K_imp = 1/2 m_eq v_imp^2 with m_eq = 1 / (g^T M_s^-1 g), g = (1, zeta_k).

Slap events, by `slap_metric`: `impact` (default): the impacts; `traverse_peak`: a crossing whose film on
side s at t1, over the part of the skirt between the pin and end k, is <= g_s c, reported at the point of
its peak s v_k with v_imp = that peak. Resolution of traverse_peak: the points.

Cycles are 720 deg of the cycle angle from -360 deg (th = 0 at firing TDC); the angle is the first
sample's theta reduced to [-360, 360) deg, then accumulated from the wrapped point-to-point changes
(so theta may be given wrapped to 720 deg or unwrapped). Per cycle: the events (each in the cycle of its
instant), the crossings (each in the cycle of its start), TKE = sum of K_imp, max K_s, friction loss
W_f = integral P_f dt (viscous, boundary, pin; trapezoid between points, each interval counted in the
cycle of its first point), FMEP contribution W_f / V_d, mean friction power, min film and max contact
pressure with crank angle and place, max |eps_t|, |eps_b|, |beta|, and the input samples it holds. A
cycle is reported when it has ended and no crossing begun before its end is still open; `complete` says
whether the stream covered it from its start (its first sample at -360 deg, or an earlier one),
`final_t_s` is the time of the input sample that made it final (the one whose points began the next
cycle, or ended the last crossing begun before the cycle's end). `update` runs the crossings point by
point, so any chunking gives the same blocks.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import crossing_kernel as xk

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
    # The rows are the integrator's points: the input samples and the virtual points between them. real:
    # which rows are samples (None: all); sample_t_s: the time of the sample each row belongs to (a
    # virtual point's is the next sample's; None: the row's own time).
    real: NDArray[np.bool_] | None = None
    sample_t_s: FloatArray | None = None
    # jfo: the film's oil balance since the stream's start at each point [m^3] (inflow - outflow - storage
    # change, and the oil across the film's boundary either way); None: no balance (other cavitation models)
    oil_residual_m3: FloatArray | None = None
    oil_throughput_m3: FloatArray | None = None


SIDE_SIGN = {"thrust": 1.0, "anti-thrust": -1.0}  # a side as a number (+1 thrust), as the outputs carry it


def summary_values(block: Mapping[str, Any], t_s: float) -> dict[str, float]:
    """The values of a cycle block's one-row summary (piston/cycle_summary, the FMU's cycle outputs) that
    the block does not hold as numbers: its time `t_s` (the caller's clock), duration, completeness, slap
    count, largest impact speed and the side of its minimum film; every other value is the block's own."""
    events: Sequence[Mapping[str, Any]] = block["slap_events"]
    return {
        "t_s": float(t_s),
        "duration_s": float(block["end_t_s"] - block["start_t_s"]),
        "complete": 1.0 if block["complete"] else 0.0,
        "slap_count": float(len(events)),
        "impact_velocity_max_m_per_s": max((float(ev["impact_velocity_m_per_s"]) for ev in events), default=0.0),
        "min_film_side": SIDE_SIGN[block["min_film_side"]],
    }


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
    oil_residual: float = 0.0
    oil_throughput: float = 0.0
    end_t: float = 0.0
    end_sample_t: float = 0.0  # the sample whose point began the next cycle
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
        mass_balance: bool = False,
    ):
        if metric not in ("impact", "traverse_peak"):
            raise ValueError(f"slap metric {metric!r}: impact or traverse_peak")
        self.metric = metric
        self.clearance = clearance_m
        self.min_centred_gap = clearance_m if min_centred_gap_m is None else min_centred_gap_m
        self.gap = gap_ratio * clearance_m
        self.m_eq = impact_masses_kg
        self.v_d = displacement_m3
        self.mass_balance = mass_balance  # the film reports its oil balance (jfo): film_mass_balance_ratio
        self.reset()

    def reset(self) -> None:
        self._open: _Open | None = None
        self._closed: list[_Open] = []
        self._done: list[dict[str, Any]] = []
        self._events: list[dict[str, Any]] = []
        self._xstate = xk.new_state()  # each end's last point and open crossing (crossing_kernel)
        # t, P visc, P bound, P pin, oil residual, oil throughput, cycle index
        self._prev: tuple[float, float, float, float, float, float, int] | None = None
        self._pending: list[tuple[str, dict[str, Any], int]] = []  # (list, item, cycle) whose cycle is not open
        self._resolved: list[tuple[float, float, float]] = []  # (t0, t1, t1's sample) of crossings ended

    def update(self, c: CycleInputs) -> None:
        n = c.t_s.size
        if n == 0:
            return
        sample_t = c.t_s if c.sample_t_s is None else c.sample_t_s
        idx = np.floor((c.cycle_angle_rad + TWO_PI) / FOUR_PI).astype(np.int64)
        t = c.t_s
        # friction work and the oil balance per interval, attributed to the cycle of the interval's first point
        pv, pb, pp = c.friction_power_viscous_w, c.friction_power_boundary_w, c.friction_power_pin_w
        zeros = np.zeros(n)
        res = c.oil_residual_m3 if c.oil_residual_m3 is not None else zeros
        thr = c.oil_throughput_m3 if c.oil_throughput_m3 is not None else zeros
        cols = np.array([t, pv, pb, pp, res, thr])
        first = cols[:, 0] if self._prev is None else np.array(self._prev[:6])
        prevs = np.concatenate((first[:, None], cols[:, :-1]), axis=1)
        dt = t - prevs[0]
        dw = np.concatenate((0.5 * (cols[1:4] + prevs[1:4]) * dt, cols[4:] - prevs[4:]))  # rows: W visc, bound,
        # pin, oil residual, oil throughput
        idx_first = int(idx[0]) if self._prev is None else self._prev[6]
        self._prev = (*(float(x) for x in cols[:, -1]), int(idx[-1]))  # type: ignore[assignment]
        # points by cycle (contiguous runs; idx is non-decreasing for forward rotation)
        bounds = (np.flatnonzero(np.diff(idx)) + 1).tolist()
        starts, ends = [0, *bounds], [*bounds, n]
        # crossings and events first (they need the cycle of their instant), sample by sample
        self._crossings(c, idx, sample_t)
        for a, b in zip(starts, ends, strict=True):
            ci = int(idx[a])
            if self._open is None:
                self._open = _Open(ci, float(t[a]), complete=_at_cycle_start(float(c.cycle_angle_rad[a]), ci))
            elif self._open.index != ci:
                self._open.end_t = float(t[a])
                self._open.end_sample_t = float(sample_t[a])
                self._closed.append(self._open)
                self._open = _Open(ci, float(t[a]), complete=True)
            self._accumulate(self._open, c, a, b)
        # interval work: in the cycle of the interval's first point
        if not bounds and idx_first == idx[0]:  # the common chunk: every interval in one cycle
            groups = [(idx_first, slice(None))]
        else:
            idx_prev = np.concatenate(([idx_first], idx[:-1]))
            groups = [(ci, idx_prev == ci) for ci in np.unique(idx_prev).tolist()]
        for ci, sel in groups:
            target = self._find(int(ci))
            if target is not None:
                w = dw[:, sel].sum(axis=1).tolist()
                target.w_visc += w[0]
                target.w_bound += w[1]
                target.w_pin += w[2]
                target.oil_residual += w[3]
                target.oil_throughput += w[4]
        self._flush()

    def _place(self, kind: str, item: dict[str, Any], cyc: int) -> None:
        """Put an event or crossing in its cycle's list, or hold it until that cycle opens."""
        target = self._find(cyc)
        if target is not None:
            getattr(target, kind).append(item)
        elif self._open is None or cyc > self._open.index:
            self._pending.append((kind, item, cyc))

    def _end_crossing(self, row: FloatArray) -> None:
        """A crossing ended (a row of `crossing_kernel.run_crossings`' out): listed in its cycle, and its
        slap event, if any, by the metric."""
        k = int(row[xk.X_END])
        s = float(row[xk.x_col(xk.S_SIDE)])
        t0, t_end, film = float(row[xk.x_col(xk.S_T0)]), float(row[xk.X_T_END]), float(row[xk.X_FILM])
        self._resolved.append((t0, t_end, float(row[xk.X_T_END_SAMPLE])))
        best_v, best_t = float(row[xk.x_col(xk.S_BEST_V)]), float(row[xk.x_col(xk.S_BEST_T)])
        best_angle = float(row[xk.x_col(xk.S_BEST_ANGLE)])
        has_impact = row[xk.x_col(xk.S_HAS_IMPACT)] != 0.0
        side = "thrust" if s > 0 else "anti-thrust"
        crossing = {
            "crank_deg": cycle_angle_deg(float(row[xk.x_col(xk.S_ANGLE0)])),
            "t_s": t0,
            "end_t_s": t_end,
            "end": ENDS[k],
            "side": side,
            "peak_velocity_m_per_s": best_v,
            "peak_kinetic_energy_j": float(row[xk.x_col(xk.S_MAX_KS)]),
            "approach_dissipation_j": float(row[xk.x_col(xk.S_DISS)]),
            "impact": bool(has_impact),
            "impact_crank_deg": cycle_angle_deg(float(row[xk.x_col(xk.S_IMPACT_ANGLE)])) if has_impact else None,
        }
        self._place("crossings", crossing, int(row[xk.x_col(xk.S_CYCLE)]))
        ev: dict[str, Any] | None = None
        if self.metric == "traverse_peak":
            if film <= self.gap and best_v > 0.0:
                ev = {
                    "crank_deg": cycle_angle_deg(best_angle),
                    "t_s": best_t,
                    "end": ENDS[k],
                    "side": side,
                    "impact_velocity_m_per_s": best_v,
                    "kinetic_energy_j": 0.5 * self.m_eq[k] * best_v**2,
                    "film_at_arrival_m": film,
                    "cycle": math.floor((best_angle + TWO_PI) / FOUR_PI),
                }
        elif has_impact:
            t_i, a_i, v_i, h_i = (float(row[xk.x_col(c)]) for c in (xk.S_IMPACT_T, xk.S_IMPACT_ANGLE, xk.S_IMPACT_V,
                                                                    xk.S_IMPACT_H))  # fmt: skip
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
                "peak_velocity_m_per_s": best_v,
                "peak_kinetic_energy_j": crossing["peak_kinetic_energy_j"],
                "approach_dissipation_j": crossing["approach_dissipation_j"],
            }
        if ev is not None:
            self._events.append(ev)
            self._place("events", ev, ev["cycle"])

    def _find(self, index: int) -> _Open | None:
        if self._open is not None and self._open.index == index:
            return self._open
        for cyc in self._closed:
            if cyc.index == index:
                return cyc
        return None

    def _accumulate(self, o: _Open, c: CycleInputs, a: int, b: int) -> None:
        o.samples += b - a if c.real is None else int(np.count_nonzero(c.real[a:b]))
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

    def _crossings(self, c: CycleInputs, idx: NDArray[np.int64], sample_t: FloatArray) -> None:
        """The chunk's points through `crossing_kernel.run_crossings` (top end, then bottom, at each point);
        the crossings that end are listed in that order."""
        rows = [sample_t, c.t_s, c.cycle_angle_rad]
        for k in range(2):
            rows += [c.e_end_m[k], c.v_end_m_per_s[k], c.a_end_m_per_s2[k], *c.part_min_film_m[k],
                     *c.band_film_m[k], *c.band_film_rate_m_per_s[k]]  # fmt: skip
        rows += [*c.pad_film_power_w, c.kinetic_energy_j]
        cols = np.array(rows, dtype=float)
        assert cols.shape[0] == xk.N_COLS
        out = np.empty((2 * c.t_s.size, xk.N_OUT))
        n = xk.run_crossings(cols, idx.astype(float), self.gap, self._xstate, out)
        for row in out[:n]:
            self._end_crossing(row)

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
        st = self._xstate
        open_t0 = min((float(st[k, xk.S_T0]) for k in range(2) if st[k, xk.S_ACTIVE] != 0.0), default=math.inf)
        keep = []
        for cyc in self._closed:
            if open_t0 >= cyc.end_t:
                ends = [t1s for t0, _, t1s in self._resolved if t0 < cyc.end_t]
                cyc.final_t = max([cyc.end_sample_t, *ends])
                self._done.append(self._summary(cyc))
            else:
                keep.append(cyc)
        self._closed = keep
        # crossings that ended before every cycle still to be finalised began can no longer matter
        oldest = min([c.end_t for c in self._closed] + ([self._open.start_t] if self._open is not None else []),
                     default=math.inf)  # fmt: skip
        self._resolved = [r for r in self._resolved if r[1] >= oldest]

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
            "film_mass_balance_ratio": (
                abs(o.oil_residual) / o.oil_throughput if self.mass_balance and o.oil_throughput > 0.0 else None
            ),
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
