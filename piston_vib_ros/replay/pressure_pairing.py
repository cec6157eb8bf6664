"""Cylinder pressure paired with crank samples by stamp (no rclpy import here).

Pressure comes on its own topic, at its own rate (per crank degree, per crank sample or much
more sparsely), so it may reach the node before or after the crank samples it belongs to. The
rule, in the spirit of message_filters' approximate-time policy, decided on message arrival
only (so replay, feeding the messages of a file at their log time, decides the same):

- A crank sample stamped t is solved with the pressure interpolated linearly between the two
  pressures that bracket t (stamped at or before t and at or after it), if they are at most
  `max_gap_s` apart; otherwise with the nearer of the two, if within `tolerance_s` of t.
- It is decided once a pressure stamped at or after t has arrived (each topic is taken in
  stamp order, as message_filters does), or once it has waited `wait_s` (arrival clock), or
  when more than `max_waiting` samples wait (the oldest goes first). Without a partner then,
  it is dropped and counted `pressure_unpaired`: never solved with a stale pressure, nor with
  the model's.
- While no pressure has arrived for `wait_s` (none yet, or the stream stopped) and no sample
  waits, a sample goes on at once without pressure: the model's cylinder pressure, as without
  a pressure topic. When a pressure stream had been seen, each such sample is counted
  `pressure_stream_silent` (solved, not dropped).
- `finish` (end of a recording) decides every waiting sample as if its wait were over;
  `drop_waiting` (a node stopping) lets them go uncounted here, for the caller to count.

Samples leave in arrival order (a later sample never overtakes a waiting one), so their stamps
stay in the order the pipeline checks. Payloads are opaque: the one-sample assembler queues
`Sample`s, the bulk one tuples of array fields.
"""

from __future__ import annotations

import bisect
from collections import Counter, deque
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np
from numpy.typing import NDArray

P = TypeVar("P")

UNPAIRED = "pressure_unpaired"
# Samples solved with the model's pressure because a pressure stream seen before has been silent
# for longer than the wait: counted (not a drop), so that a stopped pressure source is visible.
STREAM_SILENT = "pressure_stream_silent"
_MAX_HELD_PRESSURES = 65_536  # a bound whatever the stamps do; pruning keeps far fewer


@dataclass(frozen=True, slots=True)
class PairingSettings:
    """The pairing's parameters (the dynamics node's `pressure_*` settings, settings.py)."""

    tolerance_s: float = 0.05  # nearest pressure, one side: half a period of a 10 Hz stream
    max_gap_s: float = 0.1  # bracketing pressures interpolated: streams down to 10 Hz
    wait_s: float = 0.5  # a sample's wait for a pressure stamped at or after it (arrival clock)
    max_waiting: int = 20_000  # samples waiting at once: over 1 s of an 18 kHz crank stream


DEFAULT_PAIRING = PairingSettings()


@dataclass(slots=True)
class _Waiting(Generic[P]):
    stamp_ns: int
    deadline_ns: int
    payload: P


