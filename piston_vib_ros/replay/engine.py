"""Offline replay: a recording's crank inputs through DynamicsPipeline, into a new MCAP file.

Per chunk of the input file: the input messages (crank/joint_state, crank/angle,
crank/torque, cylinder/pressure, crank/batch of one namespace, in file order = the order the
recorder received them) become samples (`bulk_inputs`, InputAssembler's rules), the samples
go through one `DynamicsPipeline` (the node's validation, time keeping and solver), and the
output records are built in bulk (`bulk_outputs`, the node's message layouts). No rclpy. Inputs are copied
byte for byte; the recording's old outputs and other topics are not copied. Output messages
get the log time of the input message that produced them, like a node that answers at once.

Order inside the output: when a chunk holds only JointState messages of one size and every
sample is accepted (the usual high-rate case), each input record is followed by its outputs;
otherwise a chunk's inputs come first and their outputs after them. Either way chunks cover
disjoint time spans and message indexes are sorted by log time, which is what log-time-order
readers (rosbag2, Foxglove, rosbags) use.

With the secondary model the file also gets piston/secondary (a row per accepted single sample, a
table per batch message) and piston/cycle_summary (per completed cycle block, logged at the input
message whose sample completed it), as the node publishes them (replay/secondary_outputs.py), and
piston/cycle carries the model's outputs as the node's does; those chunks take the general order.
piston/markers (markers/output.py, the node's rate limit on the stamps) is logged at the input message of
the sample it shows, a slap's marker at the input of the first sample at or after the impact; its
messages are counted apart (`marker_messages`), not in `output_messages`.

Differences from the live node: the pipeline gets a chunk's samples in a few calls instead of
one call per message (same rules; the core's results agree to ~1e-13 relative, not bit for
bit); /diagnostics is not replayed (it is timer driven).
"""

from __future__ import annotations

import itertools
import os
import struct
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from piston_vib_core.errors import PistonVibError
from piston_vib_core.params import PistonParams
from piston_vib_core.stream import StreamOutput
from piston_vib_ros import topics
from piston_vib_ros.bag import BagReader, BulkWriter, part_path
from piston_vib_ros.bag.cdr import gather_rows
from piston_vib_ros.bag.qos import parse_profiles
from piston_vib_ros.bag.records import MessageTable
from piston_vib_ros.bag.run_params import PARAMS_METADATA, params_metadata
from piston_vib_ros.markers.output import MarkerOutput, MarkerSettings
from piston_vib_ros.replay.bulk_inputs import (
    KIND_BATCH,
    KIND_JOINT_STATE,
    KIND_OF_SUFFIX,
    KIND_TORQUE,
    BulkAssembler,
    SampleBlock,
)
from piston_vib_ros.replay.bulk_outputs import BatchEncoder, SampleEncoder
from piston_vib_ros.replay.cycle_records import CycleRecords
from piston_vib_ros.replay.cycles import CycleSettings
from piston_vib_ros.replay.inputs import NOTED
from piston_vib_ros.replay.pipeline import DynamicsPipeline, PipelineResult
from piston_vib_ros.replay.pressure_pairing import DEFAULT_PAIRING, PairingSettings
from piston_vib_ros.replay.secondary_outputs import OUTPUT_NAMES, CycleSummaryEncoder, SecondaryEncoder

# What the node's publishers offer (dynamics_node: reliable, keep_last, qos_depth default 1000);
# a recording of a live run keeps the profiles recorded for its outputs instead.
OUTPUT_QOS = [{"history": "keep_last", "depth": 1000, "reliability": "reliable", "durability": "volatile"}]
_OUT_FIELDS = ("fx_n", "fy_n", "x_m", "y_m", "vx_m_per_s", "vy_m_per_s")


class ReplayError(PistonVibError):
    """The input cannot be replayed (one line for the user; exit code 1, or 2 for a usage error)."""

    def __init__(self, message: str, exit_code: int = 1):
        super().__init__(message)
        self.exit_code = exit_code


