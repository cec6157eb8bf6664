"""The crank-angle domain: per-sample outputs resampled per engine cycle (`piston/cycle`).

Combustion analysis looks at one cycle (720 deg for a 4-stroke, 360 deg for a 2-stroke)
against crank angle, cycle after cycle. `CycleBinner` takes accepted samples (stamp, crank
angle, outputs) in order and, each time a cycle is complete, returns it as a table: one row per
crank-angle bin, columns CYCLE_FIELDS (crank_deg at the bin centre, t_s the time the crank was
there, then every output) plus any extra outputs of the model.

Crank angle within the cycle. A JointState angle wrapped to [0, 2 pi) does not say which of
the two revolutions of a 4-stroke cycle it is in. The binner unwraps the input angle across
samples, starting from the first sample's value, and takes
    crank_deg = (unwrapped angle in deg + cycle_offset_deg) mod cycle_deg.
An input that is already unwrapped (or counts 0..720 deg like an indicating system's angle)
therefore keeps its phase; for an input wrapped to one revolution, cycle_offset_deg (0 or
360) says where the firing TDC is, as a bench's cycle reference (cam or firing signal) would.
0 deg is the start of the cycle as the input counts it (normally the firing TDC).

Bins: cycle_deg / cycle_resolution_deg of them; each value is the linear interpolation, at
the bin centre, between the samples around it (not a bin average: at 1 kHz and 3000 rpm a
sample is 18 deg apart and most 0.5 deg bins would hold none). A cycle is published only
when it was observed whole: a sample at or before its start and one at or after its end,
with no restart in between. A gap longer than max_gap_s, an angle that does not increase
(engine stopped, turning back, or a jump of half a turn or more between samples: the
unwrapping would be a guess) or `reset()` (the solver restarted) drops the cycle being
collected; collection resumes at the next cycle start. An angle beyond what an engine gives
(piston_vib_core.core_types.INPUT_LIMITS, e.g. a glitch of 1e20 deg) is skipped as one bad
sample (`skipped`): nothing here grows with an input's value.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from piston_vib_core.core_types import in_limits, limit_problem
from piston_vib_ros import topics

F64 = NDArray[np.float64]
MAX_BINS = 100_000
OUTPUT_NAMES = topics.CYCLE_FIELDS[2:]  # Fx_N ... vy_m_per_s: the per-sample outputs, in this order


@dataclass(frozen=True)
class CycleSettings:
    cycle_deg: float = 720.0
    resolution_deg: float = 0.5  # 0: no cycle output
    offset_deg: float = 0.0

    @property
    def enabled(self) -> bool:
        return self.resolution_deg > 0

    @property
    def bins(self) -> int:
        return round(self.cycle_deg / self.resolution_deg)

    def problem(self) -> str | None:
        """Why these settings are invalid (None if they are valid)."""
        if not (math.isfinite(self.cycle_deg) and self.cycle_deg > 0):
            return f"cycle_deg={self.cycle_deg!r}: must be a number > 0 (720 for a 4-stroke, 360 for a 2-stroke)"
        if not (math.isfinite(self.offset_deg)):
            return f"cycle_offset_deg={self.offset_deg!r}: must be a finite number"
        if not (math.isfinite(self.resolution_deg) and self.resolution_deg >= 0):
            return f"cycle_resolution_deg={self.resolution_deg!r}: must be >= 0 (0 turns the cycle output off)"
        if self.enabled:
            n = self.cycle_deg / self.resolution_deg
            if abs(n - round(n)) > 1e-9 * n or not 1 <= round(n) <= MAX_BINS:
                return (
                    f"cycle_resolution_deg={self.resolution_deg!r}: must divide cycle_deg={self.cycle_deg!r} "
                    f"into 1..{MAX_BINS} bins"
                )
        return None


@dataclass
class Cycle:
    """One complete cycle: `index` counts cycles of the unwrapped angle; rows per bin."""

    index: int
    fields: tuple[str, ...]
    table: F64  # (bins, len(fields))
    end_stamp_ns: int  # the sample that completed it
    end_sample: int = 0  # its index among the samples of the add() call that completed it


class CycleBinner:
    """Collects accepted samples and returns each completed cycle (see the module docstring).

    The samples of the cycle being collected are kept as arrays; single samples (the node's
    one-message path) go to plain lists first and become arrays only when a cycle ends, so a
    sample costs a few list appends there and whole chunks cost numpy operations in replay.
    """

    def __init__(self, settings: CycleSettings, max_gap_s: float = 0.5):
        problem = settings.problem()
        if problem:
            raise ValueError(problem)
        self.settings = settings
        self.max_gap_ns = int(max_gap_s * 1e9)
        n = settings.bins if settings.enabled else 0
        self._centres = (np.arange(n) + 0.5) * (settings.cycle_deg / n) if n else np.empty(0)
        self.dropped = 0  # cycles dropped unfinished by a gap, restart or non-increasing angle
        self.skipped = 0  # samples skipped: an angle no engine gives
        self._extra_names: tuple[str, ...] = ()
        self._width = 0
        self.reset()

    def reset(self) -> None:
        """Forget the cycle being collected (the solver restarted: its state is not the same run)."""
        self._raw: float | None = None  # last raw angle [rad]
        self._unwrapped = 0.0  # last unwrapped angle [rad]
        self._last_ns = 0
        self._clear()

    def _clear(self) -> None:
        self._phi = np.empty(0)  # cycle angle [deg], increasing, of the buffered samples
        self._ns = np.empty(0, np.int64)
        self._vals = np.empty((0, self._width))
        self._pos = np.empty(0, np.int64)  # index of each buffered sample within its add() call
        self._p_phi: list[float] = []  # single samples not yet in the arrays
        self._p_ns: list[int] = []
        self._p_vals: list[list[float]] = []
        self._end = math.inf  # angle at which the buffered cycle is complete

    def _restart(self) -> None:
        if self._phi.size + len(self._p_phi) > 1:
            self.dropped += 1
        self._clear()

    # -- input ----------------------------------------------------------------------------------
    def add_one(
        self,
        stamp_ns: int,
        theta_rad: float,
        values: tuple[float, ...] | list[float],
        extra_names: tuple[str, ...] = (),
    ) -> Cycle | None:
        """One sample (outputs in OUTPUT_NAMES order, then the extra outputs `extra_names` in that
        order): the cycle it completes, if any."""
        if not self.settings.enabled:
            return None
        if limit_problem("theta_rad", theta_rad):
            self.skipped += 1
            return None
        if self._extra_names != extra_names or len(values) != self._width:
            self._restart()
            self._extra_names, self._width = extra_names, len(values)
            self._vals = np.empty((0, self._width))
        if self._raw is None:
            fresh = True
        else:
            step = math.remainder(theta_rad - self._raw, 2 * math.pi)  # in [-pi, pi]
            fresh = step <= 0 or abs(step) >= math.pi or stamp_ns - self._last_ns > self.max_gap_ns
        if fresh:
            self._restart()
            self._unwrapped = theta_rad
        else:
            self._unwrapped += step
        self._raw, self._last_ns = theta_rad, stamp_ns
        phi = math.degrees(self._unwrapped) + self.settings.offset_deg
        if not self._phi.size and not self._p_phi:
            self._end = self._cycle_end(phi)
        self._p_phi.append(phi)
        self._p_ns.append(stamp_ns)
        self._p_vals.append(list(values))
        if phi < self._end and len(self._p_phi) < 4096:
            return None
        self._flush(0)
        done = self._completions()
        return done[-1] if done else None

    def _flush(self, pos: int) -> None:
        if self._p_phi:
            self._phi = np.concatenate((self._phi, self._p_phi))
            self._ns = np.concatenate((self._ns, np.asarray(self._p_ns, np.int64)))
            self._vals = np.concatenate((self._vals, np.asarray(self._p_vals, np.float64).reshape(-1, self._width)))
            self._pos = np.concatenate((self._pos, np.full(len(self._p_phi), pos, np.int64)))
            self._p_phi, self._p_ns, self._p_vals = [], [], []

    def add(
        self, stamp_ns: NDArray[np.int64], theta_rad: F64, outputs: list[F64], extra: dict[str, F64] | None = None
    ) -> list[Cycle]:
        """Samples in order (outputs in OUTPUT_NAMES order, extra outputs by name): the cycles completed."""
        n = int(np.asarray(stamp_ns).size)
        if not self.settings.enabled or n == 0:
            return []
        extra = extra or {}
        good = in_limits("theta_rad", theta_rad)
        if not good.all():
            self.skipped += int((~good).sum())
            stamp_ns, theta_rad = np.asarray(stamp_ns)[good], np.asarray(theta_rad)[good]
            outputs = [np.asarray(o)[good] for o in outputs]
            extra = {k: np.asarray(v)[good] for k, v in extra.items()}
            n = int(stamp_ns.size)
            if n == 0:
                return []
        names = tuple(sorted(extra))
        width = len(outputs) + len(names)
        if names != self._extra_names or width != self._width:
            self._restart()
            self._extra_names, self._width = names, width
            self._vals = np.empty((0, width))
        self._flush(0)
        ns = np.asarray(stamp_ns, np.int64)
        theta = np.asarray(theta_rad, np.float64)
        d = np.diff(theta, prepend=theta[0] if self._raw is None else self._raw)
        step = d - 2 * math.pi * np.round(d / (2 * math.pi))
        gap = np.diff(ns, prepend=ns[0] if self._raw is None else self._last_ns) > self.max_gap_ns
        fresh = (step <= 0) | (np.abs(step) >= math.pi) | gap
        if self._raw is None:
            fresh[0] = True
        incr = np.where(fresh, 0.0, step)
        cum = np.cumsum(incr)
        seg = np.cumsum(fresh)  # 0 before the first restart: continues the state
        starts = np.flatnonzero(fresh)
        base = np.concatenate(([self._unwrapped], theta[starts] - cum[starts]))
        unwrapped = base[seg] + cum
        phi = np.degrees(unwrapped) + self.settings.offset_deg
        values = np.column_stack([*outputs, *(extra[k] for k in names)]).reshape(n, width)
        done: list[Cycle] = []
        bounds = [0, *starts.tolist(), n]
        for lo, hi in itertools.pairwise(bounds):
            if hi <= lo:
                continue
            if fresh[lo]:
                self._restart()
            self._phi = np.concatenate((self._phi, phi[lo:hi]))
            self._ns = np.concatenate((self._ns, ns[lo:hi]))
            self._vals = np.concatenate((self._vals, values[lo:hi]))
            self._pos = np.concatenate((self._pos, np.arange(lo, hi, dtype=np.int64)))
            done += self._completions()
        self._raw, self._last_ns, self._unwrapped = float(theta[-1]), int(ns[-1]), float(unwrapped[-1])
        return done

    # -- output ---------------------------------------------------------------------------------
    def _cycle_end(self, first: float) -> float:
        cd = self.settings.cycle_deg
        start = math.floor(first / cd) * cd
        if first > start:  # began inside a cycle: that one was not seen whole
            start += cd
        return start + cd

    def _completions(self) -> list[Cycle]:
        """Every cycle the buffer now covers whole; the buffer keeps what the next one needs."""
        out = []
        cd = self.settings.cycle_deg
        while self._phi.size:
            end = self._cycle_end(float(self._phi[0]))
            start = end - cd
            i = int(np.searchsorted(self._phi, end, "left"))  # first sample at or past the end
            if i == self._phi.size:
                k = int(np.searchsorted(self._phi, start, "right")) - 1  # keep from the last one at/before start
                if k > 0:
                    self._drop(k)
                self._end = end
                break
            out.append(self._cycle(start, i))
            self._drop(int(np.searchsorted(self._phi, end, "right")) - 1)
        else:
            self._end = math.inf
        return out

    def _drop(self, k: int) -> None:
        self._phi, self._ns, self._vals, self._pos = self._phi[k:], self._ns[k:], self._vals[k:], self._pos[k:]

    def _cycle(self, start: float, last: int) -> Cycle:
        phi = self._phi[: last + 1]
        ns0 = int(self._ns[0])
        rel_ns = (self._ns[: last + 1] - ns0).astype(np.float64)
        vals = self._vals[: last + 1]
        at = start + self._centres
        table = np.empty((at.size, 2 + vals.shape[1]))
        table[:, 0] = self._centres
        table[:, 1] = (ns0 + np.interp(at, phi, rel_ns)) * 1e-9
        for k in range(vals.shape[1]):
            table[:, 2 + k] = np.interp(at, phi, vals[:, k])
        fields = (*topics.CYCLE_FIELDS, *self._extra_names)
        index = round(start / self.settings.cycle_deg)
        return Cycle(index, fields, table, int(self._ns[last]), int(self._pos[last]))
