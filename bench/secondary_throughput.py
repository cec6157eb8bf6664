"""Throughput and start-up of the `secondary` model, with the `squeeze` model as baseline in the same run.

Case: the moto_127cc preset with its secondary values (reynolds cavitation, 17 x 25 nodes per pad), cylinder
pressure of the project's single-zone model at 3000 rpm full load, sampled every 0.5 deg (1440 samples per
720 deg cycle), from rest at -180 deg, default tolerances and steps. Measured:
- samples/s of `SecondaryStream.process` on whole arrays, `film_solver: table` (after a pass that fills
  its nodes and loads the kernels, in a cache directory of its own; a new stream then reads that table,
  timed on its own line, and is timed on the samples), `direct`, `direct` on the elastic skirt
  (`skirt_compliance: winkler`, 3 mm of aluminium) and `direct` with jfo cavitation (flooded), its film
  fraction solved with the pressure (`jfo_scheme: mass_conserving`) and advanced explicitly;
- `step()` per 18 deg sample, the live node's path at 1 kHz and 3000 rpm (table film), and the part of it
  spent in the compiled step loop;
- one direct film call on lu2018, compiled and numpy, beside LAPACK's banded Cholesky alone;
- a table save of one new node into a cache file of 175 840 nodes: merged as arrays (what a save does)
  against rebuilt from every value (a file that does not read back);
- a reynolds table node's fill, compiled against its numpy reference, on the same 500 nodes;
- the node bench's input (1 kHz at 3000 rpm, torque only), 6000 samples: `step()` as it runs against
  tracking each sample alone, and `process` in chunks of 4, 16 and 64 samples;
- `solve(lu2018, model="secondary", method="periodic")` at 1680 rpm (direct film), unless --quick;
- start-up of a fresh process to its first `step()` output (import, stream, table from its cache, one
  sample): cold (an empty kernel cache: numba compiles) and warm (the cache that run left);
- the baseline: the `squeeze` model's stream on the same samples.
Every rate is given per CPU second of this process (time.process_time) and per wall second: on this shared
2-core machine other jobs can take much of the wall time (the squeeze baseline shows how much).

    .venv/bin/python bench/secondary_throughput.py [--quick]

Ends with: RESULT table_ksps=... direct_ksps=... step_18deg_us=... lu2018_periodic_s=... cold_start_s=...
warm_start_s=... table_ksps_wall=... squeeze_ksps=... direct_winkler_ksps=... direct_jfo_ksps=...
direct_jfo_explicit_ksps=... film_call_us=... film_call_numpy_us=... table_save_ms=... table_save_full_ms=...
node_fill_ms=... node_fill_numpy_ms=... step_1khz_us=... step_1khz_track_each_us=... process_4_us=...
process_16_us=... process_64_us=... step_loop_us=... (CPU-second rates;
lu2018_periodic_s and the starts in wall seconds)
"""

from __future__ import annotations

import argparse
import cProfile
import io
import math
import os
import pstats
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

import piston_vib_core as pv
from piston_vib_core import _jit
from piston_vib_core.models.secondary import integrator as secondary_integrator
from piston_vib_core.models.secondary import stream as secondary_stream
from piston_vib_core.models.secondary.presets import moto_127cc_params, moto_127cc_pressure_model
from piston_vib_core.models.secondary.stream import SecondaryStream
from piston_vib_core.models.secondary.table import N_OUT, NodeStore, TableFilm, TableResolution, table_key, write_cache
from piston_vib_core.models.squeeze import SqueezeStream

RPM = 3000.0
START = r"""
import sys, time
t0 = time.perf_counter()
from piston_vib_core.models.secondary.presets import moto_127cc_params
from piston_vib_core.models.secondary.stream import SecondaryStream
s = SecondaryStream(moto_127cc_params(film_solver="table"), cache_dir=sys.argv[1])
s.step(0.0, -3.1, 0.0, 314.0, 1e5)
s.step(0.001, -2.8, 0.0, 314.0, 1e5)
print(time.perf_counter() - t0)
"""


def samples(degrees: float, step_deg: float) -> dict[str, np.ndarray]:
    omega = RPM * 2 * math.pi / 60
    th = math.radians(-180.0) + np.radians(step_deg) * np.arange(round(degrees / step_deg))
    return {"t": (th - th[0]) / omega, "theta": th, "omega": np.full(th.size, omega),
            "pressure": moto_127cc_pressure_model().pressure_pa(th)}  # fmt: skip


