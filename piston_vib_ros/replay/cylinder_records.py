"""One cylinder's outputs in replay, as MCAP Message records (no rclpy).

What a dynamics node publishes for one cylinder, built in bulk for a chunk's accepted samples: the
per-sample topics (topics.SAMPLE_TOPICS), piston/batch per batch input message, piston/cycle, the
secondary model's piston/secondary and piston/cycle_summary, and piston/markers (rate-limited as the
node's). A single-cylinder replay (replay/engine.py) has one, under the inputs' namespace; an engine's
(replay/engine_replay.py) one per cylinder under `cylinder_K/`, as the engine node publishes them.

`RecordParts` collects the records of one chunk that are written in one call; cycles, markers and
summaries are written as they complete, each at the log time of the input message whose sample
completed or showed it.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from piston_vib_core.stream import StreamOutput
from piston_vib_ros import topics
from piston_vib_ros.bag import BulkWriter
from piston_vib_ros.markers.output import MarkerOutput, MarkerSettings
from piston_vib_ros.markers.scene import ONE_CYLINDER, CylinderPlace
from piston_vib_ros.replay.bulk_outputs import BatchEncoder, SampleEncoder
from piston_vib_ros.replay.cycle_records import CycleRecords
from piston_vib_ros.replay.cycles import CycleSettings
from piston_vib_ros.replay.pipeline import DynamicsPipeline
from piston_vib_ros.replay.secondary_outputs import OUTPUT_NAMES, CycleSummaryEncoder, SecondaryEncoder

# What the node's publishers offer (dynamics_node: reliable, keep_last, qos_depth default 1000);
# a recording of a live run keeps the profiles recorded for its outputs instead.
OUTPUT_QOS = [{"history": "keep_last", "depth": 1000, "reliability": "reliable", "durability": "volatile"}]
OUT_FIELDS = ("fx_n", "fy_n", "x_m", "y_m", "vx_m_per_s", "vy_m_per_s")
Outputs = dict[str, NDArray[np.float64]]  # output name -> column over a chunk's accepted samples


@dataclass
class RecordCounts:
    """What was written: output messages (markers apart), markers, slap events, cycle summaries."""

    output_messages: int = 0
    marker_messages: int = 0
    slap_events: int = 0
    cycle_summaries: int = 0


@dataclass
class RecordParts:
    """Records written in one call: their bytes back to back, with each record's offset, channel and log time."""

    data: list[NDArray[np.uint8]] = field(default_factory=list)
    offsets: list[NDArray[np.int64]] = field(default_factory=list)
    channels: list[NDArray[np.uint16]] = field(default_factory=list)
    times: list[NDArray[np.int64]] = field(default_factory=list)
    size: int = 0  # bytes so far

    @property
    def count(self) -> int:
        return sum(c.size for c in self.channels)

    def add(self, data: NDArray[np.uint8], offsets: NDArray[np.int64], channels: NDArray[np.uint16],
            times: NDArray[np.int64]) -> None:  # fmt: skip
        """Records in `data` at `offsets` (relative to `data`)."""
        self.data.append(data.reshape(-1))
        self.offsets.append(self.size + np.asarray(offsets, np.int64))
        self.channels.append(np.asarray(channels, np.uint16))
        self.times.append(np.asarray(times, np.int64))
        self.size += int(data.size)

    def add_blob(self, blob: bytes, channel_id: int, log_time_ns: int) -> None:
        self.add(np.frombuffer(blob, np.uint8), np.zeros(1, np.int64), np.array([channel_id]), np.array([log_time_ns]))

    def write(self, writer: BulkWriter) -> None:
        if self.data:
            c = np.concatenate
            writer.write_records(c(self.data), c(self.offsets), c(self.channels), c(self.times))


