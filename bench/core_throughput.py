"""Throughput of the core streaming solvers, against scipy's solve_ivp in the same run.

Case: the seed model's reciprocating DOF (m = 0.2 kg, c = 0.484 N s/m, k = 49.3 N/m) released
from x0 = 1 mm under a constant 5 N force, sampled at 10 kHz: its exact response is a textbook
closed form, so both solvers' errors are measured against it (not against each other).
- uniform steps, whole array; jittered steps (+-40 %), whole array; chunks of 1, 100, 10 000;
- the squeeze model's streaming path, if the core has it;
- baseline: solve_ivp (DOP853) on what the streaming solver is for, a force that changes at
  every sample (here random, held between samples), at the tolerance that reaches the same
  accuracy (tightened until it does, or until rtol = 1e-13), on fewer samples because it is slow;
  both errors are against the exact response built by superposing closed-form step responses.
Absolute times on a shared machine mean little; the ratios are what to read.

    .venv/bin/python bench/core_throughput.py [--quick]

Ends with: RESULT uniform_msps=... jittered_msps=... ratio_vs_solve_ivp=... max_err=...
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable

import numpy as np
from scipy.integrate import solve_ivp

import piston_vib_core as pv
from piston_vib_core.linear.linear_sdof import SecondOrderSystem, StreamingSolver

M, C, K, F0, X0 = 0.2, 0.484, 49.3, 5.0, 1e-3


def exact(t: np.ndarray) -> np.ndarray:
    wn = math.sqrt(K / M)
    zeta = C / (2 * math.sqrt(K * M))
    wd = wn * math.sqrt(1 - zeta**2)
    a = X0 - F0 / K
    return F0 / K + np.exp(-zeta * wn * t) * (a * np.cos(wd * t) + zeta * wn * a / wd * np.sin(wd * t))


def superposed_exact(t: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Exact response to a force held between samples: free response plus step responses."""
    x = exact_free(t)
    steps = np.diff(np.concatenate(([0.0], f)))
    for tk, df in zip(t[:-1], steps[:-1], strict=True):  # the last value acts after t[-1]
        tau = t - tk
        on = tau >= 0
        x[on] += df * unit_step(tau[on])
    return x


def exact_free(t: np.ndarray) -> np.ndarray:
    """From x0 = X0, v0 = 0 with no force."""
    return exact(t) - F0 * unit_step(t)


def unit_step(t: np.ndarray) -> np.ndarray:
    """Response to a unit force switched on at t = 0, from rest."""
    wn = math.sqrt(K / M)
    zeta = C / (2 * math.sqrt(K * M))
    wd = wn * math.sqrt(1 - zeta**2)
    return (1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta * wn / wd * np.sin(wd * t))) / K


