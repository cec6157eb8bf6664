"""Our reader on every kind of valid MCAP file the `mcap` library's Writer makes.

Files are written by `mcap.writer.Writer` in every combination of its options: chunked or not,
index types (all, none, chunk only, message only, chunk + message), channels and schemas
repeated in the summary or only in the data section, with or without Statistics and Summary
Offsets, CRCs on or off, compression none / zstd / lz4 (chunked files). Each file also holds
an attachment, metadata records, a channel without schema and messages out of log-time order
(within a chunk and across chunks). What BagReader reads is compared with what was written,
message by message: channel, log time, publish time, sequence and bytes, in file order
(`tables`) and in log-time order (`messages`). `info` and `replay` run on a sample of the files
covering every option value; `replay` must give the same outputs as on the project's own recording of the same messages.
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.writer import CompressionType, IndexType, Writer
from mcap_util import assert_messages_close, read_mcap_ros2, run_cli

from piston_vib_core import load_preset
from piston_vib_ros import topics
from piston_vib_ros.bag import BagReader, BagWriter, message_schema
from piston_vib_ros.bag.cdr import encode_messages, float64_layout, joint_state_layout
from piston_vib_ros.replay.engine import replay_file

N = 240  # JointState messages per file (24 ms at 10 kHz), plus 40 Float64 and 10 JSON
INDEXES = {
    "all": IndexType.ALL,
    "none": IndexType.NONE,
    "chunk": IndexType.CHUNK,
    "message": IndexType.MESSAGE,
    "chunk+message": IndexType.CHUNK | IndexType.MESSAGE,
}
COMPRESSIONS = {"none": CompressionType.NONE, "zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4}


def _variants() -> list[dict[str, Any]]:
    out = []
    for chunked, index, rc, rs, stats, offsets, comp in itertools.product(
        (True, False), INDEXES, (True, False), (True, False), (True, False), (True, False), COMPRESSIONS
    ):
        if not chunked and comp != "none":
            continue  # compression applies to chunks only
        crcs = len(out) % 2 == 0  # CRCs on in every other file: both cases everywhere
        out.append(
            dict(chunked=chunked, index=index, repeat_channels=rc, repeat_schemas=rs, stats=stats, offsets=offsets)
            | dict(compression=comp, crcs=crcs)
        )
    return out


VARIANTS = _variants()
# info and replay read through the same BagReader: they run on a sample in which every value of
# every option appears (every 13th file), the reader itself on all of them.
SAMPLED = VARIANTS[::13]


def _name(v: dict[str, Any]) -> str:
    return "-".join(
        [
            "chunked" if v["chunked"] else "flat",
            f"idx_{v['index']}",
            "rc" if v["repeat_channels"] else "norc",
            "rs" if v["repeat_schemas"] else "nors",
            "stats" if v["stats"] else "nostats",
            "so" if v["offsets"] else "noso",
            v["compression"],
            "crc" if v["crcs"] else "nocrc",
        ]
    )


def _content() -> list[tuple[str, int, int, int, bytes]]:
    """(topic, log_time, publish_time, sequence, data) in write order."""
    rate = 10_000.0
    start = 1_700_000_000_000_000_000
    stamps = start + np.rint(np.arange(N) * (1e9 / rate)).astype(np.int64)
    theta = np.mod(314.159 * np.arange(N) / rate, 2 * np.pi)
    torque = 40.0 * np.sin(theta) + 5.0
    js = encode_messages(
        joint_state_layout("", [topics.DEFAULT_JOINT_NAME], 1, 1, 1),
        {"stamp_ns": stamps, "position": theta, "velocity": np.full(N, 314.159), "effort": torque},
        N,
    )
    f64 = encode_messages(float64_layout(), {"data": np.arange(40) * 0.5}, 40)
    out: list[tuple[str, int, int, int, bytes]] = []
    for i in range(N):
        log = int(stamps[i]) + 50_000
        out.append(("/rig/" + topics.JOINT_STATE_TOPIC, log, log - 1000, i, js[i].tobytes()))
        if i % 6 == 0:
            k = i // 6
            # log times out of order: every other Float64 is logged 3 ms early (an earlier chunk's span)
            t = log - 3_000_000 + 7 if k % 2 else log + 13
            out.append(("/rig/other", t, t, k, f64[k].tobytes()))
        if i % 24 == 0:
            out.append(("/notes", log + 29, log + 29, i, b'{"i": %d}' % i))
    return out


CONTENT = _content()


def write_variant(path: Path, v: dict[str, Any]) -> None:
    with open(path, "wb") as f:
        w = Writer(
            f,
            chunk_size=2048,
            compression=COMPRESSIONS[v["compression"]],
            index_types=INDEXES[v["index"]],
            repeat_channels=v["repeat_channels"],
            repeat_schemas=v["repeat_schemas"],
            use_chunking=v["chunked"],
            use_statistics=v["stats"],
            use_summary_offsets=v["offsets"],
            enable_crcs=v["crcs"],
            enable_data_crcs=v["crcs"],
        )
        w.start(profile="ros2", library="test")
        ids: dict[str, int] = {}
        for topic, type_name in (
            ("/rig/" + topics.JOINT_STATE_TOPIC, topics.TYPE_JOINT_STATE),
            ("/rig/other", topics.TYPE_FLOAT64),
        ):
            s = message_schema(type_name)
            sid = w.register_schema(s.name, s.encoding, s.data)
            ids[topic] = w.register_channel(topic, "cdr", sid, {"topic_type_hash": s.type_hash})
        ids["/notes"] = w.register_channel("/notes", "json", 0)
        for k, (topic, log, pub, seq, data) in enumerate(CONTENT):
            w.add_message(ids[topic], log, data, pub, seq)
            if k == 100:
                w.add_attachment(log, log, "calibration.txt", "text/plain", b"gain 1.0\n" * 50)
            if k == 200:
                w.add_metadata("run", {"operator": "test", "bench": "7"})
        w.add_metadata("rosbag2", {"serialized_metadata": "version: 9\n"})
        w.finish()


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("matrix")
    out = {}
    for v in VARIANTS:
        path = d / f"{_name(v)}.mcap"
        write_variant(path, v)
        out[_name(v)] = path
    return out


def _read_tables(path: Path) -> tuple[list[tuple[str, int, int, int, bytes]], BagReader]:
    got = []
    with BagReader(path) as bag:
        for table in bag.tables():
            for i in range(len(table)):
                got.append(
                    (
                        bag.channels[int(table.channel_id[i])].topic,
                        int(table.log_time[i]),
                        int(table.publish_time[i]),
                        int(table.sequence[i]),
                        table.data(i),
                    )
                )
    return got, bag


def test_matrix_covers_every_option() -> None:
    assert len(VARIANTS) == 320
    for key in ("chunked", "index", "repeat_channels", "repeat_schemas", "stats", "offsets", "compression", "crcs"):
        assert len({str(v[key]) for v in VARIANTS}) >= 2, key
        assert {str(v[key]) for v in SAMPLED} == {str(v[key]) for v in VARIANTS}, key


@pytest.mark.parametrize("name", [_name(v) for v in VARIANTS])
def test_reader_reads_exactly_what_was_written(files: dict[str, Path], name: str) -> None:
    path = files[name]
    got, _ = _read_tables(path)
    assert got == CONTENT  # file order = write order
    # log-time order (the order `play` uses): a stable sort of what was written
    with BagReader(path) as bag:
        ordered = [(m.channel.topic, m.log_time, m.publish_time, m.sequence, m.data) for m in bag.messages()]
        assert ordered == sorted(CONTENT, key=lambda m: m[1])
        by_topic = {c.topic: c for c in bag.channels.values()}
        assert sorted(by_topic) == ["/notes", "/rig/crank/joint_state", "/rig/other"]
        js = by_topic["/rig/" + topics.JOINT_STATE_TOPIC]
        assert js.type_name == topics.TYPE_JOINT_STATE and js.schema_encoding == "ros2msg"
        assert js.schema_text == message_schema(topics.TYPE_JOINT_STATE).text
        assert js.metadata["topic_type_hash"] == message_schema(topics.TYPE_JOINT_STATE).type_hash
        assert by_topic["/notes"].type_name == "" and by_topic["/notes"].message_encoding == "json"
        counts = {c.topic: c.message_count for c in bag.channels.values()}
        assert counts == {t: sum(1 for m in CONTENT if m[0] == t) for t in counts}
        assert bag.message_count == len(CONTENT)
        assert (bag.start_time, bag.end_time) == (min(m[1] for m in CONTENT), max(m[1] for m in CONTENT))
        assert bag.metadata["run"] == {"operator": "test", "bench": "7"}


@pytest.fixture(scope="module")
def reference_replay(tmp_path_factory: pytest.TempPathFactory, files: dict[str, Path]) -> dict:
    """Replay of the same crank messages recorded by the project's own writer."""
    d = tmp_path_factory.mktemp("ref")
    src, out = d / "ref_in.mcap", d / "ref_out.mcap"
    with BagWriter(src) as w:
        cid = w.add_channel("/rig/" + topics.JOINT_STATE_TOPIC, topics.TYPE_JOINT_STATE)
        for topic, log, pub, _, data in CONTENT:
            if topic == "/rig/" + topics.JOINT_STATE_TOPIC:
                w.write(cid, data, log, pub)
    replay_file(src, out, load_preset())
    return read_mcap_ros2(out)


