"""Every figure says when its samples are too coarse for a slap or the side-force peak, and draws gaps as gaps.

18 deg CA per sample (3000 rpm at 1 kHz) gets the note, 0.5 deg does not: on the recording's time and
cycle figures, the binned cycles, the solution figure, the secondary model's cycle and the report.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest
from test_plots import four_stroke_run

import piston_vib_core as pv
from piston_vib_ros.demo.synthetic import write_joint_state_bag
from piston_vib_ros.plots.cycles import cycles_figure
from piston_vib_ros.plots.recording import RecordedRun, cycle_figure, time_figure
from piston_vib_ros.plots.solution import solution_figure
from piston_vib_ros.report.runs import recording_report
from piston_vib_ros.resolution import COARSE_DEG, coarse_note, gap_note, time_gaps

NOTE = "deg CA per sample: too coarse to resolve a slap or the side-force peak"


def test_the_rule() -> None:
    assert coarse_note(18.0).startswith("18 deg CA per sample: too coarse") and coarse_note(0.5) == ""
    assert coarse_note(COARSE_DEG) == "" and coarse_note(math.inf) == "" and coarse_note(math.nan) == ""
    t = np.r_[np.arange(100) * 1e-3, 0.5 + np.arange(100) * 1e-3]
    gaps = time_gaps(t)
    assert np.flatnonzero(gaps).tolist() == [100]
    assert gap_note(t, gaps) == "1 gap(s) in the data, drawn as gaps (the longest 0.401 s)"


@pytest.mark.parametrize(("rate_hz", "coarse"), [(1000.0, True), (36000.0, False)])  # 18 and 0.5 deg per sample
def test_recording_figures(rate_hz: float, coarse: bool) -> None:
    run = four_stroke_run(rate_hz=rate_hz, seconds=0.2)
    for fig in (time_figure(run), cycle_figure(run, 720)[0]):
        title = fig.get_suptitle()
        assert (NOTE in title) == coarse, title
        if coarse:
            assert "18 deg CA per sample" in title
        plt.close(fig)


def test_a_gap_in_a_recording_is_a_break_and_named() -> None:
    run = four_stroke_run(seconds=1.0)
    keep = np.r_[0:300, 600:1000]  # 0.3 s missing
    cut = RecordedRun(run.name, run.stamp_ns[keep], run.fx_n[keep], run.fy_n[keep], run.x_m[keep], run.y_m[keep],
                      run.theta_rad[keep], run.pressure_pa[keep])  # fmt: skip
    fig = time_figure(cut)
    assert "1 gap(s) in the data, drawn as gaps (the longest 0.301 s)" in fig.get_suptitle()
    for ax in fig.axes[:4]:
        (line,) = ax.get_lines()
        x, y = np.asarray(line.get_xdata()), np.asarray(line.get_ydata())
        (hole,) = np.flatnonzero(np.isnan(y))
        assert x[hole - 1] < 0.3 < 0.6 <= x[hole + 1]  # the break sits in the gap, nothing drawn across it
    plt.close(fig)
    fig = time_figure(run)
    assert "gap" not in fig.get_suptitle() and not any(np.isnan(ax.get_lines()[0].get_ydata()).any()
                                                       for ax in fig.axes[:4])  # fmt: skip
    plt.close(fig)


@pytest.mark.parametrize(("bins", "coarse"), [(40, True), (1440, False)])  # 18 and 0.5 deg bins over 720 deg
def test_binned_cycles(bins: int, coarse: bool) -> None:
    res = 720.0 / bins
    angle = (np.arange(bins) + 0.5) * res
    fields = ("crank_deg", "Fx_N", "Fy_N", "x_m", "y_m")
    cycles = [np.column_stack([angle, np.sin(np.radians(angle)) * k, np.cos(np.radians(angle)), angle * 1e-9,
                               angle * 1e-6]) for k in (1.0, 2.0)]  # fmt: skip
    fig = cycles_figure("run", fields, cycles, "piston/cycle")
    assert (NOTE in fig.get_suptitle()) == coarse
    plt.close(fig)


@pytest.mark.parametrize(("samples", "coarse"), [(40, True), (1440, False)])
def test_solution_figure(samples: int, coarse: bool) -> None:
    sol = pv.solve(pv.load_preset("moto_127cc"), model="squeeze", method="time", periods=1,
                   samples_per_period=samples)  # fmt: skip
    fig = solution_figure(sol)
    assert (NOTE in fig.get_suptitle()) == coarse, fig.get_suptitle()
    plt.close(fig)


@pytest.mark.parametrize(("rate_hz", "coarse"), [(1000.0, True), (36000.0, False)])
def test_recording_report(tmp_path: Path, rate_hz: float, coarse: bool) -> None:
    path = tmp_path / "run.mcap"
    write_joint_state_bag(path, int(rate_hz * 0.2), rate_hz=rate_hz, rpm=3000.0)
    report = recording_report(path, None)
    series = [f for f in report.figures if f.x_label == "time [s]"]
    assert series and all((NOTE in f.note) == coarse for f in series), [f.note for f in series]
    if coarse:
        assert all(f.note.startswith("18 deg CA per sample") for f in series)
