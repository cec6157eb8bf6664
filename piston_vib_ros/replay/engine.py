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

import dataclasses
import functools
import itertools
import os
import re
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
from piston_vib_ros.markers.output import MarkerSettings
from piston_vib_ros.replay.bulk_inputs import (
    KIND_BATCH,
    KIND_JOINT_STATE,
    KIND_OF_SUFFIX,
    KIND_TORQUE,
    BulkAssembler,
    SampleBlock,
)
from piston_vib_ros.replay.cycles import CycleSettings
from piston_vib_ros.replay.cylinder_records import OUT_FIELDS, CylinderRecords, RecordCounts, RecordParts, output_of
from piston_vib_ros.replay.inputs import NOTED
from piston_vib_ros.replay.pipeline import DynamicsPipeline, PipelineResult
from piston_vib_ros.replay.pressure_pairing import DEFAULT_PAIRING, PairingSettings
from piston_vib_ros.replay.secondary_outputs import OUTPUT_NAMES


class ReplayError(PistonVibError):
    """The input cannot be replayed (one line for the user; exit code 1, or 2 for a usage error)."""

    def __init__(self, message: str, exit_code: int = 1):
        super().__init__(message)
        self.exit_code = exit_code


@dataclass
class ReplayReport(RecordCounts):
    """What a replay read, solved, dropped and wrote (its output counts: RecordCounts's fields)."""

    input_messages: int = 0
    samples: int = 0
    accepted: int = 0
    dropped: Counter[str] = field(default_factory=Counter)
    events: list[str] = field(default_factory=list)
    namespace: str = ""
    input_topics: list[str] = field(default_factory=list)
    seconds: float = 0.0

    def add_counts(self, counts: RecordCounts) -> None:
        """What the output records counted (cylinder_records.py)."""
        for f in dataclasses.fields(RecordCounts):
            setattr(self, f.name, getattr(self, f.name) + getattr(counts, f.name))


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
        self.counts = RecordCounts()
        self._in_map, self._kind = input_channels(reader, writer, inputs, self.report)
        self.out = CylinderRecords(
            writer,
            pipeline,
            inputs.namespace,
            recorded_profiles(reader),
            frame_id,
            KIND_BATCH in inputs.kinds.values(),
            CycleSettings() if cycles is None else cycles,
            MarkerSettings() if markers is None else markers,
            self.counts,
        )
        self._fields = self.out.fields
        engine_topics = sorted(
            info.topic
            for info in reader.channels.values()
            if info.message_count and re.fullmatch(re.escape(inputs.namespace) + r"/cylinder_\d+/pressure", info.topic)
        )
        if engine_topics:  # an engine's recording replayed as one cylinder: say what is not read
            self.report.events.append(
                f"{', '.join(engine_topics)} not read: one cylinder reads {topics.PRESSURE_TOPIC}; to replay an "
                "engine, give its parameters (docs/engine.md)"
            )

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
            solve = functools.partial(self._process, block)
            for a, res in solve_as_the_node(block.message, lo, hi, solve, self.pipeline, self.report):
                accepted[a + res.index] = True
                self._collect(res.output, outs)
        return accepted, {k: np.concatenate(v) if v else np.empty(0) for k, v in outs.items()}

    def _collect(self, output: StreamOutput, outs: dict[str, list[NDArray[np.float64]]]) -> None:
        collect(output, self._fields, outs)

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
        out = output_of(outs, acc_single)
        log = table.log_time
        acc_log = log[block.message[acc_idx]]
        cycles = self.out.cycle_records(block.stamp_ns[acc_idx], block.theta_rad[acc_idx], outs, acc_log)
        n_in = len(table)
        sizes = table.record_size
        if (
            s_msg.size == n_in
            and self.out.secondary_out is None
            and np.all(kinds == KIND_JOINT_STATE)
            and np.all(sizes == sizes[0])
            and np.array_equal(s_msg, np.arange(n_in))
        ):
            self._interleaved(table, stamps, out, int(sizes[0]))
        else:  # general case: the chunk's input records, then their outputs
            parts = RecordParts()
            parts.add(*input_records(table, self._in_map), self._in_map[table.channel_id], log)
            self.out.singles(parts, stamps, log[s_msg], out)
            b_msg = block.message[acc_idx[~acc_single]]
            for m in np.unique(b_msg).tolist():
                sel = ~acc_single & (block.message[acc_idx] == m)
                self.out.batch(parts, block.t_column_s[acc_idx[sel]], output_of(outs, sel), int(log[m]))
            self.counts.output_messages += parts.count - n_in
            parts.write(self.writer)
        self.out.write_cycles(cycles)
        self.out.write_markers(block.stamp_ns[acc_idx], block.theta_rad[acc_idx], outs, acc_log)
        self.out.write_summaries(block.stamp_ns[acc_idx], acc_log, int(log[-1]))
        self.writer.flush()

    def _interleaved(self, table: MessageTable, stamps: NDArray[np.int64], out: StreamOutput, size_in: int) -> None:
        n = len(table)
        g = self.out.samples_out.group_size
        row = size_in + g
        buf = np.empty((n, row), np.uint8)
        buf[:, :size_in] = gather_rows(table.buf, table.record_offset, size_in)
        buf[:, 9:11] = np.frombuffer(np.uint16(self._in_map[int(table.channel_id[0])]).tobytes(), np.uint8)
        buf[:, size_in:] = self.out.samples_out.template
        self.out.samples_out.fill(buf, stamps, table.log_time, out, shift=size_in)
        rec = np.concatenate(([0], size_in + np.asarray(self.out.samples_out.record_offsets, np.int64)))
        offsets = (np.arange(n, dtype=np.int64)[:, None] * row + rec).reshape(-1)
        chans = np.tile(np.concatenate(([self._in_map[int(table.channel_id[0])]], self.out.samples_out.channel_ids)), n)
        times = np.repeat(table.log_time, rec.size)
        self.counts.output_messages += n * (rec.size - 1)
        self.writer.write_records(buf.reshape(-1), offsets, chans.astype(np.uint16), times)
        self.writer.flush()

    def output_bytes_per_sample(self) -> int:
        """What a single sample's outputs take in the output (sizes the output chunks)."""
        return self.out.samples_out.group_size

    def counters(self) -> dict[str, int]:
        """The inputs' drops (not the counts of how a solved sample was taken)."""
        return {reason: n for reason, n in self.assembler.counters.items() if reason not in NOTED}

    def run(self, progress: Callable[[int, int], None] | None = None) -> ReplayReport:
        t0 = time.perf_counter()
        total = max(self.reader.size, 1)
        budget = int(self.writer.chunk_size * 0.9)
        pending: MessageTable | None = None
        for table in self.reader.tables(self.inputs.kinds):
            # slices whose inputs and outputs fill about one output chunk: chunks stay disjoint in time
            est = table.record_size + np.where(self._kind[table.channel_id] == KIND_BATCH, table.record_size, 0)
            singles = np.isin(self._kind[table.channel_id], (KIND_JOINT_STATE, KIND_TORQUE))
            est += singles * self.output_bytes_per_sample()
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
        for reason, count in self.counters().items():
            self.report.dropped[reason] += count
        self.report.add_counts(self.counts)
        self.report.seconds = time.perf_counter() - t0
        return self.report


