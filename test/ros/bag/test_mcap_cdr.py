"""The bulk CDR codec against rclpy's own serialisation, on random messages of every type.

Decoding: messages serialised by rclpy (uninitialised padding, and trailing bytes after empty
sequences, as rclpy really produces them) decode in bulk to the values rclpy deserialises.
Encoding: bulk-encoded messages deserialise, in rclpy and in rosbags, to the values encoded.
Decoded messages are compared, never raw bytes (rclpy does not zero padding).
"""

from __future__ import annotations

import numpy as np
import pytest
from geometry_msgs.msg import Vector3Stamped, WrenchStamped
from mcap_util import plain
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import FluidPressure, JointState
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension

from piston_vib_ros import topics
from piston_vib_ros.bag import cdr

RNG = np.random.default_rng(20240607)
WORDS = ["", "a", "crank", "cylinder", "base_link", "x" * 13, "joint_7"]


def word() -> str:
    return str(RNG.choice(WORDS))


def stamp(msg) -> None:
    msg.header.stamp.sec = int(RNG.integers(-(2**31), 2**31))
    msg.header.stamp.nanosec = int(RNG.integers(0, 10**9))
    msg.header.frame_id = word()


def random_joint_state() -> JointState:
    m = JointState()
    stamp(m)
    n = int(RNG.integers(0, 4))
    m.name = [word() or "crank" for _ in range(n)]
    m.position = RNG.normal(size=n).tolist()
    m.velocity = RNG.normal(size=n).tolist() if RNG.random() < 0.6 else []
    m.effort = RNG.normal(size=n).tolist() if RNG.random() < 0.9 else []
    return m


def random_float64() -> Float64:
    return Float64(data=float(RNG.normal() * 10.0 ** int(RNG.integers(-300, 300))))


def random_pressure() -> FluidPressure:
    m = FluidPressure()
    stamp(m)
    m.fluid_pressure, m.variance = RNG.normal(size=2).tolist()
    return m


def random_multi_array() -> Float64MultiArray:
    m = Float64MultiArray()
    m.layout.dim = [
        MultiArrayDimension(label=word(), size=int(RNG.integers(0, 9)), stride=int(RNG.integers(0, 99)))
        for _ in range(int(RNG.integers(0, 3)))
    ]
    m.layout.data_offset = int(RNG.integers(0, 3))
    m.data = RNG.normal(size=int(RNG.integers(0, 12))).tolist()
    return m


def random_vector3() -> Vector3Stamped:
    m = Vector3Stamped()
    stamp(m)
    m.vector.x, m.vector.y, m.vector.z = RNG.normal(size=3).tolist()
    return m


def random_wrench() -> WrenchStamped:
    m = WrenchStamped()
    stamp(m)
    w = RNG.normal(size=6).tolist()
    m.wrench.force.x, m.wrench.force.y, m.wrench.force.z, m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z = w
    return m


CASES = {
    topics.TYPE_JOINT_STATE: (random_joint_state, JointState),
    topics.TYPE_FLOAT64: (random_float64, Float64),
    topics.TYPE_FLUID_PRESSURE: (random_pressure, FluidPressure),
    topics.TYPE_FLOAT64_MULTI_ARRAY: (random_multi_array, Float64MultiArray),
    topics.TYPE_VECTOR3_STAMPED: (random_vector3, Vector3Stamped),
    topics.TYPE_WRENCH_STAMPED: (random_wrench, WrenchStamped),
}


def values_as_message(type_name: str, layout: cdr.Layout, values: dict, k: int) -> dict:
    """The plain-dict message that decoded values (row k) and the layout's structure describe."""
    v = {name: np.asarray(col)[k] for name, col in values.items()}
    arr = lambda name, n: np.atleast_1d(v[name]).tolist() if n else []  # noqa: E731
    header = None
    if "sec" in v:
        header = {"stamp": {"sec": int(v["sec"]), "nanosec": int(v["nanosec"])}, "frame_id": layout.info["frame_id"]}
    if type_name == topics.TYPE_JOINT_STATE:
        i = layout.info
        return {
            "header": header,
            "name": i["names"],
            "position": arr("position", i["n_pos"]),
            "velocity": arr("velocity", i["n_vel"]),
            "effort": arr("effort", i["n_eff"]),
        }
    if type_name == topics.TYPE_FLOAT64:
        return {"data": float(v["data"])}
    if type_name == topics.TYPE_FLUID_PRESSURE:
        return {"header": header, "fluid_pressure": float(v["fluid_pressure"]), "variance": float(v["variance"])}
    if type_name == topics.TYPE_FLOAT64_MULTI_ARRAY:
        i = layout.info
        dims = [{"label": lb, "size": s, "stride": st} for lb, s, st in i["dims"]]
        return {"layout": {"dim": dims, "data_offset": i["data_offset"]}, "data": arr("data", i["n_data"])}
    xyz = lambda p: {a: float(v[f"{p}{a}"]) for a in "xyz"}  # noqa: E731
    if type_name == topics.TYPE_VECTOR3_STAMPED:
        return {"header": header, "vector": xyz("")}
    return {"header": header, "wrench": {"force": xyz("force_"), "torque": xyz("torque_")}}


