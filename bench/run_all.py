"""Run every benchmark in bench/ (`make bench`); pass --quick for the smoke-test sizes.

Each script prints its figures and ends with one `RESULT key=value ...` line; this runner
collects those lines at the end. Benchmarks run one after another (2 cores: running them in
parallel would measure each other). Progress: a header line per benchmark ([i/N] name, what
it measures), its output as it comes, a "still running" line when it has been quiet for
HEARTBEAT_S, and its time at the end. Each RESULT is checked against the benchmark's targets
(TARGETS, the README's benchmark table): a missed one makes that benchmark's status
"MISSED <key>=<value> (target ...)" instead of "ok", and the run exits 1.
"""

from __future__ import annotations

import operator
import queue
import subprocess
import sys
import threading
import time
from pathlib import Path

BENCH = Path(__file__).resolve().parent
ORDER = (
    "core_throughput.py",
    "squeeze_throughput.py",
    "secondary_throughput.py",
    "engine_throughput.py",
    "replay_throughput.py",
    "engine_replay_throughput.py",
    "export_throughput.py",
    "report_memory.py",
    "sweep_throughput.py",
    "node_latency.py",
    "soak.py",
)
HEARTBEAT_S = 20.0
# script -> (RESULT key, comparison, target): the README's benchmark table's targets.
Target = tuple[str, str, float]
TARGETS: dict[str, tuple[Target, ...]] = {
    "core_throughput.py": (("uniform_msps", ">=", 20.0), ("jittered_msps", ">=", 2.0)),
    "squeeze_throughput.py": (("squeeze_ksps", ">=", 200.0),),
    "secondary_throughput.py": (("table_ksps", ">=", 50.0), ("direct_ksps", ">=", 1.0)),
    "replay_throughput.py": (("msgs_per_s", ">=", 200_000.0), ("ratio_vs_baseline", ">=", 5.0)),
    "sweep_throughput.py": (("speedup_2_vs_1", ">=", 1.7),),
    "node_latency.py": (
        ("drops_1khz", "<=", 0.0),
        ("p50_ms_1khz", "<", 1.0),
        ("ratio_vs_echo", ">=", 0.8),
        ("batched_samples_per_s", ">=", 500_000.0),
    ),
    "soak.py": (("rss_growth_pct", "<", 10.0), ("lost", "<=", 0.0)),
    "report_memory.py": (("largest_rss_mb", "<", 500.0),),
}
_OPS = {">=": operator.ge, ">": operator.gt, "<=": operator.le, "<": operator.lt}


def result_values(line: str) -> dict[str, str]:
    """key -> value of a `RESULT key=value ...` line."""
    return dict(item.split("=", 1) for item in line.split()[1:] if "=" in item)


def missed_targets(script: str, line: str) -> list[str]:
    """What a RESULT line misses of the script's TARGETS (a missing or non-numeric key is missed too)."""
    values = result_values(line)
    missed = []
    for key, op, target in TARGETS.get(script, ()):
        raw = values.get(key)
        try:
            ok = raw is not None and _OPS[op](float(raw), target)
        except ValueError:
            ok = False
        if not ok:
            missed.append(f"{key}={raw if raw is not None else '(absent)'} (target {op} {target:g})")
    return missed


def _what(script: Path) -> str:
    """The first line of the script's docstring: what it measures."""
    for line in script.read_text().splitlines():
        text = line.strip().strip('"').strip()
        if text:
            return text
    return ""


def _run(script: Path, extra: list[str], index: int, total: int) -> tuple[int, list[str], float]:
    args = "".join(f" {a}" for a in extra)
    print(f"== [{index}/{total}] {script.name}{args}: {_what(script)}", flush=True)
    t0 = time.monotonic()
    proc = subprocess.Popen(
        [sys.executable, "-u", str(script), *extra], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    lines: queue.Queue[str | None] = queue.Queue()

    def pump() -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            lines.put(line)
        lines.put(None)

    threading.Thread(target=pump, daemon=True).start()
    output: list[str] = []
    while True:
        try:
            line = lines.get(timeout=HEARTBEAT_S)
        except queue.Empty:
            print(f"   ... {script.name} still running ({time.monotonic() - t0:.0f} s)", flush=True)
            continue
        if line is None:
            break
        output.append(line)
        sys.stdout.write(line)
        sys.stdout.flush()
    code = proc.wait()
    return code, output, time.monotonic() - t0


def main() -> int:
    extra = sys.argv[1:]
    results, failed, missed_any = [], [], []
    present = [BENCH / name for name in ORDER if (BENCH / name).exists()]
    for name in ORDER:
        if not (BENCH / name).exists():
            print(f"== {name}: not present, skipped")
    start = time.monotonic()
    for i, script in enumerate(present, 1):
        code, output, seconds = _run(script, extra, i, len(present))
        result = [ln.strip() for ln in output if ln.startswith("RESULT ")]
        missed = missed_targets(script.name, result[-1]) if code == 0 and result else []
        if code != 0 or not result:
            status = f"FAILED (exit {code}{', no RESULT line' if not result else ''})"
        elif missed:
            status = "MISSED " + "; ".join(missed)
        else:
            status = "ok (targets met)" if script.name in TARGETS else "ok (no target)"
        print(f"== [{i}/{len(present)}] {script.name}: {status} in {seconds:.1f} s", flush=True)
        if code != 0 or not result:
            failed.append(script.name)
        else:
            results.append(f"{script.name}: {result[-1]}" + (f"  MISSED {'; '.join(missed)}" if missed else ""))
            if missed:
                missed_any.append(script.name)
    print("\n".join([f"== results ({time.monotonic() - start:.0f} s in all)", *results]))
    if failed:
        print("failed: " + ", ".join(failed))
    if missed_any:
        print("missed their targets: " + ", ".join(missed_any))
    return 1 if failed or missed_any else 0


if __name__ == "__main__":
    sys.exit(main())