class CylinderRecords:
    """One cylinder's output channels and encoders (module docstring).

    Parameters
    ----------
    writer : BulkWriter
    pipeline : DynamicsPipeline
        The cylinder's (its parameters and model, its slap events and cycle blocks).
    prefix : str
        Topic prefix of the outputs: the inputs' namespace, and `/cylinder_K` on an engine.
    recorded_qos : dict
        topic -> QoS profiles recorded in the input file (a live run's outputs keep theirs).
    batch : bool
        Whether the input has crank/batch messages (piston/batch is then written).
    """

    def __init__(
        self,
        writer: BulkWriter,
        pipeline: DynamicsPipeline,
        prefix: str,
        recorded_qos: dict[str, list[dict] | None],
        frame_id: str,
        batch: bool,
        cycles: CycleSettings,
        markers: MarkerSettings,
        counts: RecordCounts,
        place: CylinderPlace = ONE_CYLINDER,
    ):
        self.writer, self.pipeline, self.counts = writer, pipeline, counts

        def out_channel(suffix: str, type_name: str | None = None) -> int:
            topic = f"{prefix}/{suffix}"
            type_name = type_name or topics.ALL_OUTPUT_TOPICS[suffix]
            return writer.add_channel(topic, type_name, recorded_qos.get(topic) or OUTPUT_QOS)

        self.samples_out = SampleEncoder(frame_id, [out_channel(t) for t in topics.SAMPLE_TOPICS])
        self.batch_out = BatchEncoder(out_channel(topics.BATCH_OUT_TOPIC)) if batch else None
        self.cycles: CycleRecords | None = None
        if cycles.enabled:
            self.cycles = CycleRecords(out_channel(topics.CYCLE_TOPIC), cycles, pipeline.max_gap_s)
        self.secondary_out: SecondaryEncoder | None = None
        self.summary_out: CycleSummaryEncoder | None = None
        self.fields: tuple[str, ...] = OUT_FIELDS
        if pipeline.model == "secondary":
            self.secondary_out = SecondaryEncoder(out_channel(topics.SECONDARY_TOPIC))
            self.summary_out = CycleSummaryEncoder(out_channel(topics.CYCLE_SUMMARY_TOPIC))
            self.fields = (*OUT_FIELDS, *OUTPUT_NAMES)
        self.markers: MarkerOutput | None = None
        self._marker_cid = 0
        if markers.rate_hz > 0:
            self.markers = MarkerOutput(pipeline.params, pipeline.model, markers, place)
            self._marker_cid = out_channel(topics.MARKERS_TOPIC, topics.TYPE_MARKER_ARRAY)

    # -- the records of a chunk, written together -------------------------------------------------
    def singles(self, parts: RecordParts, stamps: NDArray[np.int64], log: NDArray[np.int64], out: StreamOutput) -> None:
        """The per-sample records (and piston/secondary rows) of accepted single samples, logged at `log`."""
        n = int(stamps.size)
        if not n:
            return
        rows = self.samples_out.encode(stamps, log, out)
        rec = np.asarray(self.samples_out.record_offsets, np.int64)
        g = self.samples_out.group_size
        parts.add(rows, (np.arange(n, dtype=np.int64)[:, None] * g + rec).reshape(-1),
                  np.tile(self.samples_out.channel_ids, n), np.repeat(log, rec.size))  # fmt: skip
        if self.secondary_out is not None:
            rows = self.secondary_out.singles(stamps, log, out)
            parts.add(rows, np.arange(n, dtype=np.int64) * rows.shape[1],
                      np.full(n, self.secondary_out.channel_id, np.uint16), log)  # fmt: skip

    def batch(self, parts: RecordParts, t_column_s: NDArray[np.float64], out: StreamOutput, log_ns: int) -> None:
        """piston/batch (and the secondary's table) of one batch input message's accepted rows."""
        assert self.batch_out is not None
        parts.add_blob(self.batch_out.encode(t_column_s, out, log_ns), self.batch_out.channel_id, log_ns)
        if self.secondary_out is not None:
            sec = self.secondary_out
            parts.add_blob(sec.batch(t_column_s, out, log_ns), sec.channel_id, log_ns)

    # -- what completes along the way ---------------------------------------------------------------
    def cycle_records(self, stamps: NDArray[np.int64], theta_rad: NDArray[np.float64], outs: Outputs,
                      log: NDArray[np.int64]) -> tuple[list[bytes], list[int]]:  # fmt: skip
        """piston/cycle of the cycles these accepted samples (in order, logged at `log`) complete."""
        if self.cycles is None or stamps.size == 0:
            return [], []
        extra = {k: outs[k] for k in self.fields[len(OUT_FIELDS) :]} or None
        return self.cycles.records(stamps, theta_rad, [outs[k] for k in OUT_FIELDS], log, extra)

    def write_cycles(self, cycles: tuple[list[bytes], list[int]]) -> None:
        blobs, times = cycles
        self._write_blobs(blobs, times, self.cycles.channel_id if self.cycles else 0)

    def write_markers(self, stamps: NDArray[np.int64], theta_rad: NDArray[np.float64], outs: Outputs,
                      log: NDArray[np.int64]) -> None:  # fmt: skip
        """piston/markers of the due accepted samples, each at its input's log time."""
        if self.markers is None or stamps.size == 0:
            return
        secondary = self.secondary_out is not None
        due = self.markers.due_messages(
            stamps,
            theta_rad,
            outs["x_m"],
            outs["e_top_m"] if secondary else None,
            outs["e_bottom_m"] if secondary else None,
        )
        self._write_marker_blobs([raw for _, raw in due], [int(log[i]) for i, _ in due])

    def _write_marker_blobs(self, messages: list[bytes], times: list[int]) -> None:
        """MarkerArray CDR `messages` as MCAP Message records at `times` (publish time = log time)."""
        if messages:
            cid = self._marker_cid
            blobs = [
                struct.pack("<BQHIQQ", 0x05, 22 + len(m), cid, 0, t, t) + m
                for m, t in zip(messages, times, strict=True)
            ]
            self._write_blobs(blobs, times, cid)
            self.counts.output_messages -= len(blobs)  # counted apart
            self.counts.marker_messages += len(blobs)

    def _write_blobs(self, blobs: list[bytes], times: list[int], channel_id: int) -> None:
        if not blobs:
            return
        sizes = np.array([len(b) for b in blobs], np.int64)
        offsets = np.concatenate(([0], np.cumsum(sizes)[:-1]))
        chans = np.full(len(blobs), channel_id, np.uint16)
        data = np.frombuffer(b"".join(blobs), np.uint8)
        self.writer.write_records(data, offsets, chans, np.asarray(times, np.int64))
        self.counts.output_messages += len(blobs)

    def write_summaries(self, stamps: NDArray[np.int64], log: NDArray[np.int64], last_log: int) -> None:
        """piston/cycle_summary of the blocks completed in this chunk (and the slaps' markers), each at the log
        time of the input message of the sample that completed it (the chunk's last input if not among them)."""
        if self.summary_out is None:
            return
        slaps = self.pipeline.pop_slap_events()
        self.counts.slap_events += len(slaps)
        if self.markers is not None and slaps:
            for ev in slaps:
                i = int(np.searchsorted(stamps, ev["stamp_ns"]))
                raw = self.markers.slap_message([ev])
                if raw is not None:
                    self._write_marker_blobs([raw], [int(log[i]) if i < stamps.size else last_log])
        blocks = self.pipeline.pop_cycle_blocks()
        blobs, times = [], []
        for blk in blocks:
            i = int(np.searchsorted(stamps, blk["final_stamp_ns"] - 1))  # rounding of t to ns: within 1 ns
            at = int(log[i]) if i < stamps.size and abs(int(stamps[i]) - blk["final_stamp_ns"]) <= 1 else last_log
            blobs.append(self.summary_out.encode(blk, at))
            times.append(at)
        order = np.argsort(np.asarray(times, np.int64), kind="stable")
        self._write_blobs([blobs[k] for k in order], [times[k] for k in order], self.summary_out.channel_id)
        self.counts.cycle_summaries += len(blocks)


def output_of(outs: Outputs, mask: NDArray[np.bool_] | NDArray[np.intp]) -> StreamOutput:
    """The StreamOutput of the selected accepted samples (`mask` over the columns of `outs`)."""
    cols = {k: v[mask] for k, v in outs.items() if k in OUT_FIELDS}
    extra = {k: v[mask] for k, v in outs.items() if k not in OUT_FIELDS}
    return StreamOutput(t_s=np.zeros(len(cols["fx_n"])), **cols, extra=extra)


__all__ = ["OUTPUT_QOS", "OUT_FIELDS", "CylinderRecords", "RecordCounts", "RecordParts", "output_of"]