@pytest.mark.parametrize("name", [_name(v) for v in SAMPLED])
def test_info_and_replay_on_every_variant(
    files: dict[str, Path], name: str, tmp_path: Path, reference_replay: dict
) -> None:
    info = run_cli("info", str(files[name]))
    assert info.returncode == 0, info.stderr
    lines = {ln.split()[0]: ln.split() for ln in info.stdout.splitlines() if ln.startswith("/")}
    assert lines["/rig/crank/joint_state"][2] == str(N)
    assert lines["/rig/other"][2] == "40"
    assert f"Messages:  {len(CONTENT)}" in info.stdout
    out = tmp_path / "out.mcap"
    report = replay_file(files[name], out, load_preset())
    assert report.accepted == N
    got = read_mcap_ros2(out)
    assert {t: [m[0] for m in v] for t, v in got.items()} == {t: [m[0] for m in v] for t, v in reference_replay.items()}
    for topic, ref in reference_replay.items():  # chunk boundaries differ: floats agree to rounding
        assert_messages_close([m[1] for m in got[topic]], [m[1] for m in ref])


def test_a_message_on_an_undefined_channel_is_an_error_not_a_gap(tmp_path: Path) -> None:
    """A valid-looking file whose messages name a channel nothing defines: one line, exit 1."""
    from mcap_util import assert_one_line_error

    path = tmp_path / "orphan.mcap"
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=1024, compression=CompressionType.NONE)
        w.start(profile="ros2")
        s = message_schema(topics.TYPE_FLOAT64)
        cid = w.register_channel("/ok", "cdr", w.register_schema(s.name, s.encoding, s.data))
        for k in range(50):
            w.add_message(cid, k, CONTENT[1][4], k)
            w.add_message(cid + 7, k, CONTENT[1][4], k)  # never registered
        w.finish()
    proc = run_cli("info", str(path))
    assert_one_line_error(proc, str(path), "channel 8, which no Channel record defines")
    assert proc.returncode == 2  # broken input (docs/interfaces.md, exit codes)


