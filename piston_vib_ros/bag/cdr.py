"""Bulk CDR codec for the graph's fixed-layout messages: many messages per numpy operation.

ROS 2 serialises with XCDR1 little endian: a 4-byte encapsulation header (00 01 00 00), then
fields aligned to their size counted from the end of that header; strings are a uint32 length
(with the NUL) and the bytes; sequences a uint32 count and the elements. For a given frame_id,
joint names and array sizes, every message of a type has the same length and its values sit at
the same offsets. A `Layout` records those offsets and which bytes are structure (lengths,
counts, string bytes) as opposed to values or padding.

Decoding many messages: the layout of the first message is parsed (plain Python); every
message of that length whose structural bytes equal the layout's is decoded by reading the
value columns of a (messages x bytes) array; the rest get their own layout the same way.
Padding bytes are never compared: rclpy leaves them uninitialised.
Encoding many messages: the layout's template (zero padding) is broadcast and value columns are
written in place, optionally behind a ready-made MCAP Message record header (31 bytes) so that
whole records come out in one array.

Types: sensor_msgs/JointState, std_msgs/Float64, sensor_msgs/FluidPressure,
std_msgs/Float64MultiArray, geometry_msgs/Vector3Stamped, geometry_msgs/WrenchStamped.

Why by hand: rclpy deserialises one message per call (with the mcap library's reader, about
76 us per replayed input message with its outputs against 2.6 us here: bench/replay_throughput.py,
README). Tests check every layout against rclpy's serialisation and both independent readers.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from piston_vib_core.errors import PistonVibError

# The ROS type names of the message definitions this codec knows (the standard interfaces' own
# names: nothing of our topic contract; callers pass the type name of each channel).
JOINT_STATE = "sensor_msgs/msg/JointState"
FLOAT64 = "std_msgs/msg/Float64"
FLUID_PRESSURE = "sensor_msgs/msg/FluidPressure"
FLOAT64_MULTI_ARRAY = "std_msgs/msg/Float64MultiArray"
VECTOR3_STAMPED = "geometry_msgs/msg/Vector3Stamped"
WRENCH_STAMPED = "geometry_msgs/msg/WrenchStamped"

U8 = NDArray[np.uint8]
ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR little endian, no options
RECORD_HEADER_SIZE = 31  # MCAP Message record: opcode, length, channel, sequence, log and publish time
MAX_LAYOUTS = 64  # distinct structures tried per call before giving up on the rest


class CdrError(PistonVibError, ValueError):
    """Bytes that are not a valid serialisation of the expected message type."""


@dataclass
class Layout:
    """Offsets of a message's values and which of its bytes are structure."""

    type_name: str
    template: bytearray = field(default_factory=lambda: bytearray(ENCAPSULATION))
    structural: list[bool] = field(default_factory=lambda: [True, True, False, False])
    # value name -> (byte offset in the message, numpy dtype, count)
    values: dict[str, tuple[int, str, int]] = field(default_factory=dict)
    # what the structure says, for callers: frame_id, joint names, array sizes, dims
    info: dict[str, object] = field(default_factory=dict)

    @property
    def size(self) -> int:
        return len(self.template)

    # -- building ---------------------------------------------------------------------------
    def _align(self, n: int) -> None:
        pad = (-(len(self.template) - 4)) % n
        self.template += b"\x00" * pad
        self.structural += [False] * pad

    def _raw(self, data: bytes, structural: bool) -> int:
        offset = len(self.template)
        self.template += data
        self.structural += [structural] * len(data)
        return offset

    def u32(self, value: int) -> None:
        self._align(4)
        self._raw(struct.pack("<I", value), True)

    def string(self, text: str | bytes) -> None:
        data = text.encode() if isinstance(text, str) else text
        self.u32(len(data) + 1)
        self._raw(data + b"\x00", True)

    def value(self, name: str, dtype: str, count: int = 1) -> None:
        size = np.dtype(dtype).itemsize
        self._align(size)
        offset = self._raw(b"\x00" * size * count, False)
        self.values[name] = (offset, dtype, count)

    def tail(self, n: int) -> None:
        """Trailing bytes that carry nothing (rclpy's buffer can end with up to 8 of them)."""
        self._raw(b"\x00" * n, False)
        self.info["tail"] = n

    def trimmed(self) -> Layout:
        """This layout without trailing bytes: the exact serialisation (what readers expect)."""
        n = int(self.info.get("tail", 0))  # type: ignore[call-overload]
        if not n:
            return self
        info = {k: v for k, v in self.info.items() if k != "tail"}
        return Layout(self.type_name, self.template[:-n], self.structural[:-n], dict(self.values), info)

    def f64_sequence(self, name: str, count: int) -> None:
        self.u32(count)
        if count:
            self.value(name, "<f8", count)

    def header(self, frame_id: str | bytes) -> None:
        self.value("sec", "<i4")
        self.value("nanosec", "<u4")
        self.string(frame_id)
        self.info["frame_id"] = frame_id.decode() if isinstance(frame_id, bytes) else frame_id

    # -- use --------------------------------------------------------------------------------
    def key(self) -> tuple[object, ...]:
        return (self.type_name, bytes(self.template), tuple(self.structural))

    def struct_dtype(self, prefix: int = 0, itemsize: int | None = None) -> np.dtype:
        """Structured dtype of the value fields, the message starting `prefix` bytes in."""
        names, formats, offsets = [], [], []
        for name, (offset, dtype, count) in self.values.items():
            names.append(name)
            formats.append((dtype, (count,)) if count > 1 else dtype)
            offsets.append(prefix + offset)
        return np.dtype(
            {"names": names, "formats": formats, "offsets": offsets, "itemsize": itemsize or prefix + self.size}
        )

    def matches(self, rows: U8) -> NDArray[np.bool_]:
        """Which rows (messages x self.size bytes) have this layout's structure."""
        columns = np.flatnonzero(np.asarray(self.structural))
        template = np.frombuffer(bytes(self.template), np.uint8)[columns]
        return np.asarray((rows[:, columns] == template).all(axis=1))


