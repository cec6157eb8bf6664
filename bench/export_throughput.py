"""`piston-vib export` of a 1 M-message recording: time and peak RSS per format, and a baseline.

Input: a replayed run (crank/joint_state plus the node's four outputs per sample, so N/5
JointState samples give N messages). Each format is exported in a fresh interpreter, which
reports its peak RSS after its imports and at the end (so the figure is the export's memory,
not the interpreter's), and the elapsed time.
Baseline, in the same run, for MDF4: the straightforward path (mcap's reader, mcap_ros2's
decoder per message, the values collected in Python lists, one asammdf append per topic at
the end), on the first `--baseline-n` messages, as a rate.

    .venv/bin/python bench/export_throughput.py [--quick] [--n N] [--baseline-n M]

Ends with: RESULT msgs_per_s=... ratio_vs_baseline=... mf4_s=... mf4_rss_mb=... csv_s=... mat_s=...
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

_CHILD = """
import json, resource, sys, time
import asammdf, mcap.reader, mcap_ros2.decoder, yaml
from piston_vib_ros.export.exporter import export_file
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t0 = time.perf_counter()
export_file(sys.argv[1], sys.argv[2], sys.argv[3])
seconds = time.perf_counter() - t0
print(json.dumps({"s": seconds, "rss_kb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, "base_kb": before}))
"""


def export_in_child(src: Path, out: Path, fmt: str) -> dict[str, float]:
    proc = subprocess.run(
        [sys.executable, "-c", _CHILD, str(src), str(out), fmt], capture_output=True, text=True, check=True
    )
    return json.loads(proc.stdout.strip().splitlines()[-1])


def baseline(src: Path, out: Path, limit: int) -> tuple[int, float]:
    """mcap reader + mcap_ros2 per message + lists + asammdf at the end; (messages, seconds)."""
    import numpy as np
    from asammdf import MDF, Signal
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from piston_vib_ros import topics

    t0 = time.perf_counter()
    columns: dict[str, dict[str, list[float]]] = {}
    times: dict[str, list[float]] = {}
    n = 0
    start = None
    with open(src, "rb") as f:
        for _, channel, message, msg in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            if n >= limit:
                break
            if channel.topic.endswith("/" + topics.MARKERS_TOPIC):
                continue  # the viewers' drawing: export leaves it out too
            n += 1
            start = message.log_time if start is None else start
            cols = columns.setdefault(channel.topic, {})
            header = getattr(msg, "header", None)
            stamp = header.stamp.sec * 1_000_000_000 + header.stamp.nanosec if header else message.log_time
            times.setdefault(channel.topic, []).append((stamp - start) * 1e-9)
            if hasattr(msg, "position"):
                values = {"theta_rad": msg.position[0], "omega_rad_s": msg.velocity[0], "torque_n_m": msg.effort[0]}
            elif hasattr(msg, "wrench"):
                values = {"Fx_N": msg.wrench.force.x, "Fy_N": msg.wrench.force.y, "Fz_N": msg.wrench.force.z}
            elif hasattr(msg, "vector"):
                values = {"x": msg.vector.x, "y": msg.vector.y, "z": msg.vector.z}
            else:
                values = {f"data_{k}": v for k, v in enumerate(msg.data)}
            for key, value in values.items():
                cols.setdefault(key, []).append(float(value))
    mdf = MDF(version="4.10")
    for topic, cols in columns.items():
        t = np.asarray(times[topic])
        mdf.append([Signal(np.asarray(v), t, name=k) for k, v in cols.items()], acq_name=topic, common_timebase=True)
    mdf.save(out, overwrite=True)
    return n, time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="small sizes (smoke test)")
    ap.add_argument("--n", type=int, default=None, help="messages in the file (default 1 000 000)")
    ap.add_argument("--baseline-n", type=int, default=None, help="messages for the baseline (default 100 000)")
    args = ap.parse_args()
    n = args.n or (20_000 if args.quick else 1_000_000)
    nb = min(n, args.baseline_n or (5_000 if args.quick else 100_000))

    from piston_vib_core import load_preset
    from piston_vib_ros.demo.synthetic import write_joint_state_bag
    from piston_vib_ros.replay.engine import replay_file

    with tempfile.TemporaryDirectory(prefix="export_bench_") as tmp:
        d = Path(tmp)
        write_joint_state_bag(d / "crank.mcap", n // 5)
        replay_file(d / "crank.mcap", d / "run.mcap", load_preset())
        size_mb = os.path.getsize(d / "run.mcap") / 1e6
        print(f"input: {n} messages ({n // 5} JointState + 4 outputs each), {size_mb:.0f} MB")
        res = {}
        for fmt in ("mf4", "csv", "mat"):
            out = d / ("out_csv" if fmt == "csv" else f"out.{fmt}")
            r = export_in_child(d / "run.mcap", out, fmt)
            size = sum(p.stat().st_size for p in out.iterdir()) if out.is_dir() else out.stat().st_size
            res[fmt] = r
            print(
                f"{fmt}: {r['s']:6.2f} s  {n / r['s']:10,.0f} msgs/s  peak RSS {r['rss_kb'] / 1024:6.1f} MiB "
                f"({(r['rss_kb'] - r['base_kb']) / 1024:+.1f} MiB over the imported interpreter), {size / 1e6:.0f} MB"
            )
        nb_done, base_s = baseline(d / "run.mcap", d / "base.mf4", nb)
        base_rate = nb_done / base_s
        print(f"baseline (mf4, per-message decode, lists): {base_rate:10,.0f} msgs/s ({base_s:.2f} s for {nb_done})")
    rate = n / res["mf4"]["s"]
    print(
        f"RESULT msgs_per_s={rate:.0f} ratio_vs_baseline={rate / base_rate:.1f} mf4_s={res['mf4']['s']:.2f} "
        f"mf4_rss_mb={res['mf4']['rss_kb'] / 1024:.0f} csv_s={res['csv']['s']:.2f} mat_s={res['mat']['s']:.2f}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
