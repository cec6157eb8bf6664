"""Throughput of an inline-4 streamed as one engine, against its four cylinders run as separate streams.

Case: the lu2018_i4 preset (docs/engine.md) at 1680 rpm, samples every 1 deg over two 720 deg cycles,
fed in chunks of `--chunk` samples (50: a 1 kHz bench's batch message of 50 ms at this speed is 500 deg;
1: the node's single-sample path). Measured, per CPU second of this process (best of `--repeats`,
interleaved so that machine load hits both alike):
- engine: `EngineStream.process` (every cylinder's crank angle, modelled pressure and torque, its stream,
  and the block's loads);
- separate (the baseline, in the same run): four single-cylinder streams of the same model fed the same
  cylinder inputs, precomputed outside the timing (what four single-cylinder nodes would solve).
ratio_vs_separate = engine time / separate time: above 1 is the engine's own cost (phasing, pressure
model, torques, block loads), which the separate streams do not pay because their inputs are given.

    .venv/bin/python bench/engine_throughput.py [--model squeeze] [--chunk 50] [--repeats 3] [--quick]

Ends with: RESULT engine4_ksps=... separate_ksps=... ratio_vs_separate=... (k engine samples per CPU second)
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

import piston_vib_core as pv
from piston_vib_core.engine.engine_stream import EngineStream
from piston_vib_core.stream import make_stream


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", choices=pv.MODELS, default="squeeze")
    parser.add_argument("--chunk", type=int, default=50, help="samples per process() call (default 50)")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs of each (default 3)")
    parser.add_argument("--quick", action="store_true", help="one timed run of each: checks the script works")
    args = parser.parse_args()
    if args.quick:
        args.repeats = 1
    if args.chunk < 1 or args.repeats < 1:
        parser.error("--chunk and --repeats must be >= 1")
    params = pv.load_preset("lu2018_i4")
    w = 2 * math.pi * 1680.0 / 60
    n = 1440
    t = np.arange(n) * math.radians(1.0) / w
    theta, omega, bench_torque = w * t, np.full(n, w), np.zeros(n)
    probe = EngineStream(params, args.model).process(t, theta, bench_torque, omega)  # the cylinders' own inputs
    cylinders = EngineStream(params, args.model).cylinders
    inputs = [
        (t, cylinders.cycle_angle_rad(c + 1, theta), probe.torque_n_m[c], omega, probe.pressure_pa[c])
        for c in range(cylinders.count)
    ]
    chunks = [slice(i, min(i + args.chunk, n)) for i in range(0, n, args.chunk)]

    def run_engine() -> float:
        engine = EngineStream(params, args.model)
        t0 = time.process_time()
        for s in chunks:
            engine.process(t[s], theta[s], bench_torque[s], omega[s])
        return time.process_time() - t0

    def run_separate() -> float:
        streams = [make_stream(p, args.model) for p in EngineStream(params, args.model).cylinders.params]
        t0 = time.process_time()
        for s in chunks:
            for stream, (tc, th, tq, om, pr) in zip(streams, inputs, strict=True):
                stream.process(tc[s], th[s], tq[s], om[s], pr[s])
        return time.process_time() - t0

    run_engine(), run_separate()  # warm: kernels loaded, caches filled
    engine_s, separate_s = math.inf, math.inf
    for _ in range(args.repeats):
        engine_s = min(engine_s, run_engine())
        separate_s = min(separate_s, run_separate())
    print(f"lu2018_i4, model {args.model}, {n} samples in chunks of {args.chunk}, best of {args.repeats}:")
    print(f"  engine   {engine_s * 1e3:9.1f} ms CPU  {n / engine_s / 1e3:8.2f} k samples/s")
    print(f"  separate {separate_s * 1e3:9.1f} ms CPU  {n / separate_s / 1e3:8.2f} k samples/s (4 single streams)")
    print(
        f"RESULT engine4_ksps={n / engine_s / 1e3:.2f} separate_ksps={n / separate_s / 1e3:.2f} "
        f"ratio_vs_separate={engine_s / separate_s:.2f}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
