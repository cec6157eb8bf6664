"""Output messages of the dynamics node, built from solver outputs (layouts from topics.py).

The live node's builders. Replay writes the same messages offline without rclpy
(replay/bulk_outputs.py declares the same layouts); test_mcap_cdr.py checks that both give the
same bytes for the same samples.

Per accepted sample, stamped with that sample's stamp:
- piston/force: Float64MultiArray [Fx, Fy] [N], one dim labelled FORCE_LAYOUT_LABEL;
- piston/wrench: WrenchStamped, force.x = Fx, force.y = Fy [N], rest 0;
- piston/displacement: Vector3Stamped x lateral, y reciprocating [m], z = 0;
- piston/velocity: Vector3Stamped vx, vy [m/s], z = 0.
Per batch input message: piston/batch, N rows of BATCH_OUT_FIELDS (t echoed from the input).
"""

from __future__ import annotations

import array
import struct

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Vector3Stamped, WrenchStamped
from numpy.typing import NDArray
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from piston_vib_core.stream import StreamOutput
from piston_vib_ros.bag.cdr import multi_array_layout
from piston_vib_ros.replay.bulk_outputs import batch_table
from piston_vib_ros.topics import (
    BATCH_OUT_LABEL,
    CYCLE_BINS_LABEL,
    ENGINE_FORCES_LABEL,
    FORCE_FIELDS,
    FORCE_LAYOUT_LABEL,
    SAMPLE_TOPICS,
    SAMPLES_LABEL,
    SECONDARY_LABEL,
)

__all__ = ["SAMPLE_TOPICS", "SampleMessages", "batch_message", "batch_table", "force_message", "parse_batch_out"]


def stamp_msg(stamp_ns: int) -> Time:
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def to_float64_array(values: NDArray[np.float64]) -> array.array:
    """A contiguous float64 array as array('d'): the message setter then copies it in one go."""
    out = array.array("d")
    out.frombytes(np.ascontiguousarray(values, dtype=np.float64).tobytes())
    return out


def force_message(fx_n: float, fy_n: float) -> Float64MultiArray:
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=FORCE_LAYOUT_LABEL, size=len(FORCE_FIELDS), stride=len(FORCE_FIELDS))]
    msg.data = array.array("d", (fx_n, fy_n))
    return msg


class SampleMessages:
    """Builds the four per-sample messages, reusing one instance of each.

    At 1 kHz, constructing four messages per sample costs more than publishing them, so the
    same objects are filled in again for every sample: publish or serialize them before the
    next `fill()`.
    """

    def __init__(self, frame_id: str = ""):
        self.force = force_message(0.0, 0.0)
        self.wrench = WrenchStamped()
        self.displacement = Vector3Stamped()
        self.velocity = Vector3Stamped()
        self._stamps = (self.wrench.header.stamp, self.displacement.header.stamp, self.velocity.header.stamp)
        self.frame_id = frame_id

    @property
    def frame_id(self) -> str:
        return str(self.wrench.header.frame_id)

    @frame_id.setter
    def frame_id(self, value: str) -> None:
        for header in (self.wrench.header, self.displacement.header, self.velocity.header):
            header.frame_id = value

    def fill(
        self, stamp_ns: int, fx_n: float, fy_n: float, x_m: float, y_m: float, vx_m_per_s: float, vy_m_per_s: float
    ) -> tuple[Float64MultiArray, WrenchStamped, Vector3Stamped, Vector3Stamped]:
        """(force, wrench, displacement, velocity) of one sample, in SAMPLE_TOPICS order."""
        sec, nanosec = divmod(stamp_ns, 1_000_000_000)
        for stamp in self._stamps:
            stamp.sec = sec
            stamp.nanosec = nanosec
        self.force.data[0] = fx_n
        self.force.data[1] = fy_n
        force = self.wrench.wrench.force
        force.x = fx_n
        force.y = fy_n
        disp = self.displacement.vector
        disp.x = x_m
        disp.y = y_m
        vel = self.velocity.vector
        vel.x = vx_m_per_s
        vel.y = vy_m_per_s
        return self.force, self.wrench, self.displacement, self.velocity

    def fill_row(
        self, stamp_ns: int, out: StreamOutput, i: int
    ) -> tuple[Float64MultiArray, WrenchStamped, Vector3Stamped, Vector3Stamped]:
        """`fill()` with row `i` of a StreamOutput."""
        return self.fill(
            int(stamp_ns),
            float(out.fx_n[i]),
            float(out.fy_n[i]),
            float(out.x_m[i]),
            float(out.y_m[i]),
            float(out.vx_m_per_s[i]),
            float(out.vy_m_per_s[i]),
        )