def input_channels(
    reader: BagReader, writer: BulkWriter, inputs: InputChannels, report: ReplayReport
) -> tuple[NDArray[np.uint16], NDArray[np.int8]]:
    """The output channel of each input channel (inputs are copied as recorded) and each one's KIND_*
    (-1: not an input), both indexed by the input channel id; the input topics go into `report`."""
    in_map = np.zeros(65536, np.uint16)
    kind = np.full(65536, -1, np.int8)
    for cid, k in sorted(inputs.kinds.items()):
        info = reader.channels[cid]
        qos = _profiles(info.metadata.get("offered_qos_profiles", ""))
        in_map[cid] = writer.add_channel(info.topic, info.type_name, qos)
        kind[cid] = k
        report.input_topics.append(info.topic)
    return in_map, kind


def recorded_profiles(reader: BagReader) -> dict[str, list[dict] | None]:
    """topic -> the QoS profiles the input file recorded for it (a live run's outputs keep theirs)."""
    return {c.topic: _profiles(c.metadata.get("offered_qos_profiles", "")) for c in reader.channels.values()}


def collect(output: StreamOutput, fields: tuple[str, ...], outs: dict[str, list[NDArray[np.float64]]]) -> None:
    """Append a call's outputs to the chunk's columns (the common ones, then the model's extra)."""
    for k in OUT_FIELDS:
        outs[k].append(getattr(output, k))
    for k in fields[len(OUT_FIELDS) :]:
        outs[k].append(output.extra[k])


