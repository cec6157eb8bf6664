"""What a figure can resolve: the sample spacing in crank angle, and gaps in a time series.

One rule for every figure (plots/ and the report): a series sampled coarser than COARSE_DEG deg CA
cannot show a slap (an impact lasts a few deg) or the side-force peak, and its figure says so
(`coarse_note`). A step in time more than GAP_FACTOR times the median step is a gap: drawn as a
break in the line (NaN) and named on the figure (`time_gaps`, `gap_note`).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

COARSE_DEG = 1.0  # sample spacing [deg CA] above which a figure cannot resolve a slap or the side-force peak
GAP_FACTOR = 10.0  # a time step this many times the median step is a gap in the data


def sample_spacing_deg(angle_deg: ArrayLike) -> float:
    """The median step [deg] between samples of a crank angle (wrapped or not; inf for one sample)."""
    a = np.asarray(angle_deg, dtype=float)
    if a.size < 2:
        return math.inf
    d = np.abs(np.diff(a))
    d = d[(d > 0) & (d < 180)]
    return float(np.median(d)) if d.size else math.inf


def coarse_note(deg_per_sample: float) -> str:
    """The figure's note when its samples are too far apart, else ''."""
    if not math.isfinite(deg_per_sample) or deg_per_sample <= COARSE_DEG:
        return ""
    return (f"{deg_per_sample:.3g} deg CA per sample: too coarse to resolve a slap or the side-force peak "
            f"(finer than {COARSE_DEG:g} deg is needed)")  # fmt: skip


def time_gaps(t_s: ArrayLike, factor: float = GAP_FACTOR) -> NDArray[np.bool_]:
    """Per sample: whether the step to it is more than `factor` times the median step (a gap before it)."""
    t = np.asarray(t_s, np.float64)
    if t.size < 3:
        return np.zeros(t.size, bool)
    steps = np.diff(t)
    median = float(np.median(steps))
    return np.concatenate(([False], steps > factor * median)) if median > 0 else np.zeros(t.size, bool)


def gap_note(t_s: ArrayLike, breaks: NDArray[np.bool_]) -> str:
    """'N gap(s) in the data, drawn as gaps (the longest X s)', or '' without one."""
    n = int(np.count_nonzero(breaks))
    if not n:
        return ""
    t = np.asarray(t_s, np.float64)
    idx = np.flatnonzero(breaks)
    longest = float((t[idx] - t[idx - 1]).max())
    return f"{n} gap(s) in the data, drawn as gaps (the longest {longest:.3g} s)"
