"""Offline replay of an engine (`cylinders` > 1): a recording's crank inputs through every cylinder.

What an engine node does live (nodes/dynamics.py, docs/engine.md), in bulk per chunk of the input file:

- the crank messages become samples by the single-cylinder rules (`BulkAssembler`);
- each cylinder's measured pressure, `cylinder_K/pressure` where the recording has it, is joined to
  them by the node's own chain of pairings (`EnginePressures`), message by message in file order; a
  cylinder without one runs on its modelled pressure, phased by the firing order;
- the crank angle is unwrapped over the 720 deg cycle (`EngineAngle`, `--cycle-offset-deg` says where
  cylinder 1 fires), and each cylinder gets its own cycle angle, pressure and crank torque
  (`EngineCylinders`) through its own `DynamicsPipeline`;
- the outputs are the node's: cylinder K's topics under `cylinder_K/` (cylinder_records.py) and the
  block's loads on `engine/forces` (one message per single sample, one per batch), for the samples
  every cylinder solved.

Refused as the node refuses them, each counted: a sample without the crank speed
(`engine_speed_missing`), a batch message with a pressure column (`engine_pressure_column`, whose
would it be?). A `cylinder/pressure` in the file is not read (an engine node does not subscribe to
it): said once in the report's events. A cylinder's own drops are counted under `cylinder_K/`.
The chunk's inputs come first in the output, then their outputs (replay/engine.py's general order).
"""

from __future__ import annotations

import contextlib
import dataclasses
from typing import Any

import numpy as np
from numpy.typing import NDArray

from piston_vib_core.engine.engine_stream import EngineCylinders
from piston_vib_core.engine.shaking import OUTPUT_COLUMNS
from piston_vib_core.params import PistonParams
from piston_vib_ros import topics
from piston_vib_ros.bag import BagReader, BulkWriter
from piston_vib_ros.bag.cdr import Layout, encode_records
from piston_vib_ros.bag.records import MessageTable
from piston_vib_ros.markers.output import MarkerSettings
from piston_vib_ros.markers.scene import CylinderPlace
from piston_vib_ros.nodes.engine_angle import EngineAngle
from piston_vib_ros.replay.bulk_inputs import (
    KIND_BATCH,
    KIND_JOINT_STATE,
    KIND_PRESSURE,
    BulkAssembler,
    SampleBlock,
    concat_blocks,
)
from piston_vib_ros.replay.bulk_outputs import engine_forces_layout
from piston_vib_ros.replay.cycles import CycleSettings
from piston_vib_ros.replay.cylinder_records import (
    OUTPUT_QOS,
    CylinderRecords,
    RecordCounts,
    RecordParts,
    output_of,
)
from piston_vib_ros.replay.engine import (
    InputChannels,
    ReplayEngine,
    ReplayReport,
    collect,
    input_channels,
    input_records,
    recorded_profiles,
    solve_as_the_node,
)
from piston_vib_ros.replay.engine_pressures import EnginePressures
from piston_vib_ros.replay.inputs import NOTED, Rejected, Sample
from piston_vib_ros.replay.pipeline import DynamicsPipeline
from piston_vib_ros.replay.pressure_pairing import PairingSettings

KIND_CYLINDER_PRESSURE = 16  # beyond bulk_inputs' KIND_*: a cylinder_K/pressure message
F64 = NDArray[np.float64]


def cylinder_pressure_channels(reader: BagReader, namespace: str, cylinders: int) -> dict[int, int]:
    """Input channel id -> cylinder k of the `namespace`'s cylinder_K/pressure topics that have messages
    (FluidPressure, as the engine node records them)."""
    found = {}
    for cid, info in reader.channels.items():
        for k in range(1, cylinders + 1):
            topic = f"{namespace}/{topics.cylinder_pressure_topic(k)}"
            if info.topic == topic and info.type_name == topics.TYPE_FLUID_PRESSURE and info.message_count:
                found[cid] = k
    return found


