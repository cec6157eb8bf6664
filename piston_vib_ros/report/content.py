"""What a report shows, without plotly: figures as traces in engineering units, tables, warnings, notes.

`runs.py` fills a `Report` from a solve folder, a sweep folder or a recording; `page.py` turns it into one
self-contained HTML file. Keeping the two apart lets the loaders be tested without a plotting library.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

F64 = NDArray[np.float64]
CYCLE_DEG = 720.0


@dataclass
class Trace:
    name: str
    x: F64
    y: F64
    mode: str = "lines"  # lines | markers | bars (bars: at `categories`, x unused)
    categories: list[str] | None = None  # the bars' labels
    error: F64 | None = None  # half-width of an error bar per point (bars)


@dataclass
class Figure:
    title: str
    x_label: str
    y_label: str
    traces: list[Trace]
    events_x: list[float] = field(default_factory=list)  # vertical marks (slap events) on the x axis
    note: str = ""  # shown under the figure (decimation, coarse sampling, gaps)


@dataclass
class Table:
    title: str
    header: list[str]
    rows: list[list[str]]
    highlight: list[bool] = field(default_factory=list)  # per row: differs from the preset
    note: str = ""


@dataclass
class Report:
    title: str
    source: str
    kind: str  # solve | sweep | recording
    figures: list[Figure] = field(default_factory=list)
    tables: list[Table] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def cycle_axis(theta_rad: F64) -> tuple[F64, NDArray[np.bool_]]:
    """Crank angle within the 720 deg cycle [deg CA] of unwrapped `theta_rad`, and where it wraps (a gap)."""
    deg = np.mod(np.degrees(np.asarray(theta_rad, np.float64)), CYCLE_DEG)
    wraps = np.concatenate(([False], np.diff(deg) < 0))
    return deg, wraps


def with_gaps(x: F64, y: F64, breaks: NDArray[np.bool_]) -> tuple[F64, F64]:
    """x, y with NaN inserted before each break, so that a line is not drawn across it."""
    idx = np.flatnonzero(breaks)
    if idx.size == 0:
        return x, y
    return np.insert(x.astype(float), idx, np.nan), np.insert(y.astype(float), idx, np.nan)


def fmt(value: object) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)
