"""The dynamics node's logic without ROS: validate crank samples, keep time, run the model.

The live node (`dynamics_node`) and offline replay (`commands.replay`) both push their samples
through a `DynamicsPipeline`, so a replayed run reproduces the live one exactly. Pure Python
and numpy: unit-testable without a ROS graph (the nav2_simple_commander split).

Per batch of samples (arrays of equal length, stamps in integer nanoseconds):
- rows with NaN or Inf in any field are dropped (`non_finite`), and so are rows with a value
  beyond what an engine gives (`out_of_range`: piston_vib_core.core_types.INPUT_LIMITS, e.g. an
  effort of 1e200 or an angle of 1e20 deg: a glitch, not a state to solve);
- rows whose stamp is not after the last accepted one are dropped (`stamp_not_increasing`):
  backwards or repeated stamps would ask the solver to go back in time; but a jump back by
  more than `max_gap_s` is a new run (a bench restarted its clock, a log looped) and restarts
  the state with a new origin (`stamp_jump_restarts`, the sample is kept);
- a gap longer than `max_gap_s` since the last accepted sample restarts the state from rest
  with a new time origin (`gap_restarts`, the sample itself is kept): after a bench pause, the
  old state means nothing;
- the solver runs in float seconds from the stream's origin, t = (stamp - origin) * 1e-9,
  because float seconds since the epoch resolve only ~0.2 us.
Nothing invalid ever reaches the model, so its outputs are always finite. The time rules are
written once (`_verdict`, `_start_run`); the one-sample path (`process_one`) and the array path
(`process`) both apply them.

A run that leaves the model's range of validity (piston_vib_core.results.validity: the seed model
beyond the clearance or the stroke, or fed cylinder pressure) adds one event starting with
`validity.WARNING_PREFIX`, once per parameter set: the node logs it as a warning, replay prints it.
"""

from __future__ import annotations

import copy
import itertools
import math
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from piston_vib_core.core_types import in_limits, limit_problem
from piston_vib_core.params import PistonParams
from piston_vib_core.results.validity import ValidityMonitor
from piston_vib_core.stream import PistonStream, StreamOutput, make_stream

DROP_REASONS = ("non_finite", "out_of_range", "stamp_not_increasing")


@dataclass
class PipelineResult:
    """Outputs for the accepted samples of one batch (rows match `stamp_ns`)."""

    stamp_ns: NDArray[np.int64]
    output: StreamOutput
    dropped: dict[str, int] = field(default_factory=dict)
    events: list[str] = field(default_factory=list)
    index: NDArray[np.intp] = field(default_factory=lambda: np.empty(0, dtype=np.intp))  # accepted input rows

    def __len__(self) -> int:
        return int(self.stamp_ns.size)


