"""The one place where the exporters read MCAP files: topics, metadata and decoded messages.

Everything else in `piston_vib_ros.export` sees `Recording` only, so a change of the storage
layer's reader API is a change here. Messages are read chunk by chunk (memory stays bounded
by one chunk whatever the file's length): the graph's fixed-layout types are decoded in bulk
by the bag's CDR codec (`bag/cdr.py`), any other type message by message from the schema the
file carries (`mcap_ros2`), so a recording of foreign topics exports too.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from piston_vib_core.errors import PistonVibError
from piston_vib_ros.bag import BagError, BagReader, cdr
from piston_vib_ros.bag.run_params import PARAMS_METADATA


class RecordingError(PistonVibError):
    """A file that cannot be exported (one line for the user)."""


@dataclass
class TopicInfo:
    topic: str
    type_name: str  # pkg/msg/Type
    message_count: int
    bulk: bool  # decoded by the bulk codec (else message by message)


@dataclass
class Group:
    """Messages of one topic and one layout within a chunk: `index` orders them in the chunk."""

    index: NDArray[np.intp]
    values: dict[str, NDArray[Any]]  # bulk codec value columns (sec, nanosec, position, data, ...)
    info: dict[str, object]  # what the layout says (frame_id, joint names, dims)


@dataclass
class TopicChunk:
    """One chunk's messages of one topic."""

    topic: str
    type_name: str
    log_time_ns: NDArray[np.int64]
    groups: list[Group] = field(default_factory=list)  # bulk-decoded types
    messages: list[Any] = field(default_factory=list)  # other types: decoded message objects
    bad: int = 0  # messages that are not valid serialisations of their type
    bad_reason: str = ""


class Recording:
    """An MCAP file opened for export (`recover`: read the complete chunks of a truncated one)."""

    def __init__(self, path: str | os.PathLike[str], recover: bool = False):
        self.path = Path(path)
        try:
            self._bag = BagReader(self.path, recover=recover)
        except BagError as exc:
            raise RecordingError(str(exc)) from None
        self._by_topic: dict[str, int] = {}
        self.topics: dict[str, TopicInfo] = {}
        for cid, ch in sorted(self._bag.channels.items()):
            if ch.message_encoding != "cdr":
                continue
            self._by_topic[ch.topic] = cid
            self.topics[ch.topic] = TopicInfo(ch.topic, ch.type_name, ch.message_count, cdr.supported(ch.type_name))
        self._decoders: dict[int, Any] = {}

    @property
    def size(self) -> int:
        return int(self._bag.size)

    @property
    def position(self) -> int:
        """Bytes read so far (for a progress bar)."""
        return int(self._bag.position)

    @property
    def start_ns(self) -> int:
        """The first log time of the file [ns since the epoch] (0 for an empty file)."""
        return int(self._bag.start_time)

    def params_records(self) -> list[dict[str, str]]:
        """Every `piston_vib.params` metadata record, in file order."""
        if self._bag.complete:
            from mcap.reader import make_reader

            try:
                with open(self.path, "rb") as f:
                    return [dict(m.metadata) for m in make_reader(f).iter_metadata() if m.name == PARAMS_METADATA]
            except Exception as exc:  # the mcap library's errors have no common base
                raise RecordingError(f"{self.path}: unreadable metadata ({exc})") from None
        last = self._bag.metadata.get(PARAMS_METADATA)  # a truncated file: what the scan found
        return [dict(last)] if last else []

    def _decoder(self, cid: int) -> Any:
        if cid not in self._decoders:
            from mcap.records import Schema
            from mcap_ros2.decoder import DecoderFactory

            ch = self._bag.channels[cid]
            schema = Schema(id=1, name=ch.type_name, encoding=ch.schema_encoding, data=ch.schema_text.encode())
            try:
                self._decoders[cid] = DecoderFactory().decoder_for(ch.message_encoding, schema)
            except Exception as exc:
                raise RecordingError(f"{self.path}: cannot decode {ch.topic} ({ch.type_name}): {exc}") from None
        return self._decoders[cid]

    def chunks(self, topics: Iterable[str]) -> Iterator[TopicChunk]:
        """Per chunk, per topic (of `topics`), its messages decoded; file order within a topic."""
        wanted = {self._by_topic[t]: t for t in topics}
        try:
            for table in self._bag.tables(wanted):
                for cid in np.unique(table.channel_id).tolist():
                    yield self._decode(table.take(table.channel_id == cid), cid, wanted[cid])
        except BagError as exc:
            raise RecordingError(str(exc)) from None

    def _decode(self, table: Any, cid: int, topic: str) -> TopicChunk:
        info = self.topics[topic]
        out = TopicChunk(topic, info.type_name, np.asarray(table.log_time, np.int64))
        if info.bulk:
            res = cdr.decode_many(info.type_name, table.buf, table.data_offset, table.data_size)
            out.groups = [Group(g.index, g.values, g.layout.info) for g in res.groups]
            out.bad, out.bad_reason = int(res.bad.size), res.bad_reason
            return out
        decode = self._decoder(cid)
        keep = []
        for i in range(len(table)):
            try:
                out.messages.append(decode(table.data(i)))
                keep.append(i)
            except Exception as exc:  # whatever the decoder trips over: the bytes are not a message
                out.bad += 1
                out.bad_reason = out.bad_reason or str(exc) or type(exc).__name__
        out.log_time_ns = out.log_time_ns[keep]
        return out

    def close(self) -> None:
        self._bag.close()

    def __enter__(self) -> Recording:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