def best_of(fn: Callable[[], object], repeats: int) -> float:
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def times(n: int, jitter: float, rng: np.random.Generator) -> np.ndarray:
    h = 1e-4 * (1 + jitter * rng.uniform(-1, 1, n - 1))
    return np.concatenate(([0.0], np.cumsum(h)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes: checks the script works, not the numbers")
    args = ap.parse_args()
    n = 20_000 if args.quick else 1_000_000
    n_ivp = 200 if args.quick else 2_000
    repeats = 1 if args.quick else 5
    rng = np.random.default_rng(0)
    sys = SecondOrderSystem(M, C, K)

    def whole(t: np.ndarray) -> tuple[float, float]:
        f = np.full(t.size, F0)
        secs = best_of(lambda: StreamingSolver(sys, "zoh", X0).process(t, f), repeats)
        x, _ = StreamingSolver(sys, "zoh", X0).process(t, f)
        return t.size / secs / 1e6, float(np.abs(x - exact(t)).max())

    t_uni = np.arange(n) * 1e-4
    t_jit = times(n, 0.4, rng)
    uni_msps, err_uni = whole(t_uni)
    jit_msps, err_jit = whole(t_jit)
    print(f"seed DOF, {n} samples, whole array: uniform {uni_msps:8.2f} M samples/s (max err {err_uni:.2e} m)")
    print(f"                                   jittered {jit_msps:7.2f} M samples/s (max err {err_jit:.2e} m)")

    for chunk in (1, 100, 10_000):
        m = min(n, 20_000 if chunk == 1 else n)
        t = t_jit[:m]
        f = np.full(m, F0)

        def chunked(t: np.ndarray = t, f: np.ndarray = f, chunk: int = chunk) -> None:
            s = StreamingSolver(sys, "zoh", X0)
            for i in range(0, t.size, chunk):
                s.process(t[i : i + chunk], f[i : i + chunk])

        secs = best_of(chunked, max(1, repeats // 2))
        print(f"  chunks of {chunk:>6}: {m / secs / 1e6:8.3f} M samples/s ({m} jittered samples)")

    # The two-DOF seed model stream (forces from torque, both DOFs), whole array.
    params = pv.PistonParams()
    theta = 2 * np.pi * 50 * t_jit
    torque = 10 + 5 * np.sin(theta)
    secs = best_of(lambda: pv.make_stream(params).process(t_jit, theta, torque), repeats)
    print(f"seed model stream (2 DOF + forces), jittered: {n / secs / 1e6:8.2f} M samples/s")
    if "squeeze" in pv.MODELS:
        m = min(n, 200_000)
        secs = best_of(lambda: pv.make_stream(params, "squeeze").process(t_jit[:m], theta[:m], torque[:m]), 1)
        print(f"squeeze model stream, jittered: {m / secs / 1e3:8.1f} k samples/s ({m} samples)")

    # Baseline: solve_ivp on a force that changes every sample (held between samples).
    t_ivp = t_jit[:n_ivp]
    f_ivp = F0 * rng.uniform(-1, 1, n_ivp)
    ref = superposed_exact(t_ivp, f_ivp)
    x_ours = StreamingSolver(sys, "zoh", X0).process(t_ivp, f_ivp)[0]
    ours_err = float(np.abs(x_ours - ref).max())

    def rhs(t: float, z: np.ndarray) -> np.ndarray:
        k = min(int(np.searchsorted(t_ivp, t, side="right")) - 1, n_ivp - 1)
        return np.array([z[1], (f_ivp[max(k, 0)] - C * z[1] - K * z[0]) / M])

    rtol = 1e-6
    while True:
        t0 = time.perf_counter()
        sol = solve_ivp(rhs, (0.0, t_ivp[-1]), [X0, 0.0], method="DOP853", t_eval=t_ivp, rtol=rtol, atol=rtol * 1e-6)
        if sol.status != 0:  # too tight for it to finish: report the last tolerance that did
            print(f"solve_ivp rtol={rtol:.0e} failed: {sol.message}")
            rtol *= 10
            break
        ivp_secs = time.perf_counter() - t0
        ivp_err = float(np.abs(sol.y[0] - ref).max())
        print(f"  solve_ivp rtol={rtol:.0e}: {ivp_secs:.2f} s, max err {ivp_err:.2e} m")
        if ivp_err <= 10 * max(ours_err, 1e-16) or rtol <= 1e-10 or ivp_secs > 20:
            break
        rtol /= 10
    ivp_sps = n_ivp / ivp_secs
    ratio = jit_msps * 1e6 / ivp_sps
    print(
        f"solve_ivp DOP853 rtol={rtol:.0e}, force changing every sample: {ivp_sps / 1e3:8.2f} k samples/s, "
        f"max err {ivp_err:.2e} m (ours on the same samples: {ours_err:.2e} m)"
    )
    print(f"ratio (ours jittered / solve_ivp): {ratio:.0f}x")
    max_err = max(err_uni, err_jit)
    print(
        f"RESULT uniform_msps={uni_msps:.2f} jittered_msps={jit_msps:.2f} "
        f"ratio_vs_solve_ivp={ratio:.0f} max_err={max_err:.3e}"
    )


if __name__ == "__main__":
    main()
