"""The `secondary` model's figure: one steady cycle of the piston's secondary motion against crank angle.

What a piston engineer looks at first (docs/secondary.md): the skirt ends' eccentricities e_top / c and
e_bottom / c (+1 and -1 are the liner on the thrust and anti-thrust side), the tilt, the side force and
the skirt friction force, over one 720 deg cycle from -360 deg (firing TDC at 0), with every slap event
marked on the end that slapped. `piston-vib solve --model secondary` draws it from its solution, `piston-vib
plot` from a recording's piston/secondary and piston/cycle_summary topics.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from numpy.typing import NDArray

from piston_vib_ros.plots import style

F64 = NDArray[np.float64]
_END_COLOURS = {"top": "tab:red", "bottom": "tab:blue"}


@dataclass
class SecondaryCycle:
    """One cycle's traces (arrays of equal length, crank angle in [-360, 360) deg) and its slap events."""

    crank_deg: F64
    eps_top: F64
    eps_bottom: F64
    tilt_rad: F64
    side_force_n: F64
    friction_force_n: F64
    events: Sequence[Mapping[str, Any]] = field(default_factory=list)  # crank_deg, end, side, impact_velocity_m_per_s
    title: str = ""
    note: str = ""


def draw_secondary_cycle(cycle: SecondaryCycle, path: Path) -> None:
    """Four panels over crank angle: eccentricities, tilt, side force, friction force; slaps marked."""
    with style.style():
        _draw(cycle, path)


def _draw(cycle: SecondaryCycle, path: Path) -> None:
    order = np.argsort(cycle.crank_deg, kind="stable")
    deg = cycle.crank_deg[order]
    fig, axes = plt.subplots(4, 1, figsize=(10, 10), sharex=True, constrained_layout=True)
    ax = axes[0]
    ax.plot(deg, cycle.eps_top[order], color=_END_COLOURS["top"], lw=1.6, label="top end  e_top / c")
    ax.plot(deg, cycle.eps_bottom[order], color=_END_COLOURS["bottom"], lw=1.6, label="bottom end  e_bottom / c")
    for level in (1.0, -1.0):
        ax.axhline(level, color="0.3", lw=0.8, ls="--")
    ax.text(deg[0], 1.0, " +1: on the liner at the barrel crown, thrust side", va="bottom", fontsize=8, color="0.3")
    ax.text(deg[0], -1.0, " -1: anti-thrust side", va="top", fontsize=8, color="0.3")
    for n, ev in enumerate(cycle.events):
        end = str(ev.get("end", "top"))
        at = float(ev["crank_deg"])
        eps = cycle.eps_top if end == "top" else cycle.eps_bottom
        y = float(np.interp(at, deg, eps[order]))
        ax.plot([at], [y], marker="v" if y > 0 else "^", ms=9, color=_END_COLOURS.get(end, "k"), mec="k",
                label="slap (impact speed)" if n == 0 else None)  # fmt: skip
        ax.annotate(f"{float(ev['impact_velocity_m_per_s']):.3g} m/s", (at, y), textcoords="offset points",
                    xytext=(4, -14 if y > 0 else 6), fontsize=8)  # fmt: skip
    ax.set_ylabel("eccentricity / clearance")
    low, high = ax.get_ylim()
    ax.set_ylim(min(low, -1.35), max(high, 1.35))
    ax.legend(loc="lower right", fontsize=8, ncols=3)
    axes[1].plot(deg, cycle.tilt_rad[order] * 1e3, color="tab:purple", lw=1.4)
    axes[1].set_ylabel("tilt [mrad]\n(+ crown to thrust)")
    axes[2].plot(deg, cycle.side_force_n[order] * 1e-3, color="0.25", lw=1.4)
    axes[2].set_ylabel("side force [kN]\n(+ towards thrust)")
    axes[3].plot(deg, cycle.friction_force_n[order], color="tab:green", lw=1.4)
    axes[3].set_ylabel("skirt friction [N]\n(+ along the bore, up)")
    for a in axes:
        a.grid(True, alpha=0.3)
        a.axhline(0.0, color="0.6", lw=0.6)
        for tdc in (-360.0, 0.0, 360.0):
            a.axvline(tdc, color="0.75", lw=0.8)
    axes[-1].set_xlabel("crank angle [deg after firing TDC]")
    axes[-1].set_xlim(-360.0, 360.0)
    axes[-1].set_xticks(np.arange(-360, 361, 90))
    for x, name in ((-270.0, "intake"), (-90.0, "compression"), (90.0, "expansion"), (270.0, "exhaust")):
        axes[-1].text(x, axes[-1].get_ylim()[0], name, ha="center", va="bottom", fontsize=8, color="0.4")
    fig.suptitle(cycle.title, fontsize=11)
    style.note_resolution(fig, style.sample_spacing_deg(deg))
    if cycle.note:
        axes[0].set_title(cycle.note, fontsize=9)
    fig.savefig(path, dpi=style.DPI, format="png")
    plt.close(fig)