@dataclass
class ReplayReport:
    input_messages: int = 0
    samples: int = 0
    accepted: int = 0
    output_messages: int = 0
    dropped: Counter[str] = field(default_factory=Counter)
    events: list[str] = field(default_factory=list)
    namespace: str = ""
    input_topics: list[str] = field(default_factory=list)
    seconds: float = 0.0
    slap_events: int = 0  # secondary model
    cycle_summaries: int = 0
    marker_messages: int = 0  # piston/markers (not in output_messages)


@dataclass
class InputChannels:
    namespace: str
    kinds: dict[int, int]  # input channel id -> KIND_*


def find_inputs(reader: BagReader, namespace: str | None = None) -> InputChannels:
    """The crank input channels of one namespace (raises ReplayError if there are none)."""
    found: dict[str, dict[int, int]] = {}
    for cid, info in reader.channels.items():
        for suffix, kind in KIND_OF_SUFFIX.items():
            if (info.topic == "/" + suffix or info.topic.endswith("/" + suffix)) and info.message_count:
                if info.type_name != topics.INPUT_TOPICS[suffix]:
                    continue
                ns = info.topic[: -len(suffix) - 1]
                found.setdefault(ns, {})[cid] = kind
    drivers = {ns: ch for ns, ch in found.items() if set(ch.values()) - {KIND_OF_SUFFIX[topics.PRESSURE_TOPIC]}}
    drivers = {ns: ch for ns, ch in drivers.items() if set(ch.values()) != {KIND_OF_SUFFIX[topics.ANGLE_TOPIC]}}
    if namespace is not None:
        ns = namespace.rstrip("/")
        if ns and not ns.startswith("/"):
            ns = "/" + ns
        if ns not in drivers:
            raise ReplayError(
                f"no crank inputs under namespace {namespace!r} (found: {_list(drivers) or 'none'})", exit_code=2
            )
        return InputChannels(ns, drivers[ns])
    if not drivers:
        names = ", ".join(sorted(info.topic for info in reader.channels.values())) or "no topics"
        raise ReplayError(
            f"no crank inputs ({topics.JOINT_STATE_TOPIC}, {topics.ANGLE_TOPIC} + {topics.TORQUE_TOPIC} or "
            f"{topics.BATCH_TOPIC}) with messages in this file; it has: {names}"
        )
    if len(drivers) > 1:
        raise ReplayError(
            f"crank inputs under several namespaces ({_list(drivers)}): choose one with --namespace", exit_code=2
        )
    ns = next(iter(drivers))
    return InputChannels(ns, drivers[ns])


def _list(d: dict[str, dict[int, int]]) -> str:
    return ", ".join(repr(ns or "/") for ns in sorted(d))


