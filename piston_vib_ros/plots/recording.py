"""A recorded or replayed run (`piston-vib plot`): against time, and over the engine cycle.

`plot_time`: Fx, Fy, x, y against the time from the start of the run [s] (the start itself, in
UTC, in the title); long runs are thinned to min/max envelopes per pixel column, so peaks stay.

`plot_cycles`: the same four against crank angle over the engine cycle (`cycle_deg`): 720 deg
for a four-stroke, drawn from -360 to 360 deg about the firing TDC so that combustion sits in
the middle (the gas-exchange TDC at the edges); 360 deg (0 to 360) for a two-stroke or the
source's step excitation, which repeats every revolution. TDC and BDC are marked, the firing
TDC in red. Each cycle is one line through its samples (no binning: at 18 deg between samples
the line still runs edge to edge, continued into the neighbouring cycles' samples, and the
samples are dotted), coloured by cycle number (colour bar); the mean cycle, over every
complete cycle, in black. Which revolution fires is found from the cylinder pressure (the
revolution whose TDC sees the higher pressure); without pressure, theta = 0 is taken as the
firing TDC (as the bench simulator publishes) and the figure says so.

Both say under their title when the samples are too coarse to resolve a slap or the side-force
peak (resolution.coarse_note); the time plot draws a gap in the data as a break and names it.
"""

from __future__ import annotations

import datetime
import itertools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

from piston_vib_ros.plots import style
from piston_vib_ros.report.content import with_gaps
from piston_vib_ros.resolution import gap_note, time_gaps

MAX_POINTS = 4000  # per line on the time plots: 2 points (min, max) per pixel column and more
MAX_CYCLES = 60  # cycles drawn on the crank-angle plot (evenly picked); the mean uses all
_DOTS_ABOVE_DEG = 5.0  # sample spacing from which the samples are dotted
_FIRING_WINDOW_DEG = 30.0


@dataclass
class RecordedRun:
    """The dynamics outputs of a run and the crank angle (and pressure) of each output sample."""

    name: str
    stamp_ns: NDArray[np.int64]
    fx_n: NDArray[np.float64]
    fy_n: NDArray[np.float64]
    x_m: NDArray[np.float64]
    y_m: NDArray[np.float64]
    theta_rad: NDArray[np.float64] | None = None  # matched by stamp; wrapped or unwrapped
    pressure_pa: NDArray[np.float64] | None = None  # NaN where there was none

    @property
    def t_s(self) -> NDArray[np.float64]:
        return (self.stamp_ns - self.stamp_ns[0]).astype(float) * 1e-9

    def start_text(self) -> str:
        start = datetime.datetime.fromtimestamp(int(self.stamp_ns[0]) / 1e9, tz=datetime.UTC)
        return start.strftime("%Y-%m-%d %H:%M:%S.%f")[:-3] + " UTC"


def _series(
    run: RecordedRun, clearance_m: float | None
) -> list[tuple[str, NDArray, str, str, style.DisplacementView | None]]:
    """(title, values, y label, colour, displacement view) of the four panels."""
    x_view = style.displacement_view("x", run.x_m, clearance_m)
    y_view = style.displacement_view("y", run.y_m)
    return [
        ("Fx: lateral force on the piston", run.fx_n, "Fx [N]", style.LATERAL_COLOR, None),
        ("x: lateral (secondary) motion", run.x_m, x_view.label, style.LATERAL_COLOR, x_view),
        ("Fy: force along the bore", run.fy_n, "Fy [N]", style.RECIPROCATING_COLOR, None),
        ("y: reciprocating motion", run.y_m, y_view.label, style.RECIPROCATING_COLOR, y_view),
    ]


def envelope(t: NDArray, y: NDArray, max_points: int = MAX_POINTS) -> tuple[NDArray, NDArray]:
    """At most `max_points` points: the min and the max of each bucket, in time order."""
    if t.size <= max_points:
        return t, y
    buckets = max_points // 2
    edges = np.linspace(0, t.size, buckets + 1).astype(int)
    lo_idx = np.array([a + np.argmin(y[a:b]) for a, b in itertools.pairwise(edges) if b > a])
    hi_idx = np.array([a + np.argmax(y[a:b]) for a, b in itertools.pairwise(edges) if b > a])
    idx = np.sort(np.concatenate((lo_idx, hi_idx)))
    return t[idx], y[idx]


