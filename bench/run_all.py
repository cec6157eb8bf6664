"""Run every benchmark in bench/ (`make bench`); pass --quick for the smoke-test sizes.

Each script prints its figures and ends with one `RESULT key=value ...` line; this runner
collects those lines at the end. Benchmarks run one after another (2 cores: running them in
parallel would measure each other). Progress: a header line per benchmark ([i/N] name, what
it measures), its output as it comes, a "still running" line when it has been quiet for
HEARTBEAT_S, and its time at the end.
"""

from __future__ import annotations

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
    "replay_throughput.py",
    "export_throughput.py",
    "sweep_throughput.py",
    "node_latency.py",
    "soak.py",
)
HEARTBEAT_S = 20.0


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
    results, failed = [], []
    present = [BENCH / name for name in ORDER if (BENCH / name).exists()]
    for name in ORDER:
        if not (BENCH / name).exists():
            print(f"== {name}: not present, skipped")
    start = time.monotonic()
    for i, script in enumerate(present, 1):
        code, output, seconds = _run(script, extra, i, len(present))
        result = [ln.strip() for ln in output if ln.startswith("RESULT ")]
        status = "ok" if code == 0 and result else f"FAILED (exit {code}{', no RESULT line' if not result else ''})"
        print(f"== [{i}/{len(present)}] {script.name}: {status} in {seconds:.1f} s", flush=True)
        if code != 0 or not result:
            failed.append(script.name)
        else:
            results.append(f"{script.name}: {result[-1]}")
    print("\n".join([f"== results ({time.monotonic() - start:.0f} s in all)", *results]))
    if failed:
        print("failed: " + ", ".join(failed))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