class _Cursor:
    """Reads CDR the way the layout builder writes it, to discover a message's structure."""

    def __init__(self, data: bytes | memoryview):
        self.data = memoryview(data)
        if len(self.data) < 4 or self.data[0] != 0 or self.data[1] != 1:
            raise CdrError("not little-endian CDR (bad encapsulation header)")
        self.pos = 4
        self.empty = 0  # empty sequences seen: Fast CDR's size estimate reserves alignment for each

    def align(self, n: int) -> None:
        self.pos += (-(self.pos - 4)) % n

    def take(self, n: int) -> memoryview:
        if n < 0 or self.pos + n > len(self.data):
            raise CdrError("message ends early")
        out = self.data[self.pos : self.pos + n]
        self.pos += n
        return out

    def u32(self) -> int:
        self.align(4)
        return int(struct.unpack("<I", self.take(4))[0])

    def skip(self, size: int, count: int = 1) -> None:
        if count:
            self.align(size)
            self.take(size * count)

    def string(self) -> bytes:
        n = self.u32()
        if n == 0:
            raise CdrError("string without terminating NUL")
        raw = bytes(self.take(n))
        if raw[-1] != 0:
            raise CdrError("string without terminating NUL")
        return raw[:-1]

    def count(self, element_size: int) -> int:
        n = self.u32()
        if n * element_size > len(self.data) - self.pos:
            raise CdrError("sequence longer than the message")
        self.empty += n == 0
        return n

    def header(self) -> bytes:
        self.skip(4, 2)
        return self.string()

    def done(self, layout: Layout) -> Layout:
        """`layout` with this message's trailing bytes as padding.

        rclpy's serialize_message returns Fast CDR's size estimate, which can exceed the data by
        alignment it reserved (up to 8 bytes, plus 8 per empty sequence); those bytes carry nothing.
        """
        extra = len(self.data) - self.pos
        if extra > 8 * (1 + self.empty):
            raise CdrError(f"{extra} unexpected bytes after the message")
        layout.tail(extra)
        return layout


# -- per-type structure parsers and layout builders ---------------------------------------------


