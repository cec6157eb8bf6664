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

from piston_vib_ros.bag.cdr import ENCAPSULATION
from piston_vib_ros.markers.scene import Marker

MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"
_IDENTITY = (0.0, 0.0, 0.0, 1.0)


class _Writer:
    def __init__(self) -> None:
        self.buf = bytearray(ENCAPSULATION)

    def align(self, n: int) -> None:
        pad = (-(len(self.buf) - 4)) % n
        self.buf += b"\x00" * pad

    def pack(self, fmt: str, *values: object, align: int) -> None:
        self.align(align)
        self.buf += struct.pack("<" + fmt, *values)

    def u32(self, value: int) -> None:
        self.pack("I", value, align=4)

    def string(self, text: str) -> None:
        data = text.encode()
        self.u32(len(data) + 1)
        self.buf += data + b"\x00"

    def stamp(self, stamp_ns: int, frame_id: str) -> None:
        sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
        self.pack("iI", sec, nanosec, align=4)
        self.string(frame_id)


def encode_marker_array(markers: Sequence[Marker], stamp_ns: int, frame_id: str) -> bytes:
    """The CDR serialisation of a MarkerArray of `markers`, each stamped `stamp_ns` (or its own) in `frame_id`."""
    w = _Writer()
    w.u32(len(markers))
    for m in markers:
        w.stamp(stamp_ns if m.stamp_ns is None else m.stamp_ns, frame_id)
        w.string(m.ns)
        w.pack("iii", m.id, m.type, 0, align=4)  # action ADD
        w.pack("7d", *m.position, *_IDENTITY, align=8)
        w.pack("3d", *m.scale, align=8)
        w.pack("4f", *m.color, align=4)
        sec, nanosec = divmod(m.lifetime_ns, 1_000_000_000)
        w.pack("iI", sec, nanosec, align=4)
        w.buf += b"\x00"  # frame_locked
        w.u32(len(m.points))
        if m.points:
            w.pack(f"{3 * len(m.points)}d", *(v for p in m.points for v in p), align=8)
        w.u32(len(m.colors))
        if m.colors:
            w.pack(f"{4 * len(m.colors)}f", *(v for c in m.colors for v in c), align=4)
        w.string("")  # texture_resource
        w.stamp(0, "")  # texture: CompressedImage header, format, data
        w.string("")
        w.u32(0)
        w.u32(0)  # uv_coordinates
        w.string(m.text)
        w.string("")  # mesh_resource
        w.string("")  # mesh_file: filename, data
        w.u32(0)
        w.buf += b"\x00"  # mesh_use_embedded_materials
    return bytes(w.buf)
