"""Gaps in the input stamps: samples lost before they reached the node, made visible (no rclpy here).

A bench samples at a steady rate, so a step between consecutive stamps of about k sample periods
(k >= 2) means k - 1 samples never arrived (lost on the way, or dropped by the publisher). The
period is learnt from the stream itself: the median of the last WINDOW steps, so jitter does
not count as loss. Steps longer than `max_gap_s` are not counted here: those restart the state
(the pipeline's `gap_restarts`). Samples stamped on arrival (the bare crank/angle + crank/torque
pair) carry no bench time and are not checked.

The dynamics node counts `input_gaps` (how many steps were gaps) and `samples_missing` (the
samples those steps skipped) in /diagnostics and warns once per burst (the throttled warnings:
at most once per warn_period_s, saying how many more came since).

`add_many` takes each run of a batch whose steps cannot be gaps, whatever the period learnt along
the way, at once, and the steps around a gap with `add`. Per stamp, a 1200-sample batch cost
the node more than its solve (60 % of the batched callback under py-spy,
bench/node_latency.py's batched run).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable

import numpy as np

WINDOW = 15  # steps the period is the median of
GAP_FACTOR = 1.9  # a step of more than this many periods skipped at least one sample


class StampGaps:
    """Learns the sample period from the stamps and finds the steps that skipped samples."""

    def __init__(self, max_gap_s: float):
        self.max_gap_ns = int(max_gap_s * 1e9)
        self.gaps = 0
        self.missing = 0
        self._last_ns: int | None = None
        self._steps: deque[int] = deque(maxlen=WINDOW)
        self._period_ns = 0  # 0: not learnt yet
        self._since_update = 0

    def reset(self) -> None:
        """A new run (state restarted): the period is learnt again."""
        self._last_ns = None
        self._steps.clear()
        self._period_ns = 0

    def add(self, stamp_ns: int) -> int:
        """Take the next sample's stamp; how many samples were skipped before it (0 normally)."""
        last, self._last_ns = self._last_ns, stamp_ns
        if last is None:
            return 0
        step = stamp_ns - last
        if step <= 0 or step > self.max_gap_ns:  # out of order or a pause: the pipeline's business
            self.reset()
            self._last_ns = stamp_ns
            return 0
        skipped = 0
        if self._period_ns and step > GAP_FACTOR * self._period_ns:
            skipped = max(1, round(step / self._period_ns) - 1)
            self.gaps += 1
            self.missing += skipped
        else:  # a gap does not teach the period
            self._steps.append(step)
            self._since_update += 1
            if len(self._steps) == WINDOW and (not self._period_ns or self._since_update >= WINDOW):
                self._period_ns = _median(self._steps)
                self._since_update = 0
        return skipped

    def add_many(self, stamps_ns: np.ndarray) -> int:
        """`add` for each stamp of a batch, in order; how many samples were skipped in all."""
        stamps = np.asarray(stamps_ns, dtype=np.int64)
        skipped, i = 0, 0
        while i < stamps.size:
            run = self._ordinary_run(stamps[i:])
            if run:
                self._take(stamps[i : i + run])
                i += run
            else:
                skipped += self.add(int(stamps[i]))
                i += 1
        return skipped

    def _ordinary_run(self, stamps: np.ndarray) -> int:
        """How many leading stamps have steps that cannot be gaps, whatever the period learnt on the way.

        A period is the median of earlier steps or the one already learnt, so it is at least the
        smallest of those: no step above GAP_FACTOR times that smallest can make a gap.
        """
        if self._last_ns is None or not self._period_ns:
            return 0
        steps = np.diff(stamps, prepend=self._last_ns)
        low = np.minimum.accumulate(np.minimum(steps, min(self._period_ns, min(self._steps))))
        high = np.maximum.accumulate(steps)
        ordinary = (low > 0) & (high <= self.max_gap_ns) & (high <= GAP_FACTOR * low)
        return int(ordinary.argmin()) if not ordinary.all() else int(stamps.size)

    def _take(self, stamps: np.ndarray) -> None:
        """The state `add` leaves after stamps whose steps are all ordinary: only the last update counts."""
        assert self._last_ns is not None  # an ordinary run follows a stamp
        steps = np.diff(stamps, prepend=self._last_ns)
        n = steps.size
        if self._since_update + n >= WINDOW:  # the deque is full once a period is learnt
            end = n - (self._since_update + n) % WINDOW  # steps taken when the last update came
            window = list(self._steps)[end:] + steps[max(0, end - WINDOW) : end].tolist()
            self._period_ns = _median(window)
        self._since_update = (self._since_update + n) % WINDOW
        self._steps.extend(steps[-WINDOW:].tolist())
        self._last_ns = int(stamps[-1])


def _median(steps: Iterable[int]) -> int:
    """The median of WINDOW (odd) steps, as np.median gives it, at a tenth of its cost on so few."""
    return sorted(steps)[WINDOW // 2]