def joint_state_layout(
    frame_id: str | bytes, names: Sequence[str | bytes], n_pos: int, n_vel: int, n_eff: int
) -> Layout:
    lay = Layout(JOINT_STATE)
    lay.header(frame_id)
    lay.u32(len(names))
    for name in names:
        lay.string(name)
    lay.f64_sequence("position", n_pos)
    lay.f64_sequence("velocity", n_vel)
    lay.f64_sequence("effort", n_eff)
    lay.info.update(
        names=[n.decode() if isinstance(n, bytes) else n for n in names], n_pos=n_pos, n_vel=n_vel, n_eff=n_eff
    )
    return lay


def _parse_joint_state(data: bytes | memoryview) -> Layout:
    cur = _Cursor(data)
    frame_id = cur.header()
    names = [cur.string() for _ in range(cur.count(5))]
    sizes = []
    for _ in range(3):
        n = cur.count(8)
        cur.skip(8, n)
        sizes.append(n)
    return cur.done(joint_state_layout(frame_id, names, *sizes))


@dataclass
class Stamp:
    sec: int
    nanosec: int


@dataclass
class Header:
    stamp: Stamp
    frame_id: str


@dataclass
class JointStateValues:
    """A sensor_msgs/JointState's fields, read from its CDR bytes (what rclpy's message would hold)."""

    header: Header
    name: list[str]
    position: tuple[float, ...]
    velocity: tuple[float, ...]
    effort: tuple[float, ...]


def decode_joint_state(data: bytes | memoryview) -> JointStateValues:
    """One JointState from its CDR bytes, about 20x cheaper than rclpy's deserialize_message (the live
    node reads every crank sample this way); CdrError if the bytes are not a JointState."""
    cur = _Cursor(data)
    cur.align(4)
    sec, nanosec = struct.unpack("<iI", cur.take(8))
    try:
        frame_id = cur.string().decode()
        names = [cur.string().decode() for _ in range(cur.count(5))]
    except UnicodeDecodeError as exc:
        raise CdrError(f"a string that is not UTF-8 ({exc.reason})") from None
    seqs = []
    for _ in range(3):
        n = cur.count(8)
        if n:
            cur.align(8)
            seqs.append(struct.unpack(f"<{n}d", cur.take(8 * n)))
        else:
            seqs.append(())
    extra = len(cur.data) - cur.pos
    if extra > 8 * (1 + cur.empty):
        raise CdrError(f"{extra} unexpected bytes after the message")
    return JointStateValues(Header(Stamp(sec, nanosec), frame_id), names, *seqs)


def float64_layout() -> Layout:
    lay = Layout(FLOAT64)
    lay.value("data", "<f8")
    return lay


def _parse_float64(data: bytes | memoryview) -> Layout:
    cur = _Cursor(data)
    cur.skip(8)
    return cur.done(float64_layout())


def fluid_pressure_layout(frame_id: str | bytes) -> Layout:
    lay = Layout(FLUID_PRESSURE)
    lay.header(frame_id)
    lay.value("fluid_pressure", "<f8")
    lay.value("variance", "<f8")
    return lay


def _parse_fluid_pressure(data: bytes | memoryview) -> Layout:
    cur = _Cursor(data)
    frame_id = cur.header()
    cur.skip(8, 2)
    return cur.done(fluid_pressure_layout(frame_id))


def multi_array_layout(dims: Sequence[tuple[str | bytes, int, int]], data_offset: int, n_data: int) -> Layout:
    """Float64MultiArray with `dims` = [(label, size, stride), ...] and `n_data` values."""
    lay = Layout(FLOAT64_MULTI_ARRAY)
    lay.u32(len(dims))
    for label, size, stride in dims:
        lay.string(label)
        lay.u32(size)
        lay.u32(stride)
    lay.u32(data_offset)
    lay.f64_sequence("data", n_data)
    lay.info.update(
        dims=[(lb.decode() if isinstance(lb, bytes) else lb, s, st) for lb, s, st in dims],
        data_offset=data_offset,
        n_data=n_data,
    )
    return lay


def _parse_multi_array(data: bytes | memoryview) -> Layout:
    cur = _Cursor(data)
    dims = []
    for _ in range(cur.count(12)):
        label = cur.string()
        dims.append((label, cur.u32(), cur.u32()))
    data_offset = cur.u32()
    n = cur.count(8)
    cur.skip(8, n)
    return cur.done(multi_array_layout(dims, data_offset, n))


