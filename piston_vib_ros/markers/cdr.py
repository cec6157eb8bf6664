"""visualization_msgs/msg/MarkerArray as CDR bytes, without rclpy (the node publishes them, replay records them).

XCDR1 little endian as rclpy writes it (bag/cdr.py has the rules): a 4-byte encapsulation header, then
every field aligned to its own size counted from the end of that header. The Jazzy Marker: header, ns,
id, type, action, pose, scale, color, lifetime, frame_locked, points, colors, texture_resource, texture
(sensor_msgs/CompressedImage), uv_coordinates, text, mesh_resource, mesh_file (visualization_msgs/MeshFile),
mesh_use_embedded_materials. test_markers.py reads these bytes back with rclpy and with rosbags.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

import numpy as np

from piston_vib_ros.bag.cdr import ENCAPSULATION
from piston_vib_ros.markers.scene import Marker

MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"
_IDENTITY = (0.0, 0.0, 0.0, 1.0)


_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")
_IDS = struct.Struct("<iii")
_POSE_TO_LIFETIME = struct.Struct("<10d4fiI")  # pose position, orientation, scale, color, lifetime sec, nanosec
_EMPTY_TAIL: dict[int, bytes] = {}  # texture .. mesh_use_embedded_materials of an untextured marker, by offset % 8


def _pad(buf: bytearray, n: int) -> None:
    pad = (-(len(buf) - 4)) % n
    if pad:
        buf += bytes(pad)


def _string(buf: bytearray, data: bytes) -> None:
    _pad(buf, 4)
    buf += _U32.pack(len(data) + 1)
    buf += data
    buf += b"\x00"


def _tail(buf: bytearray, text: bytes) -> None:
    """texture_resource, texture (CompressedImage), uv_coordinates, text, mesh_resource, mesh_file, mesh_use_..."""
    key = len(buf) % 8
    head = _EMPTY_TAIL.get(key)
    if head is None:  # the fields before `text` only depend on the alignment: built once per offset
        probe = bytearray(bytes(key + 4))  # 4: the encapsulation header the alignment counts from
        start = len(probe)
        _string(probe, b"")  # texture_resource
        _pad(probe, 4)
        probe += _STAMP.pack(0, 0)  # texture.header.stamp
        _string(probe, b"")  # texture.header.frame_id
        _string(probe, b"")  # texture.format
        _pad(probe, 4)
        probe += _U32.pack(0)  # texture.data
        probe += _U32.pack(0)  # uv_coordinates
        head = _EMPTY_TAIL[key] = bytes(probe[start:])
    buf += head
    _string(buf, text)
    _string(buf, b"")  # mesh_resource
    _string(buf, b"")  # mesh_file.filename
    _pad(buf, 4)
    buf += _U32.pack(0)  # mesh_file.data
    buf += b"\x00"  # mesh_use_embedded_materials


def _marker_into(buf: bytearray, m: Marker, stamp_ns: int, frame: bytes) -> tuple[int, int, int, int]:
    """Append one Marker's CDR bytes to buf; returns the offsets of its stamp, its pose (pose, scale, colour,
    lifetime follow), its points' and its colours' data."""
    sec, nanosec = divmod(int(stamp_ns if m.stamp_ns is None else m.stamp_ns), 1_000_000_000)
    _pad(buf, 4)
    at_stamp = len(buf)
    buf += _STAMP.pack(sec, nanosec)
    _string(buf, frame)
    _string(buf, m.ns.encode())
    _pad(buf, 4)
    buf += _IDS.pack(m.id, m.type, 0)  # action ADD
    _pad(buf, 8)
    at_pose = len(buf)
    # the color's floats need no padding: they follow 8-byte doubles
    buf += _POSE_TO_LIFETIME.pack(*m.position, *_IDENTITY, *m.scale, *m.color, *divmod(m.lifetime_ns, 1_000_000_000))
    buf += b"\x00"  # frame_locked
    _pad(buf, 4)
    buf += _U32.pack(len(m.points))
    if len(m.points):
        _pad(buf, 8)
    at_points = len(buf)
    if len(m.points):
        buf += np.asarray(m.points, "<f8").tobytes()
    _pad(buf, 4)
    buf += _U32.pack(len(m.colors))
    at_colors = len(buf)
    if len(m.colors):
        buf += np.asarray(m.colors, "<f4").tobytes()
    _tail(buf, m.text.encode())
    return at_stamp, at_pose, at_points, at_colors


def encode_marker_array(markers: Sequence[Marker], stamp_ns: int, frame_id: str) -> bytes:
    """The CDR serialisation of a MarkerArray of `markers`, each stamped `stamp_ns` (or its own) in `frame_id`."""
    buf = bytearray(ENCAPSULATION)
    buf += _U32.pack(len(markers))
    frame = frame_id.encode()
    for m in markers:
        _marker_into(buf, m, stamp_ns, frame)
    return bytes(buf)


class MarkerArrayEncoder:
    """`encode_marker_array` for a stream of arrays of the same structure, in one frame, cheaply.

    The bytes of all but the last marker are kept from the previous message while the markers keep their
    structure (namespace, id, type, number of points and colours, text, own stamp or not); a message then
    rewrites only each marker's stamp, pose, scale, colour, lifetime, points and colours in place, and
    encodes the last marker (the text, whose length changes) in full. The same bytes as
    `encode_marker_array`: `_marker_into` lays out both.
    """

    def __init__(self, frame_id: str):
        self.frame = frame_id.encode()
        self._key: tuple[object, ...] | None = None
        self._head = b""
        self._spans: list[tuple[int, int, int, int]] = []

    @staticmethod
    def _structure(markers: Sequence[Marker]) -> tuple[object, ...]:
        return tuple((m.ns, m.id, m.type, len(m.points), len(m.colors), m.text, m.stamp_ns is None) for m in markers)

    def encode(self, markers: Sequence[Marker], stamp_ns: int) -> bytes:
        """The CDR bytes of a MarkerArray of `markers` (at least one), as `encode_marker_array` gives them."""
        key = (len(markers), self._structure(markers[:-1]))
        if key != self._key:  # a new structure: lay it out once, the generic way
            buf = bytearray(ENCAPSULATION)
            buf += _U32.pack(len(markers))
            self._spans = [_marker_into(buf, m, stamp_ns, self.frame) for m in markers[:-1]]
            self._head, self._key = bytes(buf), key
        buf = bytearray(self._head)
        stamp = _STAMP.pack(*divmod(int(stamp_ns), 1_000_000_000))
        for m, (at_stamp, at_pose, at_points, at_colors) in zip(markers[:-1], self._spans, strict=True):
            if m.stamp_ns is None:
                buf[at_stamp : at_stamp + _STAMP.size] = stamp
            else:
                _STAMP.pack_into(buf, at_stamp, *divmod(int(m.stamp_ns), 1_000_000_000))
            life = divmod(m.lifetime_ns, 1_000_000_000)
            _POSE_TO_LIFETIME.pack_into(buf, at_pose, *m.position, *_IDENTITY, *m.scale, *m.color, *life)
            if len(m.points):
                buf[at_points : at_points + 24 * len(m.points)] = np.asarray(m.points, "<f8").tobytes()
            if len(m.colors):
                buf[at_colors : at_colors + 16 * len(m.colors)] = np.asarray(m.colors, "<f4").tobytes()
        _marker_into(buf, markers[-1], stamp_ns, self.frame)
        return bytes(buf)