class ReplayEngine:
    """Reads `reader`'s inputs, solves with `pipeline`, writes inputs and outputs to `writer`."""

    def __init__(
        self,
        reader: BagReader,
        writer: BulkWriter,
        pipeline: DynamicsPipeline,
        inputs: InputChannels,
        joint_name: str = topics.DEFAULT_JOINT_NAME,
        frame_id: str = topics.DEFAULT_FRAME_ID,
        cycles: CycleSettings | None = None,
        markers: MarkerSettings | None = None,
        pairing: PairingSettings = DEFAULT_PAIRING,
    ):
        self.reader, self.writer, self.pipeline, self.inputs = reader, writer, pipeline, inputs
        self.assembler = BulkAssembler(joint_name, pipeline.max_gap_s, pairing)
        self.report = ReplayReport(namespace=inputs.namespace)
        ns = inputs.namespace
        self._in_map = np.zeros(65536, np.uint16)  # input channel id -> output channel id
        self._kind = np.full(65536, -1, np.int8)
        for cid, kind in sorted(inputs.kinds.items()):
            info = reader.channels[cid]
            qos = _profiles(info.metadata.get("offered_qos_profiles", ""))
            self._in_map[cid] = writer.add_channel(info.topic, info.type_name, qos)
            self._kind[cid] = kind
            self.report.input_topics.append(info.topic)
        recorded = {c.topic: _profiles(c.metadata.get("offered_qos_profiles", "")) for c in reader.channels.values()}

        def out_channel(suffix: str) -> int:
            topic = f"{ns}/{suffix}"
            return writer.add_channel(topic, topics.ALL_OUTPUT_TOPICS[suffix], recorded.get(topic) or OUTPUT_QOS)

        out_ids = [out_channel(t) for t in topics.SAMPLE_TOPICS]
        self.samples_out = SampleEncoder(frame_id, out_ids)
        self._batch_cid: int | None = None
        if KIND_BATCH in inputs.kinds.values():
            self._batch_cid = out_channel(topics.BATCH_OUT_TOPIC)
            self.batch_out = BatchEncoder(self._batch_cid)
        cycles = CycleSettings() if cycles is None else cycles
        self.cycles = (
            CycleRecords(out_channel(topics.CYCLE_TOPIC), cycles, pipeline.max_gap_s) if cycles.enabled else None
        )
        self.secondary_out: SecondaryEncoder | None = None
        self.summary_out: CycleSummaryEncoder | None = None
        self._fields: tuple[str, ...] = _OUT_FIELDS
        if pipeline.model == "secondary":
            self.secondary_out = SecondaryEncoder(out_channel(topics.SECONDARY_TOPIC))
            self.summary_out = CycleSummaryEncoder(out_channel(topics.CYCLE_SUMMARY_TOPIC))
            self._fields = (*_OUT_FIELDS, *OUTPUT_NAMES)
        markers = MarkerSettings() if markers is None else markers
        self.markers: MarkerOutput | None = None
        self._marker_cid = 0
        if markers.rate_hz > 0:
            self.markers = MarkerOutput(pipeline.params, pipeline.model, markers)
            topic = f"{ns}/{topics.MARKERS_TOPIC}"
            self._marker_cid = writer.add_channel(topic, topics.TYPE_MARKER_ARRAY, recorded.get(topic) or OUTPUT_QOS)

    # -- solving -----------------------------------------------------------------------------
    def _solve(self, block: SampleBlock) -> tuple[NDArray[np.bool_], dict[str, NDArray[np.float64]]]:
        """(accepted mask over the block's samples, outputs of the accepted ones)."""
        n = len(block)
        accepted = np.zeros(n, bool)
        outs: dict[str, list[NDArray[np.float64]]] = {k: [] for k in self._fields}
        if n == 0:
            return accepted, {k: np.empty(0) for k in self._fields}
        key = block.has_omega.astype(np.int8) * 2 + block.has_pressure
        cuts = np.flatnonzero(np.diff(key)) + 1
        bounds = [0, *cuts.tolist(), n]
        for lo, hi in itertools.pairwise(bounds):
            seg = slice(lo, hi)
            snapshot = self.pipeline.snapshot()
            report_state = (Counter(self.report.dropped), len(self.report.events))
            res = self._process(block, seg)
            if not _finite(res.output):
                # The node drops a call's outputs and resets when they are not finite: redo the run
                # message by message from the same state to drop exactly what the node drops.
                self.pipeline.restore(snapshot)
                self.report.dropped = report_state[0]
                del self.report.events[report_state[1] :]
                self._per_message(block, lo, hi, accepted, outs)
                continue
            accepted[lo + res.index] = True
            self._collect(res.output, outs)
        return accepted, {k: np.concatenate(v) if v else np.empty(0) for k, v in outs.items()}

    def _collect(self, output: StreamOutput, outs: dict[str, list[NDArray[np.float64]]]) -> None:
        for k in _OUT_FIELDS:
            outs[k].append(getattr(output, k))
        for k in self._fields[len(_OUT_FIELDS) :]:
            outs[k].append(output.extra[k])

    def _process(self, block: SampleBlock, seg: slice | NDArray[np.intp]) -> PipelineResult:
        res = self.pipeline.process(
            block.stamp_ns[seg],
            block.theta_rad[seg],
            block.torque_n_m[seg],
            block.omega_rad_s[seg] if block.has_omega[seg][0] else None,
            block.pressure_pa[seg] if block.has_pressure[seg][0] else None,
        )
        self.report.dropped.update(res.dropped)
        self.report.events.extend(res.events)
        return res

    def _per_message(
        self, block: SampleBlock, lo: int, hi: int, accepted: NDArray[np.bool_], outs: dict[str, list]
    ) -> None:
        msg = block.message[lo:hi]
        starts = np.flatnonzero(np.concatenate(([True], msg[1:] != msg[:-1]))) + lo
        ends = np.append(starts[1:], hi)
        for a, b in zip(starts.tolist(), ends.tolist(), strict=True):
            res = self._process(block, slice(a, b))
            if not len(res):
                continue
            if not _finite(res.output):
                bad = ~_finite_rows(res.output)
                self.report.dropped["output_non_finite"] += int(bad.sum())
                self.pipeline.reset()
                continue
            accepted[a + res.index] = True
            self._collect(res.output, outs)

    # -- one chunk -------------------------------------------------------------------------------
    def chunk(self, table: MessageTable, last: bool = False) -> None:
        """`last`: the file's last chunk (the samples still waiting for a pressure are decided)."""
        kinds = self._kind[table.channel_id]
        block = self.assembler.assemble(table, kinds, last)
        accepted, outs = self._solve(block)
        rep = self.report
        rep.input_messages += len(table)
        rep.samples += len(block)
        rep.accepted += int(accepted.sum())
        acc_idx = np.flatnonzero(accepted)  # outs[k][j] belongs to sample acc_idx[j]
        acc_single = ~block.batch[acc_idx]
        s_msg = block.message[acc_idx[acc_single]]  # input row of each accepted single sample
        stamps = block.stamp_ns[acc_idx[acc_single]]
        out = _output(outs, acc_single)
        log = table.log_time
        cycles = self._cycle_records(block, acc_idx, outs, log)
        n_in = len(table)
        sizes = table.record_size
        if (
            s_msg.size == n_in
            and self.secondary_out is None
            and np.all(kinds == KIND_JOINT_STATE)
            and np.all(sizes == sizes[0])
            and np.array_equal(s_msg, np.arange(n_in))
        ):
            self._interleaved(table, stamps, out, int(sizes[0]))
            self._write_cycles(cycles)
            self._write_markers(block, acc_idx, outs, log)
            return
        # general case: the chunk's input records, then their outputs
        in_data, in_offsets = _input_records(table, self._in_map)
        parts = [in_data]
        offsets = [in_offsets]
        chans = [self._in_map[table.channel_id]]
        times = [log]
        base = int(in_data.size)
        if s_msg.size:
            rows = self.samples_out.encode(stamps, log[s_msg], out)
            g = self.samples_out.group_size
            rec = np.asarray(self.samples_out.record_offsets, np.int64)
            parts.append(rows.reshape(-1))
            offsets.append((base + np.arange(s_msg.size, dtype=np.int64)[:, None] * g + rec).reshape(-1))
            chans.append(np.tile(self.samples_out.channel_ids, s_msg.size))
            times.append(np.repeat(log[s_msg], rec.size))
            base += rows.size
            if self.secondary_out is not None:
                rows = self.secondary_out.singles(stamps, log[s_msg], out)
                parts.append(rows.reshape(-1))
                offsets.append(base + np.arange(s_msg.size, dtype=np.int64) * rows.shape[1])
                chans.append(np.full(s_msg.size, self.secondary_out.channel_id, np.uint16))
                times.append(log[s_msg])
                base += rows.size
        b_msg = block.message[acc_idx[~acc_single]]
        for m in np.unique(b_msg).tolist():
            sel = ~acc_single & (block.message[acc_idx] == m)
            t_column = block.t_column_s[acc_idx[sel]]
            blobs = [(self.batch_out.encode(t_column, _output(outs, sel), int(log[m])), self._batch_cid)]
            if self.secondary_out is not None:
                sec = self.secondary_out
                blobs.append((sec.batch(t_column, _output(outs, sel), int(log[m])), sec.channel_id))
            for rec_bytes, cid in blobs:
                parts.append(np.frombuffer(rec_bytes, np.uint8))
                offsets.append(np.array([base], np.int64))
                chans.append(np.array([cid], np.uint16))
                times.append(np.array([log[m]], np.int64))
                base += len(rec_bytes)
        rep.output_messages += sum(c.size for c in chans) - n_in
        self.writer.write_records(
            np.concatenate(parts), np.concatenate(offsets), np.concatenate(chans), np.concatenate(times)
        )
        self._write_cycles(cycles)
        self._write_markers(block, acc_idx, outs, log)
        self._write_summaries(block.stamp_ns[acc_idx], log[block.message[acc_idx]], int(log[-1]))
        self.writer.flush()

    # -- piston/cycle (replay/cycles.py) ------------------------------------------------------------
    def _cycle_records(
        self,
        block: SampleBlock,
        acc_idx: NDArray[np.intp],
        outs: dict[str, NDArray[np.float64]],
        log: NDArray[np.int64],
    ) -> tuple[list[bytes], list[int]]:
        if self.cycles is None or acc_idx.size == 0:
            return [], []
        columns = [outs[k] for k in _OUT_FIELDS]
        extra = {k: outs[k] for k in self._fields[len(_OUT_FIELDS) :]} or None
        return self.cycles.records(
            block.stamp_ns[acc_idx], block.theta_rad[acc_idx], columns, log[block.message[acc_idx]], extra
        )

    def _write_cycles(self, cycles: tuple[list[bytes], list[int]]) -> None:
        blobs, times = cycles
        self._write_blobs(blobs, times, self.cycles.channel_id if self.cycles else 0)

    # -- piston/markers (markers/output.py) --------------------------------------------------------
    def _write_markers(
        self,
        block: SampleBlock,
        acc_idx: NDArray[np.intp],
        outs: dict[str, NDArray[np.float64]],
        log: NDArray[np.int64],
    ) -> None:
        if self.markers is None or acc_idx.size == 0:
            return
        secondary = self.secondary_out is not None
        due = self.markers.due_messages(
            block.stamp_ns[acc_idx],
            block.theta_rad[acc_idx],
            outs["x_m"],
            outs["e_top_m"] if secondary else None,
            outs["e_bottom_m"] if secondary else None,
        )
        in_log = log[block.message[acc_idx]]
        self._write_marker_blobs([raw for _, raw in due], [int(in_log[i]) for i, _ in due])

    def _write_marker_blobs(self, messages: list[bytes], times: list[int]) -> None:
        """MarkerArray CDR `messages` as MCAP Message records at `times` (publish time = log time)."""
        if messages:
            cid = self._marker_cid
            blobs = [
                struct.pack("<BQHIQQ", 0x05, 22 + len(m), cid, 0, t, t) + m
                for m, t in zip(messages, times, strict=True)
            ]
            self._write_blobs(blobs, times, cid)
            self.report.output_messages -= len(blobs)  # counted apart
            self.report.marker_messages += len(blobs)

    def _write_blobs(self, blobs: list[bytes], times: list[int], channel_id: int) -> None:
        if not blobs:
            return
        sizes = np.array([len(b) for b in blobs], np.int64)
        offsets = np.concatenate(([0], np.cumsum(sizes)[:-1]))
        chans = np.full(len(blobs), channel_id, np.uint16)
        data = np.frombuffer(b"".join(blobs), np.uint8)
        self.writer.write_records(data, offsets, chans, np.asarray(times, np.int64))
        self.report.output_messages += len(blobs)

    def _write_summaries(self, stamps: NDArray[np.int64], log: NDArray[np.int64], last_log: int) -> None:
        """piston/cycle_summary of the blocks completed in this chunk, each at the log time of the input
        message of the sample that completed it (the chunk's last input if it is not among them)."""
        if self.summary_out is None:
            return
        slaps = self.pipeline.pop_slap_events()
        self.report.slap_events += len(slaps)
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
        self.report.cycle_summaries += len(blocks)

    def _interleaved(self, table: MessageTable, stamps: NDArray[np.int64], out: StreamOutput, size_in: int) -> None:
        n = len(table)
        g = self.samples_out.group_size
        row = size_in + g
        buf = np.empty((n, row), np.uint8)
        buf[:, :size_in] = gather_rows(table.buf, table.record_offset, size_in)
        buf[:, 9:11] = np.frombuffer(np.uint16(self._in_map[int(table.channel_id[0])]).tobytes(), np.uint8)
        buf[:, size_in:] = self.samples_out.template
        self.samples_out.fill(buf, stamps, table.log_time, out, shift=size_in)
        rec = np.concatenate(([0], size_in + np.asarray(self.samples_out.record_offsets, np.int64)))
        offsets = (np.arange(n, dtype=np.int64)[:, None] * row + rec).reshape(-1)
        chans = np.tile(np.concatenate(([self._in_map[int(table.channel_id[0])]], self.samples_out.channel_ids)), n)
        times = np.repeat(table.log_time, rec.size)
        self.report.output_messages += n * (rec.size - 1)
        self.writer.write_records(buf.reshape(-1), offsets, chans.astype(np.uint16), times)
        self.writer.flush()

    def run(self, progress: Callable[[int, int], None] | None = None) -> ReplayReport:
        t0 = time.perf_counter()
        total = max(self.reader.size, 1)
        budget = int(self.writer.chunk_size * 0.9)
        pending: MessageTable | None = None
        for table in self.reader.tables(self.inputs.kinds):
            # slices whose inputs and outputs fill about one output chunk: chunks stay disjoint in time
            est = table.record_size + np.where(self._kind[table.channel_id] == KIND_BATCH, table.record_size, 0)
            est += np.isin(self._kind[table.channel_id], (KIND_JOINT_STATE, KIND_TORQUE)) * self.samples_out.group_size
            cuts = np.searchsorted(np.cumsum(est), np.arange(budget, int(est.sum()), budget))
            for lo, hi in zip([0, *cuts.tolist()], [*cuts.tolist(), len(table)], strict=True):
                if hi > lo:  # one chunk behind, so the last one is known as such
                    if pending is not None:
                        self.chunk(pending)
                    pending = table.take(np.arange(lo, hi))
                if self.writer.error is not None:
                    raise ReplayError(self.writer.error)
            if progress is not None:
                progress(self.reader.position, total)
        if pending is not None:
            self.chunk(pending, last=True)
            if self.writer.error is not None:
                raise ReplayError(self.writer.error)
        for reason, count in self.assembler.counters.items():
            if reason not in NOTED:
                self.report.dropped[reason] += count
        self.report.seconds = time.perf_counter() - t0
        return self.report