@pytest.mark.parametrize("type_name", sorted(CASES))
def test_bulk_decode_equals_rclpy(type_name: str) -> None:
    make, cls = CASES[type_name]
    msgs = [make() for _ in range(400)]
    blobs = [serialize_message(m) for m in msgs]
    buf = np.frombuffer(b"".join(blobs), np.uint8)
    sizes = np.array([len(b) for b in blobs])
    offsets = np.concatenate(([0], np.cumsum(sizes)[:-1]))
    res = cdr.decode_many(type_name, buf, offsets, sizes)
    assert res.bad.size == 0
    seen = np.concatenate([g.index for g in res.groups])
    assert np.array_equal(np.sort(seen), np.arange(len(msgs)))  # every message decoded exactly once
    for group in res.groups:
        for k, i in enumerate(group.index.tolist()):
            expected = plain(deserialize_message(blobs[i], cls))
            assert values_as_message(type_name, group.layout, group.values, k) == expected


@pytest.mark.parametrize("type_name", sorted(CASES))
def test_bulk_encode_is_what_rclpy_and_rosbags_decode(type_name: str) -> None:
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    make, cls = CASES[type_name]
    proto = make()
    layout = cdr.parse_layout(type_name, serialize_message(proto)).trimmed()
    n = 50
    values = {}
    for name, (_, _, count) in layout.values.items():
        shape = (n,) if count == 1 else (n, count)
        if name == "sec":
            values[name] = RNG.integers(-(2**31), 2**31, size=n)
        elif name == "nanosec":
            values[name] = RNG.integers(0, 10**9, size=n)
        else:
            values[name] = RNG.normal(size=shape)
    rows = cdr.encode_messages(layout, values, n)
    for k in range(n):
        expected = values_as_message(type_name, layout, values, k)
        assert plain(deserialize_message(rows[k].tobytes(), cls)) == expected
        assert plain(store.deserialize_cdr(rows[k].tobytes(), type_name)) == expected


def test_record_rows_are_mcap_message_records() -> None:
    layout = cdr.vector3_stamped_layout("cylinder")
    rows = cdr.encode_records(
        layout,
        7,
        np.array([10, 20]),
        {"stamp_ns": np.array([1_500_000_000, 2_000_000_001]), "x": 1.0, "y": 2.0, "z": 0},
    )
    for k, log in enumerate((10, 20)):
        rec = rows[k].tobytes()
        assert rec[0] == 0x05 and int.from_bytes(rec[1:9], "little") == len(rec) - 9
        assert int.from_bytes(rec[9:11], "little") == 7
        assert int.from_bytes(rec[15:23], "little") == log == int.from_bytes(rec[23:31], "little")
        m = deserialize_message(rec[31:], Vector3Stamped)
        assert (m.header.stamp.sec, m.header.frame_id, m.vector.y) == ([1, 2][k], "cylinder", 2.0)
    assert deserialize_message(rows[1, 31:].tobytes(), Vector3Stamped).header.stamp.nanosec == 1


def test_malformed_messages_are_set_apart() -> None:
    good = serialize_message(Vector3Stamped())
    blobs = [good, good[:-9], b"\x01\x00\x00\x00" + good[4:], good + b"\x00" * 12, good]
    buf = np.frombuffer(b"".join(blobs), np.uint8)
    sizes = np.array([len(b) for b in blobs])
    res = cdr.decode_many(topics.TYPE_VECTOR3_STAMPED, buf, np.concatenate(([0], np.cumsum(sizes)[:-1])), sizes)
    assert sorted(res.bad.tolist()) == [1, 2, 3]
    assert sorted(np.concatenate([g.index for g in res.groups]).tolist()) == [0, 4]