def solution_cycle(sol: Any) -> SecondaryCycle:
    """The figure's data from a secondary `Solution` (its last period: the KPI window)."""
    from piston_vib_core.results.kpis import kpi_window

    w = kpi_window(sol)
    x = sol.extra
    c = sol.params.clearance_m
    block = sol.info.get("cycle", {})
    method = sol.method
    if method == "periodic":
        r = sol.info["periodic"]
        run = f"periodic after {r['cycles']} cycles (change {r['change']:.2g} c)"
    else:
        run = f"cycle {sol.info.get('periods', 1)} from rest"
    rpm = sol.info.get("rpm")
    title = f"secondary model, {rpm:g} rpm, {run}" if rpm is not None else f"secondary model, {run}"
    nan = float("nan")
    note = (
        f"slaps {len(block.get('slap_events', []))}, transverse kinetic energy "
        f"{block.get('transverse_kinetic_energy_j', nan) * 1e3:.3g} mJ, "
        f"FMEP {block.get('fmep_pa', nan) * 1e-3:.3g} kPa, "
        f"min film {block.get('min_film_m', nan) * 1e6:.3g} um at {block.get('min_film_crank_deg', nan):.0f} deg, "
        f"clearance {c * 1e6:.3g} um"
    )
    return SecondaryCycle(
        np.asarray(x["crank_angle_deg"][w]),
        np.asarray(x["e_top_m"][w]) / c,
        np.asarray(x["e_bottom_m"][w]) / c,
        np.asarray(x["tilt_rad"][w]),
        np.asarray(sol.fx_n[w]),
        np.asarray(x["F_friction_N"][w]),
        list(block.get("slap_events", [])),
        title,
        note,
    )


def plot_secondary_solution(sol: Any, path: Path) -> None:
    draw_secondary_cycle(solution_cycle(sol), path)


# -- a recording's piston/secondary and piston/cycle_summary ------------------------------------------
def read_secondary_topics(bag: Any, namespace: str) -> tuple[dict[str, F64], list[tuple[dict[str, float], list]]]:
    """(piston/secondary columns by field, in stamp order; [(summary, events)] of piston/cycle_summary)
    under `namespace` of an open BagReader ({} and [] when the file has none)."""
    from piston_vib_ros import topics
    from piston_vib_ros.bag import cdr
    from piston_vib_ros.bag.arrays import float64_arrays
    from piston_vib_ros.replay.secondary_outputs import parse_cycle_summary

    def ids(suffix: str) -> list[int]:
        return [
            cid
            for cid, info in bag.channels.items()
            if info.type_name == topics.TYPE_FLOAT64_MULTI_ARRAY and info.topic == f"{namespace}/{suffix}"
        ]

    rows: list[F64] = []
    for table in bag.tables(ids(topics.SECONDARY_TOPIC)):
        res = cdr.decode_many(topics.TYPE_FLOAT64_MULTI_ARRAY, table.buf, table.data_offset, table.data_size)
        for group in res.groups:
            dims: list[Any] = list(group.layout.info.get("dims", []))  # type: ignore[call-overload]
            if len(dims) != 2 or str(dims[1][0]) != topics.SECONDARY_LABEL:
                continue
            data = np.asarray(group.values["data"], np.float64)
            rows.append(data.reshape(-1, len(topics.SECONDARY_FIELDS)))
    columns: dict[str, F64] = {}
    if rows:
        table_all = np.concatenate(rows)
        table_all = table_all[np.argsort(table_all[:, 0], kind="stable")]
        columns = {name: table_all[:, k].copy() for k, name in enumerate(topics.SECONDARY_FIELDS)}
    summaries = []
    for dims, values in float64_arrays(bag, ids(topics.CYCLE_SUMMARY_TOPIC)):
        try:
            summaries.append(parse_cycle_summary([str(d[0]) for d in dims], [int(d[1]) for d in dims], values.tolist()))
        except ValueError:
            continue
    summaries.sort(key=lambda s: s[0].get("t_s", 0.0))
    return columns, summaries


def recording_cycle(
    columns: dict[str, F64], summaries: list[tuple[dict[str, float], list]], clearance_m: float, name: str
) -> SecondaryCycle | None:
    """The figure's data of a recording: its last complete cycle block (from its summary), else its last
    720 deg; None if the file has fewer samples than that."""
    if not columns or columns["t_s"].size < 4:
        return None
    t = columns["t_s"]
    complete = [(s, ev) for s, ev in summaries if s.get("complete") == 1.0]
    events: list = []
    if complete:
        summary, raw = complete[-1]
        end, start = summary["t_s"], summary["t_s"] - summary["duration_s"]
        sel = (t >= start - 1e-9) & (t < end - 1e-9)
        ends = {1.0: "top", -1.0: "bottom"}
        events = [{"crank_deg": e["crank_deg"], "end": ends[e["end"]], "impact_velocity_m_per_s":
                   e["impact_velocity_m_per_s"]} for e in raw]  # fmt: skip
        note = (
            f"cycle {int(summary['cycle'])} (the last complete one of {len(summaries)}): slaps {len(events)}, "
            f"TKE {summary['transverse_kinetic_energy_j'] * 1e3:.3g} mJ, FMEP {summary['fmep_pa'] * 1e-3:.3g} kPa, "
            f"min film {summary['min_film_m'] * 1e6:.3g} um at {summary['min_film_crank_deg']:.0f} deg"
        )
    else:
        angle = np.unwrap(np.radians(columns["crank_angle_deg"]), period=4 * np.pi)
        sel = angle >= angle[-1] - 4 * np.pi
        note = "no complete cycle block in the file: its last 720 deg"
    if int(sel.sum()) < 4:
        return None
    return SecondaryCycle(
        columns["crank_angle_deg"][sel],
        columns["e_top_m"][sel] / clearance_m,
        columns["e_bottom_m"][sel] / clearance_m,
        columns["tilt_rad"][sel],
        columns["F_side_N"][sel],
        columns["F_friction_N"][sel],
        events,
        f"{name}: secondary motion over one cycle (clearance {clearance_m * 1e6:.3g} um)",
        note,
    )
