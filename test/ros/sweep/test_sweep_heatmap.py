"""Sweep heat maps: no two labels overlap, whatever the grid size (measured on the drawn figure)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from piston_vib_core.results.kpis import kpi_names
from piston_vib_ros.sweep import plots
from piston_vib_ros.sweep.sampling import plan
from piston_vib_ros.sweep.spec import parse_spec


def _figure(na: int, nb: int, scale: float) -> tuple[Any, list[Any]]:
    spec = parse_spec({"method": "exact", "vary": {"step_force_n": {"from": 1.0, "to": 10.0, "count": na},
                       "clearance_m": {"from": 1e-4, "to": 1e-3, "count": nb, "scale": "log"}}}, Path("."))  # fmt: skip
    cases = plan(spec)
    rng = np.random.default_rng(na * 100 + nb)
    table = {k: list(rng.uniform(0.01, 1.0, len(cases)) * scale) for k in kpi_names(spec.model)}
    table["side_force_max_abs_n"][0] = float("nan")  # a failed case: a blank cell, no text
    fig = plots.heatmap_figure(spec, spec.axes[0], spec.axes[1], cases, table)
    fig.canvas.draw()
    return fig, [ax for ax in fig.axes if ax.collections and ax.get_xlabel()]  # the heat maps, not colour bars


def _boxes(texts: list[Any], renderer: Any) -> np.ndarray:
    return np.array([t.get_window_extent(renderer).extents for t in texts if t.get_visible() and t.get_text()])


GRIDS = [(3, 3, 1234.5, True), (12, 10, 9.0, True), (12, 10, 1234.5, False), (60, 45, 9.0, False)]


@pytest.mark.parametrize(("na", "nb", "scale", "values_written"), GRIDS)
def test_heat_map_labels_never_overlap(na: int, nb: int, scale: float, values_written: bool) -> None:
    fig, heat = _figure(na, nb, scale)
    renderer = fig.canvas.get_renderer()
    assert len(heat) == len(kpi_names("seed"))
    for ax in heat:
        xt, yt = _boxes(ax.get_xticklabels(), renderer), _boxes(ax.get_yticklabels(), renderer)
        assert len(xt) >= 2 and len(yt) >= 2  # thinned, not emptied
        assert not plots.overlapping(xt) and not plots.overlapping(yt)
        cells = [t for t in ax.texts if t.get_text()]
        finite = int(np.isfinite(ax.collections[0].get_array()).sum())
        if not values_written:
            assert not cells
            continue
        assert len(cells) == finite  # every solved cell, none for the failed one
        boxes = _boxes(cells, renderer)
        assert not plots.overlapping(boxes)
        assert min(t.get_fontsize() for t in cells) >= plots.MIN_CELL_FONT_PT
        cell_w, cell_h = ax.bbox.width / na, ax.bbox.height / nb
        assert (boxes[:, 2] - boxes[:, 0]).max() <= cell_w and (boxes[:, 3] - boxes[:, 1]).max() <= cell_h
        inside = ax.bbox.extents
        assert (boxes[:, 0] >= inside[0]).all() and (boxes[:, 2] <= inside[2]).all()
    # Tick labels of neighbouring panels and the note under them do not run into each other either.
    every = [_boxes([*ax.get_xticklabels(), *ax.get_yticklabels(), ax.xaxis.label], renderer) for ax in heat]
    for i in range(len(every)):
        for j in range(i + 1, len(every)):
            assert not _cross(every[i], every[j])
    note = [t for t in fig.texts if "values not written" in t.get_text()]
    assert bool(note) == (not values_written)
    if note:
        assert f"in {len(heat)} panel(s)" in note[0].get_text()
        for boxes in every:
            assert not _cross(boxes[-1:], _boxes(note, renderer))  # each panel's x axis label


def _cross(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether a box of `a` overlaps a box of `b`."""
    hit = (a[:, None, 0] < b[None, :, 2]) & (a[:, None, 2] > b[None, :, 0])
    return bool((hit & (a[:, None, 1] < b[None, :, 3]) & (a[:, None, 3] > b[None, :, 1])).any())
