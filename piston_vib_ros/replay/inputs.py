"""Input messages -> crank sample arrays, with message-level checks (no rclpy import here).

The dynamics node feeds every deserialized input message through an `InputAssembler`; MCAP
replay can do the same with each message's log time as `arrival_ns`, and then gets the same
samples as the live node (pairing and "latest value" depend only on arrival order and times).

What each input becomes (topics.py has the names and layouts):
- JointState: one sample of the configured joint; position = theta [rad], effort = torque
  [N m], velocity = omega [rad/s] (optional: an empty velocity list means "derive it"). Stamp:
  header.stamp; an unstamped message (stamp 0) is stamped on arrival (`stamped_on_arrival`).
- crank/angle + crank/torque (Float64): latest-value pairing, one sample per torque message,
  stamped on the torque's arrival; the angle must have arrived within `stale_after_s`.
- cylinder/pressure (FluidPressure): paired with JointState samples by stamp (header.stamp, 0 =
  on arrival): interpolated between the two that bracket a sample, or the nearest within a
  tolerance, a sample waiting a bounded time for it (pressure_pairing.py has the rule; an
  unpaired sample is dropped and counted `pressure_unpaired`). The angle/torque pair has no stamp of its own and a batch
  without a pressure column has one stamp per row of a block: both take the latest pressure
  if it arrived within `stale_after_s`.
- crank/batch (Float64MultiArray): N rows of BATCH_IN_FIELDS (or ..._WITH_PRESSURE), row-major,
  layout dim[0] = samples (size N), dim[1] = fields (size 4 or 5, label empty or the field
  names comma separated); the t column [s] becomes the stamp, round(t * 1e9) ns, and is echoed
  unchanged in the output batch. Rows with a non-finite t are passed on with theta = NaN, so
  the pipeline drops and counts them with the other non-finite samples.

Single-sample inputs give a `Sample` of plain floats (for `DynamicsPipeline.process_one`: no
numpy per message), a batch gives `Samples` arrays. A message that cannot become samples
raises `Rejected(reason, text)` after counting the reason in `counters`; the caller logs and
drops it. Value-level checks (NaN/Inf, stamp order, gaps) belong to `pipeline.DynamicsPipeline`.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from piston_vib_core.core_types import limit_problem
from piston_vib_core.errors import PistonVibError
from piston_vib_ros import topics
from piston_vib_ros.replay.pressure_pairing import (
    DEFAULT_PAIRING,
    STREAM_SILENT,
    UNPAIRED,
    PairingSettings,
    PressurePairing,
)
from piston_vib_ros.topics import BATCH_IN_FIELDS, BATCH_IN_FIELDS_WITH_PRESSURE

FloatArray = NDArray[np.float64]
# Message-level rejection reasons (the counters' keys).
REJECT_REASONS = (
    "joint_missing",  # JointState without the configured joint
    "length_mismatch",  # JointState position/velocity/effort lengths differ from name's
    "torque_without_angle",  # crank/torque before any crank/angle, or the angle is stale
    "pressure_non_finite",  # FluidPressure NaN/Inf (the previous value stays)
    "pressure_out_of_range",  # FluidPressure beyond what an engine gives (core_types.INPUT_LIMITS; kept as NaN is)
    UNPAIRED,  # a JointState sample with no pressure stamped within the tolerance (pressure_pairing.py)
    "batch_empty",  # no rows
    "batch_ragged",  # data length is not rows x fields
    "batch_layout",  # missing/wrong dims, unknown field count or labels
)
# Counters that note how a solved sample was taken, not a drop.
NOTED = ("stamped_on_arrival", STREAM_SILENT)
_MAX_ABS_T_S = 9.0e9  # int64 nanoseconds reach 9.2e9 s
_LAYOUTS = {len(f): ",".join(f) for f in (BATCH_IN_FIELDS, BATCH_IN_FIELDS_WITH_PRESSURE)}


class Rejected(PistonVibError):
    """A message that cannot be used: `reason` is a REJECT_REASONS key, `text` says why."""

    def __init__(self, reason: str, text: str):
        super().__init__(text)
        self.reason = reason
        self.text = text


@dataclass(slots=True)
class Sample:
    """One crank sample in plain floats, ready for `DynamicsPipeline.process_one`."""

    source: str  # "joint_state" | "pair"
    stamp_ns: int
    theta_rad: float
    torque_n_m: float
    omega_rad_s: float | None = None
    pressure_pa: float | None = None
    cylinder_pressures_pa: list[float | None] | None = None  # an engine's, per cylinder (engine_pressures.py)


@dataclass
class Samples:
    """Crank samples of one batch message, ready for `DynamicsPipeline.process`."""

    source: str  # "batch"
    stamp_ns: NDArray[np.int64]
    theta_rad: FloatArray
    torque_n_m: FloatArray
    omega_rad_s: FloatArray | None = None
    pressure_pa: FloatArray | None = None
    t_column_s: FloatArray | None = None  # batch input: the t values, echoed in the output batch
    cylinder_pressures_pa: list[FloatArray | None] | None = None  # an engine's, per cylinder (engine_pressures.py)

    def __len__(self) -> int:
        return int(self.stamp_ns.size)


def pressure_problem(p: float, topic: str = topics.PRESSURE_TOPIC) -> tuple[str, str] | None:
    """(reason, text) when a FluidPressure value on `topic` cannot be used, else None."""
    if not np.isfinite(p):
        return "pressure_non_finite", f"{topic} {p!r} dropped; keeping the previous value"
    if (problem := limit_problem("pressure_pa", p)) is not None:
        return "pressure_out_of_range", f"{topic} dropped ({problem}); keeping the previous value"
    return None


def fresh_value(held: tuple[float, int] | None, arrival_ns: int, stale_after_s: float) -> float | None:
    """The held (value, arrival [ns]) if it arrived within `stale_after_s` before `arrival_ns`, else None."""
    if held is None or arrival_ns - held[1] > stale_after_s * 1e9:
        return None
    return held[0]


def stamp_to_ns(stamp: Any) -> int:
    """builtin_interfaces/Time -> integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


