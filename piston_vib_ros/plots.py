"""Figures (matplotlib, Agg backend: works without a display)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from piston_vib_core.solve import Solution


def plot_solution(sol: Solution, path: Path) -> None:
    """Force and response against time, x (as the source's Fig. 13) above y (Fig. 14)."""
    fig, axes = plt.subplots(2, 1, figsize=(9, 7), sharex=True, constrained_layout=True)
    t_ms = sol.t_s * 1e3
    rows = (
        ("lateral (secondary) x", sol.fx_n, "Fx [N]", sol.x_m * 1e6, "x [um]", "tab:red"),
        ("reciprocating (primary) y", sol.fy_n, "Fy [N]", sol.y_m * 1e3, "y [mm]", "tab:blue"),
    )
    for ax, (title, force, flabel, resp, rlabel, color) in zip(axes, rows, strict=True):
        ax.plot(t_ms, force, color="0.45", lw=1.2, label=flabel)
        ax.set_ylabel(flabel)
        ax.grid(True, alpha=0.3)
        twin = ax.twinx()
        twin.plot(t_ms, resp, color=color, lw=1.8, label=rlabel)
        twin.set_ylabel(rlabel, color=color)
        twin.tick_params(axis="y", colors=color)
        twin.ticklabel_format(axis="y", useOffset=False)
        ax.set_title(f"{title}: force (grey) and response ({sol.model} model, {sol.method})")
    axes[-1].set_xlabel("t [ms]")
    fig.savefig(path, dpi=110)
    plt.close(fig)
