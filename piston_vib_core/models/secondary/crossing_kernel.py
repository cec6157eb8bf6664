"""The crossings of the skirt ends, point by point, as a compiled kernel (`cycle.CycleTracker` runs it).

`run_crossings` follows each end's crossing (cycle.py's module docstring has the rules): it starts where
the end's eccentricity has changed sign, collects the peak speed and kinetic energy, the approach
dissipation (trapezoid between points) and the impact instant (the first time the end band's film on the
side it moves to reaches the threshold, on the cubic Hermite between two points), and ends at the first
point where the end has stopped or turned. A crossing that ends is written as a row of `out` (the X_*
columns); one still open at the last point stays in `state` (the S_* columns, one row per end) for the
next chunk, so any chunking gives the same rows. `hermite` and `first_at_or_below` are the interval
arithmetic of the impact instant.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..._jit import kernel

FloatArray = NDArray[np.float64]

# cols, the points' inputs, by row: the sample time a point belongs to, its time and cycle angle, then per
# end (top, bottom) C_END_STRIDE rows from C_END: e, v, a, the part film (thrust, anti), the band film
# (thrust, anti), its rate (thrust, anti); then the pads' film power (thrust, anti) and K_s.
C_SAMPLE_T, C_T, C_ANGLE, C_END = 0, 1, 2, 3
E_E, E_V, E_A, E_PART, E_BAND, E_RATE = 0, 1, 2, 3, 5, 7
C_END_STRIDE = 9
C_POWER = C_END + 2 * C_END_STRIDE
C_KS = C_POWER + 2
N_COLS = C_KS + 1

# state, per end: the last nonzero sign; the previous point (t, angle, v, a, band x2, rate x2, power x2);
# the open crossing: side, t0, peak s v with its time and angle, cycle index at t0, angle at t0, peak K_s,
# dissipation, and its impact (t, angle, v, film) once found.
(S_PREV_SIGN, S_HAS_PREV, S_PT, S_PANGLE, S_PV, S_PA, S_PBAND, S_PRATE, S_PPOWER, S_ACTIVE, S_SIDE, S_T0,
 S_BEST_V, S_BEST_T, S_BEST_ANGLE, S_CYCLE, S_ANGLE0, S_MAX_KS, S_DISS, S_HAS_IMPACT, S_IMPACT_T,
 S_IMPACT_ANGLE, S_IMPACT_V, S_IMPACT_H) = (0, 1, 2, 3, 4, 5, 6, 8, 10, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21,
                                            22, 23, 24, 25, 26)  # fmt: skip
N_STATE = 27

# out, an ended crossing: end (0 top, 1 bottom), then the open crossing's S_SIDE.. S_IMPACT_H, the end's
# time, the part film on its side there, and the time of the sample that point belongs to.
X_END = 0
X_FROM_STATE = 1  # out[X_FROM_STATE + j] = state[S_SIDE + j], j < N_CARRIED
N_CARRIED = S_IMPACT_H - S_SIDE + 1
X_T_END = X_FROM_STATE + N_CARRIED
X_FILM = X_T_END + 1
X_T_END_SAMPLE = X_FILM + 1
N_OUT = X_T_END_SAMPLE + 1


def x_col(state_col: int) -> int:
    """The out column of a carried state column (S_SIDE .. S_IMPACT_H)."""
    return X_FROM_STATE + state_col - S_SIDE


def new_state() -> FloatArray:
    """The state of a tracker that has seen no point."""
    return np.zeros((2, N_STATE))


@kernel
def hermite(y0: float, y1: float, m0: float, m1: float, tau: float) -> float:
    """Cubic Hermite on [0, 1] through y0, y1 with slopes m0, m1 (per unit tau)."""
    t2, t3 = tau * tau, tau * tau * tau
    return (2 * t3 - 3 * t2 + 1) * y0 + (t3 - 2 * t2 + tau) * m0 + (3 * t2 - 2 * t3) * y1 + (t3 - t2) * m1


@kernel
def first_at_or_below(y0: float, y1: float, m0: float, m1: float, level: float) -> float:
    """The smallest tau in (0, 1] where the cubic Hermite (y0, y1, m0, m1) reaches `level` from above
    (y0 > level), or NaN if it stays above: exact on the monotone pieces between its turning points,
    then bisection to 1e-13 of the interval."""
    # H'(tau) = 3 A tau^2 + 2 B tau + m0
    a3 = 2.0 * (y0 - y1) + m0 + m1
    b2 = 3.0 * (y1 - y0) - 2.0 * m0 - m1
    qa, qb, qc = 3.0 * a3, 2.0 * b2, m0
    # the turning points inside (0, 1), ascending, then 1 (no array: this runs per interval of a crossing)
    x1, x2 = 2.0, 2.0  # 2: none
    if abs(qa) > 1e-300:
        disc = qb * qb - 4.0 * qa * qc
        if disc >= 0.0:
            r = math.sqrt(disc)
            x1, x2 = (-qb - r) / (2.0 * qa), (-qb + r) / (2.0 * qa)
            if x1 > x2:
                x1, x2 = x2, x1
    elif abs(qb) > 1e-300:
        x1 = -qc / qb
    lo = 0.0
    for hi in (x1, x2, 1.0):
        if not 0.0 < hi <= 1.0:
            continue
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
    return math.nan


@kernel
def _point(cols: FloatArray, i: int, k: int, cycle: float, gap: float, s: FloatArray, out: FloatArray,
           n_out: int) -> int:  # fmt: skip
    """Point i of end k: start, advance or end its crossing; returns the rows of out written."""
    b = C_END + k * C_END_STRIDE
    t, angle = cols[C_T, i], cols[C_ANGLE, i]
    e, v, acc = cols[b + E_E, i], cols[b + E_V, i], cols[b + E_A, i]
    ks = cols[C_KS, i]
    tp, ap, vp, accp = s[S_PT], s[S_PANGLE], s[S_PV], s[S_PA]
    bandp0, bandp1, ratep0, ratep1 = s[S_PBAND], s[S_PBAND + 1], s[S_PRATE], s[S_PRATE + 1]
    powp0, powp1 = s[S_PPOWER], s[S_PPOWER + 1]
    band0, band1 = cols[b + E_BAND, i], cols[b + E_BAND + 1, i]
    rate0, rate1 = cols[b + E_RATE, i], cols[b + E_RATE + 1, i]
    pow0, pow1 = cols[C_POWER, i], cols[C_POWER + 1, i]
    s[S_HAS_PREV] = 1.0
    s[S_PT], s[S_PANGLE], s[S_PV], s[S_PA] = t, angle, v, acc
    s[S_PBAND], s[S_PBAND + 1], s[S_PRATE], s[S_PRATE + 1] = band0, band1, rate0, rate1
    s[S_PPOWER], s[S_PPOWER + 1] = pow0, pow1
    sign = 1.0 if e > 0.0 else (-1.0 if e < 0.0 else 0.0)
    crossed = sign != 0.0 and sign != s[S_PREV_SIGN]
    if sign != 0.0:
        s[S_PREV_SIGN] = sign
    if s[S_ACTIVE] == 0.0:
        if not crossed:
            return n_out
        s[S_ACTIVE], s[S_SIDE], s[S_T0] = 1.0, sign, t
        s[S_BEST_V], s[S_BEST_T], s[S_BEST_ANGLE] = -math.inf, t, 0.0
        s[S_CYCLE], s[S_ANGLE0], s[S_MAX_KS], s[S_DISS] = cycle, angle, -math.inf, 0.0
        s[S_HAS_IMPACT] = 0.0
        band = band0 if sign > 0.0 else band1
        if band <= gap:
            s[S_HAS_IMPACT], s[S_IMPACT_T], s[S_IMPACT_ANGLE] = 1.0, t, angle
            s[S_IMPACT_V], s[S_IMPACT_H] = sign * v, band
    else:
        thrust = s[S_SIDE] > 0.0
        dt = t - tp
        s[S_DISS] += 0.5 * ((powp0 + pow0) if thrust else (powp1 + pow1)) * dt
        if s[S_HAS_IMPACT] == 0.0:
            y0, y1 = (bandp0, band0) if thrust else (bandp1, band1)
            m0, m1 = (ratep0 * dt, rate0 * dt) if thrust else (ratep1 * dt, rate1 * dt)
            tau = first_at_or_below(y0, y1, m0, m1, gap)
            if tau == tau:  # found inside this interval
                s[S_HAS_IMPACT], s[S_IMPACT_T], s[S_IMPACT_ANGLE] = 1.0, tp + tau * dt, ap + tau * (angle - ap)
                s[S_IMPACT_V] = s[S_SIDE] * hermite(vp, v, accp * dt, acc * dt, tau)
                s[S_IMPACT_H] = hermite(y0, y1, m0, m1, tau)
    sv = s[S_SIDE] * v
    if sv > s[S_BEST_V]:
        s[S_BEST_V], s[S_BEST_T], s[S_BEST_ANGLE] = sv, t, angle
    if ks > s[S_MAX_KS]:
        s[S_MAX_KS] = ks
    if sv > 0.0:
        return n_out  # still open
    out[n_out, X_END] = k
    for j in range(N_CARRIED):
        out[n_out, X_FROM_STATE + j] = s[S_SIDE + j]
    out[n_out, X_T_END] = t
    out[n_out, X_FILM] = cols[b + E_PART + (0 if s[S_SIDE] > 0.0 else 1), i]
    out[n_out, X_T_END_SAMPLE] = cols[C_SAMPLE_T, i]
    s[S_ACTIVE] = 0.0
    return n_out + 1


@kernel
def run_crossings(cols: FloatArray, cycle: FloatArray, gap: float, state: FloatArray, out: FloatArray) -> int:
    """Every point (columns of cols, N_COLS rows), the top end then the bottom end at each; cycle[i] is point
    i's cycle index, gap the impact threshold g_s c [m]. Ended crossings go to out (at least 2 n rows) in
    that order; returns how many."""
    n_out = 0
    for i in range(cols.shape[1]):
        for k in range(2):
            n_out = _point(cols, i, k, cycle[i], gap, state[k], out, n_out)
    return n_out
