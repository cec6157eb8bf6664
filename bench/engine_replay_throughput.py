"""`piston-vib replay` of an engine recording, against its four cylinders replayed one after another.

Input: a generated recording of N crank/joint_state messages (with velocity) at 10 kHz and 1680 rpm
(`demo.synthetic.write_joint_state_bag`). Measured, wall time, best of `--repeats`, interleaved so that
machine load hits both alike:
- engine: `replay_file` with the lu2018_i4 preset (every cylinder's pipeline, the modelled pressures and
  torques, the block's loads; every cylinder's four per-sample topics, piston/cycle and engine/forces);
- separate (the baseline, in the same run): `replay_file` of each of its four cylinders' parameters
  (`params.cylinder(k)`, one cylinder each) on the same file, one after another: what replaying four
  single-cylinder recordings costs. Those take the recorded crank torque, not the phased pressure: the
  solve costs the same, the phasing is the engine's own cost.
ratio_vs_separate = separate time / engine time (above 1: the engine replay is the cheaper).

    .venv/bin/python bench/engine_replay_throughput.py [--model squeeze] [--n 100000] [--repeats 3] [--quick]

Ends with: RESULT engine_replay_ksps=... separate_ksps=... ratio_vs_separate=... (k crank samples per second)
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import piston_vib_core as pv
from piston_vib_ros.demo.synthetic import write_joint_state_bag
from piston_vib_ros.markers.output import MarkerSettings
from piston_vib_ros.replay.engine import replay_file

NO_MARKERS = MarkerSettings(0.0)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", choices=pv.MODELS, default="squeeze")
    parser.add_argument("--n", type=int, default=100_000, help="JointState messages (default 100 000)")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs of each (default 3)")
    parser.add_argument("--quick", action="store_true", help="10 000 messages, one run each: checks the script")
    args = parser.parse_args()
    if args.quick:
        args.n, args.repeats = 10_000, 1
    if args.n < 1 or args.repeats < 1:
        parser.error("--n and --repeats must be >= 1")
    engine = pv.load_preset("lu2018_i4")
    singles = [engine.cylinder(k) for k in range(1, engine.cylinders + 1)]
    with tempfile.TemporaryDirectory() as tmp:
        src, out = Path(tmp) / "in.mcap", Path(tmp) / "out.mcap"
        write_joint_state_bag(src, args.n, rate_hz=10_000.0, rpm=1680.0)
        warm = Path(tmp) / "warm.mcap"  # the models' kernels loaded (or compiled) before any timing
        write_joint_state_bag(warm, 200, rate_hz=10_000.0, rpm=1680.0)
        for params in (engine, singles[0]):
            replay_file(warm, out, params, args.model, markers=NO_MARKERS)
        best_engine = best_separate = float("inf")
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            report = replay_file(src, out, engine, args.model, markers=NO_MARKERS)
            best_engine = min(best_engine, time.perf_counter() - t0)
            if report.accepted != args.n:
                raise SystemExit(f"engine replay solved {report.accepted} of {args.n} samples")
            t0 = time.perf_counter()
            for params in singles:
                one = replay_file(src, out, params, args.model, markers=NO_MARKERS)
                if one.accepted != args.n:
                    raise SystemExit(f"single-cylinder replay solved {one.accepted} of {args.n} samples")
            best_separate = min(best_separate, time.perf_counter() - t0)
    engine_ksps, separate_ksps = args.n / best_engine / 1e3, args.n / best_separate / 1e3
    print(f"lu2018_i4, model {args.model}, {args.n} JointState messages at 10 kHz, 1680 rpm, best of {args.repeats}:")
    print(f"  engine replay:                   {best_engine:7.2f} s  {engine_ksps:8.1f} k samples/s")
    print(f"  four cylinder replays in a row:  {best_separate:7.2f} s  {separate_ksps:8.1f} k samples/s")
    print(
        f"RESULT engine_replay_ksps={engine_ksps:.1f} separate_ksps={separate_ksps:.1f} "
        f"ratio_vs_separate={best_separate / best_engine:.2f}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