PLOT_VARIANTS = [v for v in VARIANTS if not v["repeat_channels"] and not v["repeat_schemas"] and not v["stats"]]
# plot reads through the same BagReader as the matrix above: one of the hardest files suffices
PLOT_VARIANTS = [next(v for v in PLOT_VARIANTS if v["chunked"] and v["index"] == "none" and v["compression"] == "lz4")]


@pytest.mark.parametrize("variant", PLOT_VARIANTS, ids=_name)
@pytest.mark.slow
def test_plot_of_a_library_written_file_equals_the_plot_of_ours(tmp_path: Path, variant: dict[str, Any]) -> None:
    """A replayed run copied message by message by the mcap library's Writer (channels and
    schemas only inside lz4 chunks, no index, no Statistics): `plot` draws exactly the same PNGs."""
    from mcap.reader import make_reader

    src, ours = tmp_path / "in.mcap", tmp_path / "ours" / "run.mcap"
    ours.parent.mkdir()
    with BagWriter(src) as w:
        cid = w.add_channel("/rig/" + topics.JOINT_STATE_TOPIC, topics.TYPE_JOINT_STATE)
        for topic, log, pub, _, data in CONTENT:
            if topic.endswith(topics.JOINT_STATE_TOPIC):
                w.write(cid, data, log, pub)
    replay_file(src, ours, load_preset())
    theirs = tmp_path / "theirs" / "run.mcap"
    theirs.parent.mkdir()
    with open(ours, "rb") as fin, open(theirs, "wb") as fout:
        reader = make_reader(fin)
        summary = reader.get_summary()
        w2 = Writer(
            fout,
            chunk_size=4096,
            compression=COMPRESSIONS[variant["compression"]],
            index_types=INDEXES[variant["index"]],
            repeat_channels=False,
            repeat_schemas=False,
            use_chunking=variant["chunked"],
            use_statistics=False,
            use_summary_offsets=variant["offsets"],
        )
        w2.start(profile="ros2", library="test")
        schema_ids = {sid: w2.register_schema(s.name, s.encoding, s.data) for sid, s in summary.schemas.items()}
        chan_ids = {
            cid: w2.register_channel(c.topic, c.message_encoding, schema_ids[c.schema_id], dict(c.metadata))
            for cid, c in summary.channels.items()
        }
        for _, channel, message in reader.iter_messages(log_time_order=False):
            w2.add_message(chan_ids[channel.id], message.log_time, message.data, message.publish_time)
        w2.finish()
    for path in (ours, theirs):
        proc = run_cli("plot", str(path))
        assert proc.returncode == 0, proc.stderr
    for name in ("run_time.png", "run_crank_angle.png"):
        assert (theirs.parent / name).read_bytes() == (ours.parent / name).read_bytes(), name