def _finite_rows(out: StreamOutput) -> NDArray[np.bool_]:
    """The node's check (dynamics_node._solve): the outputs' sum per row, and the secondary's outputs."""
    ok = np.isfinite(out.fx_n + out.fy_n + out.x_m + out.y_m + out.vx_m_per_s + out.vy_m_per_s)
    for k in OUTPUT_NAMES:
        if k in out.extra:
            ok &= np.isfinite(out.extra[k])
    return np.asarray(ok)


def _finite(out: StreamOutput) -> bool:
    return bool(_finite_rows(out).all())


def _output(outs: dict[str, NDArray[np.float64]], mask: NDArray[np.bool_]) -> StreamOutput:
    cols = {k: v[mask] for k, v in outs.items() if k in _OUT_FIELDS}
    extra = {k: v[mask] for k, v in outs.items() if k not in _OUT_FIELDS}
    return StreamOutput(t_s=np.zeros(int(mask.sum())), **cols, extra=extra)


def _profiles(text: str) -> list[dict] | None:
    try:
        return parse_profiles(text) or None
    except (ValueError, TypeError, AttributeError):
        return None


def _input_records(table: MessageTable, in_map: NDArray[np.uint16]) -> tuple[NDArray[np.uint8], NDArray[np.int64]]:
    """The table's records back to back, channel ids rewritten for the output: (bytes, offsets)."""
    sizes = table.record_size
    n = sizes.size
    starts = np.concatenate(([0], np.cumsum(sizes)[:-1])).astype(np.int64)
    first, last_end = int(table.record_offset[0]), int(table.record_offset[-1] + sizes[-1])
    if np.array_equal(table.record_offset - first, starts):  # contiguous in the chunk: one copy
        data = table.buf[first:last_end].copy()
    elif np.all(sizes == sizes[0]):
        data = gather_rows(table.buf, table.record_offset, int(sizes[0])).reshape(-1)
    else:
        seg = np.repeat(np.arange(n), sizes)
        within = np.arange(int(sizes.sum()), dtype=np.int64) - starts[seg]
        data = table.buf[table.record_offset[seg] + within]
    cid = in_map[table.channel_id].astype("<u2").view(np.uint8).reshape(n, 2)
    data[starts + 9] = cid[:, 0]
    data[starts + 10] = cid[:, 1]
    return data, starts


