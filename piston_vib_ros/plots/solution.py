"""`piston-vib solve`'s figure: forces and displacements of a solved case against time.

Four panels sharing the time axis (ms from the start; crank angle on the top axis when the
speed is constant): Fx and Fy (left), x and y (right). x and y follow style.displacement_view
(swing about the mean when the mean dominates, mean stated; the clearance drawn on x where it
fits). A seed result outside the model's range of validity carries the warning under the title.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from piston_vib_core.results.solution import Solution
from piston_vib_core.results.validity import ValidityMonitor
from piston_vib_ros.plots import style


def plot_solution(sol: Solution, path: Path) -> None:
    """Write `solution_figure` to `path` (PNG, whatever the name ends with); the secondary model's own
    figure (plots/secondary.py) for it."""
    import matplotlib.pyplot as plt

    if sol.model == "secondary":
        from piston_vib_ros.plots.secondary import plot_secondary_solution

        plot_secondary_solution(sol, path)
        return

    with style.style():
        fig = solution_figure(sol)
        fig.savefig(path, dpi=style.DPI, format="png", bbox_inches="tight")
        plt.close(fig)


def solution_figure(sol: Solution) -> Figure:
    """Fx, x (top), Fy, y (bottom) against the time from the start."""
    import matplotlib.pyplot as plt

    t_ms = (sol.t_s - sol.t_s[0]) * 1e3
    excitation = sol.info.get("excitation", "step")
    with style.style():
        fig, axes = plt.subplots(2, 2, figsize=style.FIGSIZE, sharex=True, constrained_layout=True)
        for ax, force, label, color in (
            (axes[0, 0], sol.fx_n, "Fx lateral (side) force [N]", style.LATERAL_COLOR),
            (axes[1, 0], sol.fy_n, "Fy reciprocating force [N]", style.RECIPROCATING_COLOR),
        ):
            ax.plot(t_ms, force, color=color)
            ax.set_ylabel(label)
        x_view = style.displacement_view("x", sol.x_m, sol.params.clearance_m)
        y_view = style.displacement_view("y", sol.y_m)
        for ax, view, values, color, title in (
            (axes[0, 1], x_view, sol.x_m, style.LATERAL_COLOR, "x: lateral (secondary) motion"),
            (axes[1, 1], y_view, sol.y_m, style.RECIPROCATING_COLOR, _y_title(sol.model)),
        ):
            ax.plot(t_ms, view.scaled(values), color=color, lw=1.6)
            ax.set_ylabel(view.label)
            style.draw_view_extras(ax, view, title)
        axes[0, 0].set_title("Fx: lateral force on the piston", loc="left", fontsize=11)
        axes[1, 0].set_title("Fy: force along the bore", loc="left", fontsize=11)
        for ax in axes[1]:
            ax.set_xlabel("time from the start [ms]")
        _crank_angle_axis(sol, t_ms, axes[0])
        p = sol.params
        what = f"{sol.model} model, {sol.method}, " + (
            f"engine excitation at {sol.info.get('rpm', 0):g} rpm" if excitation == "engine" else "the source's step"
        )
        fig.suptitle(
            f"{what}: rc {p.crank_radius_m * 1e3:g} mm, L {p.rod_length_m * 1e3:g} mm, "
            f"clearance {style.format_length(p.clearance_m)}, oil {p.viscosity:.3g} Pa s"
        )
        style.note_resolution(fig, style.sample_spacing_deg(np.degrees(sol.theta_rad)))
        warning = ValidityMonitor(p, sol.model).update(sol.x_m, sol.y_m, excitation == "engine")
        if warning:
            fig.text(0.5, -0.01, "WARNING: " + warning.split(". ")[0], ha="center", va="top", color="tab:red",
                     fontsize=10, wrap=True)  # fmt: skip
    return fig


def _y_title(model: str) -> str:
    if model == "squeeze":
        return "y: piston pin position along the bore (0 at TDC, -stroke at BDC)"
    return "y: reciprocating spring-mass displacement (source's eq 32)"


def _crank_angle_axis(sol: Solution, t_ms: np.ndarray, top_axes: np.ndarray) -> None:
    """Crank angle [deg] on the top axis when theta grows at a constant rate (step or steady rpm)."""
    theta = np.unwrap(sol.theta_rad)
    if t_ms.size < 3 or t_ms[-1] <= 0:
        return
    rate_deg_per_ms, start = np.polyfit(t_ms, np.degrees(theta), 1)
    fit = start + rate_deg_per_ms * t_ms
    if not math.isfinite(rate_deg_per_ms) or np.abs(np.degrees(theta) - fit).max() > 1.0:
        return
    for ax in top_axes:
        top = ax.secondary_xaxis(
            "top", functions=(lambda t: start + rate_deg_per_ms * t, lambda a: (a - start) / rate_deg_per_ms)
        )
        top.set_xlabel("crank angle [deg]")
        span = float(np.degrees(theta[-1] - theta[0]))
        top.set_xticks(np.arange(0.0, span + 1.0, 90.0 if span <= 720 else 360.0))