def vector3_stamped_layout(frame_id: str | bytes) -> Layout:
    lay = Layout(VECTOR3_STAMPED)
    lay.header(frame_id)
    for name in ("x", "y", "z"):
        lay.value(name, "<f8")
    return lay


def _parse_vector3_stamped(data: bytes | memoryview) -> Layout:
    cur = _Cursor(data)
    frame_id = cur.header()
    cur.skip(8, 3)
    return cur.done(vector3_stamped_layout(frame_id))


def wrench_stamped_layout(frame_id: str | bytes) -> Layout:
    lay = Layout(WRENCH_STAMPED)
    lay.header(frame_id)
    for part in ("force", "torque"):
        for axis in ("x", "y", "z"):
            lay.value(f"{part}_{axis}", "<f8")
    return lay


def _parse_wrench_stamped(data: bytes | memoryview) -> Layout:
    cur = _Cursor(data)
    frame_id = cur.header()
    cur.skip(8, 6)
    return cur.done(wrench_stamped_layout(frame_id))


PARSERS: dict[str, Callable[[bytes | memoryview], Layout]] = {
    JOINT_STATE: _parse_joint_state,
    FLOAT64: _parse_float64,
    FLUID_PRESSURE: _parse_fluid_pressure,
    FLOAT64_MULTI_ARRAY: _parse_multi_array,
    VECTOR3_STAMPED: _parse_vector3_stamped,
    WRENCH_STAMPED: _parse_wrench_stamped,
}


def parse_layout(type_name: str, data: bytes | memoryview) -> Layout:
    """The layout of one serialised message (raises CdrError if it is not one)."""
    try:
        parser = PARSERS[type_name]
    except KeyError:
        raise CdrError(f"no bulk codec for {type_name}") from None
    return parser(data)


def supported(type_name: str) -> bool:
    return type_name in PARSERS


# -- bulk decode --------------------------------------------------------------------------------


@dataclass
class Decoded:
    """Messages of one layout: `index` into the caller's message list, `values` by field name."""

    layout: Layout
    index: NDArray[np.intp]
    values: dict[str, NDArray[np.generic]]


@dataclass
class DecodeResult:
    groups: list[Decoded]
    bad: NDArray[np.intp]  # messages that are not valid serialisations of the type
    bad_reason: str = ""


def gather_rows(buf: U8, offsets: NDArray[np.int64], size: int) -> U8:
    """(len(offsets), size) copy of buf[offset : offset + size] for each offset."""
    if offsets.size == 0:
        return np.empty((0, size), np.uint8)
    if offsets.size > 1:
        step = np.diff(offsets)
        if step[0] >= size and np.all(step == step[0]):  # evenly spaced: a strided view, no index array
            view = np.lib.stride_tricks.as_strided(
                buf[offsets[0] :], shape=(offsets.size, size), strides=(int(step[0]), 1), writeable=False
            )
            return np.ascontiguousarray(view)
    return buf[offsets[:, None] + np.arange(size)]


def decode_many(type_name: str, buf: U8, offsets: NDArray[np.int64], sizes: NDArray[np.int64]) -> DecodeResult:
    """Decode messages buf[offsets[i] : offsets[i] + sizes[i]] of `type_name`, grouped by layout."""
    offsets = np.asarray(offsets, np.int64)
    sizes = np.asarray(sizes, np.int64)
    remaining = np.arange(offsets.size)
    groups: list[Decoded] = []
    bad: list[NDArray[np.intp]] = []
    reason = ""
    while remaining.size:
        first = int(remaining[0])
        start = int(offsets[first])
        try:
            layout = parse_layout(type_name, buf[start : start + int(sizes[first])].data)
        except CdrError as exc:
            reason = reason or str(exc)
            bad.append(remaining[:1])
            remaining = remaining[1:]
            continue
        # past MAX_LAYOUTS distinct structures (pathological variety) the rest go one by one
        candidates = remaining[:1] if len(groups) >= MAX_LAYOUTS else remaining[sizes[remaining] == layout.size]
        rows = gather_rows(buf, offsets[candidates], layout.size)
        ok = layout.matches(rows)
        ok[0] |= candidates[0] == first  # the first one defined the layout
        members = candidates[ok]
        arr = rows[ok].view(layout.struct_dtype()).ravel()
        groups.append(Decoded(layout, members, {name: arr[name].copy() for name in layout.values}))
        keep = np.ones(remaining.size, bool)
        keep[np.searchsorted(remaining, members)] = False
        remaining = remaining[keep]
    return DecodeResult(groups, np.concatenate(bad) if bad else np.empty(0, np.intp), reason)


