"""Back-pressure for the bench simulator: publish no further ahead than the consumer has answered.

A simulator that publishes in real time outruns a dynamics node that gets only a fraction of
a core: the node's input history overflows and samples are lost. With `max_in_flight` = N > 0
the simulator counts a sample as answered once the node has published an output stamped with
it (or with a later sample's stamp: a sample the node dropped is answered by the next one) and
keeps at most N samples published but unanswered. The run then goes at the rate the node
sustains (its real-time factor is logged); the samples' stamps stay 1 / rate_hz apart.

A node that answers nothing for `timeout_s` while samples wait (it drops them all, or is
stopped) would stall the run: the samples in flight are then released (counted, and the
caller warns) and pacing goes on with the next ones. No rclpy here.
"""

from __future__ import annotations

import math
from typing import Literal


class Pacer:
    """How many samples may be published, given what the consumer has answered."""

    def __init__(self, max_in_flight: int, timeout_s: float):
        self.max_in_flight = int(max_in_flight)
        self.timeout_s = float(timeout_s)
        self.answered = 0  # samples answered: the index of the last one answered, plus one
        self.released = 0  # samples given up on after timeout_s without an answer
        self.held_s = 0.0  # time spent waiting for answers
        self._waiting_since_s: float | None = None  # held back since (for held_s)
        self._stalled_since_s: float | None = None  # held back without an answer since (for timeout_s)

    @property
    def active(self) -> bool:
        return self.max_in_flight > 0

    def answer(self, index: int) -> None:
        """The consumer has answered sample `index` (and so every one before it)."""
        if index + 1 > self.answered:
            self.answered = index + 1
            self._stalled_since_s = None

    def limit(self, published: int, wanted: int, now_s: float) -> int:
        """How many samples in all may be published by now: `wanted` (what the clock allows),
        capped at what the answers allow. `published`: how many were published so far."""
        if not self.active:
            return wanted
        allowed = self.answered + self.max_in_flight
        if wanted <= allowed:
            self._stop_waiting(now_s)
            return wanted
        if self._waiting_since_s is None:
            self._waiting_since_s = now_s
        if self._stalled_since_s is None:
            self._stalled_since_s = now_s
        elif now_s - self._stalled_since_s >= self.timeout_s and published > self.answered:
            self.released += published - self.answered
            self.answered = published
            self._stop_waiting(now_s)
            return min(wanted, self.answered + self.max_in_flight)
        return max(allowed, published)

    def _stop_waiting(self, now_s: float) -> None:
        if self._waiting_since_s is not None:
            self.held_s += now_s - self._waiting_since_s
        self._waiting_since_s = self._stalled_since_s = None


def sample_index(stamp_ns: int, start_ns: int, rate_hz: float) -> int:
    """The index k of the sample stamped `stamp_ns` (stamps are start + rint(k * 1e9 / rate_hz))."""
    return math.floor((stamp_ns - start_ns) * rate_hz * 1e-9 + 0.5)


def stamp_of_cdr_header(raw: bytes) -> int:
    """The header stamp [ns] of a serialized message whose first field is a std_msgs/Header
    (Vector3Stamped, WrenchStamped): read from the CDR bytes, without deserializing the rest."""
    # the encapsulation header's byte 1: 1 = little endian CDR
    byteorder: Literal["little", "big"] = "little" if raw[1] & 1 else "big"
    sec = int.from_bytes(raw[4:8], byteorder, signed=True)
    nanosec = int.from_bytes(raw[8:12], byteorder, signed=False)
    return sec * 1_000_000_000 + nanosec