def run(stream: object, s: dict[str, np.ndarray]) -> object:
    return stream.process(s["t"], s["theta"], np.zeros(s["t"].size), s["omega"], s["pressure"])  # type: ignore[attr-defined]


def timed(fn: Callable[[], object]) -> tuple[float, float, object]:
    """(CPU seconds of this process, wall seconds, result)."""
    start, wall = time.process_time(), time.perf_counter()
    out = fn()
    return time.process_time() - start, time.perf_counter() - wall, out


def start_up(cache: str, kernel_cache: str) -> float:
    """Wall seconds of a fresh process to its first step() output, numba's cache in kernel_cache."""
    env = dict(os.environ, NUMBA_CACHE_DIR=kernel_cache)
    env.pop(_jit.NO_JIT_ENV, None)
    proc = subprocess.run([sys.executable, "-c", START, cache], env=env, capture_output=True, text=True, check=True)
    for line in proc.stderr.splitlines():
        print("   ", line)
    return float(proc.stdout.split()[-1])


def table_save_ms(n_nodes: int = 175_840) -> tuple[float, float]:
    """A table save of one new node into a cache file of `n_nodes` (the size of a cache that many runs of
    both presets filled): merged as arrays (`write_cache` given the fresh nodes, as `FilmTable.save` does),
    and rebuilt from every value (`write_cache` without them, a file that does not read back): ms each."""
    p = moto_127cc_params(film_solver="table")
    res = TableResolution()
    key = table_key(p, res)
    total = (res.n_u + 1) * (res.n_psi + 1) * 6 * (res.n_face + 1) ** 2
    rng = np.random.default_rng(0)
    nodes = rng.choice(total, n_nodes + 1, replace=False).tolist()
    values = {k: tuple(rng.standard_normal(N_OUT).tolist()) for k in nodes}
    folder = tempfile.mkdtemp(prefix="piston_vib_bench_save_")
    try:
        path = Path(folder) / "table.npz"
        write_cache(path, key, {k: values[k] for k in nodes[:-1]}, total)
        t0 = time.perf_counter()
        write_cache(path, key, values, total, nodes[-1:])
        merged = time.perf_counter() - t0
        t0 = time.perf_counter()
        write_cache(path, key, values, total)
        full = time.perf_counter() - t0
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    return merged * 1e3, full * 1e3