class DynamicsPipeline:
    """Validated, time-keeping front end of a core model stream."""

    def __init__(self, params: PistonParams, model: str = "seed", max_gap_s: float = 0.5):
        if not max_gap_s > 0:
            raise ValueError(f"max_gap_s={max_gap_s!r}: must be > 0")
        self.max_gap_s = float(max_gap_s)
        self.counters: Counter[str] = Counter()
        self.last_events: list[str] = []
        self.origin_ns: int | None = None
        self.last_stamp_ns: int | None = None
        self.model = model
        self._blocks: list[dict[str, Any]] = []
        self._slaps: list[dict[str, Any]] = []
        self.set_params(params, model)

    def set_params(self, params: PistonParams, model: str | None = None) -> None:
        """Swap parameters (and model); the state restarts from rest at the next sample."""
        stream: PistonStream = make_stream(params, model or self.model)
        if hasattr(self, "stream"):
            self._collect()
        self.params = params
        self.model = stream.model
        self.stream = stream
        self.validity = ValidityMonitor(params, stream.model)
        self.reset()

    def snapshot(self) -> object:
        """The whole mutable state (stream, time keeping, counters, validity, pending blocks), for `restore`."""
        state = (self.stream, self.origin_ns, self.last_stamp_ns, self.counters, self.last_events, self.validity,
                 self._blocks, self._slaps)  # fmt: skip
        return copy.deepcopy(state)

    def restore(self, snapshot: object) -> None:
        """Back to the state `snapshot()` saw (used to redo a call message by message)."""
        state: tuple[Any, ...] = copy.deepcopy(snapshot)  # type: ignore[arg-type]
        (self.stream, self.origin_ns, self.last_stamp_ns, self.counters, self.last_events, self.validity,
         self._blocks, self._slaps) = state  # fmt: skip

    def reset(self) -> None:
        self.last_events = []
        self._collect()
        self.stream.reset()
        self.origin_ns = None
        self.last_stamp_ns = None

    # -- the secondary model's cycle blocks and slap events, on the stamp clock ---------------------
    def _collect(self, flush: bool = True) -> None:
        """Take the stream's completed cycle blocks and slap events (the secondary model's; others have
        none) with their times as stamps [ns]: `stamp_ns` (the block's end, the event's impact) and, for
        a block, `final_stamp_ns` (the sample that completed it). Done before any reset, since the
        stream's times are relative to this run's origin. flush=False: only what the stream has tracked
        (its `step` tracks samples a few at a time; the live node asks after every sample)."""
        blocks = getattr(self.stream, "pop_cycle_summaries", None)
        if blocks is None or self.origin_ns is None:
            return
        origin = self.origin_ns
        for blk in blocks(flush=flush):
            blk["stamp_ns"] = origin + round(blk["end_t_s"] * 1e9)
            blk["final_stamp_ns"] = origin + round(blk["final_t_s"] * 1e9)
            self._blocks.append(blk)
        for ev in self.stream.pop_events(flush=flush):  # type: ignore[attr-defined]
            ev["stamp_ns"] = origin + round(ev["t_s"] * 1e9)
            self._slaps.append(ev)

    def pop_cycle_blocks(self, flush: bool = True) -> list[dict[str, Any]]:
        """Cycle blocks completed since the last call (secondary model; see `_collect`)."""
        self._collect(flush)
        out, self._blocks = self._blocks, []
        return out

    def pop_slap_events(self, flush: bool = True) -> list[dict[str, Any]]:
        """Slap events found since the last call (secondary model; see `_collect`)."""
        self._collect(flush)
        out, self._slaps = self._slaps, []
        return out

    # -- the rules, once ------------------------------------------------------------------------
    def _verdict(self, stamp: int) -> str:
        """What the time rules say of a finite sample at `stamp` (int ns), against the last
        accepted one: "first" (no run yet), "next", "gap" (after more than max_gap_s: restart
        from rest), "jump" (back by more than max_gap_s: a new run) or "stamp_not_increasing"
        (backwards or repeated within max_gap_s: dropped)."""
        last = self.last_stamp_ns
        if last is None:
            return "first"
        if stamp <= last:
            return "jump" if last - stamp > self._gap_ns else "stamp_not_increasing"
        return "gap" if stamp - last > self._gap_ns else "next"

    def _start_run(self, verdict: str, stamp: int, events: list[str]) -> None:
        """Act on a "first", "gap" or "jump" verdict: count it, say so, restart from rest at `stamp`."""
        if verdict == "gap":
            gap_s = (stamp - int(self.last_stamp_ns)) * 1e-9  # type: ignore[arg-type]
            events.append(f"gap of {gap_s:.3f} s > max_gap_s {self.max_gap_s:g} s: state restarted from rest")
            self.counters["gap_restarts"] += 1
        elif verdict == "jump":
            back_s = (int(self.last_stamp_ns) - stamp) * 1e-9  # type: ignore[arg-type]
            events.append(
                f"stamps jumped back {back_s:.3f} s (> max_gap_s {self.max_gap_s:g} s): new run, state restarted"
            )
            self.counters["stamp_jump_restarts"] += 1
        self._collect()
        self.stream.reset()
        self.origin_ns = stamp

    @property
    def _gap_ns(self) -> int:
        return int(self.max_gap_s * 1e9)

    # -- one sample, plain floats (the live node) -------------------------------------------------
    def process_one(
        self,
        stamp_ns: int,
        theta_rad: float,
        torque_n_m: float,
        omega_rad_s: float | None = None,
        pressure_pa: float | None = None,
    ) -> tuple[float, float, float, float, float, float] | str:
        """One sample, plain floats: (fx, fy, x, y, vx, vy), or the drop reason as a string.

        The same rules as `process` (`_verdict`), without numpy's per-call overhead (the live
        node's single-message path). A restart is counted and listed in `last_events`.
        """
        step = getattr(self.stream, "step", None)
        if step is None:  # a model without a scalar path: go through the array path
            res = self.process([stamp_ns], [theta_rad], [torque_n_m], None if omega_rad_s is None else [omega_rad_s],
                               None if pressure_pa is None else [pressure_pa])  # fmt: skip
            self.last_events = res.events
            if not len(res):
                return next(iter(res.dropped))
            o = res.output
            return (float(o.fx_n[0]), float(o.fy_n[0]), float(o.x_m[0]), float(o.y_m[0]),
                    float(o.vx_m_per_s[0]), float(o.vy_m_per_s[0]))  # fmt: skip
        self.last_events = []
        if not (
            math.isfinite(theta_rad)
            and math.isfinite(torque_n_m)
            and (omega_rad_s is None or math.isfinite(omega_rad_s))
            and (pressure_pa is None or math.isfinite(pressure_pa))
        ):
            self.counters["non_finite"] += 1
            return "non_finite"
        if (
            limit_problem("theta_rad", theta_rad)
            or limit_problem("torque_n_m", torque_n_m)
            or (omega_rad_s is not None and limit_problem("omega_rad_s", omega_rad_s))
            or (pressure_pa is not None and limit_problem("pressure_pa", pressure_pa))
        ):
            self.counters["out_of_range"] += 1
            return "out_of_range"
        stamp = int(stamp_ns)
        verdict = self._verdict(stamp)
        if verdict == "stamp_not_increasing":
            self.counters[verdict] += 1
            return verdict
        if verdict != "next":
            self._start_run(verdict, stamp, self.last_events)
        out: tuple[float, float, float, float, float, float] = step(
            (stamp - self.origin_ns) * 1e-9,  # type: ignore[operator]  # set by the first sample's _start_run
            theta_rad,
            torque_n_m,
            omega_rad_s,
            pressure_pa,
        )
        self.last_stamp_ns = stamp
        self.counters["accepted"] += 1
        if not self.validity.warned and (warning := self.validity.update_one(out[2], out[3], pressure_pa is not None)):
            self.last_events.append(warning)
        return out

    # -- arrays (replay, batches) -------------------------------------------------------------------
    def process(
        self,
        stamp_ns: ArrayLike,
        theta_rad: ArrayLike,
        torque_n_m: ArrayLike,
        omega_rad_s: ArrayLike | None = None,
        pressure_pa: ArrayLike | None = None,
    ) -> PipelineResult:
        """Validate and solve a batch: the rules of `_verdict` row by row (see the module docstring).

        The rows are classified in one vectorised test when no rule fires (every row finite,
        the first one a "first" or "next", the others strictly rising within max_gap_s: the
        usual case), else one by one through `_verdict`.
        """
        stamps = np.atleast_1d(np.asarray(stamp_ns, dtype=np.int64))
        cols = {
            "theta_rad": theta_rad,
            "torque_n_m": torque_n_m,
            "omega_rad_s": omega_rad_s,
            "pressure_pa": pressure_pa,
        }
        arrays: dict[str, NDArray[np.float64]] = {}
        ok = np.ones(stamps.size, dtype=bool)
        finite = np.ones(stamps.size, dtype=bool)
        for name, value in cols.items():
            if value is None:
                continue
            arr = np.atleast_1d(np.asarray(value, dtype=float))
            if arr.shape != stamps.shape:
                raise ValueError(f"{name} has shape {arr.shape}, stamps have {stamps.shape}")
            arrays[name] = arr
            finite &= np.isfinite(arr)
            ok &= in_limits(name, arr)  # False for NaN and Inf too
        dropped: Counter[str] = Counter()
        if (n_bad := int(stamps.size - ok.sum())) > 0:
            n_nan = int(stamps.size - finite.sum())
            for reason, n in (("non_finite", n_nan), ("out_of_range", n_bad - n_nan)):
                if n:
                    dropped[reason] = n
        # starts: (row, verdict) of each run start among the accepted rows
        if stamps.size == 0:
            idx, starts = np.empty(0, np.intp), []
        elif not n_bad and self._verdict(int(stamps[0])) in ("first", "next") and _rising_within(stamps, self._gap_ns):
            first = self._verdict(int(stamps[0]))
            idx, starts = np.arange(stamps.size), ([(0, first)] if first == "first" else [])
        else:
            idx, starts = self._classify(stamps, ok, dropped)
        for reason, n in dropped.items():
            self.counters[reason] += n
        events: list[str] = []
        if idx.size == 0:
            return PipelineResult(stamps[:0], StreamOutput.empty(), dict(dropped), events, idx)
        kept_stamps = stamps[idx]
        kept = {k: v[idx] for k, v in arrays.items()}
        bounds = [k for k, _ in starts] + [idx.size]
        if not starts or starts[0][0] != 0:
            bounds = [0, *bounds]
        verdicts = dict(starts)
        outputs: list[StreamOutput] = []
        for lo, hi in itertools.pairwise(bounds):
            if lo in verdicts:
                self._start_run(verdicts[lo], int(kept_stamps[lo]), events)
            seg = slice(lo, hi)
            t = (kept_stamps[seg] - int(self.origin_ns)).astype(float) * 1e-9  # type: ignore[arg-type]
            outputs.append(
                self.stream.process(
                    t,
                    kept["theta_rad"][seg],
                    kept["torque_n_m"][seg],
                    kept["omega_rad_s"][seg] if "omega_rad_s" in kept else None,
                    kept["pressure_pa"][seg] if "pressure_pa" in kept else None,
                )
            )
            self.last_stamp_ns = int(kept_stamps[hi - 1])
        self.counters["accepted"] += int(idx.size)
        result = _concat(outputs)
        if not self.validity.warned and (
            warning := self.validity.update(result.x_m, result.y_m, "pressure_pa" in kept)
        ):
            events.append(warning)
        return PipelineResult(kept_stamps, result, dict(dropped), events, idx)

    def _classify(
        self, stamps: NDArray[np.int64], finite: NDArray[np.bool_], dropped: Counter[str]
    ) -> tuple[NDArray[np.intp], list[tuple[int, str]]]:
        """Rows accepted by `_verdict` and where runs start (index into the accepted rows).

        Walks the rows with `last_stamp_ns` moving as rows are accepted, then puts it back: the
        state changes happen when the runs are solved."""
        saved = self.last_stamp_ns
        accepted: list[int] = []
        starts: list[tuple[int, str]] = []
        try:
            for i in np.flatnonzero(finite).tolist():
                stamp = int(stamps[i])
                verdict = self._verdict(stamp)
                if verdict == "stamp_not_increasing":
                    dropped[verdict] += 1
                    continue
                if verdict != "next":
                    starts.append((len(accepted), verdict))
                accepted.append(i)
                self.last_stamp_ns = stamp
        finally:
            self.last_stamp_ns = saved
        return np.asarray(accepted, np.intp), starts


def _rising_within(stamps: NDArray[np.int64], gap_ns: int) -> bool:
    """Every row after the first a "next" of the one before: strictly rising, steps <= gap_ns."""
    if stamps.size < 2:
        return True
    steps = np.diff(stamps)
    return bool((steps > 0).all() and (steps <= gap_ns).all())


def _concat(outputs: list[StreamOutput]) -> StreamOutput:
    outputs = [o for o in outputs if len(o)] or outputs[:1]
    if len(outputs) == 1:
        return outputs[0]
    names = ("t_s", "fx_n", "fy_n", "x_m", "y_m", "vx_m_per_s", "vy_m_per_s")
    merged = {n: np.concatenate([getattr(o, n) for o in outputs]) for n in names}
    extra_keys = set().union(*(o.extra for o in outputs))
    extra = {k: np.concatenate([o.extra[k] for o in outputs]) for k in extra_keys if all(k in o.extra for o in outputs)}
    return StreamOutput(**merged, extra=extra)
