"""Throughput and accuracy of the `squeeze` model's streaming path, against solve_ivp in the same run.

Case: the moto_127cc preset (22 um, half film, 9.3 mPa s, rigid rod) driven by the engine
excitation (cylinder pressure at 3000 rpm, full load) sampled every 0.144 deg (5000 samples per
720 deg cycle, 8 us). Measured:
- samples/s of `make_stream(p, "squeeze").process(...)`, whole array and in chunks of
  10 000, 100 and 1 samples (forces, kinematics, film, contact, outputs: everything), and of `step()`,
  one sample in plain floats (what the dynamics node calls per single sample);
- accuracy: x of one cycle against a reference, scipy's Radau at rtol 1e-10 on the same ODE
  with the same force (linear between samples) and the same film table;
- baseline: Radau at rtol 1e-6 on the same cycle (the lateral ODE only, no forces), its error
  against the same reference, and the time ratio.
Absolute times on a shared machine mean little; the ratio is what to read.

    .venv/bin/python bench/squeeze_throughput.py [--quick]

Ends with: RESULT squeeze_ksps=... chunk100_ksps=... chunk1_ksps=... step_ksps=... ratio_vs_solve_ivp=...
max_rel_err=...
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np
from scipy.integrate import solve_ivp

import piston_vib_core as pv
from piston_vib_core.models.squeeze import SqueezeStream, contact_force_n
from piston_vib_core.time_domain import engine_excitation


def best_of(fn: Callable[[], object], repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def radau(stream: SqueezeStream, t: np.ndarray, fn: np.ndarray, rtol: float) -> np.ndarray:
    """The same lateral ODE by scipy's implicit Radau IIA (order 5), force linear between samples."""
    p = stream.params
    film, mass = stream.film, p.mass_lateral_kg

    def rhs(tt: float, z: np.ndarray) -> np.ndarray:
        x, v = z
        c = float(film.damping_n_s_per_m(np.array([x / p.clearance_m]), np.array([v]))[0])
        fc = float(contact_force_n(np.array([x]), np.array([v]), p)[0])
        return np.array([v, (np.interp(tt, t, fn) - c * v - fc) / mass])

    sol = solve_ivp(rhs, (t[0], t[-1]), [0.0, 0.0], method="Radau", t_eval=t, rtol=rtol, atol=[1e-15, 1e-12])
    return np.asarray(sol.y[0])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smoke-test sizes")
    args = ap.parse_args()
    params = pv.load_preset("moto_127cc")
    cycles = 4 if args.quick else 200
    exc = engine_excitation(params, 3000.0, cycles, 5000)
    t, theta, torque, omega, pressure = (
        exc[k] for k in ("t_s", "theta_rad", "torque_n_m", "omega_rad_s", "pressure_pa")
    )
    n = t.size
    repeat = 1 if args.quick else 3
    pv.make_stream(params, "squeeze")  # build and cache the film table outside the timing

    secs = best_of(lambda: pv.make_stream(params, "squeeze").process(t, theta, torque, omega, pressure), repeat)
    whole = n / secs
    print(f"squeeze stream, whole array: {whole / 1e3:8.1f} k samples/s ({n} samples, {secs:.3f} s)")
    rates = {}
    for chunk in (10_000, 100, 1):
        m = min(n, 20_000 if chunk == 1 else 200_000)

        def chunked(chunk: int = chunk, m: int = m) -> None:
            s = pv.make_stream(params, "squeeze")
            for i in range(0, m, chunk):
                j = i + chunk
                s.process(t[i:j], theta[i:j], torque[i:j], omega[i:j], pressure[i:j])

        rates[chunk] = m / best_of(chunked, 1)
        print(f"squeeze stream, chunks of {chunk:>6}: {rates[chunk] / 1e3:8.1f} k samples/s ({m} samples)")
    m = min(n, 20_000)
    samples = list(zip(t[:m].tolist(), theta[:m].tolist(), torque[:m].tolist(), omega[:m].tolist(),
                       pressure[:m].tolist(), strict=True))  # fmt: skip

    def stepped() -> None:
        s = SqueezeStream(params)
        for sample in samples:
            s.step(*sample)

    step_rate = m / best_of(stepped, 1)
    print(f"squeeze stream, step() per sample: {step_rate / 1e3:8.1f} k samples/s ({m} samples; the node's path)")

    # Accuracy and baseline on one cycle (a tenth of it in --quick: the reference is slow).
    span = 500 if args.quick else 5000
    one = slice(0, span)
    stream = SqueezeStream(params)
    out = stream.process(t[one], theta[one], torque[one], omega[one], pressure[one])
    start = time.perf_counter()
    x_ref = radau(stream, t[one], out.fx_n, 1e-10)
    t_ref = time.perf_counter() - start
    start = time.perf_counter()
    x_ivp = radau(stream, t[one], out.fx_n, 1e-6)
    t_ivp = time.perf_counter() - start
    scale = np.abs(x_ref).max()
    err_ours = float(np.abs(out.x_m - x_ref).max() / scale)
    err_ivp = float(np.abs(x_ivp - x_ref).max() / scale)
    t_ours = best_of(
        lambda: SqueezeStream(params).process(t[one], theta[one], torque[one], omega[one], pressure[one]), 3
    )
    print(f"{span} samples from the firing TDC: max |x| {scale * 1e6:.3f} um")
    print(f"  ours           : {t_ours * 1e3:9.2f} ms, max error {err_ours:.2e} of max |x|")
    print(
        f"  Radau rtol 1e-6: {t_ivp * 1e3:9.2f} ms, max error {err_ivp:.2e} of max |x| "
        f"(reference: Radau rtol 1e-10, {t_ref:.2f} s)"
    )
    ratio = t_ivp / t_ours
    print(f"  ratio (Radau 1e-6 time / ours): {ratio:.0f}x")
    print(
        f"RESULT squeeze_ksps={whole / 1e3:.1f} chunk100_ksps={rates[100] / 1e3:.1f} chunk1_ksps={rates[1] / 1e3:.2f} "
        f"step_ksps={step_rate / 1e3:.2f} "
        f"ratio_vs_solve_ivp={ratio:.0f} max_rel_err={err_ours:.2e}"
    )


if __name__ == "__main__":
    main()
