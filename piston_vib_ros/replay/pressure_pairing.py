"""Cylinder pressure paired with crank samples by stamp (no rclpy import here).

Pressure comes on its own topic, so it may reach the node before or after the crank sample it
belongs to. The rule, in the spirit of message_filters' approximate-time policy, with every
decision made on message arrival (so replay, feeding messages in file order, decides the same):

- While no pressure has arrived within `stale_after_s` of a crank sample's arrival, the sample
  goes on at once without pressure (no pressure stream: a motored or torque-only input).
- Otherwise the sample waits in a first-in first-out queue. Its partner is the known pressure
  whose stamp is nearest to the sample's, if within `tolerance_s` (ties: the earlier one). The
  sample is decided once a pressure stamped at or after it has arrived (no nearer one can come
  on a stamp-ordered topic), or once `wait_samples` later crank samples have arrived.
- A decided sample without a partner is dropped and counted (`pressure_unpaired`): it is never
  solved with a stale pressure, nor without one. Samples still waiting when the input ends
  (`finish`) are counted the same way.

Samples leave in arrival order (a later sample never overtakes a waiting one), so their stamps
stay in the order the pipeline checks. Payloads are opaque: the one-sample assembler queues
`Sample`s, the bulk one tuples of array fields.
"""

from __future__ import annotations

from collections import Counter, deque
from dataclasses import dataclass
from typing import Generic, TypeVar

P = TypeVar("P")

UNPAIRED = "pressure_unpaired"
DEFAULT_TOLERANCE_S = 0.0005  # half a sample at 1 kHz: a publisher stamping both from one clock is exact
DEFAULT_WAIT_SAMPLES = 10  # 10 ms at 1 kHz
_MAX_HELD_PRESSURES = 4096  # a bound whatever the stamps do; pruning keeps far fewer


@dataclass(slots=True)
class _Waiting(Generic[P]):
    stamp_ns: int
    needs_pressure: bool
    payload: P


class PressurePairing(Generic[P]):
    """Crank samples in, (payload, pressure [Pa] or None) out, by the rule above."""

    def __init__(self, tolerance_s: float, wait_samples: int, stale_after_s: float, counters: Counter[str]):
        self.tolerance_s = float(tolerance_s)
        self.wait_samples = int(wait_samples)
        self.stale_after_s = float(stale_after_s)
        self.counters = counters
        self._pressures: deque[tuple[int, float]] = deque(maxlen=_MAX_HELD_PRESSURES)  # (stamp [ns], p [Pa])
        self._last_arrival_ns: int | None = None
        self._waiting: deque[_Waiting[P]] = deque()

    def reset(self) -> None:
        """Forget held pressures; waiting samples are counted as unpaired."""
        self.finish()
        self._pressures.clear()
        self._last_arrival_ns = None

    @property
    def waiting(self) -> int:
        return len(self._waiting)

    @property
    def last_arrival_ns(self) -> int | None:
        """Arrival of the latest pressure (None: none yet)."""
        return self._last_arrival_ns

    def streaming(self, arrival_ns: int) -> bool:
        """A pressure arrived within `stale_after_s` before `arrival_ns`."""
        last = self._last_arrival_ns
        return last is not None and arrival_ns - last <= self.stale_after_s * 1e9

    def add_pressure(self, stamp_ns: int, pressure_pa: float, arrival_ns: int) -> list[tuple[P, float | None]]:
        """Hold a (valid) pressure; returns the samples it lets go."""
        self._pressures.append((stamp_ns, pressure_pa))
        self._last_arrival_ns = arrival_ns
        return self._release()

    def add_sample(self, stamp_ns: int, payload: P, arrival_ns: int) -> list[tuple[P, float | None]]:
        """Queue a crank sample; returns the samples that leave now (this one or earlier ones)."""
        if not self._waiting and not self.streaming(arrival_ns):
            return [(payload, None)]
        self._waiting.append(_Waiting(stamp_ns, self.streaming(arrival_ns), payload))
        return self._release()

    def finish(self) -> int:
        """End of input: the samples still waiting are counted unpaired; returns how many."""
        n = sum(1 for w in self._waiting if w.needs_pressure)
        if n:
            self.counters[UNPAIRED] += n
        self._waiting.clear()
        return n

    def _release(self) -> list[tuple[P, float | None]]:
        out: list[tuple[P, float | None]] = []
        tol_ns = self.tolerance_s * 1e9
        while self._waiting:
            head = self._waiting[0]
            if not head.needs_pressure:
                out.append((self._waiting.popleft().payload, None))
                continue
            best: tuple[float, float] | None = None  # (|stamp difference| [ns], p)
            complete = len(self._waiting) > self.wait_samples
            for stamp, p in self._pressures:
                d = abs(stamp - head.stamp_ns)
                if d <= tol_ns and (best is None or d < best[0]):
                    best = (d, p)
                complete = complete or stamp >= head.stamp_ns
            if not complete:
                break
            self._waiting.popleft()
            if best is None:
                self.counters[UNPAIRED] += 1
            else:
                out.append((head.payload, best[1]))
            # later samples are stamped later: pressures too old for this one are too old for them
            while self._pressures and self._pressures[0][0] < head.stamp_ns - tol_ns:
                self._pressures.popleft()
        return out
