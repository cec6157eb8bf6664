"""DIR/plots/ of a finished sweep (matplotlib, Agg).

- `kpis_vs_<quantity>.png` for each varied quantity: one panel per KPI against it. On a grid
  with other quantities varied too, one line per combination of the others (up to 8), else
  every case as a point and a line through the worst value at each level.
- `heatmap_<q1>__<q2>.png` for each pair of varied quantities of a grid: one panel per KPI
  over the two levels; with more quantities varied, each cell is the worst over the others
  (the largest KPI, the smallest for min_film_m). Failed cases are left blank. Tick labels and
  cell values are laid out so that none overlap, whatever the grid size (`fit_labels`).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from piston_vib_core.results.kpis import kpi_higher_is_worse, kpi_unit
from piston_vib_ros.sweep.cases import Case
from piston_vib_ros.sweep.quantities import is_numeric, spec_of
from piston_vib_ros.sweep.spec import Axis, SweepSpec

MAX_LINES = 8
MAX_CELL_FONT_PT = 8.0  # a heat map cell's value, at most
MIN_CELL_FONT_PT = 5.0  # below this a cell's value is left out (the cells are too small to read it)
DPI = 90


def _label(name: str, unit: str) -> str:
    return f"{name} [{unit}]" if unit and unit != "1" else name


def _worst(values: Sequence[float], kpi: str) -> float:
    finite = [v for v in values if math.isfinite(v)]
    if not finite:
        return math.nan
    return max(finite) if kpi_higher_is_worse(kpi) else min(finite)


def _drawn(spec: SweepSpec, kpis: Sequence[str] | None) -> list[str]:
    """The KPIs a figure draws: `kpis`, or the first of `spec.kpi_groups` (the model's, an engine block's)."""
    return list(kpis if kpis is not None else next(iter(spec.kpi_groups.values())))


def _fmt(value: Any) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def _panels(n: int) -> tuple[Any, list[Any]]:
    cols = min(n, 3)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.6 * cols, 3.4 * rows), constrained_layout=True, squeeze=False)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    return fig, list(axes.flat)


def _positions(axis: Axis, values: Sequence[Any]) -> tuple[list[float], list[str] | None]:
    """x positions of values; categorical quantities get level indices and tick labels."""
    if is_numeric(axis.name):
        return [float(v) for v in values], None
    levels = list(axis.levels or sorted(set(values), key=str))
    return [float(levels.index(v)) for v in values], [str(v) for v in levels]


def plot_vs_quantity(
    spec: SweepSpec,
    axis: Axis,
    cases: Sequence[Case],
    table: dict[str, list[float]],
    path: Path,
    kpis: Sequence[str] | None = None,
) -> None:
    """`kpis` (default: the first of `spec.kpi_groups`, the model's or an engine block's) against `axis`."""
    kpis = _drawn(spec, kpis)
    others = [a for a in spec.axes if a.name != axis.name]
    fig, panels = _panels(len(kpis))
    x, ticks = _positions(axis, [c.values[axis.name] for c in cases])
    groups: dict[tuple[Any, ...], list[int]] = {}
    for i, case in enumerate(cases):
        groups.setdefault(tuple(case.values[o.name] for o in others), []).append(i)
    as_lines = spec.sample_kind == "grid" and len(groups) <= MAX_LINES
    for ax, kpi in zip(panels, kpis, strict=False):
        y = table[kpi]
        if as_lines:
            for combo, idx in groups.items():
                idx = sorted(idx, key=lambda i: x[i])
                label = ", ".join(f"{o.name}={_fmt(v)}" for o, v in zip(others, combo, strict=True)) or None
                ax.plot([x[i] for i in idx], [y[i] for i in idx], marker="o", ms=3, lw=1.2, label=label)
        else:
            ax.plot(x, y, "o", ms=3, alpha=0.5, color="tab:blue")
            if spec.sample_kind == "grid":
                levels = sorted(set(x))
                worst = [_worst([y[i] for i in range(len(x)) if x[i] == lv], kpi) for lv in levels]
                ax.plot(levels, worst, color="tab:red", lw=1.5, label="worst over the others")
        ax.set_xlabel(_label(axis.name, spec_of(axis.name).unit))
        ax.set_ylabel(_label(kpi, kpi_unit(kpi)))
        if axis.scale == "log":
            ax.set_xscale("log")
        if ticks is not None:
            ax.set_xticks(range(len(ticks)), ticks, rotation=30)
        ax.grid(True, alpha=0.3)
    handles, labels = panels[0].get_legend_handles_labels()
    if labels:
        fig.legend(handles, labels, loc="outside lower center", ncols=min(len(labels), 3), fontsize="small")
    failed = sum(1 for v in table[kpis[0]] if not math.isfinite(v))
    note = f" ({failed} failed cases not shown)" if failed else ""
    fig.suptitle(f"{spec.model} ({spec.settings.solve_method}): KPIs against {axis.name}{note}")
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def heatmap_figure(
    spec: SweepSpec,
    a: Axis,
    b: Axis,
    cases: Sequence[Case],
    table: dict[str, list[float]],
    kpis: Sequence[str] | None = None,
) -> Any:
    """The heat maps of a pair of grid quantities as a matplotlib figure (labels laid out, see `fit_labels`);
    `kpis` as `plot_vs_quantity` takes them."""
    kpis = _drawn(spec, kpis)
    la, lb = list(a.levels or ()), list(b.levels or ())
    cells: dict[tuple[int, int], list[int]] = {}
    for i, case in enumerate(cases):
        cells.setdefault((la.index(case.values[a.name]), lb.index(case.values[b.name])), []).append(i)
    others = [o.name for o in spec.axes if o.name not in (a.name, b.name)]
    fig, panels = _panels(len(kpis))
    grids = []
    for ax, kpi in zip(panels, kpis, strict=False):
        grid = np.full((len(lb), len(la)), np.nan)
        for (ia, ib), idx in cells.items():
            grid[ib, ia] = _worst([table[kpi][i] for i in idx], kpi)
        mesh = ax.pcolormesh(np.ma.masked_invalid(grid), cmap="viridis" if kpi_higher_is_worse(kpi) else "viridis_r")
        fig.colorbar(mesh, ax=ax, label=_label(kpi, kpi_unit(kpi)))
        ax.set_xticks(np.arange(len(la)) + 0.5, [_fmt(v) for v in la], fontsize="small")
        ax.set_yticks(np.arange(len(lb)) + 0.5, [_fmt(v) for v in lb], fontsize="small")
        ax.set_xlabel(_label(a.name, spec_of(a.name).unit))
        ax.set_ylabel(_label(b.name, spec_of(b.name).unit))
        grids.append((ax, mesh, grid))
    over = f", worst over {', '.join(others)}" if others else ""
    fig.suptitle(f"{spec.model} ({spec.settings.solve_method}): {a.name} x {b.name}{over} (yellow: worst)")
    fit_labels(fig, grids)
    return fig


def _extents(texts: Sequence[Any], renderer: Any) -> np.ndarray:
    """Window extents (x0, y0, x1, y1) [px] of the visible texts."""
    boxes = [t.get_window_extent(renderer).extents for t in texts if t.get_visible() and t.get_text()]
    return np.array(boxes, dtype=float).reshape(-1, 4)


def overlapping(boxes: np.ndarray, pad_px: float = 0.0) -> bool:
    """Whether any two of the boxes (x0, y0, x1, y1) overlap (touching with `pad_px` to spare does not)."""
    if len(boxes) < 2:
        return False
    x0, y0, x1, y1 = (boxes[:, k][:, None] for k in range(4))
    hit = (x0 < x1.T - pad_px) & (x1 > x0.T + pad_px) & (y0 < y1.T - pad_px) & (y1 > y0.T + pad_px)
    np.fill_diagonal(hit, False)
    return bool(hit.any())


def _thin_ticks(ax: Any, renderer: Any, which: str) -> None:
    """Rotate (x) and keep every k-th tick label until neighbours are a gap apart."""
    labels = ax.get_xticklabels() if which == "x" else ax.get_yticklabels()
    gap = 2.0  # px between neighbouring labels
    if which == "x" and overlapping(_extents(labels, renderer), -gap):
        for label in labels:
            label.set_rotation(90)
    for stride in range(1, len(labels) + 1):
        for i, label in enumerate(labels):
            label.set_visible(i % stride == 0)
        if not overlapping(_extents(labels, renderer), -gap):
            return


def _cell_font(ax: Any, grid: np.ndarray, renderer: Any) -> float:
    """The font size [pt] at which the widest and the tallest cell value fit 85 % of a cell."""
    labels = sorted({f"{v:.3g}" for v in grid.flat if math.isfinite(v)}, key=len)[-8:]  # the longest few
    probes = [ax.text(0, 0, text, fontsize=MAX_CELL_FONT_PT, in_layout=False) for text in labels]
    box = _extents(probes, renderer)
    for t in probes:
        t.remove()
    rows, cols = grid.shape
    widest, tallest = float((box[:, 2] - box[:, 0]).max()), float((box[:, 3] - box[:, 1]).max())
    fit = min(0.85 * ax.bbox.width / cols / widest, 0.85 * ax.bbox.height / rows / tallest)
    return MAX_CELL_FONT_PT * min(1.0, fit)


def fit_labels(fig: Any, grids: Sequence[tuple[Any, Any, np.ndarray]]) -> int:
    """Lay out tick labels and cell values so that no two overlap, whatever the grid size.

    Per panel, measured on the laid-out figure (Text.get_window_extent): x tick labels rotated upright and
    thinned to every k-th, y tick labels thinned, until neighbours do not touch; each cell's value at the
    largest font (<= MAX_CELL_FONT_PT) at which the widest value fits 85 % of a cell, or left out below
    MIN_CELL_FONT_PT, which a note under the panels says. Returns how many panels had their values left out.
    """
    fig.draw_without_rendering()
    renderer = fig.canvas.get_renderer()
    for ax, _, _ in grids:
        _thin_ticks(ax, renderer, "x")
        _thin_ticks(ax, renderer, "y")
    fig.draw_without_rendering()  # the layout settles around the final tick labels
    live = [(ax, mesh, grid) for ax, mesh, grid in grids if np.isfinite(grid).any()]
    sizes = [_cell_font(ax, grid, renderer) for ax, _, grid in live]
    if min(sizes, default=MAX_CELL_FONT_PT) < MIN_CELL_FONT_PT:
        note = fig.supxlabel(" ", fontsize="small")  # room for the note; its text is set below
        fig.draw_without_rendering()
        sizes = [_cell_font(ax, grid, renderer) for ax, _, grid in live]
        skipped = sum(size < MIN_CELL_FONT_PT for size in sizes)
        note.set_text(f"values not written in {skipped} panel(s): cells too small to hold them legibly "
                      f"(under {MIN_CELL_FONT_PT:g} pt); results.csv has them")  # fmt: skip
    fig.set_layout_engine("none")  # the cells keep the size the values are fitted to
    for ax, _, _ in grids:  # the layout shrank the panels around the rotated labels: thin again to fit
        _thin_ticks(ax, renderer, "x")
        _thin_ticks(ax, renderer, "y")
    skipped = 0
    for (ax, mesh, grid), size in zip(live, sizes, strict=True):
        if size < MIN_CELL_FONT_PT:
            skipped += 1
            continue
        for (ib, ia), value in np.ndenumerate(grid):
            if math.isfinite(value):
                red, green, blue, _ = mesh.cmap(mesh.norm(value))
                ink = "k" if 0.3 * red + 0.59 * green + 0.11 * blue > 0.5 else "w"  # readable on the cell's colour
                ax.text(ia + 0.5, ib + 0.5, f"{value:.3g}", ha="center", va="center", fontsize=size, color=ink,
                        in_layout=False)  # fmt: skip
    return skipped


def plot_heatmap(
    spec: SweepSpec,
    a: Axis,
    b: Axis,
    cases: Sequence[Case],
    table: dict[str, list[float]],
    path: Path,
    kpis: Sequence[str] | None = None,
) -> None:
    fig = heatmap_figure(spec, a, b, cases, table, kpis)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def kpi_table(spec: SweepSpec, cases: Sequence[Case], rows: dict[str, dict[str, str]]) -> dict[str, list[float]]:
    """KPI -> value per case in plan order (nan for a failed or missing case)."""
    table: dict[str, list[float]] = {}
    for kpi in spec.kpi_names:
        column = []
        for case in cases:
            row = rows.get(case.key)
            text = row.get(kpi, "") if row is not None and row.get("status") == "ok" else ""
            column.append(float(text) if text else math.nan)
        table[kpi] = column
    return table


def plot_sweep(spec: SweepSpec, cases: Sequence[Case], rows: dict[str, dict[str, str]], folder: Path) -> list[Path]:
    """Every plot of the sweep into `folder`; returns the files written."""
    folder.mkdir(parents=True, exist_ok=True)
    table = kpi_table(spec, cases, rows)
    written = []
    for suffix, kpis in spec.kpi_groups.items():  # an engine: the block's figure, then each cylinder's
        for axis in spec.axes:
            path = folder / f"kpis_vs_{axis.name}{suffix}.png"
            plot_vs_quantity(spec, axis, cases, table, path, kpis)
            written.append(path)
        if spec.sample_kind == "grid":
            for a, b in itertools.combinations(spec.axes, 2):
                path = folder / f"heatmap_{a.name}__{b.name}{suffix}.png"
                plot_heatmap(spec, a, b, cases, table, path, kpis)
                written.append(path)
    return written
