"""The engine figure: what the block of a multi-cylinder engine feels over its 720 deg cycle, and who slaps.

For `piston-vib solve` of an engine (engine.csv: one cycle) and `piston-vib plot` of an engine's
recording (engine/forces: every cycle recorded). Five panels against the engine's crank angle from
the first cylinder's firing TDC (0 to 720 deg, every cylinder's firing TDC marked and named):
the shaking forces F_shake x, y, z [N] and moments M_shake x, y, z [N m] (engine frame: x along the
crank axis, z along the cylinder axis of an inline engine, the bisector of the banks otherwise), the
reaction torque on the block [N m] and the sum of the side forces [N]; each recorded cycle a thin line,
the last one bold. The sixth panel: the slap energy per cylinder as bars, the mean transverse kinetic
energy per cycle (the secondary model's), the hardest cylinder in red; a model without a slap metric
says so in the panel.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from numpy.typing import NDArray

from piston_vib_ros.plots import style

F64 = NDArray[np.float64]
_AXIS_COLORS = {"x": "tab:green", "y": "tab:orange", "z": "tab:blue"}


def _cycles(theta_rad: F64) -> list[slice]:
    """Runs of samples within one 720 deg cycle (the angle over [0, 4 pi) falls back at each new cycle)."""
    if theta_rad.size == 0:
        return []
    starts = [0, *(np.flatnonzero(np.diff(theta_rad) < 0) + 1).tolist(), theta_rad.size]
    return [slice(a, b) for a, b in itertools.pairwise(starts) if b > a]


ROUNDING = 1e-6  # a load whose peak is below this [N, N m] is zero to rounding: drawn as 0, the title says so


def _lines(ax: Axes, angle_deg: F64, values: F64, runs: list[slice], color: str, label: str) -> bool:
    """Each cycle a line (the last bold); True if the values are zero to rounding (drawn as 0)."""
    values = np.asarray(values, dtype=float)
    zero = bool(np.nanmax(np.abs(values), initial=0.0) < ROUNDING)
    if zero:
        values = np.zeros_like(values)
    for k, run in enumerate(runs):
        last = k == len(runs) - 1
        ax.plot(angle_deg[run], values[run], color=color, lw=1.6 if last else 0.6, alpha=1.0 if last else 0.35,
                label=label if last else None)  # fmt: skip
    return zero


def _mark_firings(ax: Axes, firing_deg: Sequence[float], label: bool) -> None:
    for phase in firing_deg:
        ax.axvline(phase, color=style.FIRING_COLOR, lw=0.9, ls=":", zorder=0)
    ax.set_xlim(0.0, 720.0)
    ax.set_xticks(np.arange(0.0, 721.0, 90.0))
    if label:
        top = ax.secondary_xaxis("top")
        order = np.argsort(firing_deg)
        top.set_xticks([firing_deg[i] for i in order], labels=[f"{i + 1} fires" for i in order], fontsize=8)


def engine_figure(
    name: str,
    rows: Mapping[str, F64],
    firing_deg: Sequence[float],
    slap_j: Sequence[float] | None,
    model: str,
) -> Figure:
    """The figure (module docstring) of `rows` (engine.csv's columns, theta_rad in [0, 4 pi) per cycle),
    cylinder k firing at `firing_deg[k - 1]`; `slap_j` the mean TKE per cycle of each cylinder, or None."""
    import matplotlib.pyplot as plt

    theta = np.asarray(rows["theta_rad"], dtype=float)
    angle = np.degrees(theta)
    runs = _cycles(theta)
    with style.style():
        fig, axes = plt.subplots(3, 2, figsize=style.FIGSIZE, layout="constrained")
        ax_f, ax_m, ax_t, ax_s, ax_slap, ax_table = axes.ravel()
        zero: dict[Axes, list[str]] = {ax_f: [], ax_m: [], ax_t: [], ax_s: []}
        for axis in "xyz":
            if _lines(ax_f, angle, rows[f"F_shake_{axis}_N"], runs, _AXIS_COLORS[axis], f"F {axis}"):
                zero[ax_f].append(axis)
            if _lines(ax_m, angle, rows[f"M_shake_{axis}_N_m"], runs, _AXIS_COLORS[axis], f"M {axis}"):
                zero[ax_m].append(axis)
        if _lines(ax_t, angle, rows["T_reaction_N_m"], runs, "0.2", "T reaction"):
            zero[ax_t].append("it")
        if _lines(ax_s, angle, rows["F_side_sum_N"], runs, style.LATERAL_COLOR, "side forces"):
            zero[ax_s].append("it")
        panels = (
            (ax_f, "shaking force of the moving masses", "F_shake [N]"),
            (ax_m, "shaking moment about the block point", "M_shake [N m]"),
            (ax_t, "reaction torque on the block", "T_reaction [N m]"),
            (ax_s, "sum of the side forces (each + to its thrust side)", "F_side_sum [N]"),
        )
        for ax, title, label in panels:
            _mark_firings(ax, firing_deg, label=ax in (ax_f, ax_m))
            if zero[ax]:
                title += f"\n{', '.join(zero[ax])}: zero to rounding (peak below {ROUNDING:g}), drawn as 0"
            ax.set_title(title, loc="left", fontsize=11)
            ax.set_ylabel(label)
            ax.set_xlabel("engine crank angle from cylinder 1's firing TDC [deg]" if ax in (ax_t, ax_s) else "")
        for ax in (ax_f, ax_m):
            ax.legend(loc="upper right", ncols=3, fontsize=9)
        _slap_bars(ax_slap, slap_j, model)
        _peaks_table(ax_table, rows)
        cycles = f"{len(runs)} cycle{'s' if len(runs) != 1 else ''} (the last bold)"
        fig.suptitle(f"{name}: the block of {len(firing_deg)} cylinders over the 720 deg cycle, {cycles}")
    return fig


def _slap_bars(ax: Axes, slap_j: Sequence[float] | None, model: str) -> None:
    ax.set_title("slap energy per cylinder (transverse kinetic energy per cycle)", loc="left", fontsize=11)
    if slap_j is None:
        ax.text(0.5, 0.5, f"the {model} model has no slap metric\n(model secondary has)", ha="center",
                va="center", transform=ax.transAxes, color="0.35")  # fmt: skip
        ax.set_xticks([])
        ax.set_yticks([])
        return
    values = np.asarray(slap_j, dtype=float) * 1e3
    hardest = int(np.nanargmax(values)) if np.isfinite(values).any() else -1
    colors = [style.FIRING_COLOR if k == hardest else "0.55" for k in range(values.size)]
    ax.bar(np.arange(1, values.size + 1), np.nan_to_num(values), color=colors)
    ax.set_xticks(np.arange(1, values.size + 1), labels=[f"cylinder {k}" for k in range(1, values.size + 1)])
    ax.set_ylabel("TKE [mJ]")


def _peaks_table(ax: Axes, rows: Mapping[str, F64]) -> None:
    ax.axis("off")
    names = [k for k in rows if k not in ("t_s", "theta_rad")]
    lines = ["output            peak |value|        RMS"]
    for name in names:
        v = np.asarray(rows[name], dtype=float)
        v = v[np.isfinite(v)]
        peak = float(np.abs(v).max()) if v.size else math.nan
        rms = float(np.sqrt(np.mean(v * v))) if v.size else math.nan
        lines.append(f"{name:<16} {peak:>13.4g} {rms:>13.4g}")
    ax.text(0.0, 1.0, "\n".join(lines), family="monospace", fontsize=9, va="top", transform=ax.transAxes)
    ax.set_title("over the samples shown", loc="left", fontsize=11)


def plot_engine(
    name: str,
    rows: Mapping[str, F64],
    firing_deg: Sequence[float],
    slap_j: Sequence[float] | None,
    model: str,
    path: Path,
) -> None:
    """Write `engine_figure` to `path` (PNG)."""
    import matplotlib.pyplot as plt

    with style.style():
        fig = engine_figure(name, rows, firing_deg, slap_j, model)
        fig.savefig(path, dpi=style.DPI, format="png")
        plt.close(fig)