def plot_time(run: RecordedRun, path: Path, clearance_m: float | None = None) -> None:
    """Write `time_figure` to `path` (PNG)."""
    import matplotlib.pyplot as plt

    with style.style():
        fig = time_figure(run, clearance_m)
        fig.savefig(path, dpi=style.DPI, format="png")
        plt.close(fig)


def time_figure(run: RecordedRun, clearance_m: float | None = None) -> Figure:
    """Fx, Fy, x, y against the time from the start of the run."""
    import matplotlib.pyplot as plt

    t = run.t_s
    gaps = time_gaps(t)
    with style.style():
        fig, axes = plt.subplots(2, 2, figsize=style.FIGSIZE, sharex=True, constrained_layout=True)
        for ax, (title, values, label, color, view) in zip(axes.ravel(), _series(run, clearance_m), strict=True):
            shown = view.scaled(values) if view is not None else values
            tt, yy = _broken(*envelope(t, shown), t, gaps)
            ax.plot(tt, yy, color=color, lw=0.9)
            ax.set_ylabel(label)
            style.draw_view_extras(ax, view, title)
        for ax in axes[1]:
            ax.set_xlabel("time from the start of the run [s]")
        fig.suptitle(f"{run.name}: {run.stamp_ns.size} samples over {t[-1]:.3f} s, run started {run.start_text()}")
        spacing = style.sample_spacing_deg(np.degrees(run.theta_rad)) if run.theta_rad is not None else float("nan")
        style.note_resolution(fig, spacing, gap_note(t, gaps))
    return fig


def _broken(tt: NDArray, yy: NDArray, t: NDArray, gaps: NDArray[np.bool_]) -> tuple[NDArray, NDArray]:
    """The (enveloped) line with a NaN break across each gap of the full series."""
    idx = np.flatnonzero(gaps)
    if idx.size == 0:
        return tt, yy
    at = np.searchsorted(tt, t[idx])  # the first shown sample after each gap (tt is a subset of t)
    at = at[(at > 0) & (at < tt.size)]
    breaks = np.zeros(tt.size, bool)
    breaks[at] = True
    return with_gaps(np.asarray(tt, float), np.asarray(yy, float), breaks)


def firing_offset_rad(theta_unwrapped: NDArray, pressure_pa: NDArray | None) -> tuple[float, str]:
    """(theta of a firing TDC modulo 4 pi, how it was found)."""
    if pressure_pa is not None and np.isfinite(pressure_pa).any():
        best, best_p = 0.0, -math.inf
        for offset in (0.0, 2 * math.pi):
            psi = np.degrees(theta_unwrapped - offset)
            near = np.abs((psi + 360.0) % 720.0 - 360.0) < _FIRING_WINDOW_DEG
            p = pressure_pa[near & np.isfinite(pressure_pa)]
            mean = float(p.mean()) if p.size else -math.inf
            if mean > best_p:
                best, best_p = offset, mean
        return best, "firing TDC from the cylinder pressure"
    return 0.0, "firing TDC taken at theta = 0 (no cylinder pressure in the file)"


def cycle_angles(
    theta_rad: NDArray, cycle_deg: float, pressure_pa: NDArray | None = None
) -> tuple[NDArray[np.int64], NDArray[np.float64], str]:
    """(cycle number from 1, angle in the cycle [deg] on style.cycle_limits, how the phase was found)."""
    theta = np.unwrap(np.asarray(theta_rad, dtype=float))
    if cycle_deg == 720:
        offset, how = firing_offset_rad(theta, pressure_pa)
        shifted = np.degrees(theta - offset) + 360.0  # 0 at the TDC before the firing one
    else:
        how = "TDC at theta = 0"
        shifted = np.degrees(theta)
    index = np.floor(shifted / cycle_deg).astype(np.int64)
    angle = shifted - index * cycle_deg + style.cycle_limits(cycle_deg)[0]
    return index - index[0] + 1, angle, how


def plot_cycles(
    run: RecordedRun, path: Path, cycle_deg: float, clearance_m: float | None = None, cycle_source: str = ""
) -> str:
    """Write `cycle_figure` to `path` (PNG); its one-line description."""
    import matplotlib.pyplot as plt

    with style.style():
        fig, text = cycle_figure(run, cycle_deg, clearance_m, cycle_source)
        fig.savefig(path, dpi=style.DPI, format="png")
        plt.close(fig)
    return text


