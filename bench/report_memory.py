"""Peak RSS of `piston-vib report` on a large recording, against a small one in the same run.

A recording of crank/joint_state messages (one joint, with velocity, 10 kHz, uncompressed: what
`piston-vib record` of the bench simulator writes) is generated with the project's writer
(demo.synthetic.write_joint_state_bag) at each size, then `piston-vib report FILE -o page.html` runs
in a subprocess of its own, whose peak RSS is that child's ru_maxrss (getrusage(RUSAGE_CHILDREN) in a
fresh wrapper process per run, so one run's peak never hides in another's). The report streams the
file chunk by chunk and keeps at most MAX_POINTS points per series: its peak must not grow with the
file (target: a 1 GB file under 500 MB).

    .venv/bin/python bench/report_memory.py [--sizes-mb 100 1000] [--dir DIR] [--quick]

Ends with: RESULT sizes_mb=... rss_mb=... seconds=... growth_mb_per_gb=... largest_rss_mb=...
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BYTES_PER_MESSAGE = 131  # a JointState record of one joint with velocity, in the file, chunk overhead included
EXE = Path(sys.prefix) / "bin" / "piston-vib"


def _measure(cmd: list[str]) -> None:
    """Wrapper mode: run cmd, print its wall time and peak RSS as JSON."""
    start = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    seconds = time.perf_counter() - start
    peak_kb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    print(json.dumps({"rc": proc.returncode, "s": seconds, "rss_mb": peak_kb / 1024, "err": proc.stderr[-500:]}))


def measured(cmd: list[str]) -> dict[str, float]:
    out = subprocess.run([sys.executable, __file__, "--measure", *cmd], capture_output=True, text=True, check=True)
    result: dict[str, float] = json.loads(out.stdout)
    if result["rc"] != 0:
        raise SystemExit(f"{' '.join(cmd)} failed: {result['err']}")
    return result


def write_recording(path: Path, size_mb: float) -> int:
    code = (
        "import sys; from piston_vib_ros.demo.synthetic import write_joint_state_bag; "
        "write_joint_state_bag(sys.argv[1], int(sys.argv[2]), rate_hz=10_000.0)"
    )
    n = int(size_mb * 1e6 / BYTES_PER_MESSAGE)
    subprocess.run([sys.executable, "-c", code, str(path), str(n)], check=True)
    return n


def main() -> int:
    if len(sys.argv) > 1 and sys.argv[1] == "--measure":
        _measure(sys.argv[2:])
        return 0
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes-mb", type=float, nargs="+", default=[100.0, 1000.0])
    ap.add_argument("--dir", type=Path, default=None, help="where the recordings go (default: a temporary folder)")
    ap.add_argument("--quick", action="store_true", help="5 and 20 MB: checks the script works, not the numbers")
    args = ap.parse_args()
    if args.quick:
        args.sizes_mb = [5.0, 20.0]
    rows = []
    with tempfile.TemporaryDirectory(dir=args.dir) as tmp:
        for size in args.sizes_mb:
            path = Path(tmp) / f"rec_{size:g}mb.mcap"
            start = time.perf_counter()
            n = write_recording(path, size)
            written = time.perf_counter() - start
            actual_mb = path.stat().st_size / 1e6
            res = measured([str(EXE), "report", str(path), "-o", str(Path(tmp) / "page.html")])
            rows.append((actual_mb, res["rss_mb"], res["s"]))
            print(f"{actual_mb:8.1f} MB ({n} messages, written in {written:.1f} s): report peak RSS "
                  f"{res['rss_mb']:.1f} MB in {res['s']:.1f} s", flush=True)  # fmt: skip
            path.unlink()
    (small_mb, small_rss, _), (big_mb, big_rss, _) = rows[0], rows[-1]
    growth = (big_rss - small_rss) / max((big_mb - small_mb) / 1e3, 1e-9)
    print(
        "RESULT sizes_mb=" + ",".join(f"{r[0]:.0f}" for r in rows)
        + " rss_mb=" + ",".join(f"{r[1]:.1f}" for r in rows)
        + " seconds=" + ",".join(f"{r[2]:.1f}" for r in rows)
        + f" growth_mb_per_gb={growth:.1f} largest_rss_mb={big_rss:.1f}"
    )  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
