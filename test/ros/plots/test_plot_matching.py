"""plots/matching.py: outputs matched to their input samples by stamp, binned over the cycle when needed."""

from __future__ import annotations

import math

import numpy as np

from piston_vib_ros.plots.matching import CYCLE_FIELDS, bin_cycles, match_inputs
from piston_vib_ros.plots.recording import RecordedRun
from piston_vib_ros.replay.cycles import CycleSettings


def _run(n: int) -> RecordedRun:
    stamp = np.arange(n, dtype=np.int64) * 1_000_000 + 5
    ramp = np.arange(n, dtype=float)
    return RecordedRun("r", stamp, ramp, 2 * ramp, 3 * ramp, 4 * ramp)


def test_outputs_take_the_angle_of_the_input_with_their_stamp() -> None:
    run = _run(6)
    in_stamp = run.stamp_ns[[4, 0, 2, 1, 5]]  # shuffled, sample 3 has no input
    in_theta = np.array([0.4, 0.0, 0.2, 0.1, 1e20])  # sample 5's angle is a glitch
    in_pressure = np.array([np.nan, np.nan, 2e5, np.nan, np.nan])
    m = match_inputs(run, in_stamp, in_theta, in_pressure)
    assert m.samples == 4 and m.has_pressure
    assert m.run.stamp_ns.tolist() == run.stamp_ns[[0, 1, 2, 4]].tolist()
    assert m.run.theta_rad is not None and m.run.theta_rad.tolist() == [0.0, 0.1, 0.2, 0.4]
    assert m.run.fx_n.tolist() == [0.0, 1.0, 2.0, 4.0]


def test_no_inputs_match_nothing_and_without_pressure_says_so() -> None:
    run = _run(3)
    empty = match_inputs(run, np.zeros(0, np.int64), np.zeros(0), np.zeros(0))
    assert empty.samples == 0 and not empty.has_pressure
    m = match_inputs(run, run.stamp_ns, np.zeros(3), np.full(3, np.nan))
    assert m.samples == 3 and not m.has_pressure


def test_binning_gives_one_table_per_complete_cycle() -> None:
    n = 3 * 360 + 1
    stamp = np.arange(n, dtype=np.int64) * 1_000_000
    theta = np.radians(np.arange(n, dtype=float)) % (2 * math.pi)
    run = RecordedRun("r", stamp, np.ones(n), np.ones(n), np.ones(n), np.ones(n), theta, np.full(n, np.nan))
    tables = bin_cycles(CycleSettings(360.0, 10.0, 0.0), match_inputs(run, stamp, theta, np.full(n, np.nan)))
    assert len(tables) >= 2
    assert all(t.shape[1] == len(CYCLE_FIELDS) for t in tables)
