"""BagWriter: recordings in the rosbag2 (Jazzy) MCAP layout, written by `mcap.writer.Writer`.

The `mcap` library writes the file: header, schemas and channels (inside the chunks and
repeated in the summary), chunks with CRCs, message indexes, Statistics, chunk, attachment
and metadata indexes, summary offsets, footer. What this class adds is what the library
lacks (layout.py has the rosbag2 specifics; recording_file.py the naming, errors and
finishing both writers share):

- Chunks of at most `chunk_interval_s` of log time (default 1 s) besides the library's size
  limit (`chunk_size`, default 768 KiB as rosbag2): the library closes a chunk on size only,
  and a recording that is killed loses its open chunk. Every finished chunk is handed to the
  OS at once (the output stream is unbuffered), so after SIGKILL or power loss the `.part`
  file holds every finished chunk, readable with `--recover`. Call `flush()` from a timer when
  messages may stop arriving, so that an idle recording does not hold its last ones in memory.
- Crash-safe naming (RecordingFile): `close()` writes the rosbag2 Metadata record and the
  summary into `<path>.part`, then renames it to `<path>`.
- Errors as state (RecordingFile): an I/O failure (unwritable path, disk full, file size limit)
  never raises from `write`/`flush`/`close`; it sets `error` to one line, and the `.part` file
  keeps what was written. Programming errors (unknown channel id, a type that is not installed)
  raise ValueError.

Replay writes through bulk_writer.BulkWriter instead (ready-made records, measured there).
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from mcap.writer import CompressionType, IndexType, Writer

from piston_vib_ros.bag.layout import (
    DEFAULT_CHUNK_INTERVAL_S,
    DEFAULT_CHUNK_SIZE,
    METADATA_NAME,
    PROFILE,
    TopicCount,
    bag_metadata,
    channel_metadata,
    full_type,
    library_name,
)
from piston_vib_ros.bag.recording_file import RecordingFile
from piston_vib_ros.bag.schemas import MESSAGE_ENCODING, message_schema

_COMPRESSION = {"none": CompressionType.NONE, "zstd": CompressionType.ZSTD}


class _Sink:
    """The library's output stream: unbuffered writes to the `.part` file, and its position."""

    def __init__(self, path: Path):
        self.file = open(path, "wb", buffering=0)  # noqa: SIM115 - closed by BagWriter
        self.offset = 0

    def write(self, data: bytes | bytearray | memoryview) -> int:
        view = memoryview(data)
        while view:  # a regular file takes it all or raises; loop anyway
            n = self.file.write(view)
            view = view[n:]
        self.offset += len(data)
        return len(data)

    def tell(self) -> int:
        return self.offset

    def flush(self) -> None:
        """Nothing is buffered here."""


