"""Periodic steady state of the `secondary` model at constant crank speed (docs/secondary.md, section 6).

Offline start: at rest, centred, at th = -180 deg (the start of compression); the stream runs the rest of
that cycle (a 540 deg lead-in) and then whole 720 deg cycles from th = -360 deg. After each complete cycle
n >= 2 it is compared with cycle n - 1: converged when max over th of |e_t(n) - e_t(n-1)| and
|e_b(n) - e_b(n-1)| is below `periodic_tol_ratio` c, the cycle's FMEP and transverse kinetic energy changed
by less than 1 % (TKE: of the larger of the two; both below 1e-12 J counts as equal), and, for jfo,
the film fraction at the cycle's end changed by less than 0.01 at every node. A run that has not
converged after `max_cycles` complete cycles returns its last cycle with `converged` false and a warning.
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

from .params import SecondaryParams
from .stream import SecondaryStream

FloatArray = NDArray[np.float64]
TKE_FLOOR_J = 1e-12
RELATIVE_CHANGE = 0.01
THETA_CHANGE = 0.01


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


def periodic_steady_state_secondary(
    params: SecondaryParams,
    rpm: float,
    pressure: Callable[[FloatArray], ArrayLike] | ArrayLike,
    samples_per_cycle: int = 1440,
    *,
    cache_dir: str | Path | None = None,
    tolerance_scale: float = 1.0,
    keep_stream: bool = False,
) -> PeriodicResult:
    """Repeat 720 deg cycles at `rpm` until periodic (see the module docstring).

    `pressure`: absolute cylinder pressure [Pa], a function of the cycle angle [rad] after firing TDC, or
    `samples_per_cycle` values at th = -360 + k 720 / samples_per_cycle deg. Returns the last complete
    cycle's per-sample outputs (`t_s`, `theta_rad`, the StreamOutput fields and every `extra`), its
    cycle block with `cycles_used` and `final_change_ratio` (max |delta e| / c), and the change history.
    """
    if not (math.isfinite(rpm) and rpm > 0):
        raise ValueError(f"rpm={rpm!r}: must be a finite number > 0")
    if samples_per_cycle < 16 or samples_per_cycle % 4:
        raise ValueError("samples_per_cycle must be a multiple of 4, >= 16 (the lead-in starts at -180 deg)")
    pfun = _pressure_fn(pressure, samples_per_cycle)
    stream = SecondaryStream(params, cache_dir=cache_dir, tolerance_scale=tolerance_scale)
    omega = rpm * 2.0 * math.pi / 60.0
    step = 4.0 * math.pi / samples_per_cycle
    c = params.clearance_m
    jfo = params.cavitation_model == "jfo"

    def feed(k0: int, k1: int) -> dict[str, FloatArray]:
        """Samples k0..k1-1 of the run (k = 0 at th = -180 deg)."""
        k = np.arange(k0, k1)
        th = np.asarray(-math.pi + k * step, dtype=float)
        t = (th + math.pi) / omega
        out = stream.process(t, th, np.zeros(k.size), np.full(k.size, omega), pfun(th))
        d: dict[str, FloatArray] = {"t_s": out.t_s, "theta_rad": th, "fx_n": out.fx_n, "fy_n": out.fy_n, "x_m": out.x_m,
             "y_m": out.y_m, "vx_m_per_s": out.vx_m_per_s, "vy_m_per_s": out.vy_m_per_s}  # fmt: skip
        d.update(out.extra)
        return d

    lead = 3 * samples_per_cycle // 4
    feed(0, lead)
    k = lead
    prev: tuple[dict[str, FloatArray], dict[str, Any], FloatArray | None] | None = None
    history: list[dict[str, float]] = []
    max_cycles = params.max_cycles
    blocks: dict[int, dict[str, Any]] = {}
    for n in range(1, max_cycles + 1):
        arrays = feed(k, k + samples_per_cycle)
        k += samples_per_cycle
        theta_end = None if not jfo else np.array(stream.film.theta, copy=True)
        # close cycle n: feed the next cycle's samples until its block is out (chunking changes nothing)
        while n not in blocks:
            for blk in stream.pop_cycle_summaries():
                blocks[blk["cycle"]] = blk
            if n in blocks:
                break
            feed(k, k + 1)
            k += 1
        block = blocks[n]
        if prev is not None:
            pa, pb, pt = prev
            de = max(float(np.abs(arrays["e_top_m"] - pa["e_top_m"]).max()),
                     float(np.abs(arrays["e_bottom_m"] - pa["e_bottom_m"]).max())) / c  # fmt: skip
            f0, f1 = pb["fmep_pa"], block["fmep_pa"]
            t0, t1 = pb["transverse_kinetic_energy_j"], block["transverse_kinetic_energy_j"]
            dfmep = abs(f1 - f0) / max(abs(f1), 1e-300)
            big = max(t0, t1)
            dtke = 0.0 if big < TKE_FLOOR_J else abs(t1 - t0) / big
            dtheta = float(np.abs(theta_end - pt).max()) if (theta_end is not None and pt is not None) else 0.0
            history.append({"cycle": n, "change_ratio": de, "fmep_change": dfmep, "tke_change": dtke,
                            "film_fraction_change": dtheta})  # fmt: skip
            ok = (de < params.periodic_tol_ratio and dfmep < RELATIVE_CHANGE and dtke < RELATIVE_CHANGE
                  and dtheta < THETA_CHANGE)  # fmt: skip
            if ok:
                return _result(stream, arrays, block, True, n, history, None, keep_stream)
        prev = (arrays, block, theta_end)
    last = history[-1] if history else None
    msg = f"secondary: no periodic steady state after {max_cycles} cycles (last change {last})"
    warnings.warn(msg, RuntimeWarning, stacklevel=2)
    assert prev is not None
    return _result(stream, prev[0], prev[1], False, max_cycles, history, msg, keep_stream)


def _result(
    stream: SecondaryStream,
    arrays: dict[str, FloatArray],
    block: dict[str, Any],
    converged: bool,
    n: int,
    history: list[dict[str, float]],
    warning: str | None,
    keep: bool,
) -> PeriodicResult:
    stream.save_film_table()
    block = dict(block)
    block["cycles_used"] = n
    block["final_change_ratio"] = history[-1]["change_ratio"] if history else None
    block["converged"] = converged
    return PeriodicResult(arrays, block, converged, n, history, warning, stream if keep else None)
