"""BagReader: open MCAP files robustly and hand out their messages chunk by chunk, as arrays.

A complete file (footer, summary with chunk indexes) is read through its summary; each chunk is
checked as it is read (record framing, decompressed size, CRC when present, message index
entries pointing at message records), so flipped bytes surface as an error instead of wrong
numbers. A file without a footer (the writer was killed, the copy was cut short) is truncated:
opening it raises, unless `recover=True`, in which case a streaming scan finds every complete
chunk and loose message before the cut, and only those are read.

Every problem is one `BagError` with a one-line message naming the file; `kind` says which:
"io", "empty", "not_mcap", "truncated", "corrupt".

Why not the `mcap` library's readers: replay, plot and info take a chunk's messages as arrays
(`tables()`: MessageTable, decoded in bulk by cdr.py), where the library hands out one Python
object per message (part of the 76 us against 2.6 us per replayed message,
bench/replay_throughput.py); and the library's SeekingReader trusts the summary (a file whose
channels are only in the data section fails with KeyError), while its NonSeekingReader holds the
whole file in memory for log-time order. Record parsing other than Message, Chunk and Message
Index uses the library's record classes (records.py). test_mcap_reader_matrix.py checks this
reader against files the library writes in every combination of its options.
"""

from __future__ import annotations

import heapq
import os
import zlib
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap.opcode import Opcode
from numpy.typing import NDArray

from piston_vib_core.errors import PistonVibError
from piston_vib_ros.bag.records import (
    FOOTER_SIZE,
    MAGIC,
    RECORD_PREFIX,
    MessageTable,
    iter_records,
    message_table,
    parse_chunk_header,
    parse_message_index,
    read_record,
    walk_records,
)

KINDS = ("io", "empty", "not_mcap", "truncated", "corrupt")


class BagError(PistonVibError):
    """A file that cannot be read as asked: one line, no traceback needed."""

    def __init__(self, path: str | os.PathLike[str], kind: str, message: str):
        super().__init__(f"{path}: {message}")
        self.path = str(path)
        self.kind = kind


@dataclass
class ChannelInfo:
    id: int
    topic: str
    type_name: str  # the schema name, pkg/msg/Type ("" for a channel without schema)
    message_encoding: str
    schema_encoding: str
    schema_text: str
    metadata: dict[str, str]
    message_count: int = 0
    schema_id: int = 0


@dataclass
class _ChunkRef:
    offset: int  # of the record's opcode byte; -1 for a run of loose top-level messages
    length: int  # whole record, prefix included
    start_time: int
    end_time: int
    indexes: list[tuple[int, int]] = field(default_factory=list)  # (offset, length) of Message Index records
    index_channels: list[int] = field(default_factory=list)  # channel id of each Message Index record
    compression: str = ""
    loose: list[int] = field(default_factory=list)  # offsets of loose Message records
    loose_channels: list[int] = field(default_factory=list)
    loose_times: list[int] = field(default_factory=list)


@dataclass
class Message:
    """One message as stored: the general (slow) path for play, record tests and odd files."""

    channel: ChannelInfo
    log_time: int
    publish_time: int
    sequence: int
    data: bytes


