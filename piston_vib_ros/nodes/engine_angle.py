"""An engine node's crank angle over the 720 deg cycle, from an input that may be wrapped to one revolution.

Each cylinder of an engine runs on its cycle angle psi_c = theta - phi_c (engine/engine_stream.py), so
the node must know which of the two revolutions of the cycle a sample is in; a JointState angle
wrapped to [0, 2 pi) does not say. As the piston/cycle binner does (replay/cycles.py), the angle is
unwrapped across samples from the first sample's value, and `cycle_offset_deg` (0 or 360 for a
wrapped input) says where the first cylinder's firing TDC is:

    theta_engine = unwrapped angle + cycle_offset_deg.

Each step between samples is taken as the nearest one (math.remainder: within +-180 deg), so a
repeated or slightly late sample moves the angle back a little and the next moves it on: only a gap
in the stamps longer than `max_gap_s` (the pipeline restarts its run there) starts the unwrapping
afresh from the raw angle. A non-finite angle is passed through (the cylinders drop its sample) and
leaves the state as it was.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

F64 = NDArray[np.float64]
TWO_PI = 2.0 * math.pi


class EngineAngle:
    """theta_engine of each sample (module docstring); one instance per node, fed every sample in order."""

    def __init__(self, offset_deg: float, max_gap_s: float):
        self.offset_rad = math.radians(offset_deg)
        self.max_gap_ns = int(max_gap_s * 1e9)
        self.reset()

    def reset(self) -> None:
        self._raw: float | None = None
        self._unwrapped = 0.0
        self._last_ns = 0

    def one(self, stamp_ns: int, theta_rad: float) -> float:
        if not math.isfinite(theta_rad):
            return theta_rad
        if self._raw is None or abs(stamp_ns - self._last_ns) > self.max_gap_ns:
            self._unwrapped = theta_rad
        else:
            self._unwrapped += math.remainder(theta_rad - self._raw, TWO_PI)
        self._raw, self._last_ns = theta_rad, stamp_ns
        return self._unwrapped + self.offset_rad

    def many(self, stamp_ns: NDArray[np.int64], theta_rad: F64) -> F64:
        """`one` of each sample in order, vectorised."""
        theta = np.asarray(theta_rad, dtype=np.float64)
        out = np.full(theta.shape, np.nan)
        good = np.flatnonzero(np.isfinite(theta))
        if not good.size:
            return theta.copy()
        th, ns = theta[good], np.asarray(stamp_ns, np.int64)[good]
        prev_raw = th[0] if self._raw is None else self._raw
        prev_ns = ns[0] if self._raw is None else self._last_ns
        d = np.diff(th, prepend=prev_raw)
        step = d - TWO_PI * np.round(d / TWO_PI)  # math.remainder's nearest step, ties aside
        fresh = np.abs(np.diff(ns, prepend=prev_ns)) > self.max_gap_ns
        if self._raw is None:
            fresh[0] = True
        cum = np.cumsum(np.where(fresh, 0.0, step))
        seg = np.cumsum(fresh)  # 0 before the first restart: continues the state
        starts = np.flatnonzero(fresh)
        base = np.concatenate(([self._unwrapped], th[starts] - cum[starts]))
        unwrapped = base[seg] + cum
        self._raw, self._last_ns, self._unwrapped = float(th[-1]), int(ns[-1]), float(unwrapped[-1])
        out[good] = unwrapped + self.offset_rad
        out[np.flatnonzero(~np.isfinite(theta))] = theta[~np.isfinite(theta)]
        return out