def node_fill_ms(n_states: int = 20, per_state: int = 25) -> tuple[float, float]:
    """CPU ms per reynolds table node (moto_127cc, n_states states of per_state directions each, as a run
    reaches them): the compiled active set (`NodeStore` as it runs) and the numpy loop (its reference) on the
    same nodes, each store with its own state cache, the compiled solve loaded first."""
    p = moto_127cc_params(film_solver="table")
    folder = tempfile.mkdtemp(prefix="piston_vib_bench_nodes_")
    try:
        t = TableFilm(p, cache_dir=folder).table
        rng = np.random.default_rng(0)
        per = 6 * (t.res.n_face + 1) ** 2
        nodes = [si * per + d for si in rng.choice(t.n_nodes // per, n_states, replace=False).tolist()
                 for d in rng.choice(per, per_state, replace=False).tolist()]  # fmt: skip
        times = []
        for compiled in (True, False):
            store = NodeStore(p, t.res, t.grid, t.coords, compiled=compiled)
            store.warm_up()
            c0 = time.process_time()
            for node in nodes:
                store.compute(node)
            times.append((time.process_time() - c0) / len(nodes) * 1e3)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    return times[0], times[1]


def live_input(n: int) -> dict[str, np.ndarray]:
    """n samples of the node bench's input (bench/_bench_source.py): 1 kHz at 3000 rpm, torque 10 + 5 sin."""
    omega = 2.0 * math.pi * RPM / 60.0
    t = np.arange(n) / 1000.0
    theta = np.fmod(omega * t, 2.0 * math.pi)
    return {"t": t, "theta": theta, "torque": 10.0 + 5.0 * np.sin(theta), "omega": np.full(n, omega)}


def step_loop_us(stream: SecondaryStream, live: dict[str, np.ndarray]) -> float:
    """CPU us per sample inside the compiled step loop (`integrator.run_points`, timed around each of its
    calls) while `stream.step` runs the samples: the part of `step()` the loop alone takes."""
    inner = secondary_integrator.run_points
    spent = [0.0]

    def timed_loop(*args: Any) -> int:
        t0 = time.process_time()
        ask = inner(*args)
        spent[0] += time.process_time() - t0
        return int(ask)

    secondary_integrator.run_points = timed_loop  # type: ignore[assignment]
    try:
        for i in range(live["t"].size):
            stream.step(float(live["t"][i]), float(live["theta"][i]), 0.0, float(live["omega"][i]),
                        float(live["pressure"][i]))  # fmt: skip
    finally:
        secondary_integrator.run_points = inner
    return spent[0] / live["t"].size * 1e6


def live_path_us(cache: str, n: int) -> dict[str, float]:
    """CPU us per sample of that input: `step()` as it runs (the cycle tracker fed TRACK_EVERY_SAMPLES at a
    time) and tracking each sample alone (TRACK_EVERY_SAMPLES = 1, the baseline), then `process` in chunks of
    4, 16 and 64 samples (what solving a node's queue at once would cost)."""
    s = live_input(n)
    out: dict[str, float] = {}

    def timed_steps(label: str) -> None:
        st = SecondaryStream(moto_127cc_params(film_solver="table"), cache_dir=cache)
        st.warm_up()
        c0 = time.process_time()
        for i in range(n):
            st.step(float(s["t"][i]), float(s["theta"][i]), float(s["torque"][i]), float(s["omega"][i]))
        out[label] = (time.process_time() - c0) / n * 1e6

    timed_steps("step")
    kept = secondary_stream.TRACK_EVERY_SAMPLES
    secondary_stream.TRACK_EVERY_SAMPLES = 1
    try:
        timed_steps("step_track_each")
    finally:
        secondary_stream.TRACK_EVERY_SAMPLES = kept
    for k in (4, 16, 64):
        st = SecondaryStream(moto_127cc_params(film_solver="table"), cache_dir=cache)
        st.warm_up()
        c0 = time.process_time()
        for i in range(0, n, k):
            st.process(s["t"][i : i + k], s["theta"][i : i + k], s["torque"][i : i + k], s["omega"][i : i + k])
        out[f"process_{k}"] = (time.process_time() - c0) / n * 1e6
    return out


def film_call_us(reps: int = 2000) -> tuple[float, float, float]:
    """CPU us per stage-1 film call on lu2018 (17 x 25 nodes per pad, warm set): the compiled solve, the
    numpy solver, and LAPACK's banded Cholesky (pbsv) alone on a matrix of the same size and band."""
    from scipy.linalg.lapack import dpbsv

    from piston_vib_core.models.secondary.film import DirectFilm
    from piston_vib_core.models.secondary.presets import lu2018_params

    p = lu2018_params()
    c = p.clearance_m
    state = (0.5 * c, -0.3 * c, 0.01, -0.02, 6.0)
    out = []
    for compiled in (True, False):
        film = DirectFilm(p, compiled=compiled)
        film.stage1(*state)
        cpu, _, _ = timed(lambda: [film.stage1(*state) for _ in range(reps)])  # noqa: B023
        out.append(cpu / reps * 1e6)
    n, w = film.grid.n, film.grid.bandwidth
    ab = np.zeros((w + 1, n))
    ab[w], ab[w - 1, 1:], ab[0, w:] = 4.0, -1.0, -1.0
    b = np.ones((n, 3))
    cpu, _, _ = timed(lambda: [dpbsv(ab, b, lower=0) for _ in range(reps)])
    return out[0], out[1], cpu / reps * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smoke-test sizes")
    args = ap.parse_args()
    if not _jit.COMPILED:
        print("numba is not available: the kernels run interpreted")
    s = samples(720.0 * (0.5 if args.quick else 2.0), 0.5)
    n = s["t"].size
    cache = tempfile.mkdtemp(prefix="piston_vib_bench_")
    kernels = tempfile.mkdtemp(prefix="piston_vib_bench_numba_")
    try:
        p_table = moto_127cc_params(film_solver="table")
        p_direct = moto_127cc_params(film_solver="direct")
        filler = SecondaryStream(p_table, cache_dir=cache)
        fill_cpu, fill_wall, _ = timed(lambda: run(filler, s))
        filler.save_film_table()
        live = samples(720.0 * (1.0 if args.quick else 3.0), 18.0)
        warm = SecondaryStream(p_table, cache_dir=cache)
        run(warm, live)  # the nodes 18 deg samples need
        warm.save_film_table()
        load_cpu, load_wall, loaded = timed(lambda: SecondaryStream(p_table, cache_dir=cache))
        t_cpu, t_wall, out_t = timed(lambda: run(loaded, s))
        nd = n if not args.quick else min(n, 200)
        sd = {k: v[:nd] for k, v in s.items()}
        d_cpu, d_wall, _ = timed(lambda: run(SecondaryStream(p_direct), sd))
        p_elastic = moto_127cc_params(film_solver="direct", skirt_compliance="winkler")
        e_cpu, e_wall, _ = timed(lambda: run(SecondaryStream(p_elastic), sd))
        jfo = {
            scheme: timed(lambda scheme=scheme: run(SecondaryStream(moto_127cc_params(  # type: ignore[misc]
                film_solver="direct", cavitation_model="jfo", jfo_scheme=scheme)), sd))[:2]
            for scheme in ("mass_conserving", "explicit")
        }  # fmt: skip
        sq = SqueezeStream(pv.load_preset("moto_127cc"))
        run(sq, {k: v[:2] for k, v in s.items()})  # its kernels loaded, as the table's first pass loads ours
        sq.reset()
        sq_cpu, sq_wall, _ = timed(lambda: run(sq, s))
        st = SecondaryStream(p_table, cache_dir=cache)
        st.warm_up()  # the live path's kernels compiled or loaded before the timing, as the node does
        m = live["t"].size

        def steps() -> None:
            for i in range(m):
                st.step(float(live["t"][i]), float(live["theta"][i]), 0.0, float(live["omega"][i]),
                        float(live["pressure"][i]))  # fmt: skip

        s_cpu, s_wall, _ = timed(steps)
        steps_per = st.integrator.stats.steps / m
        print(f"moto_127cc at {RPM:.0f} rpm, 0.5 deg samples, {n} samples from rest, default tolerances")
        print(f"  kernels       : {'compiled (numba)' if _jit.COMPILED else 'interpreted'}")
        print(f"  table, first pass (node fill, kernel load): {fill_cpu:.2f} s CPU, {fill_wall:.2f} s wall")
        print(f"  table, a new stream reading the cached table: {load_cpu:.2f} s CPU, {load_wall:.2f} s wall")
        ex = out_t.extra  # type: ignore[attr-defined]
        spt = float(ex["integrator_steps"].sum()) / n
        print(f"  table, arrays : {n / t_cpu / 1e3:8.2f} k samples/CPU s, {n / t_wall / 1e3:8.2f} k/wall s "
              f"({spt:.2f} steps per sample)")  # fmt: skip
        print(f"  direct, arrays: {nd / d_cpu / 1e3:8.3f} k samples/CPU s, {nd / d_wall / 1e3:8.3f} k/wall s")
        print(f"  direct, elastic skirt (winkler): {nd / e_cpu / 1e3:8.3f} k samples/CPU s, "
              f"{nd / e_wall / 1e3:8.3f} k/wall s")  # fmt: skip
        for scheme, (j_cpu, j_wall) in jfo.items():
            print(f"  direct, jfo ({scheme}): {nd / j_cpu / 1e3:8.3f} k samples/CPU s, "
                  f"{nd / j_wall / 1e3:8.3f} k/wall s")  # fmt: skip
        print(f"  squeeze (baseline): {n / sq_cpu / 1e3:8.1f} k samples/CPU s, {n / sq_wall / 1e3:8.1f} k/wall s")
        print(f"  step(), 18 deg: {s_cpu / m * 1e6:8.1f} us/sample CPU, {s_wall / m * 1e6:8.1f} us wall "
              f"({steps_per:.0f} steps per sample)")  # fmt: skip
        if not args.quick:
            prof = cProfile.Profile()
            st2 = SecondaryStream(p_table, cache_dir=cache)
            prof.enable()
            for i in range(m):
                st2.step(float(live["t"][i]), float(live["theta"][i]), 0.0, float(live["omega"][i]),
                         float(live["pressure"][i]))  # fmt: skip
            prof.disable()
            buf = io.StringIO()
            pstats.Stats(prof, stream=buf).sort_stats("tottime").print_stats(8)
            print("  where step()'s time goes (cProfile, tottime):")
            for line in buf.getvalue().splitlines():
                if "(" in line and "/" in line:
                    print("   ", line.strip()[:150])
        loop_us = step_loop_us(SecondaryStream(p_table, cache_dir=cache), live)
        print(f"  of step(), the compiled step loop alone: {loop_us:.1f} us/sample CPU")
        k_us, np_us, lapack_us = film_call_us(200 if args.quick else 2000)
        print(f"  a film call (lu2018, stage 1): compiled {k_us:.1f} us, numpy {np_us:.1f} us; LAPACK pbsv alone "
              f"(3 right-hand sides) {lapack_us:.1f} us (CPU)")  # fmt: skip
        fill_ms, fill_numpy_ms = node_fill_ms(4 if args.quick else 20)
        print(f"  a reynolds table node: compiled {fill_ms:.3f} ms, numpy {fill_numpy_ms:.3f} ms (CPU)")
        lp = live_path_us(cache, 128 if args.quick else 6000)
        print(f"  1 kHz input (18 deg a sample, {128 if args.quick else 6000} samples), us/sample CPU: step() "
              f"{lp['step']:.0f} (tracking each sample alone {lp['step_track_each']:.0f}); process in chunks of "
              f"4 / 16 / 64: {lp['process_4']:.0f} / {lp['process_16']:.0f} / {lp['process_64']:.0f}")  # fmt: skip
        save_ms, save_full_ms = table_save_ms(20_000 if args.quick else 175_840)
        print(
            f"  a table save of one new node into a cache of {20_000 if args.quick else 175_840} nodes: "
            f"{save_ms:.0f} ms (merged as arrays), {save_full_ms:.0f} ms (rebuilt from every value)"
        )
        lu_s = float("nan")
        if not args.quick:
            lu = pv.load_preset("lu2018")
            _, lu_s, _ = timed(lambda: pv.solve(lu, model="secondary", method="periodic", rpm=1680.0))
            print(f"  lu2018 solve --method periodic (direct film, 1680 rpm): {lu_s:.1f} s wall")
        cold = start_up(cache, kernels)
        warm_s = start_up(cache, kernels)
        print(f"  start to first step() output: cold (empty kernel cache) {cold:.1f} s, warm {warm_s:.1f} s (wall)")
        print(
            f"RESULT table_ksps={n / t_cpu / 1e3:.2f} direct_ksps={nd / d_cpu / 1e3:.3f} "
            f"step_18deg_us={s_cpu / m * 1e6:.1f} lu2018_periodic_s={lu_s:.1f} cold_start_s={cold:.1f} "
            f"warm_start_s={warm_s:.1f} table_ksps_wall={n / t_wall / 1e3:.2f} squeeze_ksps={n / sq_cpu / 1e3:.1f} "
            f"direct_winkler_ksps={nd / e_cpu / 1e3:.3f} direct_jfo_ksps={nd / jfo['mass_conserving'][0] / 1e3:.3f} "
            f"direct_jfo_explicit_ksps={nd / jfo['explicit'][0] / 1e3:.3f} film_call_us={k_us:.1f} "
            f"film_call_numpy_us={np_us:.1f} table_save_ms={save_ms:.0f} table_save_full_ms={save_full_ms:.0f} "
            f"node_fill_ms={fill_ms:.3f} node_fill_numpy_ms={fill_numpy_ms:.3f} step_1khz_us={lp['step']:.0f} "
            f"step_1khz_track_each_us={lp['step_track_each']:.0f} process_4_us={lp['process_4']:.0f} "
            f"process_16_us={lp['process_16']:.0f} process_64_us={lp['process_64']:.0f} step_loop_us={loop_us:.1f}"
        )
    finally:
        shutil.rmtree(cache, ignore_errors=True)
        shutil.rmtree(kernels, ignore_errors=True)


if __name__ == "__main__":
    main()