def batch_message(t_s: NDArray[np.float64], out: StreamOutput) -> Float64MultiArray:
    """piston/batch: row-major N x BATCH_OUT_FIELDS, dims (samples, fields) labelled."""
    table = batch_table(t_s, out)
    rows, fields = table.shape
    msg = Float64MultiArray()
    msg.layout.dim = [
        MultiArrayDimension(label=SAMPLES_LABEL, size=rows, stride=rows * fields),
        MultiArrayDimension(label=BATCH_OUT_LABEL, size=fields, stride=fields),
    ]
    msg.data = to_float64_array(table)
    return msg


def cycle_message(fields: tuple[str, ...], table: NDArray[np.float64]) -> Float64MultiArray:
    """piston/cycle: row-major bins x fields (CYCLE_FIELDS + extra outputs), dims labelled."""
    rows, width = table.shape
    msg = Float64MultiArray()
    msg.layout.dim = [
        MultiArrayDimension(label=CYCLE_BINS_LABEL, size=rows, stride=rows * width),
        MultiArrayDimension(label=",".join(fields), size=width, stride=width),
    ]
    msg.data = to_float64_array(table)
    return msg


def multi_array_message(dims: list[tuple[str, int, int]], data: NDArray[np.float64]) -> Float64MultiArray:
    """A Float64MultiArray of these dims (label, size, stride) and data (piston/secondary, cycle_summary)."""
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=label, size=size, stride=stride) for label, size, stride in dims]
    msg.data = to_float64_array(data)
    return msg


def secondary_message(table: NDArray[np.float64]) -> Float64MultiArray:
    """piston/secondary: row-major N x SECONDARY_FIELDS (replay/secondary_outputs.py has the layout)."""
    rows, width = table.shape
    return multi_array_message([(SAMPLES_LABEL, rows, rows * width), (SECONDARY_LABEL, width, width)], table)


class SecondaryRowBytes:
    """piston/secondary of one sample as CDR bytes: `secondary_message` of one row, its values packed into a
    copy of that layout's template. The live node publishes it after every sample: 1 us a row, against 16 us
    to build the message and let rclpy serialise it (both timed in a loop of 20 000 rows on one machine).
    test/ros/bag/test_mcap_cdr.py holds it to rclpy's bytes."""

    def __init__(self, width: int):
        lay = multi_array_layout([(SAMPLES_LABEL, 1, width), (SECONDARY_LABEL, width, width)], 0, width)
        self._template = bytes(lay.template)
        self._offset = lay.values["data"][0]
        self._pack = struct.Struct(f"<{width}d")

    def encode(self, t_s: float, values: tuple[float, ...]) -> bytes:
        """The row (t_s, *values) serialised."""
        buf = bytearray(self._template)
        self._pack.pack_into(buf, self._offset, t_s, *values)
        return bytes(buf)


def engine_message(table: NDArray[np.float64]) -> Float64MultiArray:
    """engine/forces: row-major N x ENGINE_FORCES_FIELDS, dims (samples, fields) labelled."""
    rows, width = table.shape
    return multi_array_message([(SAMPLES_LABEL, rows, rows * width), (ENGINE_FORCES_LABEL, width, width)], table)


def parse_batch_out(msg: Float64MultiArray) -> dict[str, NDArray[np.float64]]:
    """piston/batch -> {field: column} (for consumers and tests)."""
    fields = msg.layout.dim[1].label.split(",")
    table = np.asarray(msg.data, dtype=np.float64)[msg.layout.data_offset :].reshape(-1, len(fields))
    return {name: table[:, k].copy() for k, name in enumerate(fields)}
