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
"""

from __future__ import annotations

from collections import deque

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
                self._period_ns = int(np.median(self._steps))
                self._since_update = 0
        return skipped

    def add_many(self, stamps_ns: np.ndarray) -> int:
        """`add` for each stamp of a batch, in order; how many samples were skipped in all."""
        return sum(self.add(int(s)) for s in stamps_ns.tolist())
