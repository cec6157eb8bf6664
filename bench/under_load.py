"""The first command and the graph tests on a busy machine: N runs of each beside CPU hogs.

A bench PC or CI runner is rarely idle. This starts `--hogs` CPU-bound processes (each one a
`while True: pass` loop that also ends itself after the run's time limit), then runs, one after
another, `piston-vib demo` (the README's first command without its setup) and the ROS-graph tests
(`pytest -m ros`), `--runs` times each, and counts the green runs. Each run has its own
ROS_DOMAIN_ID and output folder; the hogs are ended by their process id at the end, whatever
happens.

    .venv/bin/python bench/under_load.py [--runs 10] [--hogs 2] [--what demo,graph] [--quick]

Not part of `make bench` (ten graph-test runs take hours on two loaded cores); run it by hand.

Prints one line per run (exit code, wall time, the demo's real-time factor) and ends with:
RESULT demo_ok=K demo_runs=N graph_ok=K graph_runs=N
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PY = sys.executable
# A run that takes longer than this is counted as failed (and ended): it would hang a CI job.
DEMO_TIMEOUT_S = 600.0
GRAPH_TIMEOUT_S = 3600.0
HOG_SOURCE = "import sys, time\nend = time.monotonic() + float(sys.argv[1])\nwhile time.monotonic() < end: pass\n"


def start_hogs(count: int, seconds: float) -> list[subprocess.Popen[bytes]]:
    """`count` CPU-bound processes that end themselves after `seconds`."""
    return [subprocess.Popen([PY, "-c", HOG_SOURCE, str(seconds)]) for _ in range(count)]


def run_once(cmd: list[str], timeout_s: float, domain: int) -> tuple[int, float, str]:
    """(exit code, wall seconds, combined output) of one run; -9 when it timed out."""
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(domain), MPLBACKEND="Agg")
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        out, _ = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
        return -9, time.monotonic() - t0, out
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM of this script: the run in progress ends with it
        proc.terminate()
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        raise
    return proc.returncode, time.monotonic() - t0, out


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt(signal.Signals(signum).name)


def demo_cmd(out_dir: Path, quick: bool) -> list[str]:
    cmd = [PY, "-m", "piston_vib_ros", "demo", "--out", str(out_dir)]
    return [*cmd, "--duration", "1"] if quick else cmd


def graph_cmd(quick: bool) -> list[str]:
    target = "test/ros/nodes/test_launch_file.py" if quick else "test"
    return [PY, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-m", "ros", target]


def summary_line(out: str) -> str:
    """The line of a run's output worth printing: the demo's real-time factor or pytest's tally."""
    for pattern in (r"real-time factor[^\n]*", r"\d+ (?:passed|failed)[^\n]*", r"error:[^\n]*"):
        found = re.findall(pattern, out)
        if found:
            return str(found[-1])
    return out.strip().splitlines()[-1] if out.strip() else ""


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=None, help="runs of each (default 10, 1 with --quick)")
    ap.add_argument("--hogs", type=int, default=None, help="CPU hogs beside them (default 2, 0 with --quick)")
    ap.add_argument("--what", default="demo,graph", help="comma list of demo, graph (default both)")
    ap.add_argument(
        "--quick", action="store_true", help="one 1 s demo and the launch file's graph test, no hogs: checks the script"
    )
    args = ap.parse_args()
    if args.runs is None:
        args.runs = 1 if args.quick else 10
    if args.hogs is None:
        args.hogs = 0 if args.quick else 2
    what = [w.strip() for w in args.what.split(",") if w.strip()]
    unknown = sorted(set(what) - {"demo", "graph"})
    if unknown or not what:
        ap.error(f"--what: {', '.join(unknown) or 'nothing'} is not one of demo, graph")
    if args.runs < 1 or args.hogs < 0:
        ap.error("--runs must be >= 1 and --hogs >= 0")
    signal.signal(signal.SIGTERM, _interrupt)  # as Ctrl-C: the hogs and the run in progress are ended
    limit_s = args.runs * (("demo" in what) * DEMO_TIMEOUT_S + ("graph" in what) * GRAPH_TIMEOUT_S)
    hogs = start_hogs(args.hogs, limit_s)
    tally: dict[str, list[int]] = {w: [] for w in what}
    tmp = Path(tempfile.mkdtemp(prefix="piston_under_load_"))
    base_domain = 100 + os.getpid() % 60
    try:
        for i in range(args.runs):
            for w in what:
                domain = base_domain + (2 * i + (w == "graph")) % 60
                if w == "demo":
                    cmd, timeout_s = demo_cmd(tmp / f"demo_{i}", args.quick), DEMO_TIMEOUT_S
                else:
                    cmd, timeout_s = graph_cmd(args.quick), GRAPH_TIMEOUT_S
                rc, wall_s, out = run_once(cmd, timeout_s, domain)
                tally[w].append(rc)
                load = os.getloadavg()[0]
                print(
                    f"{w} run {i + 1}/{args.runs}: exit {rc}, {wall_s:.0f} s, load {load:.1f}: {summary_line(out)}",
                    flush=True,
                )
                if rc != 0:
                    log = tmp / f"{w}_{i + 1}.log"
                    log.write_text(out)
                    print("\n".join(out.strip().splitlines()[-30:]), flush=True)
                    print(f"(the whole output of this run: {log})", flush=True)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()
    fields = " ".join(f"{w}_ok={sum(rc == 0 for rc in tally[w])} {w}_runs={len(tally[w])}" for w in what)
    print(f"RESULT {fields}")
    return 0 if all(rc == 0 for rcs in tally.values() for rc in rcs) else 1


if __name__ == "__main__":
    sys.exit(main())
