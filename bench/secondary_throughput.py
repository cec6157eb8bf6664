"""Throughput of the `secondary` model's two film solvers, with the `squeeze` model as baseline in the same run.

Case: the moto_127cc preset with its secondary values (reynolds cavitation, 17 x 25 nodes per pad), cylinder
pressure of the project's single-zone model at 3000 rpm full load, sampled every 0.5 deg (1440 samples per
720 deg cycle, 27.8 us), from rest at -180 deg. Measured:
- samples/s of `SecondaryStream.process` on whole arrays, `film_solver: direct` and `table` (the table's
  lazy node fill on first use timed apart: a warm-up cycle first, in a cache directory of its own);
- the table in chunks of 100 samples, and one sample per `step()` call (the plain-float path the live node
  takes) at 0.5 deg and at the live node's 1 kHz (18 deg per sample at 3000 rpm), at the accurate defaults
  and in the real-time form (table, integrator_tolerance_scale 30, integrator_max_step_deg 4);
- table against direct on the same cycle: max and RMS of e_t - e_b differences over the clearance;
- baseline: the `squeeze` model's stream on the same samples;
- where the table's time goes (cProfile, top entries), unless --quick.
Targets (docs/secondary.md section 10): table >= 50 k samples/s, direct >= 1 k samples/s, step well under 1 ms.
Rates are per CPU second of this process (time.process_time), wall time beside them: on this shared 2-core
machine other jobs can take most of the wall time (the squeeze baseline in the same run shows how much).

    .venv/bin/python bench/secondary_throughput.py [--quick]

Ends with: RESULT table_ksps=... direct_ksps=... table_chunk100_ksps=... step_table_us=... step_1khz_table_us=...
step_1khz_realtime_us=... realtime_ksps=...
"""

from __future__ import annotations

import argparse
import cProfile
import io
import math
import pstats
import shutil
import tempfile
import time
from collections.abc import Callable

import numpy as np

import piston_vib_core as pv
from piston_vib_core.models.secondary.presets import moto_127cc_params, moto_127cc_pressure_model
from piston_vib_core.models.secondary.stream import SecondaryStream
from piston_vib_core.models.squeeze import SqueezeStream

RPM = 3000.0
REALTIME = {"film_solver": "table", "integrator_tolerance_scale": 30.0, "integrator_max_step_deg": 4.0}


def samples(degrees: float, step_deg: float) -> dict[str, np.ndarray]:
    omega = RPM * 2 * math.pi / 60
    th = math.radians(-180.0) + np.radians(step_deg) * np.arange(round(degrees / step_deg))
    return {"t": (th - th[0]) / omega, "theta": th, "omega": np.full(th.size, omega),
            "pressure": moto_127cc_pressure_model().pressure_pa(th)}  # fmt: skip


def run(stream: object, s: dict[str, np.ndarray], chunk: int | None = None) -> object:
    n = s["t"].size
    torque = np.zeros(n)
    if chunk is None:
        return stream.process(s["t"], s["theta"], torque, s["omega"], s["pressure"])  # type: ignore[attr-defined]
    out = None
    for i in range(0, n, chunk):
        j = i + chunk
        out = stream.process(s["t"][i:j], s["theta"][i:j], torque[i:j], s["omega"][i:j], s["pressure"][i:j])  # type: ignore[attr-defined]
    return out


WALL: list[float] = []


def timed(fn: Callable[[], object]) -> tuple[float, object]:
    """(CPU seconds of this process, result); the wall time goes to WALL."""
    start, wall = time.process_time(), time.perf_counter()
    out = fn()
    WALL.append(time.perf_counter() - wall)
    return time.process_time() - start, out


