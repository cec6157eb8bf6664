"""What `piston-vib plot` draws over the engine cycle, from a recording's outputs and inputs.

`match_inputs`: the crank angle (and pressure) of each output sample is the one of the input
sample with the same stamp (an output without one, or with an angle outside the model's limits,
is left out of the crank-angle figures). `bin_cycles`: when the recording has no piston/cycle
topic, the matched outputs binned over crank angle here, as the node does (replay/cycles.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from piston_vib_core.core_types import in_limits
from piston_vib_ros.plots.recording import RecordedRun
from piston_vib_ros.replay.cycles import CycleSettings

CYCLE_FIELDS = ("crank_deg", "t_s", "Fx_N", "Fy_N", "x_m", "y_m")


@dataclass(frozen=True)
class MatchedRun:
    """The outputs that found their input sample, with its crank angle and pressure."""

    run: RecordedRun
    has_pressure: bool  # some matched input carries a finite cylinder pressure

    @property
    def samples(self) -> int:
        return int(self.run.stamp_ns.size)


def match_inputs(
    run: RecordedRun,
    in_stamp_ns: NDArray[np.int64],
    in_theta_rad: NDArray[np.float64],
    in_pressure_pa: NDArray[np.float64],
) -> MatchedRun:
    """The outputs of `run` matched to the input samples by stamp (see the module docstring)."""
    order = np.argsort(in_stamp_ns, kind="stable")
    stamp, theta, pressure = in_stamp_ns[order], in_theta_rad[order], in_pressure_pa[order]
    if stamp.size:
        pos = np.minimum(np.searchsorted(stamp, run.stamp_ns), stamp.size - 1)
        ok = (stamp[pos] == run.stamp_ns) & in_limits("theta_rad", theta[pos])  # a glitched angle: one bad sample
    else:
        pos = np.zeros(run.stamp_ns.size, np.intp)
        ok = np.zeros(run.stamp_ns.size, bool)
    p = pressure[pos[ok]] if stamp.size else np.zeros(0)
    matched = RecordedRun(
        run.name, run.stamp_ns[ok], run.fx_n[ok], run.fy_n[ok], run.x_m[ok], run.y_m[ok],
        theta[pos[ok]] if stamp.size else np.zeros(0), p,
    )  # fmt: skip
    return MatchedRun(matched, bool(ok.any() and np.isfinite(p).any()))


def bin_cycles(settings: CycleSettings, matched: MatchedRun) -> list[NDArray[np.float64]]:
    """The complete cycles of the matched outputs binned over crank angle (columns CYCLE_FIELDS)."""
    from piston_vib_ros.replay.cycles import CycleBinner

    run = matched.run
    assert run.theta_rad is not None
    binner = CycleBinner(settings, max_gap_s=0.5)
    done = binner.add(run.stamp_ns, run.theta_rad, [run.fx_n, run.fy_n, run.x_m, run.y_m])
    return [c.table for c in done]
