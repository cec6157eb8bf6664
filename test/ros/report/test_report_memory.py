"""`piston-vib report` streams a recording: its peak RSS does not grow with the file (bench/report_memory.py
measures a 1 GB file against a 100 MB one). Opening a file counts its messages chunk by chunk, never
holding a time and a channel id per message (which alone took a 1 GB file's report from 190 to 313 MB)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from piston_vib_ros.demo.synthetic import write_joint_state_bag

pytestmark = pytest.mark.slow
EXE = Path(sys.prefix) / "bin" / "piston-vib"
# Runs cmd in a fresh interpreter and prints the child's peak RSS [kB]: one run's peak never hides another's.
PEAK = (
    "import resource, subprocess, sys; rc = subprocess.run(sys.argv[1:]).returncode; "
    "print(rc, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)"
)
# VmHWM, this process's own peak: ru_maxrss would start from the parent's (Linux keeps it across exec)
OPEN = (
    "import re, sys; from piston_vib_ros.bag.reader import BagReader; r = BagReader(sys.argv[1]); "
    "hwm = re.search(r'VmHWM:\\s+(\\d+)', open('/proc/self/status').read()).group(1); "
    "print(0, hwm, r.message_count)"
)
SMALL, BIG = 40_000, 1_000_000  # messages: 5 MB and 131 MB


@pytest.fixture(scope="module")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    folder = tmp_path_factory.mktemp("memory")
    small, big = folder / "small.mcap", folder / "big.mcap"
    write_joint_state_bag(small, SMALL)
    write_joint_state_bag(big, BIG)
    assert big.stat().st_size > 20 * small.stat().st_size
    return small, big


def peak_rss_mb(*cmd: str) -> tuple[float, list[str]]:
    out = subprocess.run([sys.executable, "-c", *cmd], capture_output=True, text=True, timeout=300, check=True)
    rc, kb, *rest = out.stdout.splitlines()[-1].split()
    assert rc == "0", out.stderr
    return int(kb) / 1024, rest


def test_opening_a_recording_holds_nothing_per_message(recordings: tuple[Path, Path]) -> None:
    small, big = recordings
    base, (n_small,) = peak_rss_mb(OPEN, str(small))
    peak, (n_big,) = peak_rss_mb(OPEN, str(big))
    assert (int(n_small), int(n_big)) == (SMALL, BIG)
    # a time and a channel id per message would be 10 MB here, and their concatenation as much again
    assert peak - base < 5.0, f"peak RSS opening {base:.0f} MB on 5 MB, {peak:.1f} MB on 131 MB"


def test_report_peak_rss_does_not_grow_with_the_recording(recordings: tuple[Path, Path], tmp_path: Path) -> None:
    small, big = recordings
    pages = tmp_path / "small.html", tmp_path / "big.html"
    base, _ = peak_rss_mb(PEAK, str(EXE), "report", str(small), "-o", str(pages[0]))
    peak, _ = peak_rss_mb(PEAK, str(EXE), "report", str(big), "-o", str(pages[1]))
    assert peak - base < 10.0, f"report peak RSS {base:.0f} MB on 5 MB, {peak:.1f} MB on 131 MB"
    assert pages[1].stat().st_size < 3 * pages[0].stat().st_size  # decimated: the page does not grow either
