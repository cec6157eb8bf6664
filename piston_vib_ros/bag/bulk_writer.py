"""BulkWriter: replay's output writer, for records built in bulk (the same layout as BagWriter).

Why not `mcap.writer.Writer`: replay builds whole Message records as numpy rows (bag/cdr.py,
replay/bulk_outputs.py) and hands over a chunk's worth at a time; the library takes one
message at a time, and on the node's path (mcap reader, rclpy deserialize, process_one, rclpy
serialize, mcap writer) replay costs about 76 us per input message against 2.6 us on this
one (`bench/replay_throughput.py`, README). So this writer takes ready-made records
(`write_records`) and writes Chunk and Message Index records itself; every other record
(Header, Schema, Channel, Statistics, Chunk Index, Metadata, Summary Offset, Footer) is
encoded by the mcap library's record classes (records.encode). Layout (layout.py): as BagWriter,
except that Schema and Channel records are written top-level as soon as they are added.
Tests read every file it writes with the mcap library's readers (indexed and streamed),
rosbags and mcap_ros2.

Crash safety and errors are BagWriter's (recording_file.RecordingFile): `<path>.part` renamed
by `close()`; every finished chunk handed to the OS at once; chunks close after `chunk_size`
bytes or `chunk_interval_s` of log time; an I/O failure sets `error` (one line) and never raises.
"""

from __future__ import annotations

import contextlib
import os
import struct
import zlib
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from mcap import records as mr
from mcap.opcode import Opcode
from numpy.typing import NDArray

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
from piston_vib_ros.bag.records import MAGIC, chunk_record, encode, message_index_record
from piston_vib_ros.bag.schemas import MESSAGE_ENCODING, MessageSchema, message_schema