def per_call(fn: Callable[[int], object], count: int) -> float:
    """CPU seconds per call of fn(i), i = 0..count-1."""
    start = time.process_time()
    for i in range(count):
        fn(i)
    return (time.process_time() - start) / count


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smoke-test sizes (a few seconds)")
    args = ap.parse_args()
    cycles = 0.5 if args.quick else 4
    s = samples(720.0 * cycles, 0.5)
    n = s["t"].size
    cache = tempfile.mkdtemp(prefix="piston_vib_bench_")
    try:
        p_direct = moto_127cc_params(film_solver="direct")
        p_table = moto_127cc_params(film_solver="table")
        # table: the first pass fills the nodes this operating point needs, the second measures
        filler = SecondaryStream(p_table, cache_dir=cache)
        fill_s, _ = timed(lambda: run(filler, s))
        filler.save_film_table()
        warm = SecondaryStream(p_table, cache_dir=cache)
        nodes = warm.film.cache_info["loaded_nodes"]
        t_table, out_t = timed(lambda: run(SecondaryStream(p_table, cache_dir=cache), s))
        t_direct, out_d = timed(lambda: run(SecondaryStream(p_direct), s))
        m = min(n, 720)
        t_chunk, _ = timed(
            lambda: run(SecondaryStream(p_table, cache_dir=cache), {k: v[:m] for k, v in s.items()}, 100)
        )
        sq = SqueezeStream(pv.load_preset("moto_127cc"))
        t_sq, _ = timed(lambda: run(sq, s))

        # one sample per call at 0.5 deg, table and direct
        def stepper(stream: SecondaryStream, x: dict[str, np.ndarray]) -> Callable[[int], object]:
            return lambda i: stream.step(float(x["t"][i]), float(x["theta"][i]), 0.0, float(x["omega"][i]),
                                         float(x["pressure"][i]))  # fmt: skip

        step_table = per_call(stepper(SecondaryStream(p_table, cache_dir=cache), s), min(n, 200))
        step_direct = per_call(stepper(SecondaryStream(p_direct), s), min(n, 60))
        # the live node: 1 kHz at 3000 rpm is 18 deg per sample; the accurate defaults and the real-time form
        live = samples(720.0 * (1.0 if args.quick else 3.0), 18.0)
        p_rt = moto_127cc_params(**REALTIME)

        def live_step(p: object) -> tuple[float, float]:
            """(CPU s per 18 deg sample through step(), integrator steps per sample), after a filling pass."""
            sl = SecondaryStream(p, cache_dir=cache)  # type: ignore[arg-type]
            run(sl, live)  # fill what 18 deg steps need
            sl.save_film_table()
            sl = SecondaryStream(p, cache_dir=cache)  # type: ignore[arg-type]
            cost = per_call(stepper(sl, live), live["t"].size)
            return cost, sl.integrator.stats.steps / live["t"].size

        step_live, steps_live = live_step(p_table)
        step_rt, steps_rt = live_step(p_rt)
        run(SecondaryStream(p_rt, cache_dir=cache), s)  # fill for the whole-array rate below
        t_rt, _ = timed(lambda: run(SecondaryStream(p_rt, cache_dir=cache), s))
        c = p_table.clearance_m
        ex_t, ex_d = out_t.extra, out_d.extra  # type: ignore[attr-defined]
        d = np.concatenate([ex_t[k] - ex_d[k] for k in ("e_top_m", "e_bottom_m")])
        steps_t = float(ex_t["integrator_steps"].sum()) / n
        steps_d = float(ex_d["integrator_steps"].sum()) / n
        print(f"moto_127cc at {RPM:.0f} rpm, 0.5 deg samples, {n} samples from rest at -180 deg (rates per CPU s)")
        rate_t, rate_d = n / t_table / 1e3, n / t_direct / 1e3
        print(f"  table,  whole array : {rate_t:8.2f} k samples/s ({t_table:.2f} s, {steps_t:.2f} steps/sample)")
        print(f"  table,  first use   : node fill {fill_s:.2f} s ({nodes} nodes)")
        print(f"  direct, whole array : {rate_d:8.2f} k samples/s ({t_direct:.2f} s, {steps_d:.2f} steps/sample)")
        print(f"  (wall time of these: fill {WALL[0]:.2f} s, table {WALL[1]:.2f} s, direct {WALL[2]:.2f} s)")
        print(f"  table,  chunks of 100: {m / t_chunk / 1e3:8.2f} k samples/s")
        us_t, us_d = step_table * 1e6, step_direct * 1e6
        print(f"  step(), 0.5 deg     : table {us_t:8.1f} us/sample, direct {us_d:8.0f} us/sample")
        print(f"  step(), 1 kHz live  : table {step_live * 1e6:8.1f} us/sample (18 deg, {steps_live:.0f} steps/sample)")
        print(f"  real-time form      : step() at 1 kHz {step_rt * 1e6:8.1f} us/sample ({steps_rt:.0f} steps/sample), "
              f"whole array {n / t_rt / 1e3:.2f} k samples/s")  # fmt: skip
        print(f"  baseline squeeze    : {n / t_sq / 1e3:8.2f} k samples/s")
        rms = np.sqrt(np.mean(d * d)) / c
        print(f"  table vs direct     : e_t, e_b max {np.abs(d).max() / c:.4f} c, RMS {rms:.4f} c")
        print(f"  targets             : table {rate_t / 50:.2f} x of 50 k/s, direct {rate_d:.2f} x of 1 k/s")
        if not args.quick:
            prof = cProfile.Profile()
            prof.enable()
            run(SecondaryStream(p_table, cache_dir=cache), s)
            prof.disable()
            buf = io.StringIO()
            pstats.Stats(prof, stream=buf).sort_stats("tottime").print_stats(6)
            print("  where the table's time goes (cProfile, tottime):")
            for line in buf.getvalue().splitlines():
                if "(" in line and "/" in line:
                    print("   ", line.strip()[:150])
        print(
            f"RESULT table_ksps={n / t_table / 1e3:.2f} direct_ksps={n / t_direct / 1e3:.3f} "
            f"table_chunk100_ksps={m / t_chunk / 1e3:.2f} step_table_us={step_table * 1e6:.1f} "
            f"step_direct_us={step_direct * 1e6:.0f} step_1khz_table_us={step_live * 1e6:.0f} "
            f"squeeze_ksps={n / t_sq / 1e3:.1f} table_vs_direct_max_c={np.abs(d).max() / c:.4f} "
            f"step_1khz_realtime_us={step_rt * 1e6:.0f} realtime_ksps={n / t_rt / 1e3:.2f}"
        )
    finally:
        shutil.rmtree(cache, ignore_errors=True)


if __name__ == "__main__":
    main()
