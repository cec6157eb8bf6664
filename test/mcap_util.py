"""Helpers for the MCAP tests: the two independent readers, and messages as plain values.

`plain()` turns an rclpy message, a rosbags message or an mcap_ros2 message into nested dicts
and lists of Python scalars, so the three can be compared with ==.
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parent.parent


def plain(msg: Any) -> Any:
    if isinstance(msg, (bool, int, float, str)) or msg is None:
        return msg
    if isinstance(msg, bytes):
        return list(msg)
    if isinstance(msg, np.ndarray):
        return msg.tolist()
    if isinstance(msg, (list, tuple)) or type(msg).__name__ == "array":
        return [plain(v) for v in msg]
    if hasattr(msg, "get_fields_and_field_types"):  # rclpy
        return {k: plain(getattr(msg, k)) for k in msg.get_fields_and_field_types()}
    # A message's constants (Marker.ARROW, ...) are not its content: ROS 2 spells them in upper case,
    # fields in lower case; one reader carries them as attributes, the other does not.
    if dataclasses.is_dataclass(msg):  # rosbags
        names = [f.name for f in dataclasses.fields(msg) if not f.name.startswith("__")]
        return {k: plain(getattr(msg, k)) for k in names if not k.isupper()}
    if hasattr(msg, "__slots__"):  # mcap_ros2 dynamic classes
        return {k: plain(getattr(msg, k)) for k in msg.__slots__ if not k.isupper()}
    if hasattr(msg, "__dict__"):
        return {k: plain(v) for k, v in vars(msg).items() if not k.isupper()}
    raise TypeError(f"cannot make {type(msg)} plain")


def read_rosbags(path: Path) -> dict[str, list[tuple[int, Any]]]:
    """topic -> [(log_time, plain message)] via rosbags.highlevel.AnyReader."""
    from rosbags.highlevel import AnyReader

    out: dict[str, list[tuple[int, Any]]] = {}
    with AnyReader([Path(path)]) as reader:
        for conn, t, raw in reader.messages():
            out.setdefault(conn.topic, []).append((t, plain(reader.deserialize(raw, conn.msgtype))))
    return out


def read_mcap_ros2(path: Path) -> dict[str, list[tuple[int, Any]]]:
    """topic -> [(log_time, plain message)] via mcap's reader and mcap_ros2.decoder."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out: dict[str, list[tuple[int, Any]]] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
            out.setdefault(channel.topic, []).append((message.log_time, plain(decoded)))
    return out


