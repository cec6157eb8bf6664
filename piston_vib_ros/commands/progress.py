"""A one-line progress bar on stderr (`replay`, `export`), drawn only when stderr is a terminal."""

from __future__ import annotations

import sys
import time


class Progress:
    """Call with (done, total) as work advances; `rate_unit` (e.g. "MB/s", done counted in bytes)
    adds the rate since the start. At most ten redraws a second, and always the last one."""

    def __init__(self, label: str, enabled: bool, rate_unit: str | None = None):
        self.label = label
        self.rate_unit = rate_unit
        self.enabled = enabled and sys.stderr.isatty()
        self.t0 = time.perf_counter()
        self.last = 0.0

    def __call__(self, done: int, total: int) -> None:
        now = time.perf_counter()
        if not self.enabled or (now - self.last < 0.1 and done < total):
            return
        self.last = now
        frac = min(1.0, done / max(total, 1))
        line = f"\r{self.label} [{'#' * int(frac * 30):<30}] {frac * 100:5.1f}%"
        if self.rate_unit:
            line += f"  {done / max(now - self.t0, 1e-9) / 1e6:6.1f} {self.rate_unit}"
        sys.stderr.write(line)
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")
