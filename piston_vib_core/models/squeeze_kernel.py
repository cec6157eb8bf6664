"""The compiled step loop of the `squeeze` model's lateral equation (`squeeze.LateralFilmSolver`).

`lateral_steps` runs the ROS2 sub-steps of M x'' + C(e) x' + Fc(x, x') = F(t) over a block of samples
(the method, its step-size rule and why: squeeze.py's module docstring). The film factor and the
wall contact are evaluated by the named helpers `film_factor` and `contact_force` at both stage
points. Written once: compiled by numba where it is installed (`_jit.kernel`), interpreted otherwise.

Arrays (all float64):
- `params` (P_*): C0 of the reference viscosity [N s/m], 1/ds of the film table, clearance c [m],
  e_cap, contact stiffness [N/m] and damping [N s/m], contact angular frequency (0 when the film
  overdamps the contact) [rad/s], 1/M [1/kg];
- `state` (S_*), read and written: x [m], v [m/s], t, F and theta of the last sample, the last
  viscosity scale, armed (1.0: a new contact onset is a slap event), recoveries;
- `events` (rows t [s], theta [rad], |v| [m/s], side +1 thrust / -1 anti-thrust): filled from row 0.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .._jit import kernel

FloatArray = NDArray[np.float64]
TWO_PI = 2.0 * math.pi
GAMMA = 1.0 + 1.0 / math.sqrt(2.0)
MAX_SUBSTEPS = 2000  # per sample interval; bounds the cost of a long gap (accuracy then degrades, stability not)
TRAVEL_FRACTION = 0.2
CONTACT_STEP = 0.3  # h omega_contact per sub-step
REARM = 1e-3  # a new slap needs the skirt to leave contact by this share of the clearance
# An interval of n sub-steps holds at most n / 2 + 1 onsets (each needs a sub-step out of contact first):
# a block stops before a sample when fewer rows than that are left in `events`.
EVENTS_PER_INTERVAL_MAX = MAX_SUBSTEPS // 2 + 1

P_C0, P_INV_DS, P_CLEARANCE, P_E_CAP, P_K_CONTACT, P_C_CONTACT, P_W_CONTACT, P_INV_MASS = range(8)
N_PARAMS = 8
S_X, S_V, S_T, S_F, S_THETA, S_SCALE, S_ARMED, S_RECOVERIES = range(8)
N_STATE = 8


@kernel
def film_factor(tab: FloatArray, ax: float, inv_ds: float, clearance_m: float, e_cap: float) -> tuple[float, float]:
    """(f, df/d|x| [1/m]) of the film table at |x| = ax: linear in s = -ln(1 - |e|), held beyond e_cap."""
    cells = tab.shape[0] - 1
    if ax < e_cap * clearance_m:
        om = 1.0 - ax * (1.0 / clearance_m)
        u = -math.log(om) * inv_ds
        j = int(u)
        if j >= cells:
            return tab[cells], 0.0
        t0 = tab[j]
        dt_ = tab[j + 1] - t0
        return t0 + (u - j) * dt_, dt_ * inv_ds / (om * clearance_m)
    return tab[cells], 0.0


@kernel
def contact_force(x: float, v: float, clearance_m: float, k_n_per_m: float, c_n_s_per_m: float) -> float:
    """Fc = sign(x) max(0, k d + c_c d'), d = |x| - c > 0: what the wall pushes back with [N] (+ thrust side)."""
    if x > clearance_m:
        fc = k_n_per_m * (x - clearance_m) + c_n_s_per_m * v
        return fc if fc > 0.0 else 0.0
    if x < -clearance_m:
        fc = k_n_per_m * (x + clearance_m) + c_n_s_per_m * v
        return fc if fc < 0.0 else 0.0
    return 0.0


@kernel
def slap_event(
    t_prev: float, h: float, k: int, hs: float, ax_old: float, ax_new: float, v_old: float, v_new: float,
    theta_prev: float, theta_now: float, clearance_m: float,
) -> tuple[float, float, float]:  # fmt: skip
    """(t [s], theta [rad] in [0, 2 pi), |v| [m/s]) of a contact onset inside sub-step k (linear in it)."""
    r = (clearance_m - ax_old) / (ax_new - ax_old) if ax_new > ax_old else 1.0
    r = min(max(r, 0.0), 1.0)
    t_ev = t_prev + (k + r) * hs
    v_ev = v_old + r * (v_new - v_old)
    d_theta = theta_now - theta_prev
    d_theta -= TWO_PI * round(d_theta / TWO_PI)
    theta_ev = (theta_prev + (t_ev - t_prev) / h * d_theta) % TWO_PI
    return t_ev, theta_ev, abs(v_ev)


@kernel
def lateral_steps(
    t_s: FloatArray, f_n: FloatArray, theta_rad: FloatArray, scale: FloatArray, use_scale: bool, start: int,
    state: FloatArray, tab_approach: FloatArray, tab_recede: FloatArray, params: FloatArray,
    x_out: FloatArray, v_out: FloatArray, events: FloatArray,
) -> tuple[int, int]:  # fmt: skip
    """Samples start.. of the block: x, v into x_out, v_out; returns (next sample, event rows written).

    The next sample is len(t_s) when the block is done; less when `events` had too few rows left
    (call again from there with an emptied `events`). `state` is committed sample by sample.
    """
    n = t_s.shape[0]
    cap = events.shape[0]
    c0_ref = params[P_C0]
    inv_ds = params[P_INV_DS]
    clr = params[P_CLEARANCE]
    e_cap = params[P_E_CAP]
    kc = params[P_K_CONTACT]
    cc = params[P_C_CONTACT]
    wc = params[P_W_CONTACT]
    inv_m = params[P_INV_MASS]
    gap_floor = clr * (1.0 - e_cap)  # = h_min
    rearm = clr * (1.0 - REARM)
    g = GAMMA
    x, v = state[S_X], state[S_V]
    tl, fl, thl = state[S_T], state[S_F], state[S_THETA]
    sc_last = state[S_SCALE]
    armed = state[S_ARMED] > 0.5
    recoveries = state[S_RECOVERIES]
    c0 = c0_ref
    n_ev = 0
    i = start
    while i < n:
        if n_ev + EVENTS_PER_INTERVAL_MAX > cap:
            break
        ti = t_s[i]
        fi = f_n[i]
        h = ti - tl
        if use_scale:
            si = scale[i]
            c0 = c0_ref * 0.5 * (sc_last + si)
            sc_last = si
        if h > 0.0:
            sl = (fi - fl) / h
            sl_m = sl * inv_m
            f0 = fl
            nsub = 1
            k = 0
            hs = h
            vq = 0.0
            fmax = 0.0
            while k < nsub:
                # --- film and contact at (x, v): value, and d/dx of the film force ---
                ax = x if x >= 0.0 else -x
                tab = tab_approach if x * v >= 0.0 else tab_recede
                fac, dfx = film_factor(tab, ax, inv_ds, clr, e_cap)
                cf = c0 * fac
                # d(C v)/dx = C0 f'(|x|) sign(x) v; keep it only where it stabilises (W-method).
                jx = c0 * dfx * (v if x >= 0.0 else -v)
                if jx < 0.0:
                    jx = 0.0
                jv = cf
                fc = contact_force(x, v, clr, kc, cc)
                if k == 0:
                    # --- sub-steps for this interval, from the state at its start ---
                    av = v if v >= 0.0 else -v
                    fmax = fl if fl >= 0.0 else -fl
                    if fi > fmax or -fi > fmax:
                        fmax = fi if fi >= 0.0 else -fi
                    vq = fmax / (cf + cc) if fmax > 0.0 else 0.0
                    if av > vq:
                        vq = av
                    travel = vq * h
                    gap = clr - ax
                    if gap < gap_floor:
                        gap = gap_floor
                    if travel > TRAVEL_FRACTION * gap:
                        nsub = int(travel / (TRAVEL_FRACTION * gap)) + 1
                    if wc > 0.0 and ax + travel > clr:
                        nc = int(h * wc / CONTACT_STEP) + 1
                        if nc > nsub:
                            nsub = nc
                    if nsub > MAX_SUBSTEPS:
                        nsub = MAX_SUBSTEPS
                    hs = h / nsub
                av = v if v >= 0.0 else -v
                in_j = ax + hs * (vq if vq > av else av) > clr  # contact possible in this sub-step
                if in_j:
                    jx += kc
                    jv += cc
                # --- ROS2 step: (I - g hs J) k = rhs, J = [[0, 1], [-jx/M, -jv/M]] ---
                gh = g * hs
                acc = (f0 - cf * v - fc) * inv_m
                r2 = acc + gh * sl_m
                while True:
                    a = -jx * inv_m
                    b = -jv * inv_m
                    d22 = 1.0 - gh * b
                    inv_det = 1.0 / (d22 - gh * gh * a)
                    k1x = (d22 * v + gh * r2) * inv_det
                    k1v = (gh * a * v + r2) * inv_det
                    x2 = x + hs * k1x
                    v2 = v + hs * k1v
                    if in_j or (x2 if x2 >= 0.0 else -x2) <= clr:
                        break
                    in_j = True  # the stage point is in contact after all: redo with contact in J
                    jx += kc
                    jv += cc
                # film and contact at the second stage's point (value only). The film's direction
                # (half film) stays the one of the step's start: the force is then smooth within the
                # step, and the switch costs nothing where it happens (at v = 0 the force is 0 either
                # way, at x = 0 both tables give C0 / 2).
                fac2, _ = film_factor(tab, x2 if x2 >= 0.0 else -x2, inv_ds, clr, e_cap)
                fc2 = contact_force(x2, v2, clr, kc, cc)
                acc2 = (f0 + sl * hs - c0 * fac2 * v2 - fc2) * inv_m
                r1 = v2 - 2.0 * k1x
                r2 = acc2 - 2.0 * k1v - gh * sl_m
                k2x = (d22 * r1 + gh * r2) * inv_det
                k2v = (gh * a * r1 + r2) * inv_det
                xn = x + hs * (1.5 * k1x + 0.5 * k2x)
                vn = v + hs * (1.5 * k1v + 0.5 * k2v)
                if not (xn - xn == 0.0 and vn - vn == 0.0):  # overflow: never seen, but never NaN
                    lim = clr + (fmax + 1.0) / kc
                    xn = lim if x > lim else (-lim if x < -lim else x)
                    vn = 0.0
                    recoveries += 1.0
                axn = xn if xn >= 0.0 else -xn
                if armed:
                    if axn > clr:
                        t_ev, th_ev, v_ev = slap_event(tl, h, k, hs, ax, axn, v, vn, thl, theta_rad[i], clr)
                        events[n_ev, 0] = t_ev
                        events[n_ev, 1] = th_ev
                        events[n_ev, 2] = v_ev
                        events[n_ev, 3] = 1.0 if xn > 0.0 else -1.0
                        n_ev += 1
                        armed = False
                elif axn < rearm:
                    armed = True
                x, v = xn, vn
                f0 += sl * hs
                k += 1
        x_out[i] = x
        v_out[i] = v
        tl, fl, thl = ti, fi, theta_rad[i]
        i += 1
    state[S_X], state[S_V] = x, v
    state[S_T], state[S_F], state[S_THETA] = tl, fl, thl
    state[S_SCALE] = sc_last
    state[S_ARMED] = 1.0 if armed else 0.0
    state[S_RECOVERIES] = recoveries
    return i, n_ev
