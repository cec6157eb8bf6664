"""The dynamics node's output messages as bytes (no rclpy): for many samples at once as ready MCAP
records (replay), and for one sample as the serialised messages the live node publishes (SampleBytes).

The layouts are the ones nodes/messages.py builds, declared here field by field with the CDR
codec's layout builders (bag/cdr.py):
- piston/force: Float64MultiArray, one dim (FORCE_LAYOUT_LABEL, 2, 2), data [Fx, Fy];
- piston/wrench: WrenchStamped, header (stamp, frame_id), force (Fx, Fy, 0), torque (0, 0, 0);
- piston/displacement: Vector3Stamped, header, vector (x, y, 0);
- piston/velocity: Vector3Stamped, header, vector (vx, vy, 0);
- piston/batch: Float64MultiArray, dims (samples, N, 7N) and (BATCH_OUT_LABEL, 7, 7), data the
  N x 7 table of batch_table();
- engine/forces: Float64MultiArray, dims (samples, N, N F) and (ENGINE_FORCES_LABEL, F, F).
test_mcap_cdr.py serialises the node's own messages with rclpy for random samples and frame ids
and checks that these records carry the same bytes (every byte but CDR padding, which rclpy
leaves uninitialised) and decode to the same values: "replay writes what the node publishes"
is a test, not an rclpy import at run time.
"""

from __future__ import annotations

import operator
import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from piston_vib_core.stream import StreamOutput
from piston_vib_ros import topics
from piston_vib_ros.bag import cdr

_ZERO = 0.0


@dataclass
class _Source:
    """Where the values of one layout field come from: per element, a solver output or a constant."""

    name: str
    elements: list[str | float]


def batch_table(t_s: NDArray[np.float64], out: StreamOutput) -> NDArray[np.float64]:
    """N x len(BATCH_OUT_FIELDS) table of the batch output."""
    return np.column_stack((t_s, out.fx_n, out.fy_n, out.x_m, out.y_m, out.vx_m_per_s, out.vy_m_per_s))


def sample_layouts(frame_id: str) -> list[tuple[cdr.Layout, list[_Source]]]:
    """Layout and value sources of each per-sample output, in topics.SAMPLE_TOPICS order."""
    n_force = len(topics.FORCE_FIELDS)
    force = cdr.multi_array_layout([(topics.FORCE_LAYOUT_LABEL, n_force, n_force)], 0, n_force)
    wrench = cdr.wrench_stamped_layout(frame_id)
    disp = cdr.vector3_stamped_layout(frame_id)
    vel = cdr.vector3_stamped_layout(frame_id)
    stamp = [_Source("sec", ["sec"]), _Source("nanosec", ["nanosec"])]
    wrench_values = {"force_x": "fx_n", "force_y": "fy_n"}
    return [
        (force, [_Source("data", ["fx_n", "fy_n"])]),
        (
            wrench,
            stamp
            + [
                _Source(name, [wrench_values.get(name, _ZERO)])
                for name in wrench.values
                if name not in ("sec", "nanosec")
            ],
        ),
        (disp, [*stamp, _Source("x", ["x_m"]), _Source("y", ["y_m"]), _Source("z", [_ZERO])]),
        (vel, [*stamp, _Source("x", ["vx_m_per_s"]), _Source("y", ["vy_m_per_s"]), _Source("z", [_ZERO])]),
    ]


def batch_layout(n: int) -> cdr.Layout:
    """piston/batch of n rows."""
    fields = len(topics.BATCH_OUT_FIELDS)
    return cdr.multi_array_layout(
        [(topics.SAMPLES_LABEL, n, n * fields), (topics.BATCH_OUT_LABEL, fields, fields)], 0, n * fields
    )


def engine_forces_layout(n: int) -> cdr.Layout:
    """engine/forces of n rows (nodes/messages.engine_message's layout): dims (samples, n, n F), (fields, F, F)."""
    width = len(topics.ENGINE_FORCES_FIELDS)
    return cdr.multi_array_layout(
        [(topics.SAMPLES_LABEL, n, n * width), (topics.ENGINE_FORCES_LABEL, width, width)], 0, n * width
    )


class EngineForcesBytes:
    """One sample's engine/forces (one row of topics.ENGINE_FORCES_FIELDS) as the serialised message the live
    node publishes: the values packed into a copy of the one-row layout's template."""

    def __init__(self) -> None:
        layout = engine_forces_layout(1)
        self._template = bytes(layout.template)
        self._offset, _, count = layout.values["data"]
        self._pack = struct.Struct("<" + "d" * count)

    def encode(self, row: list[float]) -> bytes:
        buf = bytearray(self._template)
        self._pack.pack_into(buf, self._offset, *row)
        return bytes(buf)


