"""The binned engine cycles of a run (`piston-vib plot`'s `<name>_cycles.png`).

The cycles come binned over crank angle, one table per cycle (piston/cycle as the node
publishes it, or binned by `plot` the same way: replay/cycles.py): rows per bin centre, columns
named by `fields` (crank_deg, t_s, Fx_N, Fy_N, x_m, y_m, ...). The cycle angle runs from 0 to
the cycle (720 deg for a four-stroke), 0 being the cycle angle of input angle 0 plus
cycle_offset_deg: the firing TDC for the bench simulator's angle. Drawn as the other figures
are (style.py): Fx, x on top, Fy, y below; one line per cycle coloured by cycle number (colour
bar), the mean cycle in black; TDC and BDC marked, the firing TDC (cycle angle 0) in red;
displacements as swings about the mean when the mean dwarfs them, the clearance where it fits.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

from piston_vib_ros.plots import style

MAX_CYCLES = 60  # cycles drawn (evenly picked); the mean uses all


def _marks(cycle_deg: float) -> list[tuple[float, str, bool]]:
    """(angle, label, firing) on a 0..cycle axis: firing TDC at 0 (and at the cycle's end)."""
    if cycle_deg == 720:
        return [(0.0, "firing TDC", True), (180.0, "BDC", False), (360.0, "TDC", False),
                (540.0, "BDC", False), (720.0, "firing TDC", True)]  # fmt: skip
    return [(0.0, "TDC", False), (cycle_deg / 2, "BDC", False), (cycle_deg, "TDC", False)]


def cycles_figure(
    name: str, fields: tuple[str, ...], cycles: list[NDArray], source: str, clearance_m: float | None = None
) -> Figure:
    """Every cycle against its crank angle and the mean cycle (see the module docstring)."""
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection
    from matplotlib.colors import Normalize

    stack = np.stack(cycles)  # cycles x bins x fields
    angle = stack[0, :, fields.index("crank_deg")]
    span = float(angle[-1] + angle[0])  # bin centres: first = res / 2, last = cycle - res / 2
    keep = np.linspace(0, len(cycles) - 1, min(len(cycles), MAX_CYCLES)).astype(int)
    numbers = np.arange(1, len(cycles) + 1, dtype=float)
    norm = Normalize(vmin=1.0, vmax=float(max(len(cycles), 2)))
    x_view = style.displacement_view("x", stack[:, :, fields.index("x_m")], clearance_m)
    y_view = style.displacement_view("y", stack[:, :, fields.index("y_m")])
    panels = (
        ("Fx: lateral force on the piston", "Fx_N", "Fx [N]", None),
        ("x: lateral (secondary) motion", "x_m", x_view.label, x_view),
        ("Fy: force along the bore", "Fy_N", "Fy [N]", None),
        ("y: reciprocating motion", "y_m", y_view.label, y_view),
    )
    with style.style():
        fig, axes = plt.subplots(2, 2, figsize=style.FIGSIZE, sharex=True, layout="constrained")
        lines = None
        for ax, (title, column, label, view) in zip(axes.ravel(), panels, strict=True):
            values = stack[:, :, fields.index(column)]
            shown = view.scaled(values) if view is not None else values
            lines = LineCollection(
                [np.column_stack((angle, shown[c])) for c in keep],
                cmap="viridis",
                norm=norm,
                linewidths=0.9,
                alpha=0.75,
            )
            lines.set_array(numbers[keep])
            ax.add_collection(lines)
            ax.plot(angle, shown.mean(axis=0), color="black", lw=1.5)
            ax.autoscale_view()
            for where, _text, firing in _marks(span):
                ax.axvline(where, color=style.FIRING_COLOR if firing else "0.55", lw=1.3 if firing else 0.9,
                           ls="-" if firing else ":", zorder=0)  # fmt: skip
            ax.set_xlim(0.0, span)
            ax.set_xticks(np.arange(0.0, span + 1.0, 90.0 if span > 360 else 45.0))
            if ax in axes[0]:
                top = ax.secondary_xaxis("top")
                marks = _marks(span)
                top.set_xticks([m[0] for m in marks], labels=[m[1] for m in marks], fontsize=9)
                for tick, mark in zip(top.get_xticklabels(), marks, strict=True):
                    tick.set_color(style.FIRING_COLOR if mark[2] else "0.3")
            ax.set_ylabel(label)
            style.draw_view_extras(ax, view, title)
        for ax in axes[1]:
            ax.set_xlabel(
                "crank angle in the cycle [deg]" + (" (0: the firing TDC at cycle_offset_deg 0)" if span == 720 else "")
            )
        assert lines is not None
        fig.colorbar(lines, ax=axes, shrink=0.9, pad=0.01).set_label("cycle number")
        fig.suptitle(f"{name}: {len(cycles)} cycles of {span:g} deg ({len(keep)} drawn), mean in black; {source}")
        style.note_resolution(fig, style.sample_spacing_deg(angle))
    return fig


def plot_cycles_table(
    name: str, fields: tuple[str, ...], cycles: list[NDArray], source: str, path: Path, clearance_m: float | None
) -> None:
    """Write `cycles_figure` to `path` (PNG)."""
    import matplotlib.pyplot as plt

    with style.style():
        fig = cycles_figure(name, fields, cycles, source, clearance_m)
        fig.savefig(path, dpi=style.DPI, format="png")
        plt.close(fig)