def cycle_figure(
    run: RecordedRun, cycle_deg: float, clearance_m: float | None = None, cycle_source: str = ""
) -> tuple[Figure, str]:
    """The four against crank angle over the cycle, and a one-line description of the figure."""
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection
    from matplotlib.colors import Normalize

    assert run.theta_rad is not None
    cycle, angle, how = cycle_angles(run.theta_rad, cycle_deg, run.pressure_pa)
    lo, hi = style.cycle_limits(cycle_deg)
    numbers = np.unique(cycle)
    drawn = numbers[np.linspace(0, numbers.size - 1, min(numbers.size, MAX_CYCLES)).astype(int)]
    starts = np.searchsorted(cycle, numbers)  # cycles are contiguous: samples in time order
    stops = np.append(starts[1:], cycle.size)
    bounds = dict(zip(numbers.tolist(), zip(starts.tolist(), stops.tolist(), strict=True), strict=True))
    spacing = style.sample_spacing_deg(angle)
    grid = np.linspace(lo, hi, 721 if cycle_deg == 720 else 361)
    norm = Normalize(vmin=float(numbers[0]), vmax=float(max(numbers[-1], numbers[0] + 1)))
    series = _series(run, clearance_m)
    complete = 0
    with style.style():
        fig, axes = plt.subplots(2, 2, figsize=style.FIGSIZE, sharex=True, layout="constrained")
        for ax, (title, values, label, _color, view) in zip(axes.ravel(), series, strict=True):
            shown = view.scaled(values) if view is not None else np.asarray(values, dtype=float)
            segments, colours, means = [], [], []
            for number in numbers.tolist():
                a, b = bounds[number]
                # continue the line into the neighbouring cycles' samples: edge to edge, no gap
                i0, i1 = max(a - 1, 0), min(b + 1, cycle.size)
                ang = angle[i0:i1].copy()
                if i0 < a:
                    ang[0] -= cycle_deg
                if i1 > b:
                    ang[-1] += cycle_deg
                val = shown[i0:i1]
                if number in drawn:
                    segments.append(np.column_stack((ang, val)))
                    colours.append(number)
                if ang[0] <= lo and ang[-1] >= hi and np.all(np.diff(ang) > 0):
                    means.append(np.interp(grid, ang, val))
            lines = LineCollection(segments, cmap="viridis", norm=norm, linewidths=0.9, alpha=0.75)
            lines.set_array(np.asarray(colours, dtype=float))
            ax.add_collection(lines)
            if spacing > _DOTS_ABOVE_DEG:  # coarse sampling: show where the samples are
                pts = np.concatenate(segments) if segments else np.empty((0, 2))
                ax.plot(pts[:, 0], pts[:, 1], ".", ms=2.5, color="0.35")
            complete = len(means)
            if complete >= 2:
                ax.plot(grid, np.mean(means, axis=0), color="black", lw=1.5, label=f"mean of {complete} cycles")
            ax.autoscale_view()
            style.mark_dead_centres(ax, cycle_deg, label=ax in axes[0])
            ax.set_ylabel(label)
            style.draw_view_extras(ax, view, title)
        for ax in axes[1]:
            ax.set_xlabel("crank angle from the firing TDC [deg]" if cycle_deg == 720 else "crank angle from TDC [deg]")
        bar = fig.colorbar(lines, ax=axes, shrink=0.9, pad=0.01)
        bar.set_label("cycle number")
        sampled = f"{spacing:.3g} deg between samples" if math.isfinite(spacing) else "one sample"
        fig.suptitle(f"{run.name}: {numbers.size} cycles of {cycle_deg:g} deg ({drawn.size} drawn), {sampled}")
        style.note_resolution(fig, spacing)
        handles = [plt.Line2D([], [], color="black", lw=1.5)]
        texts = [f"mean of {complete} complete cycles" if complete >= 2 else "fewer than 2 complete cycles: no mean"]
        if spacing > _DOTS_ABOVE_DEG:
            handles.append(plt.Line2D([], [], ls="", marker=".", color="0.35"))
            texts.append("samples")
        handles.append(plt.Line2D([], [], ls=""))
        texts.append(f"cycle: {cycle_source}; {how}" if cycle_source else f"cycle: {how}")
        fig.legend(handles, texts, loc="outside lower center", ncols=len(texts), frameon=False)
    return fig, f"{numbers.size} cycles of {cycle_deg:g} deg, {complete} complete; {how}"
