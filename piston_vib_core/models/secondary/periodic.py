"""Periodic steady state of the `secondary` model: the core's cycle driver with the model's measure.

One machinery for every model: `cyclic.run_to_steady_state` repeats one 720 deg cycle of input on
one stream (its state, film fraction included, carried from cycle to cycle) until the change from one
cycle to the next is at most `periodic_tol_ratio` or `max_cycles` have run. The secondary's measure
(`skirt_end_change_ratio`) is max over the cycle's samples of |e_t(n) - e_t(n-1)| and
|e_b(n) - e_b(n-1)|, over the clearance: the lateral motion of both skirt ends, which fixes the tilt
too, in the unit `periodic_tol_ratio` has for the squeeze model (x over the clearance). The cycle's
FMEP and transverse kinetic energy are reported per cycle (`history`), not tested: they follow the
motion (a run converged to 1e-4 c moves them by less than 0.1 %).

The offline cycle starts at th = -360 deg (the intake stroke's start, at rest and centred), so each
driver cycle is one of the stream's cycle blocks (720 deg from -360 deg, `cycle.CycleTracker`). A
block is complete once the next cycle has begun and no crossing begun in it is still open;
`close_cycle_block` feeds the following cycle's first samples to the stream until it is.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ...core_types import StreamInput, StreamOutput
from ...cyclic import CycleExcitation, Measure, SteadyStateReport, SteadyStateRun, run_to_steady_state
from ...errors import PistonVibWarning
from .params import SecondaryParams
from .stream import SecondaryStream

FloatArray = NDArray[np.float64]
START_DEG = -360.0  # offline runs start here, at rest and centred
_CLOSE_CHUNK = 16  # samples fed per call while closing a cycle block (any size gives the same block)


class SecondarySteadyStateWarning(PistonVibWarning, RuntimeWarning):
    """The secondary model found no periodic steady state within max_cycles (the result is the last cycle)."""


def skirt_end_change_ratio(clearance_m: float) -> Measure:
    """max over the samples of |e_t(n) - e_t(n-1)| and |e_b(n) - e_b(n-1)|, over the clearance."""
    if not clearance_m > 0:
        raise ValueError("clearance_m must be > 0")

    def measure(previous: StreamOutput, current: StreamOutput) -> float:
        top = np.abs(current.extra["e_top_m"] - previous.extra["e_top_m"]).max()
        bottom = np.abs(current.extra["e_bottom_m"] - previous.extra["e_bottom_m"]).max()
        return float(max(top, bottom)) / clearance_m

    measure.__doc__ = f"max |e_top_n - e_top_(n-1)|, |e_bottom_n - e_bottom_(n-1)| / {clearance_m:g} m (the clearance)"
    return measure


def close_cycle_block(stream: SecondaryStream, following: StreamInput, index: int) -> dict[str, Any]:
    """The block of cycle `index` (the stream's last, just fed): the `following` samples are fed until
    the tracker completes it (ValueError if they do not suffice)."""
    blocks = {b["cycle"]: b for b in stream.pop_cycle_summaries()}
    k = 0
    while index not in blocks:
        if k >= following.t_s.size:
            raise ValueError(f"cycle {index} is still open after {k} more samples")
        part = slice(k, k + _CLOSE_CHUNK)
        stream.process(
            following.t_s[part],
            following.theta_rad[part],
            following.torque_n_m[part],
            None if following.omega_rad_s is None else following.omega_rad_s[part],
            None if following.pressure_pa is None else following.pressure_pa[part],
        )
        blocks.update({b["cycle"]: b for b in stream.pop_cycle_summaries()})
        k += _CLOSE_CHUNK
    return blocks[index]


@dataclass
class SecondaryRun:
    """A secondary steady-state run: the driver's result, the last cycle's block and every block."""

    run: SteadyStateRun
    cycle: dict[str, Any]
    blocks: dict[int, dict[str, Any]]

    @property
    def stream(self) -> SecondaryStream:
        return self.run.stream  # type: ignore[return-value]


def run_secondary_to_steady_state(
    make: Callable[[], SecondaryStream],
    excitation: CycleExcitation,
    clearance_m: float,
    tolerance: float,
    max_cycles: int,
) -> SecondaryRun:
    """`cyclic.run_to_steady_state` with `skirt_end_change_ratio(clearance_m)`, then the last cycle's block
    (with `cycles_used`, `final_change_ratio`, `converged`). The excitation's first sample must be at
    -360 deg (mod 720) for driver cycles to be cycle blocks."""
    run = run_to_steady_state(make, excitation, skirt_end_change_ratio(clearance_m), tolerance, max_cycles)
    stream: SecondaryStream = run.stream  # type: ignore[assignment]
    last = run.report.cycles - 1  # the tracker numbers the first cycle 0
    blocks = {b["cycle"]: b for b in stream.pop_cycle_summaries()}
    if last not in blocks:
        blocks[last] = close_cycle_block(stream, excitation.cycle(run.report.cycles), last)
    stream.save_film_table()
    block = dict(blocks[last])
    block["cycles_used"] = run.report.cycles
    block["final_change_ratio"] = run.report.change if math.isfinite(run.report.change) else None
    block["converged"] = run.report.converged
    return SecondaryRun(run, block, blocks)


@dataclass
class PeriodicResult:
    """The last complete cycle: per-sample arrays, its cycle block, and how the run got there."""

    samples: dict[str, FloatArray]
    cycle: dict[str, Any]
    converged: bool
    cycles_used: int
    history: list[dict[str, float]] = field(default_factory=list)
    warning: str | None = None
    stream: SecondaryStream | None = None
    report: SteadyStateReport | None = None


def _pressure_fn(
    pressure: Callable[[FloatArray], ArrayLike] | ArrayLike, samples_per_cycle: int
) -> Callable[[FloatArray], FloatArray]:
    if callable(pressure):
        fn = pressure
        return lambda th: np.asarray(fn(th), dtype=float)
    values = np.asarray(pressure, dtype=float)
    if values.shape != (samples_per_cycle,) or not np.all(np.isfinite(values)):
        raise ValueError(
            f"pressure samples: need {samples_per_cycle} finite values at th = -360 + k 720/{samples_per_cycle} deg"
        )
    step = 4.0 * math.pi / samples_per_cycle

    def sampled(th: FloatArray) -> FloatArray:
        k = np.round((np.asarray(th) + 2.0 * math.pi) / step).astype(np.int64) % samples_per_cycle
        return np.asarray(values[k])

    return sampled


def engine_cycle(
    rpm: float, pressure: Callable[[FloatArray], ArrayLike] | ArrayLike, samples_per_cycle: int
) -> CycleExcitation:
    """One 720 deg cycle at constant `rpm` from th = -360 deg, cylinder pressure given (torque unused: 0)."""
    if not (math.isfinite(rpm) and rpm > 0):
        raise ValueError(f"rpm={rpm!r}: must be a finite number > 0")
    if samples_per_cycle < 16:
        raise ValueError("samples_per_cycle must be >= 16")
    omega = rpm * 2.0 * math.pi / 60.0
    th = math.radians(START_DEG) + np.arange(samples_per_cycle) * (4.0 * math.pi / samples_per_cycle)
    t = (th - th[0]) / omega
    p = _pressure_fn(pressure, samples_per_cycle)(np.asarray(th, np.float64))
    n = samples_per_cycle
    return CycleExcitation.from_arrays(t, th, np.zeros(n), 4.0 * math.pi / omega, 4.0 * math.pi, np.full(n, omega), p)


def periodic_steady_state_secondary(
    params: SecondaryParams,
    rpm: float,
    pressure: Callable[[FloatArray], ArrayLike] | ArrayLike,
    samples_per_cycle: int = 1440,
    *,
    cache_dir: str | Path | None = None,
    tolerance_scale: float | None = None,
    keep_stream: bool = False,
) -> PeriodicResult:
    """Repeat 720 deg cycles at `rpm` until periodic (see the module docstring).

    `pressure`: absolute cylinder pressure [Pa], a function of the cycle angle [rad] after firing TDC, or
    `samples_per_cycle` values at th = -360 + k 720 / samples_per_cycle deg. Returns the last complete
    cycle's per-sample outputs (`t_s`, `theta_rad`, the StreamOutput fields and every `extra`), its
    cycle block with `cycles_used` and `final_change_ratio` (max |delta e| / c), and the change history.
    """
    excitation = engine_cycle(rpm, pressure, samples_per_cycle)
    res = run_secondary_to_steady_state(
        lambda: SecondaryStream(params, cache_dir=cache_dir, tolerance_scale=tolerance_scale),
        excitation,
        params.clearance_m,
        params.periodic_tol_ratio,
        params.max_cycles,
    )
    out = res.run.output
    samples: dict[str, FloatArray] = {
        "t_s": out.t_s,
        "theta_rad": res.run.inputs.theta_rad,
        "fx_n": out.fx_n,
        "fy_n": out.fy_n,
        "x_m": out.x_m,
        "y_m": out.y_m,
        "vx_m_per_s": out.vx_m_per_s,
        "vy_m_per_s": out.vy_m_per_s,
        **out.extra,
    }
    report = res.run.report
    history = []
    for n, change in enumerate(report.changes, start=2):
        blk = res.blocks.get(n - 1, {})
        history.append(
            {
                "cycle": n,
                "change_ratio": change,
                "fmep_pa": blk.get("fmep_pa", math.nan),
                "transverse_kinetic_energy_j": blk.get("transverse_kinetic_energy_j", math.nan),
            }
        )
    warning = None
    if not report.converged:
        warning = (
            f"secondary: no periodic steady state after {report.cycles} cycles: the last change "
            f"{report.change:.3g} of the clearance exceeds periodic_tol_ratio {report.tolerance:.3g}"
        )
        warnings.warn(SecondarySteadyStateWarning(warning), stacklevel=2)
    return PeriodicResult(
        samples,
        res.cycle,
        report.converged,
        report.cycles,
        history,
        warning,
        res.stream if keep_stream else None,
        report,
    )