class BagReader:
    """An open MCAP file. `recover=True` reads what a truncated file holds before its cut.

    How a file is opened, whatever wrote it (see https://mcap.dev/spec): the footer and the
    summary section, when present, give schemas, channels and Statistics; then the data
    section's top-level records are walked (chunk bodies are skipped by seeking, so this reads
    a few bytes per chunk), which finds every chunk, its Message Index records, loose messages,
    schemas, channels, metadata and attachments whether or not the summary repeats or indexes
    them. If a message refers to a channel (or a channel to a schema) that neither the summary
    nor the top level defines, or a chunk has no message index, the chunks are decompressed
    and walked once at open to find the records they hold. Message counts and the time range
    are then counted from the indexes (or the walk) and checked against Statistics: a file
    that disagrees with itself is an error, never a partial result.
    """

    def __init__(self, path: str | os.PathLike[str], recover: bool = False):
        self.path = Path(path)
        self.recover = recover
        self.complete = True
        self.truncated_at: int | None = None  # byte where the readable part of a truncated file ends
        self.position = 0  # how far tables() has read (for progress bars)
        self.profile = ""
        self.library = ""
        self.channels: dict[int, ChannelInfo] = {}
        self.metadata: dict[str, dict[str, str]] = {}
        self.attachment_count = 0
        self.message_count = 0
        self.start_time = 0
        self.end_time = 0
        self._schemas: dict[int, Any] = {}
        self._stats: Any = None
        self._summary_chunks: list[Any] = []
        self._chunks: list[_ChunkRef] = []
        self._decompressor: Any = None
        try:
            self._file = open(self.path, "rb")  # noqa: SIM115 - closed by close()
        except OSError as exc:
            raise BagError(path, "io", f"cannot read ({exc.strerror or exc})") from None
        try:
            self.size = os.fstat(self._file.fileno()).st_size
            self._open()
        except BagError:
            self._file.close()
            raise
        except OSError as exc:
            self._file.close()
            raise BagError(path, "io", f"cannot read ({exc.strerror or exc})") from None

    # -- opening ----------------------------------------------------------------------------
    def _error(self, kind: str, message: str) -> BagError:
        return BagError(self.path, kind, message)

    def _read_at(self, offset: int, length: int) -> bytes:
        self._file.seek(offset)
        data = self._file.read(length)
        if len(data) != length:
            raise self._error("truncated", f"ends at byte {self.size}, inside a record at byte {offset}")
        return bytes(data)

    def _open(self) -> None:
        if self.size == 0:
            raise self._error("empty", "empty file (0 bytes), not an MCAP file")
        head = self._read_at(0, min(self.size, len(MAGIC) + RECORD_PREFIX))
        if not head.startswith(MAGIC[: min(len(head), len(MAGIC))]) or len(head) < len(MAGIC):
            raise self._error("not_mcap", "not an MCAP file (it does not start with the MCAP magic bytes)")
        if len(head) < len(MAGIC) + RECORD_PREFIX or head[len(MAGIC)] != Opcode.HEADER:
            if len(head) < len(MAGIC) + RECORD_PREFIX:
                self._truncated(len(MAGIC), "before the header record")
            raise self._error("corrupt", "the MCAP header record is missing")
        header_len = int.from_bytes(head[len(MAGIC) + 1 :], "little")
        data_start = len(MAGIC) + RECORD_PREFIX + header_len
        if data_start > self.size:
            self._truncated(len(MAGIC), "inside the header record")
        try:
            header = read_record(self._read_at(len(MAGIC) + RECORD_PREFIX, header_len), Opcode.HEADER)
        except BagError:
            raise
        except Exception:  # whatever the record parser trips over: the bytes are not a header
            raise self._error("corrupt", "the MCAP header record is unreadable") from None
        self.profile, self.library = header.profile, header.library  # type: ignore[attr-defined]
        summary_start = self._footer()
        if summary_start is None:
            self.complete = False
            self._scan(data_start, self.size)
        else:
            if summary_start:
                self._read_summary(summary_start)
            self._scan(data_start, summary_start if summary_start else self.size - FOOTER_SIZE)
            self._check_chunk_indexes()
        self._chunks.sort(key=lambda c: c.offset if c.offset >= 0 else c.loose[0])
        self._count()
        if not self.complete:
            if not self.recover:
                raise self._truncation_error()
        else:
            self._check_statistics()

    def _truncated(self, at: int, where: str) -> None:
        self.complete = False
        self.truncated_at = at
        raise self._error("truncated", f"truncated {where} (file is {self.size} bytes): nothing readable")

    def _truncation_error(self) -> BagError:
        n_chunks = sum(1 for c in self._chunks if c.offset >= 0)
        return self._error(
            "truncated",
            f"incomplete: no footer (recording interrupted or file cut short); the first {self.truncated_at} of "
            f"{self.size} bytes hold {self.message_count} messages in {n_chunks} complete chunks, "
            "readable with --recover",
        )

    def _footer(self) -> int | None:
        """Summary start from a valid footer, 0 for a footer without summary, None if absent."""
        if self.size < len(MAGIC) * 2 + FOOTER_SIZE - len(MAGIC):
            return None
        tail = self._read_at(self.size - FOOTER_SIZE, FOOTER_SIZE)
        if tail[-len(MAGIC) :] != MAGIC or tail[0] != Opcode.FOOTER or int.from_bytes(tail[1:9], "little") != 20:
            return None
        summary_start = int.from_bytes(tail[9:17], "little")
        summary_offset_start = int.from_bytes(tail[17:25], "little")
        crc = int.from_bytes(tail[25:29], "little")
        footer_at = self.size - FOOTER_SIZE
        if summary_start > footer_at or (
            summary_offset_start and not summary_start <= summary_offset_start <= footer_at
        ):
            raise self._error("corrupt", "the footer points outside the file")
        if crc:
            summary = self._read_at(summary_start, footer_at - summary_start) if summary_start else b""
            if zlib.crc32(tail[:25], zlib.crc32(summary)) != crc:
                raise self._error("corrupt", "the summary section fails its CRC check (bytes changed?)")
        return summary_start

    def _read_summary(self, summary_start: int) -> None:
        end = self.size - FOOTER_SIZE
        data = self._read_at(summary_start, end - summary_start)
        pos = 0
        try:
            for opcode, content, length in iter_records(data):
                pos = content + length
                body = data[content : content + length]
                if opcode == Opcode.SCHEMA:
                    schema = read_record(body, opcode)
                    self._schemas[schema.id] = schema  # type: ignore[attr-defined]
                elif opcode == Opcode.CHANNEL:
                    self._add_channel(read_record(body, opcode))
                elif opcode == Opcode.STATISTICS:
                    self._stats = read_record(body, opcode)
                elif opcode == Opcode.CHUNK_INDEX:
                    self._summary_chunks.append(read_record(body, opcode))
        except BagError:
            raise
        except Exception:
            raise self._error(
                "corrupt", f"unreadable record in the summary section at byte {summary_start + pos}"
            ) from None
        if pos != len(data):
            raise self._error("corrupt", f"the summary section is malformed at byte {summary_start + pos}")
        for ci in self._summary_chunks:
            if ci.chunk_start_offset + ci.chunk_length > summary_start:
                raise self._error("corrupt", "a chunk index points outside the data section")

    def _check_chunk_indexes(self) -> None:
        """The summary's Chunk Index records must point at chunks the data section holds."""
        chunks = {(c.offset, c.length) for c in self._chunks if c.offset >= 0}
        for ci in self._summary_chunks:
            if (ci.chunk_start_offset, ci.chunk_length) not in chunks:
                raise self._error("corrupt", f"no chunk record at byte {ci.chunk_start_offset} where the index says")

    def _add_channel(self, channel: Any) -> None:
        self.channels[channel.id] = ChannelInfo(
            channel.id,
            channel.topic,
            "",
            channel.message_encoding,
            "",
            "",
            dict(channel.metadata),
            schema_id=channel.schema_id,
        )

    def _resolve_schemas(self) -> None:
        for info in self.channels.values():
            schema = self._schemas.get(info.schema_id)
            if schema is not None:
                info.type_name = schema.name
                info.schema_encoding = schema.encoding
                info.schema_text = bytes(schema.data).decode("utf-8", "replace")

    def _scan(self, start: int, end: int) -> None:
        """Walk the data section's top-level records, as a streaming reader does (chunks skipped)."""
        pos = start
        current: _ChunkRef | None = None  # the chunk that Message Index records belong to
        loose: _ChunkRef | None = None  # the run of top-level Message records being collected
        limit = end
        while pos + RECORD_PREFIX <= limit:
            prefix = self._read_at(pos, min(RECORD_PREFIX + 8, limit - pos)).ljust(RECORD_PREFIX + 8, b"\0")
            opcode, length = prefix[0], int.from_bytes(prefix[1:9], "little")
            if pos + RECORD_PREFIX + length > limit:
                break
            content = pos + RECORD_PREFIX
            if opcode == Opcode.MESSAGE_INDEX:
                if length < 6:
                    raise self._error("corrupt", f"message index record at byte {pos} is too short")
                if current is not None:
                    current.indexes.append((pos, RECORD_PREFIX + length))
                    current.index_channels.append(int.from_bytes(prefix[9:11], "little"))
                pos += RECORD_PREFIX + length
                continue
            current = None
            if opcode == Opcode.CHUNK:
                head = self._read_at(content, min(length, 64)).ljust(64, b"\0")
                comp_len = min(int.from_bytes(head[28:32], "little"), 32)
                current = _ChunkRef(
                    pos,
                    RECORD_PREFIX + length,
                    int.from_bytes(head[:8], "little"),
                    int.from_bytes(head[8:16], "little"),
                    compression=head[32 : 32 + comp_len].decode("utf-8", "replace"),
                )
                self._chunks.append(current)
                loose = None
            elif opcode == Opcode.MESSAGE:
                if length < 22:
                    raise self._error("corrupt", f"message record at byte {pos} is too short")
                fields = self._read_at(content, 14)
                t = int.from_bytes(fields[6:14], "little")
                if loose is None:
                    loose = _ChunkRef(-1, 0, t, t)
                    self._chunks.append(loose)
                loose.loose.append(pos)
                loose.loose_channels.append(int.from_bytes(fields[:2], "little"))
                loose.loose_times.append(t)
                loose.start_time, loose.end_time = min(loose.start_time, t), max(loose.end_time, t)
                pos += RECORD_PREFIX + length
                continue
            elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.METADATA):
                try:
                    record = read_record(self._read_at(content, length), opcode)
                except BagError:
                    raise
                except Exception:
                    raise self._error("corrupt", f"unreadable record at byte {pos}") from None
                if opcode == Opcode.SCHEMA:
                    self._schemas[record.id] = record  # type: ignore[attr-defined]
                elif opcode == Opcode.CHANNEL:
                    self._add_channel(record)
                else:
                    self.metadata[record.name] = dict(record.metadata)  # type: ignore[attr-defined]
            elif opcode == Opcode.ATTACHMENT:
                self.attachment_count += 1
            elif opcode == Opcode.DATA_END:
                pos += RECORD_PREFIX + length
                limit = pos
                break
            elif opcode in (0, Opcode.HEADER, Opcode.FOOTER):
                raise self._error("corrupt", f"unexpected record (opcode {opcode:#04x}) at byte {pos}")
            loose = None  # other records (attachments, ...) end a run of loose messages
            pos += RECORD_PREFIX + length
        self.truncated_at = pos
        if self.complete and pos != limit:
            raise self._error("corrupt", f"the data section is malformed at byte {pos}")
        self._resolve_schemas()

    def _unknown_ids(self) -> bool:
        """Whether a message index, a loose message, Statistics or a channel refers to an id
        that no record read so far defines."""
        channels: set[int] = set()
        for ref in self._chunks:
            channels.update(ref.index_channels)
            channels.update(ref.loose_channels)
        if self._stats is not None:
            channels.update(self._stats.channel_message_counts)
        schemas = {c.schema_id for c in self.channels.values() if c.schema_id}
        return bool(channels - set(self.channels)) or bool(schemas - set(self._schemas))

    def _count(self) -> None:
        """Message counts and time range, from the message indexes or by walking the chunks."""
        walk = not self.complete or self._unknown_ids()
        self.message_count = 0
        for info in self.channels.values():
            info.message_count = 0
        # Running counts and time range, chunk by chunk: a 1 GB file's millions of (channel, time)
        # pairs are never held at once (piston-vib report keeps its RSS flat in the file's size).
        counts: dict[int, int] = {}
        total, lo, hi = 0, None, None

        def add(chan: NDArray[Any], time: NDArray[Any]) -> None:
            nonlocal total, lo, hi
            if not chan.size:
                return
            ids, n = np.unique(chan, return_counts=True)
            for cid, count in zip(ids.tolist(), n.tolist(), strict=True):
                counts[cid] = counts.get(cid, 0) + count
            total += int(chan.size)
            t_lo, t_hi = int(time.min()), int(time.max())
            lo, hi = (t_lo, t_hi) if lo is None or hi is None else (min(lo, t_lo), max(hi, t_hi))

        for ref in self._chunks:
            if ref.offset < 0:
                add(np.asarray(ref.loose_channels, np.uint16), np.asarray(ref.loose_times, np.int64))
            elif ref.indexes and not walk:
                for off, length in ref.indexes:
                    cid, pairs = self._message_index(off, length)
                    add(np.full(pairs.shape[0], cid, np.uint16), pairs[:, 0].astype(np.int64))
            else:
                buf = self._chunk_data(ref)
                offs, others, end = walk_records(buf)
                if end != buf.size:
                    raise self._error("corrupt", f"chunk at byte {ref.offset} holds a malformed record")
                self._records_in_chunk(buf, others, ref.offset)
                table = message_table(buf, offs)
                add(table.channel_id, table.log_time)
        self._resolve_schemas()
        for cid, count in sorted(counts.items()):
            if cid not in self.channels:
                raise self._error("corrupt", f"messages on channel {cid}, which no Channel record defines")
            self.channels[cid].message_count = count
        for info in self.channels.values():
            if info.schema_id and info.schema_id not in self._schemas:
                raise self._error(
                    "corrupt", f"channel {info.topic} refers to schema {info.schema_id}, which no Schema record defines"
                )
        self.message_count = total
        if lo is not None and hi is not None:
            self.start_time, self.end_time = lo, hi

    def _check_statistics(self) -> None:
        stats = self._stats
        if stats is None:
            return
        counted = {cid: c.message_count for cid, c in self.channels.items() if c.message_count}
        said = {int(cid): int(n) for cid, n in stats.channel_message_counts.items() if n}
        if stats.message_count != self.message_count or (said and said != counted):
            raise self._error(
                "corrupt",
                f"the Statistics record says {stats.message_count} messages, the data section holds "
                f"{self.message_count}",
            )

    def _records_in_chunk(self, buf: NDArray[np.uint8], others: list[tuple[int, int, int]], at: int) -> None:
        for opcode, content, length in others:
            if opcode not in (Opcode.SCHEMA, Opcode.CHANNEL):
                continue
            body = buf[content : content + length].tobytes()
            try:
                record = read_record(body, opcode)
            except Exception:
                raise self._error("corrupt", f"chunk at byte {at} holds an unreadable record") from None
            if opcode == Opcode.SCHEMA:
                self._schemas.setdefault(record.id, record)  # type: ignore[attr-defined]
            elif record.id not in self.channels:  # type: ignore[attr-defined]
                self._add_channel(record)

    # -- chunks -----------------------------------------------------------------------------
    def _message_index(self, offset: int, length: int) -> tuple[int, NDArray[np.uint64]]:
        if length == 0:
            prefix = self._read_at(offset, RECORD_PREFIX)
            length = RECORD_PREFIX + int.from_bytes(prefix[1:], "little")
        raw = self._read_at(offset, length)
        if raw[0] != Opcode.MESSAGE_INDEX:
            raise self._error("corrupt", f"no message index record at byte {offset}")
        try:
            return parse_message_index(memoryview(raw)[RECORD_PREFIX:])
        except ValueError as exc:
            raise self._error("corrupt", f"message index at byte {offset}: {exc}") from None

    def _decompress(self, compression: str, payload: bytes, size: int, offset: int) -> bytes:
        if compression == "":
            return payload
        try:
            if compression == "zstd":
                if self._decompressor is None:
                    import zstandard

                    self._decompressor = zstandard.ZstdDecompressor()
                return bytes(self._decompressor.decompress(payload, max_output_size=size))
            if compression == "lz4":
                import lz4.frame

                return bytes(lz4.frame.decompress(payload))
        except Exception:
            raise self._error("corrupt", f"chunk at byte {offset} does not decompress ({compression})") from None
        raise self._error("corrupt", f"chunk at byte {offset} uses unknown compression {compression!r}")

    def _chunk_data(self, ref: _ChunkRef) -> NDArray[np.uint8]:
        raw = self._read_at(ref.offset, ref.length)
        if raw[0] != Opcode.CHUNK or int.from_bytes(raw[1:9], "little") + RECORD_PREFIX != ref.length:
            raise self._error("corrupt", f"no chunk record at byte {ref.offset} where the index says")
        body = memoryview(raw)[RECORD_PREFIX:]
        try:
            head = parse_chunk_header(body)
        except ValueError as exc:
            raise self._error("corrupt", f"chunk at byte {ref.offset}: {exc}") from None
        payload = bytes(body[head.payload_offset : head.payload_offset + head.payload_size])
        records = self._decompress(head.compression, payload, head.uncompressed_size, ref.offset)
        if len(records) != head.uncompressed_size:
            raise self._error("corrupt", f"chunk at byte {ref.offset} decompresses to the wrong size")
        if head.uncompressed_crc and zlib.crc32(records) != head.uncompressed_crc:
            raise self._error("corrupt", f"chunk at byte {ref.offset} fails its CRC check (bytes changed?)")
        return np.frombuffer(records, np.uint8)

    def _table(self, ref: _ChunkRef) -> MessageTable:
        """All Message records of a chunk (or loose run), validated, in file order."""
        if ref.offset < 0:
            blobs = []
            offsets = []
            pos = 0
            for off in ref.loose:
                prefix = self._read_at(off, RECORD_PREFIX)
                length = RECORD_PREFIX + int.from_bytes(prefix[1:], "little")
                blobs.append(self._read_at(off, length))
                offsets.append(pos)
                pos += length
            buf = np.frombuffer(b"".join(blobs), np.uint8)
            return message_table(buf, np.asarray(offsets, np.int64))
        buf = self._chunk_data(ref)
        offs = None
        if ref.indexes:
            try:
                parts = [self._message_index(off, length)[1][:, 1] for off, length in ref.indexes]
                offs = np.sort(np.concatenate(parts).astype(np.int64)) if parts else np.empty(0, np.int64)
            except BagError:
                if self.complete:
                    raise
                offs = None  # index cut off by the truncation: walk the chunk instead
            if offs is not None:
                self._check_offsets(buf, offs, ref.offset)
                if not self._gaps_hold_no_messages(buf, offs, ref.offset):
                    offs = None  # the index misses messages (e.g. one cut off): walk the chunk
        if offs is None:
            offs, _, end = walk_records(buf)
            if end != buf.size:
                raise self._error("corrupt", f"chunk at byte {ref.offset} holds a malformed record")
            self._check_offsets(buf, offs, ref.offset)
        table = message_table(buf, offs)
        unknown = np.setdiff1d(np.unique(table.channel_id), np.fromiter(self.channels, np.uint16, len(self.channels)))
        if unknown.size:
            raise self._error("corrupt", f"chunk at byte {ref.offset} has messages on unknown channel {unknown[0]}")
        return table

    def _check_offsets(self, buf: NDArray[np.uint8], offs: NDArray[np.int64], at: int) -> None:
        if offs.size == 0:
            return
        if offs[0] < 0 or offs[-1] + RECORD_PREFIX + 22 > buf.size:
            raise self._error("corrupt", f"chunk at byte {at}: message index points outside the chunk")
        if np.any(buf[offs] != Opcode.MESSAGE):
            raise self._error("corrupt", f"chunk at byte {at}: message index does not point at message records")
        lengths = buf[(offs + 1)[:, None] + np.arange(8)].copy().view("<u8").ravel().astype(np.int64)
        ends = offs + RECORD_PREFIX + lengths
        if np.any(lengths < 22) or ends[-1] > buf.size or np.any(ends[:-1] > offs[1:]):
            raise self._error("corrupt", f"chunk at byte {at}: message records overlap or overrun the chunk")

    def _gaps_hold_no_messages(self, buf: NDArray[np.uint8], offs: NDArray[np.int64], at: int) -> bool:
        """Whether the bytes of a chunk that its message index does not cover are whole records
        other than messages (schemas, channels): then the index lists every message."""
        lengths = buf[(offs + 1)[:, None] + np.arange(8)].copy().view("<u8").ravel().astype(np.int64)
        starts = np.concatenate(([0], offs + RECORD_PREFIX + lengths))
        stops = np.concatenate((offs, [buf.size]))
        view = buf.data
        for lo, hi in zip(starts[starts < stops].tolist(), stops[starts < stops].tolist(), strict=True):
            pos = lo
            for opcode, content, length in iter_records(view, lo, hi):
                if opcode == Opcode.MESSAGE:
                    return False
                pos = content + length
            if pos != hi:
                raise self._error("corrupt", f"chunk at byte {at} holds a malformed record")
        return True

    def channel_ids(self, topics: Iterable[str] | None) -> set[int]:
        if topics is None:
            return set(self.channels)
        wanted = set(topics)
        return {cid for cid, info in self.channels.items() if info.topic in wanted}

    def tables(self, channel_ids: Iterable[int] | None = None) -> Iterator[MessageTable]:
        """Per chunk, in file order: the messages on `channel_ids` (all if None), file order."""
        ids = None if channel_ids is None else np.fromiter(channel_ids, np.uint16)
        for ref in self._chunks:
            table = self._table(ref)
            self.position = max(self.position, ref.offset + ref.length if ref.offset >= 0 else ref.loose[-1])
            if ids is not None:
                table = table.take(np.isin(table.channel_id, ids))
            if len(table):
                yield table

    def messages(self, topics: Iterable[str] | None = None, log_time_order: bool = True) -> Iterator[Message]:
        """Messages one by one (general path); in log-time order unless asked for file order."""
        ids = self.channel_ids(topics)

        def per_chunk(ref: _ChunkRef) -> Iterator[tuple[int, int, int, Message]]:
            table = self._table(ref)
            table = table.take(np.isin(table.channel_id, np.fromiter(ids, np.uint16, len(ids))))
            order = np.argsort(table.log_time, kind="stable") if log_time_order else np.arange(len(table))
            for i in order.tolist():
                info = self.channels[int(table.channel_id[i])]
                yield (
                    int(table.log_time[i]),
                    ref.offset,
                    i,
                    Message(
                        info, int(table.log_time[i]), int(table.publish_time[i]), int(table.sequence[i]), table.data(i)
                    ),
                )

        if not log_time_order:
            for ref in self._chunks:
                for *_, msg in per_chunk(ref):
                    yield msg
            return
        # k-way merge; a chunk joins once the merge reaches its start time
        refs = sorted(self._chunks, key=lambda c: (c.start_time, c.offset))
        heap: list[tuple[int, int, int, Iterator[tuple[int, int, int, Message]], Message]] = []
        k = 0
        serial = 0
        while k < len(refs) or heap:
            while k < len(refs) and (not heap or refs[k].start_time <= heap[0][0]):
                it = per_chunk(refs[k])
                k += 1
                first = next(it, None)
                if first is not None:
                    heapq.heappush(heap, (first[0], serial, first[2], it, first[3]))
                    serial += 1
            if not heap:
                continue
            _t, s, _, it, msg = heapq.heappop(heap)
            yield msg
            nxt = next(it, None)
            if nxt is not None:
                heapq.heappush(heap, (nxt[0], s, nxt[2], it, nxt[3]))

    def compressions(self) -> list[str]:
        """Compression formats of the chunks ("none" for uncompressed)."""
        return sorted({c.compression or "none" for c in self._chunks if c.offset >= 0})

    @property
    def chunk_count(self) -> int:
        return sum(1 for c in self._chunks if c.offset >= 0)

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> BagReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_bag(path: str | os.PathLike[str], recover: bool = False) -> BagReader:
    """BagReader for `path` (raises BagError with a one-line message)."""
    return BagReader(path, recover=recover)