@pytest.mark.parametrize("frame_id", ["", "cylinder", "a_much_longer_frame_id_7"])
def test_replay_records_carry_the_nodes_bytes(frame_id: str) -> None:
    """bulk_outputs declares the node's layouts without rclpy: for random samples, every byte of
    its records but CDR padding equals rclpy's serialisation of messages.py's messages."""
    from rclpy.serialization import serialize_message

    from piston_vib_core.stream import StreamOutput
    from piston_vib_ros.nodes.messages import SampleMessages, batch_message
    from piston_vib_ros.replay.bulk_outputs import BatchEncoder, SampleEncoder

    rng = np.random.default_rng(7)
    n = 50
    cols = {k: rng.normal(size=n) * 10.0 ** rng.integers(-8, 3) for k in ("fx_n", "fy_n", "x_m", "y_m")}
    cols |= {k: rng.normal(size=n) for k in ("vx_m_per_s", "vy_m_per_s")}
    out = StreamOutput(t_s=np.arange(n) * 1e-3, **cols)
    stamps = 1_700_000_000_000_000_000 + rng.integers(0, 10**12, n)
    enc = SampleEncoder(frame_id, [1, 2, 3, 4])
    rows = enc.encode(stamps, stamps + 5, out)
    node = SampleMessages(frame_id)
    for i in range(n):
        for k, msg in enumerate(node.fill_row(int(stamps[i]), out, i)):
            layout = enc.layouts[k]
            start = enc.record_offsets[k] + cdr.RECORD_HEADER_SIZE
            ours = rows[i, start : start + layout.size]
            theirs = np.frombuffer(bytes(serialize_message(msg)), np.uint8)[: layout.size]
            meaningful = np.asarray(layout.structural) | _value_bytes(layout)
            assert np.array_equal(ours[meaningful], theirs[meaningful]), (frame_id, k)
    t = np.arange(n) * 1e-3
    ours = np.frombuffer(BatchEncoder(9).encode(t, out, 1), np.uint8)[cdr.RECORD_HEADER_SIZE :]
    theirs = np.frombuffer(bytes(serialize_message(batch_message(t, out))), np.uint8)[: ours.size]
    layout = cdr.parse_layout(cdr.FLOAT64_MULTI_ARRAY, bytes(ours))
    meaningful = np.asarray(layout.structural) | _value_bytes(layout)
    assert layout.size == ours.size and np.array_equal(ours[meaningful], theirs[meaningful])


def _value_bytes(layout: cdr.Layout) -> np.ndarray:
    mask = np.zeros(layout.size, bool)
    for offset, dtype, count in layout.values.values():
        mask[offset : offset + np.dtype(dtype).itemsize * count] = True
    return mask


@pytest.mark.slow
def test_offline_replay_and_the_codec_load_no_rclpy(tmp_path) -> None:
    """The replay engine (and plot's and info's reading) run without rclpy, and the CDR codec
    does not depend on the topic contract."""
    import subprocess
    import sys

    src, dst = tmp_path / "in.mcap", tmp_path / "out.mcap"
    code = f"""
import sys
import piston_vib_ros.bag.cdr
assert "piston_vib_ros.topics" not in sys.modules, "cdr imports the topic contract"
from piston_vib_core import load_preset
from piston_vib_ros.demo.synthetic import write_joint_state_bag
from piston_vib_ros.replay.engine import replay_file
write_joint_state_bag({str(src)!r}, 3000)
report = replay_file({str(src)!r}, {str(dst)!r}, load_preset())
assert report.accepted == 3000
from piston_vib_ros.cli import main
assert main(["info", {str(dst)!r}]) == 0
assert main(["plot", {str(dst)!r}, "-o", {str(tmp_path / "plots")!r}]) == 0
loaded = sorted(m for m in sys.modules if m.split(".")[0] in ("rclpy", "rosidl_runtime_py", "rpyutils"))
assert not loaded, loaded
print("OK")
"""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 0 and proc.stdout.strip().endswith("OK"), proc.stderr


@pytest.mark.parametrize("frame_id", ["", "cylinder", "a_much_longer_frame_id_7"])
def test_the_nodes_sample_bytes_are_rclpys_messages(frame_id: str) -> None:
    """SampleBytes (what the live node publishes and records) deserialise, in rclpy, to messages.py's
    messages of the same sample, and carry their bytes but CDR padding."""
    from piston_vib_ros.nodes.messages import SampleMessages
    from piston_vib_ros.replay.bulk_outputs import SampleBytes, sample_layouts

    rng = np.random.default_rng(11)
    ours, ref = SampleBytes(frame_id), SampleMessages(frame_id)
    layouts = [layout for layout, _ in sample_layouts(frame_id)]
    for _ in range(40):
        stamp = 1_700_000_000_000_000_000 + int(rng.integers(0, 10**12))
        values = (rng.normal(size=6) * 10.0 ** rng.integers(-9, 4, 6)).tolist()
        for data, msg, layout in zip(ours.encode(stamp, *values), ref.fill(stamp, *values), layouts, strict=True):
            assert plain(deserialize_message(data, type(msg))) == plain(msg)
            theirs = np.frombuffer(bytes(serialize_message(msg)), np.uint8)[: len(data)]
            meaningful = np.asarray(layout.structural) | _value_bytes(layout)
            assert np.array_equal(np.frombuffer(data, np.uint8)[meaningful], theirs[meaningful])


