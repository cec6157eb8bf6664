"""MCAP record encoding and decoding at the byte level (https://mcap.dev/spec).

The hot records (Message, Chunk, Message Index) are built and parsed here with struct and numpy;
the rest (Header, Schema, Channel, Statistics, Chunk Index, Metadata, Footer, ...) use the
`mcap` library's record classes so that their encoding is the library's own.

A record is opcode (uint8), length (uint64) and `length` bytes of content. The hot records are
hand-written because replay handles them by the thousand per numpy call (2.6 us per replayed
message against 76 us on the library's per-message path: bench/replay_throughput.py).
"""

from __future__ import annotations

import io
import struct
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from mcap.data_stream import ReadDataStream, RecordBuilder
from mcap.opcode import Opcode
from mcap.records import McapRecord
from numpy.typing import NDArray

MAGIC = b"\x89MCAP0\r\n"
RECORD_PREFIX = 9  # opcode + uint64 length
MESSAGE_HEADER = 22  # channel u16, sequence u32, log_time u64, publish_time u64
_PREFIX = struct.Struct("<BQ")
_CHUNK_HEAD = struct.Struct("<QQQI")  # start, end, uncompressed size, uncompressed crc
_FOOTER = struct.Struct("<BQQQI")
FOOTER_SIZE = _FOOTER.size + len(MAGIC)  # footer record + magic at the end of a complete file


def encode(record: McapRecord) -> bytes:
    """One record encoded by the mcap library."""
    builder = RecordBuilder()
    record.write(builder)
    return bytes(builder.end())


def chunk_record(
    start: int, end: int, records: bytes | memoryview, crc: int, compression: str, payload: bytes
) -> bytes:
    comp = compression.encode()
    head = _CHUNK_HEAD.pack(start, end, len(records), crc) + struct.pack("<I", len(comp)) + comp
    body_len = len(head) + 8 + len(payload)
    return _PREFIX.pack(Opcode.CHUNK, body_len) + head + struct.pack("<Q", len(payload)) + payload


def message_index_record(channel_id: int, times: NDArray[np.int64], offsets: NDArray[np.int64]) -> bytes:
    pairs = np.empty((times.size, 2), "<u8")
    pairs[:, 0] = times
    pairs[:, 1] = offsets
    body = pairs.tobytes()
    return _PREFIX.pack(Opcode.MESSAGE_INDEX, 2 + 4 + len(body)) + struct.pack("<HI", channel_id, len(body)) + body


def read_record(body: bytes, opcode: int) -> McapRecord:
    """Parse a non-message record's content with the mcap library's classes."""
    from mcap import records as r

    classes = {
        Opcode.HEADER: r.Header,
        Opcode.FOOTER: r.Footer,
        Opcode.SCHEMA: r.Schema,
        Opcode.CHANNEL: r.Channel,
        Opcode.STATISTICS: r.Statistics,
        Opcode.CHUNK_INDEX: r.ChunkIndex,
        Opcode.METADATA: r.Metadata,
        Opcode.METADATA_INDEX: r.MetadataIndex,
        Opcode.ATTACHMENT_INDEX: r.AttachmentIndex,
        Opcode.SUMMARY_OFFSET: r.SummaryOffset,
        Opcode.DATA_END: r.DataEnd,
    }
    stream = ReadDataStream(io.BytesIO(body))
    return classes[Opcode(opcode)].read(stream)  # type: ignore[attr-defined]


@dataclass
class ChunkHeader:
    """The fields of a Chunk record before its records, and where its payload lies."""

    start_time: int
    end_time: int
    uncompressed_size: int
    uncompressed_crc: int
    compression: str
    payload_offset: int  # within the record content
    payload_size: int


def parse_chunk_header(body: bytes | memoryview) -> ChunkHeader:
    if len(body) < _CHUNK_HEAD.size + 4:
        raise ValueError("chunk record too short")
    start, end, size, crc = _CHUNK_HEAD.unpack_from(body, 0)
    pos = _CHUNK_HEAD.size
    (comp_len,) = struct.unpack_from("<I", body, pos)
    pos += 4
    if pos + comp_len + 8 > len(body):
        raise ValueError("chunk record too short")
    compression = bytes(body[pos : pos + comp_len]).decode("utf-8", "replace")
    pos += comp_len
    (payload_size,) = struct.unpack_from("<Q", body, pos)
    pos += 8
    if pos + payload_size != len(body):
        raise ValueError("chunk payload size disagrees with the record length")
    return ChunkHeader(start, end, size, crc, compression, pos, payload_size)