class BulkWriter(RecordingFile):
    """Write a rosbag2-layout MCAP file from ready-made records; see the module docstring."""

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
        self._compressor: Any = None
        if compression == "zstd":
            import zstandard

            self._compressor = zstandard.ZstdCompressor(level=1)
        self._schemas: dict[str, tuple[int, MessageSchema]] = {}
        self._channels: dict[int, mr.Channel] = {}
        self._counts: dict[int, int] = {}
        self._chunk_indexes: list[mr.ChunkIndex] = []
        self._metadata_indexes: list[mr.MetadataIndex] = []  # add_metadata's records
        self._reset_chunk()
        self._file: Any = None
        self._offset = 0
        try:
            self._file = open(self.part_path, "wb")  # noqa: SIM115 - lives as long as the writer
        except OSError as exc:
            self._record_error(exc)
            return
        self._emit(MAGIC + encode(mr.Header(profile=PROFILE, library=library_name())))

    def _reset_chunk(self) -> None:
        self._buf = bytearray()
        self._chunk_start: int | None = None
        self._chunk_end = 0
        self._idx_blocks: list[tuple[NDArray[np.uint16], NDArray[np.int64], NDArray[np.int64]]] = []

    def _release(self) -> None:
        if self._file is not None:
            with contextlib.suppress(OSError):
                self._file.close()
        self._file = None

    def _emit(self, data: bytes | bytearray | memoryview) -> bool:
        """Append to the file and hand it to the OS; False (and `error` set) on failure."""
        if self._file is None:
            return False
        try:
            self._file.write(data)
            self._file.flush()
        except OSError as exc:
            self._record_error(exc)
            return False
        self._offset += len(data)
        return True

    # -- channels ---------------------------------------------------------------------------
    def add_channel(self, topic: str, type_name: str, qos_profiles: Sequence[Mapping[str, Any]] | None = None) -> int:
        """Channel id for `topic` of `type_name` ('pkg/msg/Type'); adds schema and channel once.

        `qos_profiles`: the publishers' offered QoS as dicts (see qos.py); None stores rosbag2's
        default profile. Raises SchemaError (a ValueError) if the type's .msg is not installed.
        """
        with self._lock:
            known = self._known_channel(topic, type_name)
            if known is not None:
                return known
            schema_id, schema = self._schema(type_name)
            cid = self._new_channel(topic, schema.name)
            channel = mr.Channel(
                id=cid,
                topic=topic,
                message_encoding=MESSAGE_ENCODING,
                schema_id=schema_id,
                metadata=channel_metadata(schema, qos_profiles),
            )
            self._channels[cid] = channel
            self._counts[cid] = 0
            if self.ok:
                self._emit(encode(channel))
            return cid

    def _schema(self, type_name: str) -> tuple[int, MessageSchema]:
        full = full_type(type_name)
        if full not in self._schemas:
            schema = message_schema(full)
            sid = len(self._schemas) + 1
            self._schemas[full] = (sid, schema)
            if self.ok:
                self._emit(encode(mr.Schema(id=sid, name=schema.name, encoding=schema.encoding, data=schema.data)))
        return self._schemas[full]

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """A Metadata record (name, string map) between chunks, indexed in the summary."""
        with self._lock:
            if not self.ok:
                return
            self._close_chunk()
            record = encode(mr.Metadata(name=name, metadata={str(k): str(v) for k, v in data.items()}))
            offset = self._offset
            if self._emit(record):
                self._metadata_indexes.append(mr.MetadataIndex(offset=offset, length=len(record), name=name))

    # -- messages ---------------------------------------------------------------------------
    def _note(self, log_time: int) -> None:
        if self._chunk_start is None or log_time < self._chunk_start:
            self._chunk_start = log_time
        self._chunk_end = max(self._chunk_end, log_time)
        self._note_time(log_time)

    def write_records(
        self,
        data: NDArray[np.uint8] | bytes,
        record_offsets: NDArray[np.int64],
        channel_ids: NDArray[np.integer[Any]],
        log_time_ns: NDArray[np.int64],
    ) -> None:
        """Add ready-made Message records (bulk path): `data` holds them back to back.

        `record_offsets[i]` is where record i starts in `data`; its channel and log time are
        given again as arrays (they are in the records too) so that indexes and statistics are
        built without parsing. Chunks are cut at record boundaries.
        """
        offs = np.asarray(record_offsets, np.int64)
        chans = np.asarray(channel_ids, np.uint16)
        times = np.asarray(log_time_ns, np.int64)
        if not (offs.size == chans.size == times.size):
            raise ValueError("record_offsets, channel_ids and log_time_ns differ in length")
        if offs.size == 0:
            return
        raw = np.ascontiguousarray(np.frombuffer(data, np.uint8) if isinstance(data, bytes) else data).data
        unknown = np.setdiff1d(np.unique(chans), np.fromiter(self._channels, np.uint16, len(self._channels)))
        if unknown.size:
            raise ValueError(f"unknown channel id {int(unknown[0])}")
        if times.min() < 0:
            raise ValueError("MCAP times are unsigned: log time must be >= 0 ns")
        if offs.size > 1 and np.any(np.diff(offs) <= 0):
            raise ValueError("record_offsets must increase (records back to back in data)")
        running_max = np.maximum.accumulate(times)  # sorted view of time, for the interval cut
        with self._lock:
            if not self.ok:
                self.dropped += int(offs.size)
                return
            ends = np.append(offs[1:], len(raw))
            i = 0
            n = offs.size
            while i < n and self.ok:
                room = self.chunk_size - len(self._buf)
                # records i..j-1 fit in the open chunk (at least one record per chunk)
                j = int(np.searchsorted(ends, offs[i] + max(room, 1), side="right"))
                if self.chunk_interval_ns > 0:
                    start = self._chunk_start if self._chunk_start is not None else int(times[i])
                    j = min(j, int(np.searchsorted(running_max, start + self.chunk_interval_ns, side="left")))
                if j <= i:
                    if self._buf:
                        self._close_chunk()
                        continue
                    j = i + 1
                base = len(self._buf)
                lo, hi = int(offs[i]), int(ends[j - 1])
                self._buf += raw[lo:hi]
                self._idx_blocks.append((chans[i:j], times[i:j], offs[i:j] - lo + base))
                self._counts_add(chans[i:j])
                t_lo, t_hi = int(times[i:j].min()), int(times[i:j].max())
                self._note(t_lo)
                self._note(t_hi)
                self._message_count += j - i
                i = j
                if len(self._buf) >= self.chunk_size or i < n:
                    self._close_chunk()
            if i < n:
                self.dropped += n - i

    def _counts_add(self, chans: NDArray[np.uint16]) -> None:
        ids, counts = np.unique(chans, return_counts=True)
        for cid, count in zip(ids.tolist(), counts.tolist(), strict=True):
            self._counts[cid] += count

    def _close_chunk(self) -> None:
        if not self._buf or not self.ok:
            self._reset_chunk()
            return
        chan = np.concatenate([b[0] for b in self._idx_blocks])
        time = np.concatenate([b[1] for b in self._idx_blocks])
        off = np.concatenate([b[2] for b in self._idx_blocks])
        records = bytes(self._buf)
        crc = zlib.crc32(records)
        if self._compressor is not None:
            payload, comp = self._compressor.compress(records), "zstd"
        else:
            payload, comp = records, ""
        start, end = int(self._chunk_start or 0), int(self._chunk_end)
        chunk = chunk_record(start, end, records, crc, comp, payload)
        chunk_offset = self._offset
        index_parts: list[bytes] = []
        index_offsets: dict[int, int] = {}
        pos = chunk_offset + len(chunk)
        by_channel = np.argsort(chan, kind="stable")
        sorted_chan = chan[by_channel]
        ids, firsts = np.unique(sorted_chan, return_index=True)
        bounds = np.append(firsts, sorted_chan.size)
        for k, cid in enumerate(ids.tolist()):
            sel = by_channel[bounds[k] : bounds[k + 1]]
            t, o = time[sel], off[sel]
            if t.size > 1 and np.any(np.diff(t) < 0):
                o2 = np.argsort(t, kind="stable")
                t, o = t[o2], o[o2]
            rec = message_index_record(cid, t, o)
            index_offsets[cid] = pos
            pos += len(rec)
            index_parts.append(rec)
        index_bytes = b"".join(index_parts)
        self._reset_chunk()
        if self._emit(chunk + index_bytes):
            self._chunk_indexes.append(
                mr.ChunkIndex(
                    message_start_time=start,
                    message_end_time=end,
                    chunk_start_offset=chunk_offset,
                    chunk_length=len(chunk),
                    message_index_offsets=index_offsets,
                    message_index_length=len(index_bytes),
                    compression=comp,
                    compressed_size=len(payload),
                    uncompressed_size=len(records),
                )
            )

    def flush(self) -> None:
        """Close the open chunk and hand it to the OS (call from a timer when idle)."""
        with self._lock:
            if self.ok:
                self._close_chunk()

    # -- finishing --------------------------------------------------------------------------
    def close(self) -> bool:
        """Finish the file (summary, footer) and rename it to its final name.

        Returns True when the complete file is in place; False if an error occurred (then
        `error` says what, and the `.part` file keeps every chunk written before it).
        """
        with self._lock:
            if self.closed:
                return self.error is None
            self._close_chunk()
            finished = self.ok and self._finish()
            self.closed = True
            if not finished or self._file is None:
                self._release()
                return False
            return self._publish(self._file.fileno())

    def _finish(self) -> bool:
        """Write the rosbag2 Metadata record, the summary and the footer; False on an I/O error."""
        topics = [
            TopicCount(c.topic, self._types[cid], dict(c.metadata), self._counts[cid])
            for cid, c in self._channels.items()
        ]
        content = bag_metadata(
            self.path.name, topics, self._message_count, self._start_time or 0, self._end_time, self.ros_distro
        )
        metadata = mr.Metadata(name=METADATA_NAME, metadata=content)
        metadata_offset = self._offset
        metadata_bytes = encode(metadata)
        if not self._emit(metadata_bytes + encode(mr.DataEnd(data_section_crc=0))):
            return False
        summary_start = self._offset
        parts: list[bytes] = []
        offsets: list[mr.SummaryOffset] = []
        pos = summary_start

        def group(opcode: int, records: list[bytes]) -> None:
            nonlocal pos
            if not records:
                return
            blob = b"".join(records)
            offsets.append(mr.SummaryOffset(group_opcode=opcode, group_start=pos, group_length=len(blob)))
            parts.append(blob)
            pos += len(blob)

        group(
            Opcode.SCHEMA,
            [
                encode(mr.Schema(id=sid, name=s.name, encoding=s.encoding, data=s.data))
                for sid, s in self._schemas.values()
            ],
        )
        group(Opcode.CHANNEL, [encode(c) for c in self._channels.values()])
        stats = mr.Statistics(
            message_count=self._message_count,
            schema_count=len(self._schemas),
            channel_count=len(self._channels),
            attachment_count=0,
            metadata_count=1 + len(self._metadata_indexes),
            chunk_count=len(self._chunk_indexes),
            message_start_time=self._start_time or 0,
            message_end_time=self._end_time,
            channel_message_counts=dict(self._counts),
        )
        group(Opcode.STATISTICS, [encode(stats)])
        group(Opcode.CHUNK_INDEX, [encode(ci) for ci in self._chunk_indexes])
        group(
            Opcode.METADATA_INDEX,
            [
                *(encode(index) for index in self._metadata_indexes),
                encode(mr.MetadataIndex(offset=metadata_offset, length=len(metadata_bytes), name="rosbag2")),
            ],
        )
        summary_offset_start = pos
        parts.extend(encode(o) for o in offsets)
        summary = b"".join(parts)
        footer_head = struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, summary_offset_start)
        crc = zlib.crc32(footer_head, zlib.crc32(summary))
        return self._emit(summary + footer_head + struct.pack("<I", crc) + MAGIC)