class EngineReplay(ReplayEngine):
    """An engine recording's inputs, solved by every cylinder, written with their outputs (module docstring).

    Parameters
    ----------
    params : PistonParams
        The engine (`cylinders` > 1, its layout, firing order and per-cylinder overrides).
    cycles : CycleSettings
        piston/cycle of each cylinder; its `offset_deg` is where cylinder 1 fires on the recorded angle.
    """

    def __init__(
        self,
        reader: BagReader,
        writer: BulkWriter,
        params: PistonParams,
        model: str,
        inputs: InputChannels,
        joint_name: str,
        frame_id: str,
        max_gap_s: float,
        cycles: CycleSettings,
        markers: MarkerSettings,
        pairing: PairingSettings,
    ):
        self.reader, self.writer = reader, writer
        self.report = ReplayReport(namespace=inputs.namespace)
        self.counts = RecordCounts()
        ns = inputs.namespace
        crank_kinds = {cid: kind for cid, kind in inputs.kinds.items() if kind != KIND_PRESSURE}
        if len(crank_kinds) < len(inputs.kinds):
            self.report.events.append(
                f"{ns}/{topics.PRESSURE_TOPIC} not read: an engine reads each cylinder's cylinder_K/pressure"
            )
        self.cylinders = EngineCylinders(params, model)
        pressure_cids = cylinder_pressure_channels(reader, ns, self.cylinders.count)
        self.inputs = InputChannels(ns, crank_kinds | dict.fromkeys(pressure_cids, KIND_CYLINDER_PRESSURE))
        self._in_map, self._kind = input_channels(reader, writer, self.inputs, self.report)
        self._cylinder_of = np.zeros(65536, np.int8)
        for cid, k in pressure_cids.items():
            self._cylinder_of[cid] = k
        self.assembler = BulkAssembler(joint_name, max_gap_s, pairing)
        self.pressures = EnginePressures(self.cylinders.count, pairing, max_gap_s) if pressure_cids else None
        self._carried: list[tuple[Sample, SampleBlock]] = []  # samples waiting in the chain, with their row
        self.angle = EngineAngle(cycles.offset_deg, max_gap_s)
        self.pipelines = [DynamicsPipeline(p, model, max_gap_s) for p in self.cylinders.params]
        self.pipeline = self.pipelines[0]
        recorded = recorded_profiles(reader)
        own_cycles = CycleSettings(cycles.cycle_deg, cycles.resolution_deg, 0.0)  # cycle angles: offset in them
        layout = self.cylinders.layout
        self.outs = [
            CylinderRecords(
                writer,
                pipeline,
                f"{ns}/{topics.cylinder_prefix(k).rstrip('/')}",
                recorded,
                frame_id,
                KIND_BATCH in crank_kinds.values(),
                own_cycles,
                markers,
                self.counts,
                CylinderPlace(k, layout.x_m[k - 1], layout.bank_deg[k - 1]),
            )
            for k, pipeline in enumerate(self.pipelines, start=1)
        ]
        self.out = self.outs[0]
        topic = f"{ns}/{topics.ENGINE_FORCES_TOPIC}"
        self._engine_cid = writer.add_channel(topic, topics.TYPE_FLOAT64_MULTI_ARRAY, recorded.get(topic) or OUTPUT_QOS)
        self._engine_layouts: dict[int, Layout] = {}

    def output_bytes_per_sample(self) -> int:
        return self.out.samples_out.group_size * len(self.outs)

    def counters(self) -> dict[str, int]:
        out = dict(self.assembler.counters)
        if self.pressures is not None:
            for key, n in self.pressures.counters.items():
                if key.split("/", 1)[1] not in NOTED:
                    out[key] = out.get(key, 0) + n
        return out

    # -- samples and their cylinders' pressures -------------------------------------------------------
    def _samples(self, table: MessageTable, last: bool) -> tuple[SampleBlock, F64]:
        """(the chunk's crank samples in the order they are solved, with `message` the row whose arrival let
        each go; each cylinder's measured pressure per sample, NaN where it runs on its model: (cylinders,
        samples))."""
        kinds = self._kind[table.channel_id]
        crank_rows = np.flatnonzero(kinds != KIND_CYLINDER_PRESSURE)
        block = self.assembler.assemble(table.take(crank_rows), kinds[crank_rows], last)
        block = dataclasses.replace(block, message=crank_rows[block.message])
        n = len(block)
        self.report.samples += n  # assembled (an unpaired sample is dropped in the chain)
        if self.pressures is None:
            return block, np.full((self.cylinders.count, n), np.nan)
        return self._paired(block, table, kinds, last)

    def _paired(
        self, block: SampleBlock, table: MessageTable, kinds: NDArray[np.int8], last: bool
    ) -> tuple[SampleBlock, F64]:
        """The samples through the node's chain of per-cylinder pairings, message by message in file order."""
        joined = self.pressures
        assert joined is not None
        p_rows = np.flatnonzero(kinds == KIND_CYLINDER_PRESSURE)
        p_val, p_ok, p_stamp = self.assembler.decode_scalars(
            topics.TYPE_FLUID_PRESSURE, "fluid_pressure", table, p_rows
        )
        arrival = table.log_time
        # the samples still waiting in the chain from earlier chunks come first, then this chunk's
        carried, self._carried = self._carried, []
        combined = concat_blocks([row for _, row in carried] + [block])
        m = len(carried)
        index_of: dict[int, tuple[int, Sample]] = {id(s): (i, s) for i, (s, _) in enumerate(carried)}
        order, rows, pressures = [], [], []

        def leave(samples: list[Sample], row: int) -> None:
            for s in samples:
                order.append(index_of.pop(id(s))[0])
                rows.append(row)
                pressures.append(s.cylinder_pressures_pa)

        events = sorted(
            [(int(r), 0, j) for j, r in enumerate(p_rows.tolist())]
            + [(int(r), 1, j) for j, r in enumerate(block.message.tolist())]
        )
        for row, what, j in events:
            t = int(arrival[row])
            leave(joined.expire(t), row)  # the node's timer: waits over by now
            if what == 0:
                if p_ok[j]:
                    k = int(self._cylinder_of[table.channel_id[row]])
                    with contextlib.suppress(Rejected):  # counted by the pairing under its cylinder
                        leave(joined.add_pressure(k, float(p_val[j]), int(p_stamp[j]), t), row)
                continue
            omega = float(block.omega_rad_s[j]) if block.has_omega[j] else None
            sample = Sample("joint_state", int(block.stamp_ns[j]), float(block.theta_rad[j]), 0.0, omega)
            index_of[id(sample)] = (m + j, sample)
            if kinds[row] == KIND_JOINT_STATE:
                leave(joined.add([sample], t), row)
            else:  # the angle/torque pair and a batch's rows: each cylinder's latest fresh pressure
                leave([joined.latest(sample, t)], row)
        if last and len(table):
            leave(joined.finish(int(arrival[-1])), len(table) - 1)
        # what still waits for a pressure goes on with the next chunk
        self._carried = [(s, _take(combined, np.array([i]))) for i, s in sorted(index_of.values(), key=lambda v: v[0])]
        idx = np.asarray(order, np.intp)
        held = np.array(
            [[np.nan if v is None else v for v in (p or [None] * self.cylinders.count)] for p in pressures], float
        ).reshape(idx.size, self.cylinders.count)
        moved = _take(combined, idx)
        return dataclasses.replace(moved, message=np.asarray(rows, np.intp)), held.T

    # -- solving ----------------------------------------------------------------------------------------
    def _refuse(self, block: SampleBlock) -> NDArray[np.bool_]:
        """Samples the engine can solve; the others counted (module docstring)."""
        column = block.batch & block.has_pressure
        if column.any():
            self.report.dropped["engine_pressure_column"] += int(np.unique(block.message[column]).size)
        no_speed = ~block.has_omega & ~column
        if no_speed.any():
            self.report.dropped["engine_speed_missing"] += int(no_speed.sum())
        return ~column & ~no_speed

    def _solve_cylinder(
        self, c: int, block: SampleBlock, theta: F64, torque: F64, pressure: F64
    ) -> tuple[NDArray[np.bool_], dict[str, F64]]:
        """Cylinder c (0-based) over the samples: (accepted mask, outputs of the accepted ones)."""
        pipeline, fields = self.pipelines[c], self.outs[c].fields
        n = len(block)
        accepted = np.zeros(n, bool)
        outs: dict[str, list[F64]] = {k: [] for k in fields}
        label = topics.cylinder_prefix(c + 1)

        def run(seg: slice) -> Any:
            res = pipeline.process(block.stamp_ns[seg], theta[seg], torque[seg], block.omega_rad_s[seg], pressure[seg])
            for reason, count in res.dropped.items():
                self.report.dropped[label + reason] += count
            self.report.events.extend(label + e for e in res.events)
            return res

        if n:
            for a, res in solve_as_the_node(
                block.message, 0, n, run, pipeline, self.report, label + "output_non_finite"
            ):
                accepted[a + res.index] = True
                collect(res.output, fields, outs)
        return accepted, {k: np.concatenate(v) if v else np.empty(0) for k, v in outs.items()}

    # -- one chunk ----------------------------------------------------------------------------------------
    def chunk(self, table: MessageTable, last: bool = False) -> None:
        block, measured = self._samples(table, last)
        rep = self.report
        rep.input_messages += len(table)
        ok = self._refuse(block)
        block, measured = _take(block, np.flatnonzero(ok)), measured[:, ok]
        engine = self.cylinders
        theta = self.angle.many(block.stamp_ns, block.theta_rad)  # over the 720 deg cycle
        omega = block.omega_rad_s
        modelled = engine.model_pressures_pa(theta) if np.isnan(measured).any() else []
        pressures = [np.where(np.isnan(m), modelled[c] if modelled else m, m) for c, m in enumerate(measured)]
        torques = engine.torques_n_m(theta, omega, pressures)
        thetas = [engine.cycle_angle_rad(c, theta) for c in range(1, engine.count + 1)]
        solved = [self._solve_cylinder(c, block, thetas[c], torques[c], pressures[c]) for c in range(engine.count)]
        log = table.log_time
        parts = RecordParts()
        parts.add(*input_records(table, self._in_map), self._in_map[table.channel_id], log)
        for out, (accepted, outs) in zip(self.outs, solved, strict=True):
            self._cylinder_records(parts, out, block, accepted, outs, log)
        every = np.logical_and.reduce([accepted for accepted, _ in solved])
        rep.accepted += self._engine_records(parts, block, every, theta, torques, solved, log)
        self.counts.output_messages += parts.count - len(table)
        parts.write(self.writer)
        for out, theta_c, (accepted, outs) in zip(self.outs, thetas, solved, strict=True):
            acc = np.flatnonzero(accepted)
            acc_log = log[block.message[acc]]
            out.write_cycles(out.cycle_records(block.stamp_ns[acc], theta_c[acc], outs, acc_log))
            out.write_markers(block.stamp_ns[acc], theta_c[acc], outs, acc_log)
            out.write_summaries(block.stamp_ns[acc], acc_log, int(log[-1]))
        self.writer.flush()

    @staticmethod
    def _cylinder_records(
        parts: RecordParts,
        out: CylinderRecords,
        block: SampleBlock,
        accepted: NDArray[np.bool_],
        outs: dict[str, F64],
        log: NDArray[np.int64],
    ) -> None:
        acc = np.flatnonzero(accepted)
        single = ~block.batch[acc]
        out.singles(parts, block.stamp_ns[acc[single]], log[block.message[acc[single]]], output_of(outs, single))
        for m in np.unique(block.message[acc[~single]]).tolist():
            sel = ~single & (block.message[acc] == m)
            out.batch(parts, block.t_column_s[acc[sel]], output_of(outs, sel), int(log[m]))

    def _engine_records(
        self,
        parts: RecordParts,
        block: SampleBlock,
        every: NDArray[np.bool_],
        theta: F64,
        torques: list[F64],
        solved: list[tuple[NDArray[np.bool_], dict[str, F64]]],
        log: NDArray[np.int64],
    ) -> int:
        """engine/forces of the samples every cylinder solved (as the node: t_s the stamp of a single sample,
        the t column of a batch's; one message per single sample, one per batch message); returns how many."""
        rows = np.flatnonzero(every)
        if not rows.size:
            return 0
        sides = [outs["fx_n"][np.flatnonzero(every[accepted])] for accepted, outs in solved]
        loads = self.cylinders.outputs(theta[rows], block.omega_rad_s[rows], [t[rows] for t in torques], sides)
        t_s = np.where(block.batch[rows], block.t_column_s[rows], block.stamp_ns[rows] * 1e-9)
        table = np.column_stack([t_s, np.mod(theta[rows], 4.0 * np.pi), *(loads[name] for name in OUTPUT_COLUMNS)])
        good = np.isfinite(table).all(axis=1)
        if not good.all():
            self.report.dropped["output_non_finite"] += int((~good).sum())
        msg = block.message[rows]
        width = table.shape[1]
        single = ~block.batch[rows] & good
        if single.any():
            parts_rows = encode_records(
                self._engine_layout(1), self._engine_cid, log[msg[single]], {"data": table[single]}
            )
            size = parts_rows.shape[1]
            parts.add(parts_rows, np.arange(int(single.sum()), dtype=np.int64) * size,
                      np.full(int(single.sum()), self._engine_cid, np.uint16), log[msg[single]])  # fmt: skip
        batch = block.batch[rows] & good
        for m in np.unique(msg[batch]).tolist():
            sel = batch & (msg == m)
            n = int(sel.sum())
            data = table[sel].reshape(1, n * width)
            rec = encode_records(self._engine_layout(n), self._engine_cid, np.array([log[m]], np.int64), {"data": data})
            parts.add_blob(rec.tobytes(), self._engine_cid, int(log[m]))
        return int(good.sum())

    def _engine_layout(self, n: int) -> Layout:
        if n not in self._engine_layouts:  # building one costs ~0.3 ms
            self._engine_layouts[n] = engine_forces_layout(n)
        return self._engine_layouts[n]


def _take(block: SampleBlock, idx: NDArray[np.intp]) -> SampleBlock:
    return SampleBlock(**{f.name: getattr(block, f.name)[idx] for f in dataclasses.fields(SampleBlock)})


__all__ = ["EngineReplay", "cylinder_pressure_channels"]
