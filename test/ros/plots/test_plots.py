"""Figures an engineer reads at a glance: time from the start, the engine cycle, swings, units.

Each test reproduces a complaint about the old figures (raw epoch seconds on the time axis, a
four-stroke folded onto 360 deg, no dead-centre marks or cycle colours, a 0.3 um swing drawn on
a 3 cm offset, gaps between samples 18 deg apart) and checks the figure's artists, not pixels.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.collections import LineCollection

import piston_vib_core as pv
from piston_vib_ros.plots import style
from piston_vib_ros.plots.recording import RecordedRun, cycle_angles, cycle_figure, plot_cycles, time_figure
from piston_vib_ros.plots.solution import plot_solution, solution_figure

EPOCH_NS = 1_797_000_000_000_000_000


def four_stroke_run(rpm: float = 3000.0, rate_hz: float = 1000.0, seconds: float = 1.0, fire_odd: bool = False):
    """An engine-like run: 18 deg between samples at 3000 rpm and 1 kHz; pressure peaks every
    other revolution (the odd ones with `fire_odd`), theta wrapped as a bench publishes it."""
    n = int(seconds * rate_hz)
    t = np.arange(n) / rate_hz
    theta = 2 * math.pi * rpm / 60 * t
    cycle_phase = np.mod(theta - (2 * math.pi if fire_odd else 0.0) + 2 * math.pi, 4 * math.pi) - 2 * math.pi
    pressure = 1e5 + 40e5 * np.exp(-((cycle_phase / 0.4) ** 2))
    x = 3.18e-2 + 0.15e-6 * np.sin(theta)  # the seed's kind of result: a tiny swing on a big offset
    y = -0.025 + 0.025 * np.cos(theta)
    return RecordedRun(
        "run.mcap",
        EPOCH_NS + np.rint(t * 1e9).astype(np.int64),
        200 * np.sin(theta),
        5000 * np.exp(-((cycle_phase / 0.3) ** 2)),
        x,
        y,
        np.mod(theta, 2 * math.pi),
        pressure,
    )


def _labels(fig) -> list[str]:
    return [ax.get_ylabel() for ax in fig.axes if ax.get_ylabel()] + [ax.get_xlabel() for ax in fig.axes]


def test_time_axis_starts_at_the_run_not_the_epoch() -> None:
    run = four_stroke_run()
    fig = time_figure(run)
    for ax in fig.axes[:4]:
        lo, hi = ax.get_xlim()
        assert -0.1 < lo <= 0.0 and 0.99 < hi < 1.1  # seconds from the start, not 1.797e9
        assert ax.xaxis.get_offset_text().get_text() == ""  # and no "+1.797e9" corner label
    assert "time from the start of the run [s]" in _labels(fig)
    assert "run started 2026-12-11 14:40:00.000 UTC" in fig.get_suptitle()
    plt.close(fig)


def test_a_tiny_swing_on_a_big_offset_is_drawn_about_its_mean_with_the_mean_stated() -> None:
    fig = time_figure(four_stroke_run(), clearance_m=0.5e-3)
    x_ax = fig.axes[1]
    assert x_ax.get_ylabel() == "x - mean [um]"
    assert "mean 31.8 mm, swing 0.3 um" in x_ax.get_title(loc="left")
    assert "clearance ±0.5 mm off scale (|mean| = 63.6x the clearance)" in x_ax.get_title(loc="left")
    (line,) = x_ax.get_lines()
    assert np.abs(line.get_ydata()).max() == pytest.approx(0.15, rel=0.01)  # um about the mean
    for ax in fig.axes[:4]:
        fig.canvas.draw()
        assert ax.yaxis.get_offset_text().get_text() == "", ax.get_ylabel()
        assert "[" in ax.get_ylabel()  # a unit on every axis
    plt.close(fig)


def test_the_clearance_is_drawn_where_it_fits() -> None:
    view = style.displacement_view("x", np.array([0.0, 4.4e-6, 2e-6]), clearance_m=22e-6)
    assert view.offset_m == 0.0 and view.unit == "um"
    assert [round(v, 6) for v, _ in view.lines] == [22.0, -22.0]


def test_a_four_stroke_is_drawn_over_720_deg_about_the_firing_tdc_found_from_pressure() -> None:
    for fire_odd in (False, True):
        run = four_stroke_run(fire_odd=fire_odd)
        assert run.theta_rad is not None
        number, angle, how = cycle_angles(run.theta_rad, 720, run.pressure_pa)
        assert how == "firing TDC from the cylinder pressure"
        assert angle.min() >= -360 and angle.max() < 360
        peak = angle[np.argmax(run.pressure_pa)]
        assert abs(peak) < 1e-6, (fire_odd, peak)  # the pressure peak sits at the firing TDC
        assert np.all(np.diff(number) >= 0) and number[0] == 1
    fig, text = cycle_figure(four_stroke_run(), 720, cycle_source="four-stroke")
    ax = fig.axes[0]
    assert ax.get_xlim() == (-360.0, 360.0)
    assert "crank angle from the firing TDC [deg]" in _labels(fig)
    fig.canvas.draw()
    tops = [t.get_text() for child in ax.child_axes for t in child.get_xticklabels()]
    assert {"TDC", "BDC", "firing TDC"} <= set(tops), tops
    assert "25 cycles of 720 deg" in text or "26 cycles of 720 deg" in text
    plt.close(fig)


def test_cycles_are_coloured_by_number_have_a_mean_and_no_gaps_at_18_deg() -> None:
    run = four_stroke_run()  # 18 deg between samples
    fig, _ = cycle_figure(run, 720)
    ax = fig.axes[0]
    (lines,) = [c for c in ax.collections if isinstance(c, LineCollection)]
    segments = lines.get_segments()
    colours = np.asarray(lines.get_array())
    assert len(segments) == len(np.unique(colours)) >= 24  # one line per cycle, its number as colour
    inner = segments[1:-1]  # every complete cycle's line runs from edge to edge: no gap at the wrap
    assert all(seg[0, 0] <= -360.0 and seg[-1, 0] >= 360.0 for seg in inner)
    assert all(np.diff(seg[:, 0]).max() <= 18.0 + 1e-9 for seg in inner)
    bars = [a for a in fig.axes if a.get_ylabel() == "cycle number"]
    assert len(bars) == 1
    means = [line for line in ax.get_lines() if line.get_color() == "black"]
    assert len(means) == 1 and len(means[0].get_xdata()) == 721
    dots = [line for line in ax.get_lines() if line.get_linestyle() == "None"]
    assert dots, "coarse sampling: the samples are shown"
    plt.close(fig)


def test_the_step_excitation_is_a_360_deg_cycle(tmp_path: Path) -> None:
    run = four_stroke_run()
    run.pressure_pa = None
    path = tmp_path / "c.png"
    text = plot_cycles(run, path, 360)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "of 360 deg" in text and "TDC at theta = 0" in text


def test_the_solution_figure_shows_swings_units_and_the_validity_warning(tmp_path: Path) -> None:
    sol = pv.solve(pv.load_preset("seed_127cc"), method="exact")
    fig = solution_figure(sol)
    x_ax = fig.axes[1]
    assert x_ax.get_ylabel() == "x - mean [um]" and "mean 31.8 mm, swing 0.317 um" in x_ax.get_title(loc="left")
    assert "time from the start [ms]" in _labels(fig)
    assert any("WARNING: model outside its range of validity" in t.get_text() for t in fig.texts)
    plt.close(fig)
    squeeze = pv.solve(pv.load_preset("moto_127cc"), model="squeeze", periods=1, samples_per_period=720)
    fig = solution_figure(squeeze)
    assert [round(v, 3) for v, _ in style.displacement_view("x", squeeze.x_m, 22e-6).lines] == [22.0, -22.0]
    assert not any("WARNING" in t.get_text() for t in fig.texts)
    plt.close(fig)
    plot_solution(sol, tmp_path / "s.png")
    assert (tmp_path / "s.png").stat().st_size > 20_000