def cli(*args: str, env: dict[str, str] | None = None, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    """`piston-vib ARGS` in a subprocess (the real entry point, as a user runs it)."""
    return subprocess.run(
        [sys.executable, "-m", "piston_vib_ros", *args],
        capture_output=True,
        text=True,
        env=env or dict(os.environ),
        timeout=timeout,
        cwd=REPO,
        check=False,
    )


def replayed_recording(folder: Path, samples: int) -> Path:
    """`folder`/r.mcap: `samples` crank inputs (1 kHz, 18 deg per sample, 5 N m) replayed from a CSV by
    the real executable (no ROS graph needed); the recording the command-line tests work on."""
    csv = folder / "in.csv"
    csv.write_text("time,angle,torque\n" + "".join(f"{i / 1000!r},{i * 18.0 % 720!r},5.0\n" for i in range(samples)))
    out = folder / "r.mcap"
    res = subprocess.run(
        [str(Path(sys.prefix) / "bin" / "piston-vib"), "replay", "--input", str(csv), "--map", "theta_rad=angle[deg]",
         "torque_n_m=torque[N m]", "-o", str(out), "--quiet"],
        capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    return out


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    """`piston-vib ARGS` in this process (cli.main, as the entry point calls it), output captured.

    Cheaper than a subprocess (no interpreter start-up); an exception escaping main() would be
    a traceback for the user, so it fails the test here.
    """
    import contextlib
    import io

    from piston_vib_ros.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(list(args))
        except SystemExit as exc:  # argparse errors
            code = int(exc.code or 0)
    return subprocess.CompletedProcess(["piston-vib", *args], code, out.getvalue(), err.getvalue())


def assert_one_line_error(proc: subprocess.CompletedProcess[str], *fragments: str) -> None:
    """Non-zero exit, one line on stderr naming the problem, no traceback."""
    assert proc.returncode != 0, proc.stdout
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    assert "error:" in lines[0], lines[0]
    for frag in fragments:
        assert frag in lines[0], (frag, lines[0])


def wait_for(condition: Callable[[], bool], timeout: float, what: str, period: float = 0.02) -> None:
    """Poll `condition` until it holds; fail with `what` after `timeout` seconds."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return
        time.sleep(period)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def _leaves(obj: Any, path: str, out: dict[str, list[Any]]) -> None:
    if isinstance(obj, dict):
        for k in sorted(obj):
            _leaves(obj[k], f"{path}.{k}", out)
    elif isinstance(obj, list):
        out.setdefault(f"{path}#len", []).append(len(obj))
        for i, v in enumerate(obj):
            _leaves(v, f"{path}[{i}]", out)
    else:
        out.setdefault(path, []).append(obj)


def assert_messages_close(got: list[Any], ref: list[Any], rtol: float = 1e-9) -> None:
    """Same messages: structure, strings and integers exactly; floats to `rtol` of each field's
    largest magnitude (the core's array and one-sample paths agree to ~1e-13, not bit for bit)."""
    assert len(got) == len(ref), (len(got), len(ref))
    lg: dict[str, list[Any]] = {}
    lr: dict[str, list[Any]] = {}
    for g, r in zip(got, ref, strict=True):
        _leaves(g, "", lg)
        _leaves(r, "", lr)
    assert sorted(lg) == sorted(lr), set(lg) ^ set(lr)
    for key, rv in lr.items():
        gv = lg[key]
        assert len(gv) == len(rv), key
        if rv and isinstance(rv[0], float):
            a, b = np.asarray(gv, float), np.asarray(rv, float)
            scale = float(np.max(np.abs(b))) if b.size else 0.0
            assert np.allclose(a, b, rtol=rtol, atol=rtol * scale), (key, float(np.max(np.abs(a - b))), scale)
        else:
            assert gv == rv, key


def assert_valid_mcap(path: Path) -> int:
    """The checks of `mcap doctor` that the mcap library's readers and rosbags can make.

    Seeking reader with CRCs validated: header profile ros2; summary with Statistics, chunk
    indexes, schemas and channels (rosbag2 metadata on each channel); every chunk's CRC, time
    range and message index entries (each points at a Message record with that log time);
    Statistics' counts and time range equal to the messages. Streamed reader (data-section CRC
    validated): the same messages. rosbags opens the file as a rosbag2 bag and reads them all.
    Returns the message count.
    """
    import zlib

    import lz4.frame
    import zstandard
    from mcap.data_stream import ReadDataStream
    from mcap.reader import NonSeekingReader, SeekingReader
    from mcap.records import Chunk, Message
    from mcap.stream_reader import StreamReader, breakup_chunk
    from rosbags.highlevel import AnyReader

    with open(path, "rb") as f:
        reader = SeekingReader(f, validate_crcs=True)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.chunk_indexes or summary.statistics.message_count == 0
        for channel in summary.channels.values():
            assert channel.schema_id in summary.schemas, channel.topic
            assert channel.message_encoding == "cdr"
            assert summary.schemas[channel.schema_id].encoding == "ros2msg"
            assert set(channel.metadata) >= {"offered_qos_profiles", "topic_type_hash"}, channel.topic
            assert channel.metadata["topic_type_hash"].startswith("RIHS01_"), channel.topic
        assert "rosbag2" in [m.name for m in reader.iter_metadata()]
        counts: dict[int, int] = {}
        times = []
        for ci in summary.chunk_indexes:
            f.seek(ci.chunk_start_offset + 9)
            chunk = Chunk.read(ReadDataStream(f))
            if chunk.compression == "zstd":
                data = zstandard.ZstdDecompressor().decompress(chunk.data, max_output_size=chunk.uncompressed_size)
            elif chunk.compression == "lz4":
                data = lz4.frame.decompress(chunk.data)
            else:
                assert chunk.compression == "", chunk.compression
                data = chunk.data
            assert chunk.uncompressed_crc == zlib.crc32(data), "chunk CRC"
            msgs = [r for r in breakup_chunk(chunk, validate_crc=True) if isinstance(r, Message)]
            assert msgs, "empty chunk"
            assert chunk.message_start_time == min(m.log_time for m in msgs)
            assert chunk.message_end_time == max(m.log_time for m in msgs)
            assert ci.message_index_offsets, "chunk without message indexes"
            indexed = 0
            for cid, offset in ci.message_index_offsets.items():
                f.seek(offset)
                index = next(StreamReader(f, skip_magic=True).records)
                assert index.channel_id == cid
                for log_time, at in index.records:
                    assert data[at] == 0x05 and int.from_bytes(data[at + 15 : at + 23], "little") == log_time
                indexed += len(index.records)
            assert indexed == len(msgs), "message index misses messages"
            for m in msgs:
                counts[m.channel_id] = counts.get(m.channel_id, 0) + 1
                times.append(m.log_time)
        stats = summary.statistics
        assert stats.message_count == len(times) == sum(counts.values())
        assert {k: v for k, v in stats.channel_message_counts.items() if v} == counts
        if times:
            assert (stats.message_start_time, stats.message_end_time) == (min(times), max(times))
        assert stats.chunk_count == len(summary.chunk_indexes)
        f.seek(0)
        seeking = sum(1 for _ in SeekingReader(f, validate_crcs=True).iter_messages(log_time_order=False))
        f.seek(0)
        streamed = sum(1 for _ in NonSeekingReader(f, validate_crcs=True).iter_messages(log_time_order=False))
    assert seeking == streamed == len(times)
    with AnyReader([Path(path)]) as bag:
        assert sum(1 for _ in bag.messages()) == len(times)
        assert bag.message_count == len(times)
    return len(times)