class SampleEncoder:
    """Per accepted single sample, the node's records (topics.SAMPLE_TOPICS order)."""

    def __init__(self, frame_id: str, channel_ids: list[int]):
        layouts = sample_layouts(frame_id)
        if len(layouts) != len(channel_ids):
            raise ValueError("one channel id per output topic of topics.SAMPLE_TOPICS")
        self.layouts = [layout for layout, _ in layouts]
        self.sources = [sources for _, sources in layouts]
        template = b""
        self.record_offsets: list[int] = []
        names, formats, offsets = [], [], []
        for k, (layout, cid) in enumerate(zip(self.layouts, channel_ids, strict=True)):
            start = len(template)
            self.record_offsets.append(start)
            template += cdr.record_template(layout, cid)
            rec = cdr.record_dtype(layout)
            assert rec.names is not None and rec.fields is not None
            for name in rec.names:
                fmt, off = rec.fields[name][:2]
                names.append(f"{k}.{name}")
                formats.append(fmt)
                offsets.append(start + off)
        self.channel_ids = np.asarray(channel_ids, np.uint16)
        self.template = np.frombuffer(template, np.uint8)
        self.group_size = len(template)
        self._fields = (names, formats, offsets)
        self._dtypes: dict[tuple[int, int], np.dtype] = {}

    def dtype(self, shift: int = 0, itemsize: int | None = None) -> np.dtype:
        """Structured dtype of a row holding the group `shift` bytes in (rows of `itemsize`)."""
        key = (shift, itemsize or self.group_size)
        if key not in self._dtypes:
            names, formats, offsets = self._fields
            self._dtypes[key] = np.dtype(
                {"names": names, "formats": formats, "offsets": [o + shift for o in offsets], "itemsize": key[1]}
            )
        return self._dtypes[key]

    def encode(
        self, stamp_ns: NDArray[np.int64], log_time_ns: NDArray[np.int64], out: StreamOutput
    ) -> NDArray[np.uint8]:
        """(N, group_size) rows: the records of N samples, back to back per row."""
        n = int(stamp_ns.size)
        rows = np.empty((n, self.group_size), np.uint8)
        rows[:] = self.template
        self.fill(rows, stamp_ns, log_time_ns, out)
        return rows

    def fill(
        self,
        rows: NDArray[np.uint8],
        stamp_ns: NDArray[np.int64],
        log_time_ns: NDArray[np.int64],
        out: StreamOutput,
        shift: int = 0,
    ) -> None:
        """Write times and values into C-contiguous (N, width) rows holding the template at `shift`."""
        if not rows.flags.c_contiguous or rows.ndim != 2:
            raise ValueError("rows must be a C-contiguous 2-D array")
        view = rows.view(self.dtype(shift, rows.shape[1])).reshape(-1)
        sec, nsec = np.divmod(np.asarray(stamp_ns, np.int64), 1_000_000_000)
        for k, sources in enumerate(self.sources):
            view[f"{k}.log_time"] = log_time_ns
            view[f"{k}.publish_time"] = log_time_ns
            for src in sources:
                key = f"{k}.{src.name}"
                if src.name == "sec":
                    view[key] = sec
                elif src.name == "nanosec":
                    view[key] = nsec
                elif len(src.elements) == 1:
                    view[key] = _column(src.elements[0], out)
                else:
                    view[key] = np.column_stack([np.broadcast_to(_column(e, out), sec.shape) for e in src.elements])


_STRUCT_CODE = {"<f8": "d", "<i4": "i", "<u4": "I"}


class SampleBytes:
    """One sample's four messages as CDR bytes, in topics.SAMPLE_TOPICS order: what the live node
    publishes (rclpy sends bytes as they are) and records, the same layouts as SampleEncoder's.

    Packing the values into a copy of each layout's template takes a few microseconds; building
    rclpy messages and letting rclpy convert them on publish took about 100 us per message
    (`bench/node_latency.py` prints both in its in-process line).
    """

    _NAMES = ("sec", "nanosec", "fx_n", "fy_n", "x_m", "y_m", "vx_m_per_s", "vy_m_per_s")  # encode()'s values

    def __init__(self, frame_id: str):
        self.frame_id = frame_id
        # per message: (template with its constant fields packed, [(offset, packer, values getter)])
        self._plans: list[tuple[bytes, list[tuple[int, struct.Struct, Callable[..., Any]]]]] = []
        for layout, sources in sample_layouts(frame_id):
            template = bytearray(layout.template)
            packs = []
            for src in sources:
                offset, dtype, count = layout.values[src.name]
                packer = struct.Struct("<" + _STRUCT_CODE[dtype] * count)
                if not any(isinstance(e, str) for e in src.elements):  # a constant: in the template once
                    packer.pack_into(template, offset, *src.elements)
                    continue
                if not all(isinstance(e, str) for e in src.elements):
                    raise ValueError(f"{src.name}: a field of values and constants at once")
                index = [self._NAMES.index(str(e)) for e in src.elements]
                get = operator.itemgetter(*index) if len(index) > 1 else (lambda v, i=index[0]: (v[i],))
                packs.append((offset, packer, get))
            self._plans.append((bytes(template), packs))

    def encode(
        self, stamp_ns: int, fx_n: float, fy_n: float, x_m: float, y_m: float, vx_m_per_s: float, vy_m_per_s: float
    ) -> list[bytes]:
        """(force, wrench, displacement, velocity) of one sample as serialised messages."""
        sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
        values = (sec, nanosec, fx_n, fy_n, x_m, y_m, vx_m_per_s, vy_m_per_s)
        out = []
        for template, packs in self._plans:
            buf = bytearray(template)
            for offset, packer, get in packs:
                packer.pack_into(buf, offset, *get(values))
            out.append(bytes(buf))
        return out


def _column(source: str | float, out: StreamOutput) -> NDArray[np.float64] | float:
    if isinstance(source, str):
        return np.asarray(getattr(out, source), float)
    return float(source)


class BatchEncoder:
    """piston/batch records: one per batch input message, N rows of BATCH_OUT_FIELDS."""

    def __init__(self, channel_id: int):
        self.channel_id = channel_id
        self._cache: dict[int, cdr.Layout] = {}

    def encode(self, t_s: NDArray[np.float64], out: StreamOutput, log_time_ns: int) -> bytes:
        n = int(t_s.size)
        if n not in self._cache:
            self._cache[n] = batch_layout(n)
        values: dict[str, object] = {"data": batch_table(t_s, out).reshape(-1)}
        rows = cdr.encode_records(self._cache[n], self.channel_id, np.array([log_time_ns], np.int64), values)
        return rows.tobytes()