def test_the_nodes_secondary_row_bytes_are_rclpys_message() -> None:
    """SecondaryRowBytes (piston/secondary of one sample, as the live node publishes it) deserialises, in
    rclpy, to secondary_message of the same row, and carries its bytes."""
    from piston_vib_ros.nodes.messages import SecondaryRowBytes, secondary_message
    from piston_vib_ros.topics import SECONDARY_FIELDS

    rng = np.random.default_rng(12)
    width = len(SECONDARY_FIELDS)
    ours = SecondaryRowBytes(width)
    for _ in range(40):
        row = (rng.normal(size=width) * 10.0 ** rng.integers(-9, 4, width)).tolist()
        data = ours.encode(row[0], tuple(row[1:]))
        msg = secondary_message(np.array([row]))
        assert plain(deserialize_message(data, type(msg))) == plain(msg)
        assert bytes(serialize_message(msg))[: len(data)] == data


def test_decode_joint_state_reads_what_rclpy_deserialises() -> None:
    """cdr.decode_joint_state (the live node's reader of crank samples) against rclpy, on random
    JointStates: several joints, empty and unequal lists, non-ASCII names, any stamp; and bytes
    that are no JointState are a CdrError, not a crash."""

    def wire_bytes(msg: JointState) -> bytes:  # as a subscription receives it (no spare bytes at the end)
        data = bytes(serialize_message(msg))
        return data[: cdr.parse_layout(cdr.JOINT_STATE, data).trimmed().size]

    rng = np.random.default_rng(3)
    for _ in range(200):
        m = JointState()
        m.header.stamp.sec, m.header.stamp.nanosec = int(rng.integers(0, 2**31)), int(rng.integers(0, 10**9))
        m.header.frame_id = rng.choice(["", "base", "bänk_7"])
        n = int(rng.integers(0, 4))
        m.name = [str(rng.choice(["crank", "x", "wéll", ""])) for _ in range(n)]
        sizes = [int(rng.choice([0, n, n + 1])) for _ in range(3)]
        m.position, m.velocity, m.effort = (rng.normal(size=k).tolist() for k in sizes)
        data = wire_bytes(m) if rng.random() < 0.5 else bytes(serialize_message(m))
        got = cdr.decode_joint_state(data)
        want = deserialize_message(data, JointState)
        assert (got.header.stamp.sec, got.header.stamp.nanosec) == (want.header.stamp.sec, want.header.stamp.nanosec)
        assert got.header.frame_id == want.header.frame_id and got.name == list(want.name)
        for field in ("position", "velocity", "effort"):
            assert list(getattr(got, field)) == list(getattr(want, field)), field
    good = wire_bytes(m)
    for bad in (b"", b"\x00\x01\x00\x00", good[:-3], good + bytes(40), b"\x01" + good[1:]):
        with pytest.raises(cdr.CdrError):
            cdr.decode_joint_state(bad)


def test_engine_forces_bytes_are_rclpys_engine_message() -> None:
    """engine/forces three ways: the live node's one-sample bytes (EngineForcesBytes) and replay's n-row layout
    (engine_forces_layout) against rclpy's serialisation of messages.engine_message of the same rows."""
    from piston_vib_ros.nodes.messages import engine_message
    from piston_vib_ros.replay.bulk_outputs import EngineForcesBytes, engine_forces_layout

    rng = np.random.default_rng(13)
    width = len(topics.ENGINE_FORCES_FIELDS)
    one = EngineForcesBytes()
    for _ in range(30):
        row = (rng.normal(size=width) * 10.0 ** rng.integers(-6, 5, width)).tolist()
        ours = one.encode(row)
        msg = engine_message(np.array([row]))
        assert plain(deserialize_message(ours, Float64MultiArray)) == plain(msg)
        layout = engine_forces_layout(1)
        theirs = np.frombuffer(bytes(serialize_message(msg)), np.uint8)[: len(ours)]
        meaningful = np.asarray(layout.structural) | _value_bytes(layout)
        assert len(ours) == layout.size and np.array_equal(
            np.frombuffer(ours, np.uint8)[meaningful], theirs[meaningful]
        )
    for n in (2, 17):
        table = rng.normal(size=(n, width))
        layout = engine_forces_layout(n)  # as replay writes a batch's engine/forces record
        rec = cdr.encode_records(layout, 5, np.array([7], np.int64), {"data": table.reshape(1, n * width)})
        buf = rec[0, cdr.RECORD_HEADER_SIZE :].tobytes()
        msg = engine_message(table)
        assert plain(deserialize_message(bytes(buf), Float64MultiArray)) == plain(msg)
        theirs = np.frombuffer(bytes(serialize_message(msg)), np.uint8)[: layout.size]
        meaningful = np.asarray(layout.structural) | _value_bytes(layout)
        assert np.array_equal(np.frombuffer(bytes(buf), np.uint8)[meaningful], theirs[meaningful])