def parse_message_index(body: bytes | memoryview) -> tuple[int, NDArray[np.uint64]]:
    """(channel id, (n, 2) array of [log_time, offset]) of a Message Index record's content."""
    if len(body) < 6:
        raise ValueError("message index record too short")
    channel_id, nbytes = struct.unpack_from("<HI", body, 0)
    if nbytes % 16 or 6 + nbytes != len(body):
        raise ValueError("message index length is inconsistent")
    return channel_id, np.frombuffer(body, "<u8", count=nbytes // 8, offset=6).reshape(-1, 2)


def iter_records(data: bytes | memoryview, start: int = 0, end: int | None = None) -> Iterator[tuple[int, int, int]]:
    """(opcode, content offset, content length) of consecutive records in data[start:end].

    Stops at the first record that does not fit; the caller compares the last position with
    `end` to see whether the data ended cleanly.
    """
    end = len(data) if end is None else end
    pos = start
    while pos + RECORD_PREFIX <= end:
        opcode, length = _PREFIX.unpack_from(data, pos)
        if pos + RECORD_PREFIX + length > end:
            return
        yield opcode, pos + RECORD_PREFIX, length
        pos += RECORD_PREFIX + length


@dataclass
class MessageTable:
    """Every message record of a chunk (or a run of top-level messages) as arrays, file order."""

    buf: NDArray[np.uint8]  # the bytes the offsets point into
    channel_id: NDArray[np.uint16]
    sequence: NDArray[np.uint32]
    log_time: NDArray[np.int64]
    publish_time: NDArray[np.int64]
    record_offset: NDArray[np.int64]  # start of the record (its opcode byte)
    data_offset: NDArray[np.int64]
    data_size: NDArray[np.int64]

    def __len__(self) -> int:
        return int(self.record_offset.size)

    @property
    def record_size(self) -> NDArray[np.int64]:
        return self.data_size + (RECORD_PREFIX + MESSAGE_HEADER)

    def take(self, index: NDArray[np.intp] | NDArray[np.bool_]) -> MessageTable:
        return MessageTable(
            self.buf,
            self.channel_id[index],
            self.sequence[index],
            self.log_time[index],
            self.publish_time[index],
            self.record_offset[index],
            self.data_offset[index],
            self.data_size[index],
        )

    def data(self, i: int) -> bytes:
        start = int(self.data_offset[i])
        return self.buf[start : start + int(self.data_size[i])].tobytes()


def _u64_at(buf: NDArray[np.uint8], offsets: NDArray[np.int64], shift: int) -> NDArray[np.uint64]:
    cols = buf[(offsets + shift)[:, None] + np.arange(8)]
    return np.ascontiguousarray(cols).view("<u8").ravel()


def message_table(buf: NDArray[np.uint8], record_offsets: NDArray[np.int64]) -> MessageTable:
    """Arrays of the Message records starting at `record_offsets` in `buf` (already validated)."""
    offs = np.asarray(record_offsets, np.int64)
    n = offs.size
    if n == 0:
        empty = np.empty(0, np.int64)
        return MessageTable(buf, np.empty(0, np.uint16), np.empty(0, np.uint32), empty, empty, empty, empty, empty)
    heads = buf[offs[:, None] + np.arange(RECORD_PREFIX + MESSAGE_HEADER)]
    length = heads[:, 1:9].copy().view("<u8").ravel().astype(np.int64)
    channel = heads[:, 9:11].copy().view("<u2").ravel()
    sequence = heads[:, 11:15].copy().view("<u4").ravel()
    log_time = heads[:, 15:23].copy().view("<u8").ravel().astype(np.int64)
    publish_time = heads[:, 23:31].copy().view("<u8").ravel().astype(np.int64)
    return MessageTable(
        buf,
        channel,
        sequence,
        log_time,
        publish_time,
        offs,
        offs + RECORD_PREFIX + MESSAGE_HEADER,
        length - MESSAGE_HEADER,
    )


def walk_records(buf: NDArray[np.uint8]) -> tuple[NDArray[np.int64], list[tuple[int, int, int]], int]:
    """Walk a chunk's records: (message record offsets, other records, end position reached).

    Tries a fixed stride first (one channel of fixed-size messages: no Python loop), then walks
    record by record.
    """
    size = buf.size
    data = buf.data
    if size >= RECORD_PREFIX and buf[0] == Opcode.MESSAGE:
        (length,) = struct.unpack_from("<Q", data, 1)
        stride = RECORD_PREFIX + length
        if length >= MESSAGE_HEADER and size % stride == 0:
            offs = np.arange(0, size, stride, dtype=np.int64)
            ops = buf[offs]
            lens = _u64_at(buf, offs, 1)
            if np.all(ops == Opcode.MESSAGE) and np.all(lens == length):
                return offs, [], size
    messages: list[int] = []
    others: list[tuple[int, int, int]] = []
    pos = 0
    for opcode, content, length in iter_records(data):
        if opcode == Opcode.MESSAGE:
            if length < MESSAGE_HEADER:
                break
            messages.append(content - RECORD_PREFIX)
        else:
            others.append((opcode, content, length))
        pos = content + length
    return np.asarray(messages, np.int64), others, pos