def finite_rows(out: StreamOutput) -> NDArray[np.bool_]:
    """The node's check (dynamics_node._solve): the outputs' sum per row, and the secondary's outputs."""
    ok = np.isfinite(out.fx_n + out.fy_n + out.x_m + out.y_m + out.vx_m_per_s + out.vy_m_per_s)
    for k in OUTPUT_NAMES:
        if k in out.extra:
            ok &= np.isfinite(out.extra[k])
    return np.asarray(ok)


def solve_as_the_node(
    message: NDArray[np.int64],
    lo: int,
    hi: int,
    solve: Callable[[slice], PipelineResult],
    pipeline: DynamicsPipeline,
    report: ReplayReport,
    reason: str = "output_non_finite",
) -> list[tuple[int, PipelineResult]]:
    """Samples [lo, hi) solved as the node solves them: `solve(slice(lo, hi))`, all in one call; if its outputs are
    not finite, the pipeline and `report` (its `dropped` counter and `events` list) go back to their state
    before, and each input message's samples (`message`: the message of each sample) are solved on their
    own: a message whose outputs are not finite is dropped, counted in report.dropped[reason], and the
    pipeline reset, as the node drops a call's outputs. Returns (first sample, result) of each solved part."""
    snapshot = pipeline.snapshot()
    before = (Counter(report.dropped), len(report.events))
    res = solve(slice(lo, hi))
    if finite_rows(res.output).all():
        return [(lo, res)]
    pipeline.restore(snapshot)
    report.dropped = before[0]
    del report.events[before[1] :]
    msg = message[lo:hi]
    starts = np.flatnonzero(np.concatenate(([True], msg[1:] != msg[:-1]))) + lo
    parts = []
    for a, b in itertools.pairwise([*starts.tolist(), hi]):
        res = solve(slice(a, b))
        if not len(res):
            continue
        bad = ~finite_rows(res.output)
        if bad.any():
            report.dropped[reason] += int(bad.sum())
            pipeline.reset()
            continue
        parts.append((a, res))
    return parts


def _profiles(text: str) -> list[dict] | None:
    try:
        return parse_profiles(text) or None
    except (ValueError, TypeError, AttributeError):
        return None


def input_records(table: MessageTable, in_map: NDArray[np.uint16]) -> tuple[NDArray[np.uint8], NDArray[np.int64]]:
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
            replay: ReplayEngine
            if params.cylinders > 1:  # every cylinder of the engine (engine_replay.py)
                from piston_vib_ros.replay.engine_replay import EngineReplay

                replay = EngineReplay(
                    reader,
                    writer,
                    params,
                    model,
                    inputs,
                    joint_name,
                    frame_id,
                    max_gap_s,
                    CycleSettings() if cycles is None else cycles,
                    MarkerSettings() if markers is None else markers,
                    pairing,
                )
            else:
                pipeline = DynamicsPipeline(params, model, max_gap_s)
                replay = ReplayEngine(reader, writer, pipeline, inputs, joint_name, frame_id, cycles, markers, pairing)
            writer.add_metadata(PARAMS_METADATA, params_metadata(params, replay.pipeline.model, "piston-vib replay"))
            report = replay.run(progress)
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