class PressurePairing(Generic[P]):
    """Crank samples in, (payload, pressure [Pa] or None) out, by the rule above."""

    def __init__(self, settings: PairingSettings, counters: Counter[str]):
        self.settings = settings
        self.counters = counters
        self._stamps: list[int] = []  # held pressures, sorted by stamp [ns]
        self._values: list[float] = []  # [Pa], alongside
        self._last_arrival_ns: int | None = None
        self._last_decided_ns: int | None = None  # stamp of the latest sample decided
        self._waiting: deque[_Waiting[P]] = deque()

    def reset(self) -> None:
        """Forget held pressures; waiting samples are decided with what is held."""
        self.finish()
        self._stamps.clear()
        self._values.clear()
        self._last_arrival_ns = None
        self._last_decided_ns = None

    @property
    def waiting(self) -> int:
        return len(self._waiting)

    def streaming(self, arrival_ns: int) -> bool:
        """A pressure arrived within `wait_s` before `arrival_ns`."""
        last = self._last_arrival_ns
        return last is not None and arrival_ns - last <= self.settings.wait_s * 1e9

    def add_pressure(self, stamp_ns: int, pressure_pa: float, arrival_ns: int) -> list[tuple[P, float | None]]:
        """Hold a (valid) pressure; returns the samples that leave now."""
        out = self.expire(arrival_ns)
        i = bisect.bisect_right(self._stamps, stamp_ns)
        self._stamps.insert(i, stamp_ns)
        self._values.insert(i, pressure_pa)
        if len(self._stamps) > _MAX_HELD_PRESSURES:
            del self._stamps[0], self._values[0]
        self._last_arrival_ns = arrival_ns
        out += self._release(arrival_ns, force=0)
        return out

    def add_sample(self, stamp_ns: int, payload: P, arrival_ns: int) -> list[tuple[P, float | None]]:
        """Queue a crank sample; returns the samples that leave now (this one or earlier ones)."""
        out = self.expire(arrival_ns)
        if not self._waiting and not self.streaming(arrival_ns):
            if self._last_arrival_ns is not None:
                self.counters[STREAM_SILENT] += 1
            return [*out, (payload, None)]
        self._waiting.append(_Waiting(stamp_ns, arrival_ns + round(self.settings.wait_s * 1e9), payload))
        out += self._release(arrival_ns, force=len(self._waiting) - self.settings.max_waiting)
        return out

    def expire(self, now_ns: int) -> list[tuple[P, float | None]]:
        """The samples whose wait is over by `now_ns` (and those queued behind them that are decided)."""
        return self._release(now_ns, force=0) if self._waiting else []

    def finish(self) -> list[tuple[P, float | None]]:
        """End of input: every waiting sample is decided with the pressures held."""
        return self._release(None, force=len(self._waiting))

    def drop_waiting(self) -> int:
        """Let the waiting samples go undecided (a node stopping); returns how many."""
        n = len(self._waiting)
        self._waiting.clear()
        return n

    def exact_in_order(
        self,
        p_row: NDArray[np.intp],
        p_stamp: NDArray[np.int64],
        p_value: NDArray[np.float64],
        p_arrival: NDArray[np.int64],
        s_row: NDArray[np.intp],
        s_stamp: NDArray[np.int64],
        s_arrival: NDArray[np.int64],
    ) -> NDArray[np.float64] | None:
        """A chunk of pressures and samples (rows: their order of arrival) at once, when each
        sample finds a pressure of its own stamp arrived before it and nothing waits (a bench
        stamping both alike): every sample then leaves on arrival with that pressure, as one by
        one. Returns the pressure per sample and holds the pressures; None (nothing changed)
        when the chunk must go one message at a time."""
        if self._waiting or not p_row.size or not s_row.size:
            return None
        last_decided = self._last_decided_ns
        if np.any(np.diff(p_stamp) <= 0) or np.any(np.diff(s_stamp) <= 0):
            return None
        if self._stamps and p_stamp[0] <= self._stamps[-1]:
            return None
        if last_decided is not None and s_stamp[0] <= last_decided:
            return None
        # the latest pressure held (arrived before the chunk) is a candidate too
        c_row, c_stamp, c_value, c_arrival = p_row, p_stamp, p_value, p_arrival
        if self._stamps and self._last_arrival_ns is not None:
            c_row = np.concatenate(([-1], p_row))
            c_stamp = np.concatenate(([self._stamps[-1]], p_stamp))
            c_value = np.concatenate(([self._values[-1]], p_value))
            c_arrival = np.concatenate(([self._last_arrival_ns], p_arrival))
        i = np.minimum(np.searchsorted(c_stamp, s_stamp), c_stamp.size - 1)
        if not np.all((c_stamp[i] == s_stamp) & (c_row[i] < s_row)):
            return None
        latest = c_arrival[np.searchsorted(c_row, s_row) - 1]  # the latest pressure before each sample
        if np.any(s_arrival - latest > self.settings.wait_s * 1e9):
            return None  # a sample after a silence longer than the wait: no stream for it
        self._stamps += p_stamp.tolist()
        self._values += p_value.tolist()
        self._last_arrival_ns = int(p_arrival[-1])
        self._last_decided_ns = int(s_stamp[-1])
        self._prune()
        if len(self._stamps) > _MAX_HELD_PRESSURES:
            del self._stamps[: len(self._stamps) - _MAX_HELD_PRESSURES]
            del self._values[: len(self._values) - _MAX_HELD_PRESSURES]
        return c_value[i]

    # -- the rule ------------------------------------------------------------------------------
    def pressure_at(self, stamp_ns: int) -> tuple[bool, float | None]:
        """(decided, pressure [Pa] or None) for a sample stamped `stamp_ns` from the held pressures:
        decided once a pressure stamped at or after it is held."""
        s, v = self._stamps, self._values
        i = bisect.bisect_left(s, stamp_ns)
        later = i < len(s)
        if later and s[i] == stamp_ns:
            return True, v[i]
        earlier = i > 0
        if earlier and later and s[i] - s[i - 1] <= self.settings.max_gap_s * 1e9:
            w = (stamp_ns - s[i - 1]) / (s[i] - s[i - 1])
            return True, v[i - 1] + w * (v[i] - v[i - 1])
        tol_ns = self.settings.tolerance_s * 1e9
        near = [j for j in (i - 1, i) if 0 <= j < len(s) and abs(s[j] - stamp_ns) <= tol_ns]
        best = min(near, key=lambda j: (abs(s[j] - stamp_ns), s[j])) if near else None
        return later, None if best is None else v[best]

    def _release(self, now_ns: int | None, force: int) -> list[tuple[P, float | None]]:
        """Let the decided samples at the head of the queue go; the first `force` are decided
        whatever comes later, as are those whose deadline is before `now_ns`."""
        out: list[tuple[P, float | None]] = []
        while self._waiting:
            head = self._waiting[0]
            decided, p = self.pressure_at(head.stamp_ns)
            if not decided and force <= 0 and (now_ns is None or now_ns <= head.deadline_ns):
                break
            self._waiting.popleft()
            force -= 1
            self._last_decided_ns = head.stamp_ns
            if p is None:
                self.counters[UNPAIRED] += 1
            else:
                out.append((head.payload, p))
        self._prune()
        return out

    def _prune(self) -> None:
        """Drop the pressures no later sample needs: keep one at or before the oldest stamp still
        to be decided (samples come in stamp order)."""
        ref = self._waiting[0].stamp_ns if self._waiting else self._last_decided_ns
        if ref is None:
            return
        k = bisect.bisect_right(self._stamps, ref) - 1  # the last pressure at or before ref
        if k > 0:
            del self._stamps[:k], self._values[:k]