class BagWriter(RecordingFile):
    """Write a rosbag2-layout MCAP file through the mcap library; see the module docstring."""

    def __init__(
        self,
        path: str | os.PathLike[str],
        compression: str = "none",
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        *,
        chunk_interval_s: float = DEFAULT_CHUNK_INTERVAL_S,
        ros_distro: str | None = None,
    ):
        super().__init__(path, compression, chunk_size, chunk_interval_s=chunk_interval_s, ros_distro=ros_distro)
        self._schemas: dict[str, int] = {}
        self._channels: dict[int, TopicCount] = {}
        self._chunk_first: int | None = None  # log time of the open chunk's first message
        self._sink: _Sink | None = None
        self._writer: Writer | None = None
        try:
            self._sink = _Sink(self.part_path)
            self._writer = Writer(
                self._sink,  # type: ignore[arg-type]  # a stream: write/tell/flush
                chunk_size=self.chunk_size,
                compression=_COMPRESSION[compression],
                index_types=IndexType.ALL,
                repeat_channels=True,
                repeat_schemas=True,
                use_chunking=True,
                use_statistics=True,
                use_summary_offsets=True,
                enable_crcs=True,
            )
            self._writer.start(profile=PROFILE, library=library_name())
        except OSError as exc:
            self._record_error(exc)

    def _release(self) -> None:
        self._writer = None
        if self._sink is not None:
            with contextlib.suppress(OSError):
                self._sink.file.close()
        self._sink = None

    # -- channels ---------------------------------------------------------------------------
    def add_channel(self, topic: str, type_name: str, qos_profiles: Sequence[Mapping[str, Any]] | None = None) -> int:
        """Channel id for `topic` of `type_name` ('pkg/msg/Type'); adds schema and channel once.

        `qos_profiles`: the publishers' offered QoS as dicts (see qos.py); None stores rosbag2's
        default profile. Raises SchemaError (a ValueError) if the type's .msg is not installed.
        """
        full = full_type(type_name)
        with self._lock:
            known = self._known_channel(topic, full)
            if known is not None:
                return known
            schema = message_schema(full)
            metadata = channel_metadata(schema, qos_profiles)
            cid = self._new_channel(topic, full)
            self._channels[cid] = TopicCount(topic, full, metadata, 0)
            if self._writer is not None:
                try:
                    if full not in self._schemas:
                        self._schemas[full] = self._writer.register_schema(schema.name, schema.encoding, schema.data)
                    got = self._writer.register_channel(topic, MESSAGE_ENCODING, self._schemas[full], metadata)
                except OSError as exc:
                    self._record_error(exc)
                else:
                    assert got == cid, "channel ids follow the library's numbering"
            return cid

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """A Metadata record (name, string map), e.g. the run's parameters (bag/run_params.py).

        The open chunk is closed first, so the record lies between chunks and a streaming reader
        of a cut-off file still finds it; the library indexes it in the summary.
        """
        with self._lock:
            if not self.ok or self._writer is None:
                return
            try:
                self._writer.flush()
                self._writer.add_metadata(name, {str(k): str(v) for k, v in data.items()})
            except OSError as exc:
                self._record_error(exc)
            self._chunk_first = None

    # -- messages ---------------------------------------------------------------------------
    def write(self, channel_id: int, cdr: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        """Add one message (CDR bytes as published); never raises on I/O errors."""
        with self._lock:
            if channel_id not in self._channels:
                raise ValueError(f"unknown channel id {channel_id}")
            log_time = int(log_time_ns)
            publish = log_time if publish_time_ns is None else int(publish_time_ns)
            if log_time < 0 or publish < 0:
                raise ValueError("MCAP times are unsigned: log and publish time must be >= 0 ns")
            if not self.ok or self._writer is None or self._sink is None:
                self.dropped += 1
                return
            before = self._sink.offset
            try:
                self._writer.add_message(channel_id, log_time, cdr, publish)
                if self._sink.offset != before:  # the library closed the chunk (size)
                    self._chunk_first = None
                elif self._chunk_first is None:
                    self._chunk_first = log_time
                elif self.chunk_interval_ns > 0 and log_time - self._chunk_first >= self.chunk_interval_ns:
                    self._writer.flush()
                    self._chunk_first = None
            except OSError as exc:
                self._record_error(exc)
                self.dropped += 1
                return
            self._channels[channel_id].message_count += 1
            self._message_count += 1
            self._note_time(log_time)

    def flush(self) -> None:
        """Close the open chunk and hand it to the OS (call from a timer when idle)."""
        with self._lock:
            if self.ok and self._writer is not None:
                try:
                    self._writer.flush()
                except OSError as exc:
                    self._record_error(exc)
                self._chunk_first = None

    # -- finishing --------------------------------------------------------------------------
    def close(self) -> bool:
        """Finish the file (summary, footer) and rename it to its final name.

        Returns True when the complete file is in place; False if an error occurred (then
        `error` says what, and the `.part` file keeps every chunk written before it).
        """
        with self._lock:
            if self.closed:
                return self.error is None
            self.closed = True
            writer, sink = self._writer, self._sink
            if writer is None or sink is None:
                return False
            try:
                writer.flush()  # the last chunk before the rosbag2 record, as rosbag2 orders them
                writer.add_metadata(
                    METADATA_NAME,
                    bag_metadata(
                        self.path.name,
                        list(self._channels.values()),
                        self._message_count,
                        self._start_time or 0,
                        self._end_time,
                        self.ros_distro,
                    ),
                )
                writer.finish()
            except OSError as exc:
                self._record_error(exc)
                return False
            return self._publish(sink.file.fileno())
