"""BagWriter and BulkWriter files as rosbag2 lays them out, read back by rosbags, mcap_ros2, the
mcap library's indexed and streamed readers (assert_valid_mcap: the checks of `mcap doctor`) and
our reader.

Also the writer's failure behaviour: unwritable paths and a file-size limit (a real EFBIG from
the kernel, the stand-in for a full disk) set `error` and never raise from write/close.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml
from geometry_msgs.msg import Vector3Stamped
from mcap_util import assert_valid_mcap, plain, read_mcap_ros2, read_rosbags
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from piston_vib_ros import topics
from piston_vib_ros.bag import BagWriter, BulkWriter, message_schema, open_bag, part_path
from piston_vib_ros.bag.cdr import encode_records, joint_state_layout
from piston_vib_ros.bag.qos import profiles_yaml


def joint_state(i: int) -> JointState:
    m = JointState()
    m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id = 1000 + i // 100, (i % 100) * 10_000_000, "base"
    m.name = ["crank"]
    m.position, m.velocity, m.effort = [0.01 * i], [314.0], [float(i % 17)]
    return m


def force(i: int) -> Float64MultiArray:
    m = Float64MultiArray()
    m.layout.dim = [MultiArrayDimension(label=topics.FORCE_LAYOUT_LABEL, size=2, stride=2)]
    m.data = [float(i), -0.5 * i]
    return m


def displacement(i: int) -> Vector3Stamped:
    m = Vector3Stamped()
    m.header.stamp.sec, m.header.frame_id = i, "cylinder"
    m.vector.x, m.vector.y = 1e-6 * i, 2e-3 * i
    return m


def write_sample(path: Path, compression: str = "none", n: int = 600) -> dict[str, list[tuple[int, object]]]:
    """A file with three topics written message by message; returns what was written."""
    written: dict[str, list[tuple[int, object]]] = {}
    with BagWriter(path, compression=compression, chunk_size=8 * 1024) as w:
        qos = [{"reliability": "best_effort", "depth": 5}]
        ids = {
            "/crank/joint_state": w.add_channel("/crank/joint_state", topics.TYPE_JOINT_STATE, qos),
            "/piston/force": w.add_channel("/piston/force", topics.TYPE_FLOAT64_MULTI_ARRAY),
            "/piston/displacement": w.add_channel("/piston/displacement", topics.TYPE_VECTOR3_STAMPED),
        }
        for i in range(n):
            t = 1_700_000_000_000_000_000 + i * 1_000_000
            for topic, make in (("/crank/joint_state", joint_state), ("/piston/force", force)):
                msg = make(i)
                w.write(ids[topic], serialize_message(msg), t, t - 1000)
                written.setdefault(topic, []).append((t, plain(msg)))
            if i % 3 == 0:
                msg = displacement(i)
                w.write(ids["/piston/displacement"], serialize_message(msg), t + 1)
                written.setdefault("/piston/displacement", []).append((t + 1, plain(msg)))
    assert w.error is None
    return written


@pytest.mark.parametrize("compression", ["none", "zstd"])
def test_independent_readers_decode_what_was_written(tmp_path: Path, compression: str) -> None:
    path = tmp_path / "run.mcap"
    written = write_sample(path, compression)
    assert path.exists() and not part_path(path).exists()
    assert read_rosbags(path) == written
    assert read_mcap_ros2(path) == written
    assert assert_valid_mcap(path) == sum(len(v) for v in written.values())
    with open_bag(path) as bag:
        assert bag.complete and bag.message_count == sum(len(v) for v in written.values())
        got = {}
        for m in bag.messages():
            got.setdefault(m.channel.topic, []).append(m.log_time)
        assert got == {t: [lt for lt, _ in v] for t, v in written.items()}


def test_layout_matches_rosbag2(tmp_path: Path) -> None:
    """Header profile, schemas, channel metadata, chunks with message indexes, summary and
    Statistics, the 'rosbag2' metadata record: read with the mcap library itself."""
    from mcap.reader import make_reader

    path = tmp_path / "run.mcap"
    written = write_sample(path, "zstd")
    with open(path, "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        schemas = {s.name: s for s in summary.schemas.values()}
        for type_name in (topics.TYPE_JOINT_STATE, topics.TYPE_FLOAT64_MULTI_ARRAY, topics.TYPE_VECTOR3_STAMPED):
            expected = message_schema(type_name)
            assert schemas[type_name].encoding == "ros2msg"
            assert schemas[type_name].data.decode() == expected.text
        channels = {c.topic: c for c in summary.channels.values()}
        js = channels["/crank/joint_state"]
        assert js.message_encoding == "cdr"
        assert set(js.metadata) == {"offered_qos_profiles", "topic_type_hash"}
        assert js.metadata["topic_type_hash"] == message_schema(topics.TYPE_JOINT_STATE).type_hash
        assert js.metadata["offered_qos_profiles"] == profiles_yaml([{"reliability": "best_effort", "depth": 5}])
        assert channels["/piston/force"].metadata["offered_qos_profiles"] == profiles_yaml(None)
        stats = summary.statistics
        assert stats.message_count == sum(len(v) for v in written.values())
        assert {channels[t].id: len(v) for t, v in written.items()} == stats.channel_message_counts
        assert stats.chunk_count == len(summary.chunk_indexes) > 1
        for ci in summary.chunk_indexes:
            assert ci.compression == "zstd" and ci.message_index_length > 0 and ci.message_index_offsets
        meta = list(reader.iter_metadata())
        assert [m.name for m in meta] == ["rosbag2"]
    bag_meta = yaml.safe_load(meta[0].metadata["serialized_metadata"])
    assert bag_meta["version"] == 9 and bag_meta["storage_identifier"] == "mcap"
    assert bag_meta["message_count"] == stats.message_count
    topics_meta = {t["topic_metadata"]["name"]: t for t in bag_meta["topics_with_message_count"]}
    assert (
        topics_meta["/crank/joint_state"]["topic_metadata"]["offered_qos_profiles"][0]["reliability"] == "best_effort"
    )
    assert topics_meta["/piston/force"]["message_count"] == len(written["/piston/force"])


def test_bulk_writer_records(tmp_path: Path) -> None:
    path = tmp_path / "bulk.mcap"
    layout = joint_state_layout("", ["crank"], 1, 1, 1)
    n = 5000
    with BulkWriter(path, chunk_size=64 * 1024, chunk_interval_s=0.25) as w:
        cid = w.add_channel("/crank/joint_state", topics.TYPE_JOINT_STATE)
        log = 10_000_000_000 + np.arange(n, dtype=np.int64) * 100_000  # 10 kHz
        values = {"stamp_ns": log, "position": np.arange(n) * 1e-3, "velocity": 1.0, "effort": -np.arange(n) * 1.0}
        rows = encode_records(layout, cid, log, values)
        w.write_records(rows.reshape(-1), np.arange(n) * rows.shape[1], np.full(n, cid), log)
    assert assert_valid_mcap(path) == n
    got = read_rosbags(path)
    js = got["/crank/joint_state"]
    assert len(js) == n and [t for t, _ in js] == log.tolist()
    assert js[123][1]["position"] == [0.123] and js[123][1]["effort"] == [-123.0]
    assert js[123][1]["header"]["stamp"] == {"sec": 10, "nanosec": 12_300_000}
    with open_bag(path) as bag:
        # 0.5 s of messages in chunks of at most 0.25 s span (and 64 KiB)
        assert bag.chunk_count >= 2
        assert all(c.end_time - c.start_time < 250_000_000 for c in bag._chunks)


def test_part_file_until_close_and_abort_removes_it(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    w = BagWriter(path)
    cid = w.add_channel("/piston/displacement", topics.TYPE_VECTOR3_STAMPED)
    w.write(cid, serialize_message(displacement(1)), 5)
    assert part_path(path).exists() and not path.exists()
    assert w.close() and path.exists() and not part_path(path).exists()
    w2 = BagWriter(tmp_path / "other.mcap")
    w2.add_channel("/x", topics.TYPE_FLOAT64)
    w2.abort()
    assert not (tmp_path / "other.mcap").exists() and not part_path(tmp_path / "other.mcap").exists()


@pytest.mark.parametrize("where", ["missing_dir", "under_a_file"])
def test_unwritable_path_sets_error_and_never_raises(tmp_path: Path, where: str) -> None:
    (tmp_path / "file").write_text("x")
    path = tmp_path / ("missing/run.mcap" if where == "missing_dir" else "file/run.mcap")
    w = BagWriter(path)
    assert w.error is not None and str(path) in w.error and "\n" not in w.error
    cid = w.add_channel("/x", topics.TYPE_FLOAT64)  # still usable: the caller keeps running
    w.write(cid, b"\x00\x01\x00\x00" + bytes(8), 1)
    assert w.dropped == 1
    assert w.close() is False
    assert not path.exists() and not part_path(path).exists()


def test_file_size_limit_is_an_error_not_a_crash(tmp_path: Path) -> None:
    """A real write failure: RLIMIT_FSIZE makes the kernel refuse the write (EFBIG), as a full
    disk would (ENOSPC). The writer reports it, keeps the complete chunks, and stays usable."""
    path = tmp_path / "big.mcap"
    script = textwrap.dedent(
        f"""
        import resource, signal
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # get EFBIG instead of being killed
        resource.setrlimit(resource.RLIMIT_FSIZE, (200_000, 200_000))
        from piston_vib_ros.bag import BagWriter
        w = BagWriter({str(path)!r}, chunk_size=16 * 1024)
        cid = w.add_channel("/x", "std_msgs/msg/Float64")
        for i in range(100_000):
            w.write(cid, b"\\x00\\x01\\x00\\x00" + i.to_bytes(8, "little"), 1_000_000 + i)
        assert w.close() is False
        print("ERROR", w.error)
        print("DROPPED", w.dropped)
        """
    )
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60, check=False)
    assert proc.returncode == 0, proc.stderr
    assert "File too large" in proc.stdout and int(proc.stdout.split("DROPPED")[1]) > 0
    assert not path.exists()
    with open_bag(part_path(path), recover=True) as bag:  # what was written before is there
        assert not bag.complete and bag.chunk_count >= 5
        assert bag.message_count == sum(len(t) for t in bag.tables()) > 1000


def test_writer_refuses_bad_arguments(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="compression"):
        BagWriter(tmp_path / "a.mcap", compression="lz5")
    w = BagWriter(tmp_path / "a.mcap")
    with pytest.raises(ValueError, match="unknown channel"):
        w.write(3, b"", 0)
    cid = w.add_channel("/x", topics.TYPE_FLOAT64)
    assert w.add_channel("/x", topics.TYPE_FLOAT64) == cid
    with pytest.raises(ValueError, match="already has type"):
        w.add_channel("/x", topics.TYPE_JOINT_STATE)
    w.abort()
    assert not os.listdir(tmp_path)


@pytest.mark.parametrize("layout", ["chunked_lz4", "unchunked", "mcap_ros2"])
def test_reads_files_of_other_writers(tmp_path: Path, layout: str) -> None:
    """Files from the mcap library's own writers (lz4 chunks with schemas inside them, loose
    unchunked messages, mcap_ros2's writer) read back message for message."""
    from mcap.writer import CompressionType, Writer

    path = tmp_path / "foreign.mcap"
    msgs = [joint_state(i) for i in range(300)]
    schema = message_schema(topics.TYPE_JOINT_STATE)
    if layout == "mcap_ros2":
        from mcap_ros2.writer import Writer as Ros2Writer

        with open(path, "wb") as f:
            w2 = Ros2Writer(f)
            s = w2.register_msgdef(schema.name, schema.text)
            for i, m in enumerate(msgs):
                w2.write_message("/crank/joint_state", s, m, log_time=1000 + i, publish_time=1000 + i)
            w2.finish()
    else:
        with open(path, "wb") as f:
            w = Writer(
                f,
                compression=CompressionType.LZ4,
                chunk_size=4096,
                use_chunking=layout == "chunked_lz4",
            )
            w.start(profile="ros2", library="test")
            sid = w.register_schema(schema.name, schema.encoding, schema.data)
            cid = w.register_channel("/crank/joint_state", "cdr", sid)
            for i, m in enumerate(msgs):
                w.add_message(cid, 1000 + i, serialize_message(m), 1000 + i)
            w.finish()
    with open_bag(path) as bag:
        assert bag.message_count == 300
        got = [(m.log_time, m.data) for m in bag.messages()]
        assert [t for t, _ in got] == list(range(1000, 1300))
        assert len({c.topic for c in bag.channels.values()}) == 1
        if layout == "chunked_lz4":
            assert bag.compressions() == ["lz4"] and bag.chunk_count > 1
    from rclpy.serialization import deserialize_message

    assert [plain(deserialize_message(d, JointState)) for _, d in got] == [plain(m) for m in msgs]
