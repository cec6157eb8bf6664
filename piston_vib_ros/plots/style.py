"""What every figure shares: readable at 100 % zoom, units on every axis, displacements as swings.

- Size and type: 13 x 9 in at 110 dpi (1430 x 990 px, a laptop screen at 100 %), 11 pt text,
  12 pt titles; grids light; Agg backend (no display needed).
- Lengths get the unit that puts their swing between 1 and 1000 (nm, um, mm, m); no
  matplotlib offset notation ever (a "+3.18e-2" corner label is how a 0.3 um swing on a 3 cm
  offset became unreadable).
- A displacement whose mean dominates its swing is drawn as the swing about its mean, with
  the mean stated on the axes; else as it is. The clearance is drawn (+-c about the liner
  centre) where the model has one and it falls in or near the range shown; otherwise the axes
  say how far off it is.
- Crank-angle axes show TDC and BDC, the firing TDC in red.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from numpy.typing import ArrayLike, NDArray

from piston_vib_core.results.validity import format_length
from piston_vib_ros.resolution import coarse_note, sample_spacing_deg  # noqa: F401  (sample_spacing_deg: re-exported)

FIGSIZE = (13.0, 9.0)
DPI = 110
RC: Any = {  # matplotlib rcParams (its stubs type the keys as literals)
    "font.size": 11,
    "axes.titlesize": 12,
    "axes.labelsize": 11,
    "xtick.labelsize": 10,
    "ytick.labelsize": 10,
    "legend.fontsize": 10,
    "figure.titlesize": 13,
    "axes.formatter.useoffset": False,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "lines.linewidth": 1.2,
}
LATERAL_COLOR, RECIPROCATING_COLOR, FIRING_COLOR = "tab:red", "tab:blue", "tab:red"
_LENGTH_UNITS = ((1.0, "m"), (1e-3, "mm"), (1e-6, "um"), (1e-9, "nm"))


@contextmanager
def style() -> Iterator[None]:
    with plt.rc_context(RC):
        yield


def length_unit(span_m: float) -> tuple[float, str]:
    """(metres per unit, unit name) that shows `span_m` as a number between 0.1 and 100 (m from 1 m up)."""
    span = abs(span_m)
    for size, name in _LENGTH_UNITS:
        if span >= (size if name == "m" else 0.1 * size):
            return size, name
    return _LENGTH_UNITS[-1]


@dataclass
class DisplacementView:
    """How to draw one displacement: values in `unit`, about `offset_m`, with notes and lines."""

    name: str
    offset_m: float
    size_m: float
    unit: str
    note: str
    lines: list[tuple[float, str]] = field(default_factory=list)  # (value in unit, label)

    @property
    def label(self) -> str:
        return f"{self.name} - mean [{self.unit}]" if self.offset_m else f"{self.name} [{self.unit}]"

    def scaled(self, values_m: ArrayLike) -> NDArray[np.float64]:
        return (np.asarray(values_m, dtype=float) - self.offset_m) / self.size_m


def displacement_view(name: str, values_m: ArrayLike, clearance_m: float | None = None) -> DisplacementView:
    """Swing about the mean when the mean dominates, else absolute; the clearance where it fits."""
    v = np.asarray(values_m, dtype=float)
    v = v[np.isfinite(v)]
    mean = float(v.mean()) if v.size else 0.0
    swing = float(np.ptp(v)) if v.size else 0.0
    offset = mean if abs(mean) > swing else 0.0
    extent = float(np.abs(v - offset).max()) if v.size else 0.0
    size, unit = length_unit(extent or swing or abs(mean) or 1e-9)
    note = f"mean {format_length(mean)}, swing {format_length(swing)}"
    view = DisplacementView(name, offset, size, unit, note)
    if clearance_m:
        edges = [(+clearance_m - offset) / size, (-clearance_m - offset) / size]
        reach = max(extent / size, 1e-12)
        if all(abs(e) <= 10.0 * reach for e in edges):  # data on at least a tenth of the axis
            c = format_length(clearance_m)
            view.lines = [(edges[0], f"clearance +{c} (liner)"), (edges[1], f"clearance -{c} (liner)")]
        else:
            ratio = abs(mean) / clearance_m
            view.note += f"; clearance ±{format_length(clearance_m)} off scale" + (
                f" (|mean| = {ratio:.3g}x the clearance)" if ratio > 1 else ""
            )
    return view


def draw_view_extras(ax: Axes, view: DisplacementView | None, title: str) -> None:
    """A panel's title; on a displacement axis (`view` given) with the mean/swing note, and the
    clearance lines."""
    if view is None:
        ax.set_title(title, loc="left", fontsize=11)
        return
    ax.set_title(f"{title}\n{view.note}", loc="left", fontsize=11)
    for value, label in view.lines:
        ax.axhline(value, color="0.25", lw=1.0, ls="--")
        ax.annotate(label, (1.0, value), xycoords=("axes fraction", "data"), xytext=(-4, 3),
                    textcoords="offset points", ha="right", va="bottom", fontsize=9, color="0.25")  # fmt: skip


def dead_centres(cycle_deg: float) -> list[tuple[float, str, bool]]:
    """(angle, label, is firing TDC) on a cycle axis: [-360, 360) about the firing TDC for 720 deg,
    [0, cycle] with a TDC at each end otherwise (a two-stroke, the step excitation)."""
    if cycle_deg == 720:
        return [(-360.0, "TDC", False), (-180.0, "BDC", False), (0.0, "firing TDC", True),
                (180.0, "BDC", False), (360.0, "TDC", False)]  # fmt: skip
    marks = [(a, "TDC" if round(a / 180.0) % 2 == 0 else "BDC", False) for a in np.arange(0.0, cycle_deg + 1.0, 180.0)]
    return [(float(a), t, f) for a, t, f in marks]


def cycle_limits(cycle_deg: float) -> tuple[float, float]:
    return (-360.0, 360.0) if cycle_deg == 720 else (0.0, float(cycle_deg))


def mark_dead_centres(ax: Axes, cycle_deg: float, label: bool) -> None:
    """Vertical lines at TDC and BDC (the firing TDC red); with `label`, their names on a top axis."""
    marks = dead_centres(cycle_deg)
    for angle, _text, firing in marks:
        ax.axvline(angle, color=FIRING_COLOR if firing else "0.55", lw=1.3 if firing else 0.9,
                   ls="-" if firing else ":", zorder=0)  # fmt: skip
    lo, hi = cycle_limits(cycle_deg)
    ax.set_xlim(lo, hi)
    ax.set_xticks(np.arange(lo, hi + 1, 90.0))
    if label:
        top = ax.secondary_xaxis("top")
        top.set_xticks([a for a, _, _ in marks], labels=[t for _, t, _ in marks], fontsize=9)
        for tick, (_a, _t, firing) in zip(top.get_xticklabels(), marks, strict=True):
            tick.set_color(FIRING_COLOR if firing else "0.3")


def note_resolution(fig: Any, spacing_deg: float, gaps: str = "") -> None:
    """Append the coarse-sampling note (resolution.coarse_note) and the gaps' note to the figure's title."""
    notes = [n for n in (coarse_note(spacing_deg), gaps) if n]
    if notes:
        fig.suptitle("\n".join([fig.get_suptitle(), *notes]))