def replay_file(
    in_path: str | os.PathLike[str],
    out_path: str | os.PathLike[str],
    params: PistonParams,
    model: str = "seed",
    *,
    namespace: str | None = None,
    joint_name: str | None = None,
    frame_id: str = topics.DEFAULT_FRAME_ID,
    max_gap_s: float = 0.5,
    pairing: PairingSettings = DEFAULT_PAIRING,
    compression: str = "none",
    recover: bool = False,
    progress: Callable[[int, int], None] | None = None,
    cycles: CycleSettings | None = None,
    markers: MarkerSettings | None = None,
) -> ReplayReport:
    """Replay `in_path` into `out_path` (complete, or not there at all: raises on any failure).

    `joint_name`: the JointState joint (default topics.DEFAULT_JOINT_NAME); naming one for a
    file without JointState inputs is an error, and so is a run in which no sample was solved.
    `pairing`: the node's pressure pairing (its `pressure_*` settings, settings.py).
    """
    in_path, out_path = Path(in_path), Path(out_path)
    joint_name_given = joint_name is not None
    joint_name = topics.DEFAULT_JOINT_NAME if joint_name is None else joint_name
    pipeline = DynamicsPipeline(params, model, max_gap_s)
    with BagReader(in_path, recover=recover) as reader:
        inputs = find_inputs(reader, namespace)
        writer: BulkWriter | None = None
        try:
            writer = BulkWriter(out_path, compression=compression)
            if writer.error is not None:
                raise ReplayError(writer.error)
            if joint_name_given and KIND_JOINT_STATE not in inputs.kinds.values():
                raise ReplayError(
                    f"--joint-name applies to {topics.JOINT_STATE_TOPIC} inputs, and this file has none", exit_code=2
                )
            writer.add_metadata(PARAMS_METADATA, params_metadata(params, pipeline.model, "piston-vib replay"))
            engine = ReplayEngine(
                reader,
                writer,
                pipeline,
                inputs,
                joint_name,
                frame_id,
                cycles,
                markers,
                pairing,
            )
            report = engine.run(progress)
            if report.accepted == 0:
                reasons = ", ".join(f"{k} {v}" for k, v in sorted(report.dropped.items())) or "no samples"
                hint = (
                    f" (joint {joint_name!r} missing: see --joint-name)" if report.dropped.get("joint_missing") else ""
                )
                raise ReplayError(f"no sample solved of {report.samples} ({reasons}){hint}: nothing written")
            if not writer.close():
                raise ReplayError(writer.error or "cannot finish the output")
        except BaseException:  # any failure, Ctrl-C, SIGTERM (cli.Terminated): no output left behind
            if writer is not None:
                writer.abort()
            else:  # stopped inside the writer's constructor, perhaps after it created the file
                part_path(out_path).unlink(missing_ok=True)
            raise
    return report