def stamp_ns(values: dict[str, NDArray[np.generic]]) -> NDArray[np.int64]:
    """Header stamp as int64 ns (sec may be negative, nanosec in [0, 1e9))."""
    return np.asarray(values["sec"], np.int64) * 1_000_000_000 + np.asarray(values["nanosec"], np.int64)


# -- bulk encode --------------------------------------------------------------------------------


def record_dtype(layout: Layout) -> np.dtype:
    """Structured dtype of an MCAP Message record carrying a message of `layout`."""
    base = {
        "log_time": (15, "<u8"),
        "publish_time": (23, "<u8"),
        "sequence": (11, "<u4"),
    }
    inner = layout.struct_dtype(prefix=RECORD_HEADER_SIZE)
    assert inner.names is not None and inner.fields is not None
    names = list(base) + list(inner.names)
    formats = [fmt for _, fmt in base.values()] + [inner.fields[n][0] for n in inner.names]
    offsets = [off for off, _ in base.values()] + [inner.fields[n][1] for n in inner.names]
    return np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": inner.itemsize})


def record_template(layout: Layout, channel_id: int) -> bytes:
    """An MCAP Message record (header and zeroed message) for `channel_id`."""
    return struct.pack("<BQHIQQ", 0x05, 22 + layout.size, channel_id, 0, 0, 0) + bytes(layout.template)


def encode_records(
    layout: Layout,
    channel_id: int,
    log_time_ns: NDArray[np.int64],
    values: dict[str, object],
    publish_time_ns: NDArray[np.int64] | None = None,
) -> U8:
    """(N, 31 + size) array: N complete MCAP Message records of `layout` messages.

    `values` maps each value field of the layout to an array (or scalar); a header stamp may be
    given as "stamp_ns" instead of "sec"/"nanosec".
    """
    n = int(np.asarray(log_time_ns).size)
    rows = np.empty((n, RECORD_HEADER_SIZE + layout.size), np.uint8)
    rows[:] = np.frombuffer(record_template(layout, channel_id), np.uint8)
    fill_records(rows, layout, log_time_ns, values, publish_time_ns)
    return rows


def fill_records(
    rows: U8,
    layout: Layout,
    log_time_ns: NDArray[np.int64],
    values: dict[str, object],
    publish_time_ns: NDArray[np.int64] | None = None,
) -> None:
    """Write times and values into `rows` that already hold the record template."""
    view = rows.view(record_dtype(layout)).reshape(-1)
    view["log_time"] = log_time_ns
    view["publish_time"] = log_time_ns if publish_time_ns is None else publish_time_ns
    vals = dict(values)
    if "stamp_ns" in vals:
        ns = np.asarray(vals.pop("stamp_ns"), np.int64)
        sec, nsec = np.divmod(ns, 1_000_000_000)
        vals["sec"], vals["nanosec"] = sec, nsec
    missing = set(layout.values) - set(vals)
    if missing:
        raise ValueError(f"values missing for {sorted(missing)}")
    for name in layout.values:
        view[name] = vals[name]


def encode_messages(layout: Layout, values: dict[str, object], n: int) -> U8:
    """(n, size) array of serialised messages (no record header)."""
    rows = np.empty((n, layout.size), np.uint8)
    rows[:] = np.frombuffer(bytes(layout.template), np.uint8)
    view = rows.view(layout.struct_dtype()).reshape(-1)
    vals = dict(values)
    if "stamp_ns" in vals:
        sec, nsec = np.divmod(np.asarray(vals.pop("stamp_ns"), np.int64), 1_000_000_000)
        vals["sec"], vals["nanosec"] = sec, nsec
    for name in layout.values:
        view[name] = vals[name]
    return rows