Handler = Callable[[Any, int], list[Sample] | Samples | None]


def _with_pressure(released: list[tuple[Sample, float | None]]) -> list[Sample]:
    for sample, p in released:
        sample.pressure_pa = p
    return [sample for sample, _ in released]


class InputAssembler:
    """Turns input messages into `Samples`; holds the latest angle and pressure and the
    JointState samples waiting for their pressure."""

    def __init__(
        self,
        joint_name: str = "crank",
        stale_after_s: float = 0.5,
        pairing: PairingSettings = DEFAULT_PAIRING,
    ):
        self.joint_name = joint_name
        self.stale_after_s = float(stale_after_s)
        self.counters: Counter[str] = Counter()
        self._angle: tuple[float, int] | None = None  # (theta [rad], arrival [ns])
        self._pressure: tuple[float, int] | None = None  # (p [Pa], arrival [ns])
        self.pairing: PressurePairing[Sample] = PressurePairing(pairing, self.counters)

    def reset(self) -> None:
        self._angle = None
        self._pressure = None
        self.pairing.reset()

    def handlers(self) -> dict[str, Handler]:
        """Input topic suffix -> the call that turns one of its messages into the samples that
        are ready (the dynamics node's and the replay reference's wiring)."""
        return {
            topics.JOINT_STATE_TOPIC: lambda msg, t: self.paired(self.joint_state(msg, t), t),
            topics.ANGLE_TOPIC: lambda msg, t: self.angle(msg, t),
            topics.TORQUE_TOPIC: lambda msg, t: [self.torque(msg, t)],
            topics.PRESSURE_TOPIC: self.pressure,
            topics.BATCH_TOPIC: self.batch,
        }

    def paired(self, sample: Sample, arrival_ns: int) -> list[Sample]:
        """A JointState sample through the pressure pairing: the samples ready now."""
        return _with_pressure(self.pairing.add_sample(sample.stamp_ns, sample, arrival_ns))

    def expire(self, now_ns: int) -> list[Sample]:
        """The JointState samples whose wait for a pressure is over by `now_ns` (the node's timer)."""
        return _with_pressure(self.pairing.expire(now_ns))

    def finish(self) -> list[Sample]:
        """End of a recording: the JointState samples still waiting, decided with what is held."""
        return _with_pressure(self.pairing.finish())

    def _reject(self, reason: str, text: str) -> Rejected:
        self.counters[reason] += 1
        return Rejected(reason, text)

    def _fresh(self, held: tuple[float, int] | None, arrival_ns: int) -> float | None:
        return fresh_value(held, arrival_ns, self.stale_after_s)

    def _pressure_for(self, n: int, arrival_ns: int) -> FloatArray | None:
        p = self._fresh(self._pressure, arrival_ns)
        return None if p is None else np.full(n, p)

    def joint_state(self, msg: Any, arrival_ns: int) -> Sample:
        names = list(msg.name)
        try:
            i = names.index(self.joint_name)
        except ValueError:
            raise self._reject(
                "joint_missing", f"JointState has no joint {self.joint_name!r} (names: {names[:8]})"
            ) from None
        n = len(names)
        pos, eff, vel = msg.position, msg.effort, msg.velocity
        if len(pos) != n or len(eff) != n or len(vel) not in (0, n):
            raise self._reject(
                "length_mismatch",
                f"JointState lists differ in length: name {n}, position {len(pos)}, velocity {len(vel)}, "
                f"effort {len(eff)} (position and effort must match name; velocity may be empty)",
            )
        stamp = stamp_to_ns(msg.header.stamp)
        if stamp == 0:
            self.counters["stamped_on_arrival"] += 1
            stamp = arrival_ns
        return Sample(
            "joint_state",
            stamp,
            float(pos[i]),
            float(eff[i]),
            float(vel[i]) if len(vel) else None,
        )

    def angle(self, msg: Any, arrival_ns: int) -> None:
        self._angle = (float(msg.data), arrival_ns)

    def torque(self, msg: Any, arrival_ns: int) -> Sample:
        theta = self._fresh(self._angle, arrival_ns)
        if theta is None:
            why = "no crank/angle yet" if self._angle is None else f"crank/angle is over {self.stale_after_s:g} s old"
            raise self._reject("torque_without_angle", f"crank/torque dropped: {why}")
        return Sample("pair", arrival_ns, theta, float(msg.data), None, self._fresh(self._pressure, arrival_ns))

    def pressure(self, msg: Any, arrival_ns: int) -> list[Sample]:
        """Hold a valid pressure; returns the JointState samples that were waiting for it."""
        p = float(msg.fluid_pressure)
        if (problem := pressure_problem(p)) is not None:
            raise self._reject(*problem)
        self._pressure = (p, arrival_ns)
        stamp = stamp_to_ns(msg.header.stamp) or arrival_ns
        return _with_pressure(self.pairing.add_pressure(stamp, p, arrival_ns))

    def batch(self, msg: Any, arrival_ns: int) -> Samples:
        dims = list(msg.layout.dim)
        if len(dims) != 2:
            raise self._reject("batch_layout", f"crank/batch needs 2 layout dims (samples, fields), got {len(dims)}")
        rows, fields = int(dims[0].size), int(dims[1].size)
        if fields not in _LAYOUTS:
            raise self._reject(
                "batch_layout", f"crank/batch has {fields} fields; expected {' or '.join(_LAYOUTS.values())}"
            )
        label = dims[1].label.replace(" ", "")
        if label and label != _LAYOUTS[fields]:
            raise self._reject("batch_layout", f"crank/batch fields {dims[1].label!r}; expected {_LAYOUTS[fields]!r}")
        if (dims[1].stride not in (0, fields)) or (dims[0].stride not in (0, rows * fields)):
            raise self._reject(
                "batch_layout",
                f"crank/batch strides ({dims[0].stride}, {dims[1].stride}); expected ({rows * fields}, {fields})",
            )
        data = np.asarray(msg.data, dtype=np.float64).reshape(-1)  # array('d') from rclpy: no per-item work
        data = data[int(msg.layout.data_offset) :]
        if rows == 0 or data.size == 0:
            raise self._reject("batch_empty", "crank/batch holds no samples")
        if data.size != rows * fields:
            raise self._reject(
                "batch_ragged", f"crank/batch has {data.size} values, layout says {rows} x {fields} = {rows * fields}"
            )
        table = data.reshape(rows, fields)
        t = table[:, 0].copy()
        theta = table[:, 1].copy()
        bad_t = ~(np.isfinite(t) & (np.abs(t) < _MAX_ABS_T_S))
        if bad_t.any():
            theta[bad_t] = np.nan  # the pipeline drops and counts these as non-finite
            t[bad_t] = 0.0
        stamps = np.rint(t * 1e9).astype(np.int64)
        pressure = table[:, 4].copy() if fields == 5 else self._pressure_for(rows, arrival_ns)
        return Samples("batch", stamps, theta, table[:, 3].copy(), table[:, 2].copy(), pressure, table[:, 0].copy())
