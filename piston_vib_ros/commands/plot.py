"""Plot a recorded or replayed run: forces and displacements against time and crank angle.

Writes DIR/<name>_time.png (Fx, Fy and x, y against the time from the start of the run) and,
when the file also holds the crank inputs, DIR/<name>_crank_angle.png (the same four through
every sample over the engine cycle: 720 deg about the firing TDC when the file has cylinder
pressure, else 360 deg, or --cycle-deg; one line per cycle coloured by cycle number, and the
mean cycle) and DIR/<name>_cycles.png (the view of combustion analysis: the cycles binned over
crank angle, 0..cycle, overlaid, and the mean cycle), from piston/cycle when the file has it,
else binned here the same way (plots/matching.py; --cycle-deg, --cycle-offset-deg,
--cycle-resolution-deg). Outputs are read from piston/wrench and piston/displacement (stamped;
matched to the inputs by stamp) or from piston/batch. `--preset/--params` name the engine of
the run: its clearance is drawn on x. The drawing is piston_vib_ros.plots' (recording.py,
cycles.py). DIR (default: the file's folder) is created if missing; a folder that cannot be
written is one line of error (exit 1); the PNGs appear together, each under its name only once
complete (commands/outputs.py). With the secondary model's topics it also
writes DIR/<name>_secondary.png (its last complete cycle: skirt ends, tilt, side force,
friction, slaps; plots/secondary.py). An engine's recording (cylinder_K/ namespaces, the parameters
the node recorded): each cylinder's figures as <name>_cylinder_K_*.png, over its own cycle (the
engine's crank inputs unwrapped as the node does, nodes/engine_angle.py, at the cylinder's cycle
angle, with its recorded cylinder_K/pressure where the file has it, else its modelled pressure), and
DIR/<name>_engine.png from engine/forces (plots/engine.py).
"""

from __future__ import annotations

import argparse
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from piston_vib_ros import topics
from piston_vib_ros.bag import BagError, BagReader, cdr, open_bag
from piston_vib_ros.bag.arrays import float64_arrays
from piston_vib_ros.commands import EXIT_FAILURE, CommandError
from piston_vib_ros.commands.outputs import OutputError, OutputSet
from piston_vib_ros.commands.replay_options import add_cycle_arguments
from piston_vib_ros.commands.solve import add_param_arguments
from piston_vib_ros.plots.cycles import plot_cycles_table
from piston_vib_ros.plots.matching import CYCLE_FIELDS, bin_cycles, match_inputs
from piston_vib_ros.plots.recording import RecordedRun, plot_cycles, plot_time
from piston_vib_ros.replay.cycles import CycleSettings

HELP = "PNG plots of forces and displacements against time and crank angle"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", type=Path, help="MCAP file with the dynamics node's outputs")
    parser.add_argument("-o", "--out", type=Path, default=None, help="output directory (default: the file's)")
    parser.add_argument("--namespace", default=None, help="namespace of the topics if the file has several")
    parser.add_argument("--recover", action="store_true", help="plot the complete chunks of a truncated file")
    # --cycle-deg defaults to 720 if the file has cylinder pressure, else 360 (the step's cycle)
    add_cycle_arguments(parser, cycle_default=None)
    add_param_arguments(parser)  # the engine of the run: its clearance is drawn


def _topic_ids(bag: BagReader, suffix: str, type_name: str, namespace: str | None) -> dict[int, str]:
    out = {}
    for cid, info in bag.channels.items():
        if info.type_name != type_name or not (info.topic == "/" + suffix or info.topic.endswith("/" + suffix)):
            continue
        ns = info.topic[: -len(suffix) - 1]
        if namespace is None or ns == namespace:
            out[cid] = ns
    return out


def _decode(bag: BagReader, ids: dict[int, str], type_name: str, fields: tuple[str, ...]) -> dict[str, NDArray]:
    cols: dict[str, list[NDArray]] = {f: [] for f in ("stamp_ns", *fields)}
    for table in bag.tables(ids):
        res = cdr.decode_many(type_name, table.buf, table.data_offset, table.data_size)
        for group in res.groups:
            order = np.argsort(group.index)
            cols["stamp_ns"].append(cdr.stamp_ns(group.values)[order])
            for f in fields:
                cols[f].append(np.asarray(group.values[f], float)[order])
    return {k: np.concatenate(v) if v else np.empty(0) for k, v in cols.items()}


def _batch(bag: BagReader, ids: dict[int, str]) -> dict[str, NDArray]:
    names = ("t_s", "fx", "fy", "x", "y")
    rows: list[NDArray] = []
    fields = len(topics.BATCH_OUT_FIELDS)
    for _, values in float64_arrays(bag, ids):
        if values.size and values.size % fields == 0:
            rows.append(values.reshape(-1, fields)[:, :5])
    table_all = np.concatenate(rows) if rows else np.empty((0, 5))
    out = {n: table_all[:, k].copy() for k, n in enumerate(names)}
    out["stamp_ns"] = np.rint(out["t_s"] * 1e9).astype(np.int64)
    return out


def _recorded_cycles(bag: BagReader, ids: dict[int, str]) -> tuple[tuple[str, ...], list[NDArray]]:
    """piston/cycle messages: (fields of the first, [bins x fields table per cycle of those fields])."""
    fields: tuple[str, ...] = ()
    tables: list[NDArray] = []
    for dims, values in float64_arrays(bag, ids):
        if len(dims) != 2 or not values.size:
            continue
        names = tuple(str(dims[1][0]).split(","))
        fields = fields or names
        if names != fields or values.size != dims[0][1] * len(names):
            continue
        tables.append(values.reshape(-1, len(names)))
    return fields, tables


def _crank_angles(bag: BagReader, namespace: str) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
    """(stamp, theta, pressure or NaN) of every input sample (the assembler's view of the inputs)."""
    from piston_vib_ros.replay.bulk_inputs import KIND_OF_SUFFIX, BulkAssembler

    kinds = np.full(65536, -1, np.int8)
    for suffix, kind in KIND_OF_SUFFIX.items():
        for cid in _topic_ids(bag, suffix, topics.INPUT_TOPICS[suffix], namespace):
            kinds[cid] = kind
    ids = np.flatnonzero(kinds >= 0)
    asm = BulkAssembler()
    stamps, thetas, pressures = [], [], []

    def add(table: Any, last: bool) -> None:
        block = asm.assemble(table, kinds[table.channel_id], last)
        stamps.append(block.stamp_ns)
        thetas.append(block.theta_rad)
        pressures.append(block.pressure_pa)

    pending = None  # one table behind: the last one lets go the samples still waiting for a pressure
    for table in bag.tables(ids.tolist()):
        if pending is not None:
            add(pending, False)
        pending = table
    if pending is not None:
        add(pending, True)
    if not stamps:
        return np.empty(0, np.int64), np.empty(0), np.empty(0)
    return np.concatenate(stamps), np.concatenate(thetas), np.concatenate(pressures)


def _secondary_cycle(bag: BagReader, namespace: str, name: str) -> Any:
    """The secondary model's figure data (plots/secondary.py) if the file has piston/secondary, else None."""
    import json

    from piston_vib_ros.bag.run_params import PARAMS_METADATA
    from piston_vib_ros.plots.secondary import read_secondary_topics, recording_cycle

    columns, summaries = read_secondary_topics(bag, namespace)
    if not columns:
        return None
    try:
        clearance = float(json.loads(bag.metadata.get(PARAMS_METADATA, {}).get("clearance_m", "null")))
    except (TypeError, ValueError):
        print(f"{topics.SECONDARY_TOPIC}: the file records no clearance_m ({PARAMS_METADATA}): no secondary figure")
        return None
    return recording_cycle(columns, summaries, clearance, name)


@dataclass
class _Space:
    """One namespace's outputs and what goes with them, read from the file."""

    space: str
    data: dict[str, NDArray]
    inputs: tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]
    cycle_fields: tuple[str, ...]
    cycles: list[NDArray]
    secondary: Any
    cylinder: int = 0  # an engine's cylinder (1-based), 0 for a single one
    slap_j: float | None = None  # its mean transverse kinetic energy per complete cycle (secondary)
    pressure_from: str = ""  # an engine's cylinder: what its crank-angle figure's pressure is


@dataclass
class _Engine:
    """An engine's recording: the cylinders' namespaces under `base`, and its parameters."""

    base: str
    cylinder_of: dict[str, int]
    cylinders: Any  # piston_vib_core.engine.engine_stream.EngineCylinders
    model: str


def run(args: argparse.Namespace) -> int:
    clearance = _clearance(args)  # a bad --preset/--params fails before the file is read
    ns = None if args.namespace is None else "/" + args.namespace.strip("/") if args.namespace.strip("/") else ""
    try:
        with open_bag(args.file, recover=args.recover) as bag:
            # a namespace has outputs with piston/wrench and piston/displacement both, or piston/batch
            wrench, disp, batch = (set(_topic_ids(bag, suffix, kind, ns).values()) for suffix, kind in _OUTPUTS)
            spaces = (wrench & disp) | batch
            engine = _engine_recording(bag, spaces, args.file)
            if len(spaces) > 1 and engine is None:
                raise CommandError(
                    f"outputs under several namespaces ({', '.join(sorted(s or '/' for s in spaces))}): "
                    "choose one with --namespace",
                    exit_code=1,
                )
            if not spaces:
                raise CommandError(
                    f"{args.file}: no dynamics outputs ({topics.WRENCH_TOPIC} + {topics.DISPLACEMENT_TOPIC} or "
                    f"{topics.BATCH_OUT_TOPIC}); replay the inputs first (piston-vib replay)",
                    exit_code=1,
                )
            read = [_read_space(bag, space, args, engine) for space in sorted(spaces, key=_cylinder_order(engine))]
            engine_rows = _engine_rows(bag, engine.base) if engine is not None else None
    except BagError as exc:
        raise CommandError(str(exc)) from None

    out_dir = args.out or args.file.parent
    stem = args.file.name.removesuffix(".part").removesuffix(".mcap")
    written: list[Path] = []
    notes: list[str] = []
    try:
        with OutputSet(out_dir) as outputs:
            for one in read:
                name = f"{stem}_cylinder_{one.cylinder}" if one.cylinder else stem
                _plot_space(one, name, args, clearance, outputs, out_dir, written, notes)
            if engine is not None:
                _plot_engine(engine, read, engine_rows, args.file.name, outputs, out_dir / f"{stem}_engine.png",
                             written, notes)  # fmt: skip
    except OutputError as exc:
        raise CommandError(str(exc), exit_code=EXIT_FAILURE) from None
    print("wrote " + ", ".join(str(p) for p in written))
    for note in notes:
        print(note)
    return 0


_OUTPUTS = (
    (topics.WRENCH_TOPIC, topics.TYPE_WRENCH_STAMPED),
    (topics.DISPLACEMENT_TOPIC, topics.TYPE_VECTOR3_STAMPED),
    (topics.BATCH_OUT_TOPIC, topics.TYPE_FLOAT64_MULTI_ARRAY),
)


def _cylinder_order(engine: _Engine | None) -> Any:
    return lambda space: engine.cylinder_of.get(space, 0) if engine is not None else 0


def _engine_recording(bag: BagReader, spaces: set[str], path: Path) -> _Engine | None:
    """The engine whose cylinders' namespaces (BASE/cylinder_K) these are, from the file's parameters; None
    unless every namespace is one cylinder of the one engine the file records."""
    found = [re.fullmatch(r"(.*)/cylinder_(\d+)", space) for space in spaces]
    if not spaces or not all(found) or len({m.group(1) for m in found if m}) != 1:
        return None
    from piston_vib_core.engine.engine_stream import EngineCylinders
    from piston_vib_core.params import ParameterError, from_mapping
    from piston_vib_ros.bag.run_params import PARAMS_METADATA, parse_params_metadata

    record = bag.metadata.get(PARAMS_METADATA)
    if record is None:
        raise CommandError(f"{path}: cylinder outputs but no {PARAMS_METADATA} record: the engine is unknown", 1)
    try:
        run_params = parse_params_metadata(record)
        params = from_mapping({k: v for k, v in run_params.values.items() if v is not None})
    except (ValueError, ParameterError) as exc:
        raise CommandError(f"{path}: {PARAMS_METADATA}: {exc}", exit_code=1) from None
    cylinder_of = {space: int(m.group(2)) for space, m in zip(spaces, found, strict=True) if m}
    if params.cylinders < max(cylinder_of.values()):
        return None
    return _Engine(found[0].group(1) if found[0] else "", cylinder_of, EngineCylinders(params, run_params.model),
                   run_params.model)  # fmt: skip


def _read_space(bag: BagReader, space: str, args: argparse.Namespace, engine: _Engine | None) -> _Space:
    wrench_ids = _topic_ids(bag, topics.WRENCH_TOPIC, topics.TYPE_WRENCH_STAMPED, space)
    disp_ids = _topic_ids(bag, topics.DISPLACEMENT_TOPIC, topics.TYPE_VECTOR3_STAMPED, space)
    batch_ids = _topic_ids(bag, topics.BATCH_OUT_TOPIC, topics.TYPE_FLOAT64_MULTI_ARRAY, space)
    data: dict[str, NDArray] = {"stamp_ns": np.empty(0, np.int64)}
    if wrench_ids and disp_ids:
        w = _decode(bag, wrench_ids, topics.TYPE_WRENCH_STAMPED, ("force_x", "force_y"))
        d = _decode(bag, disp_ids, topics.TYPE_VECTOR3_STAMPED, ("x", "y"))
        n = min(w["stamp_ns"].size, d["stamp_ns"].size)
        data = {"stamp_ns": w["stamp_ns"][:n], "fx": w["force_x"][:n], "fy": w["force_y"][:n],
                "x": d["x"][:n], "y": d["y"][:n]}  # fmt: skip
    if data["stamp_ns"].size == 0 and batch_ids:  # a node fed batches records empty per-sample channels
        data = _batch(bag, batch_ids)
    if data["stamp_ns"].size == 0:
        raise CommandError(f"{args.file}: the output topics hold no messages", exit_code=1)
    cylinder = engine.cylinder_of[space] if engine is not None else 0
    if engine is None:
        inputs = _crank_angles(bag, space)
    else:  # the engine's crank inputs, as the cylinder ran on them (nodes/engine_angle.py)
        from piston_vib_ros.nodes.engine_angle import EngineAngle
        from piston_vib_ros.settings import DYNAMICS

        stamp, theta, _ = _crank_angles(bag, engine.base)
        theta_e = EngineAngle(args.cycle_offset_deg, DYNAMICS["max_gap_s"].default).many(stamp, theta)
        pressure, pressure_from = _cylinder_pressure(bag, engine, cylinder, stamp, theta_e)
        inputs = (stamp, engine.cylinders.cycle_angle_rad(cylinder, theta_e), pressure)
    cycle_fields, cycles = _recorded_cycles(
        bag, _topic_ids(bag, topics.CYCLE_TOPIC, topics.TYPE_FLOAT64_MULTI_ARRAY, space)
    )
    secondary = _secondary_cycle(bag, space, args.file.name)
    slap = None
    if engine is not None and engine.model == "secondary":
        from piston_vib_ros.plots.secondary import read_secondary_topics

        complete = [s for s, _ in read_secondary_topics(bag, space)[1] if s.get("complete") == 1.0]
        slap = float(np.mean([s["transverse_kinetic_energy_j"] for s in complete])) if complete else math.nan
    return _Space(space, data, inputs, cycle_fields, cycles, secondary, cylinder, slap,
                  pressure_from if engine is not None else "")  # fmt: skip


def _cylinder_pressure(
    bag: BagReader, engine: _Engine, cylinder: int, stamp: NDArray[np.int64], theta_e: NDArray[np.float64]
) -> tuple[NDArray[np.float64], str]:
    """(pressure [Pa] at each crank sample, what it is): the recorded cylinder_K/pressure where the file has it
    (linear between its stamps, as the node's pairing interpolates), the modelled pressure elsewhere."""
    model = engine.cylinders.model_pressures_pa(theta_e)[cylinder - 1]
    topic = topics.cylinder_pressure_topic(cylinder)
    measured = _decode(bag, _topic_ids(bag, topic, topics.TYPE_FLUID_PRESSURE, engine.base),
                       topics.TYPE_FLUID_PRESSURE, ("fluid_pressure",))  # fmt: skip
    t, p = measured["stamp_ns"], measured["fluid_pressure"]
    ok = np.isfinite(p)
    t, p = t[ok], p[ok]
    if t.size < 2:
        return model, "its modelled pressure, phased by the firing order"
    order = np.argsort(t, kind="stable")
    t, p = t[order], p[order]
    inside = (stamp >= t[0]) & (stamp <= t[-1])
    pressure = np.where(inside, np.interp(stamp.astype(float), t.astype(float), p), model)
    if inside.all():
        return pressure, f"its recorded {topic}"
    return pressure, f"its recorded {topic} ({int(inside.sum())} of {stamp.size} samples; the model elsewhere)"


def _engine_rows(bag: BagReader, base: str) -> dict[str, NDArray] | None:
    """engine/forces of the engine under `base`: {field: column}, or None when the file has none."""
    topic, kind = f"{base}/{topics.ENGINE_FORCES_TOPIC}", topics.TYPE_FLOAT64_MULTI_ARRAY
    ids = {cid: base for cid, info in bag.channels.items() if info.topic == topic and info.type_name == kind}
    width = len(topics.ENGINE_FORCES_FIELDS)
    tables = [
        values.reshape(-1, width)
        for dims, values in float64_arrays(bag, ids)
        if len(dims) == 2 and str(dims[1][0]) == topics.ENGINE_FORCES_LABEL and values.size % width == 0
    ]
    if not tables:
        return None
    table = np.concatenate(tables)
    table = table[np.argsort(table[:, 0], kind="stable")]
    return {name: table[:, k].copy() for k, name in enumerate(topics.ENGINE_FORCES_FIELDS)}


def _plot_space(one: _Space, stem: str, args: argparse.Namespace, clearance: float | None, outputs: OutputSet,
                out_dir: Path, written: list[Path], notes: list[str]) -> None:  # fmt: skip
    """One namespace's figures: against time, over the cycle (crank angle, piston/cycle) and the secondary's."""
    d = one.data
    label = f"{args.file.name} cylinder {one.cylinder}" if one.cylinder else args.file.name
    run_data = RecordedRun(label, d["stamp_ns"], d["fx"], d["fy"], d["x"], d["y"])
    matched = match_inputs(run_data, *one.inputs)
    cycle_deg = args.cycle_deg if args.cycle_deg is not None else (720.0 if matched.has_pressure else 360.0)
    offset = 0.0 if one.cylinder else args.cycle_offset_deg  # a cylinder's angle has the offset in it
    settings = CycleSettings(cycle_deg, args.cycle_resolution_deg, offset)
    if problem := settings.problem():
        raise CommandError(f"invalid --cycle-* option: {problem}")
    cycle_fields, cycles = one.cycle_fields, one.cycles
    if not cycles and matched.samples >= 2 and settings.enabled:  # no piston/cycle in the file: bin here
        cycle_fields, cycles = CYCLE_FIELDS, bin_cycles(settings, matched)
        cycle_source = f"binned from the outputs ({settings.resolution_deg:g} deg bins)"
    else:
        cycle_source = f"{topics.CYCLE_TOPIC}"
    written.append(out_dir / f"{stem}_time.png")
    plot_time(run_data, outputs.path(written[-1].name), clearance)
    prefix = f"cylinder {one.cylinder}: " if one.cylinder else ""
    if matched.samples >= 2:
        how = (
            one.pressure_from
            if one.cylinder
            else "four-stroke: the file has cylinder pressure"
            if matched.has_pressure
            else "no cylinder pressure"
        )
        written.append(out_dir / f"{stem}_crank_angle.png")
        note = plot_cycles(matched.run, outputs.path(written[-1].name), settings.cycle_deg, clearance, how)
        notes.append(prefix + note + (f" (pressure: {how})" if one.cylinder else ""))
    else:
        notes.append(prefix + "no crank inputs matching the outputs' stamps in the file: no crank-angle plot")
    if cycles:
        written.append(out_dir / f"{stem}_cycles.png")
        plot_cycles_table(label, cycle_fields, cycles, cycle_source, outputs.path(written[-1].name), clearance)
    else:
        notes.append(prefix + "no complete engine cycle in the file: no cycle plot")
    if one.secondary is not None:
        from piston_vib_ros.plots.secondary import draw_secondary_cycle

        written.append(out_dir / f"{stem}_secondary.png")
        draw_secondary_cycle(one.secondary, outputs.path(written[-1].name))


def _plot_engine(engine: _Engine, read: list[_Space], rows: dict[str, NDArray] | None, name: str,
                 outputs: OutputSet, path: Path, written: list[Path], notes: list[str]) -> None:  # fmt: skip
    if rows is None:
        notes.append(f"no {topics.ENGINE_FORCES_TOPIC} in the file: no engine figure")
        return
    from piston_vib_ros.plots.engine import plot_engine

    slap: list[float] | None = None
    if engine.model == "secondary":
        by_cylinder = {one.cylinder: one.slap_j for one in read}
        found = [by_cylinder.get(k) for k in range(1, engine.cylinders.count + 1)]
        slap = [math.nan if v is None else v for v in found]  # a cylinder without blocks; 0 J stays 0
    plot_engine(name, rows, engine.cylinders.layout.firing_phase_deg, slap, engine.model, outputs.path(path.name))
    written.append(path)


def _clearance(args: argparse.Namespace) -> float | None:
    """The clearance of the engine named by --preset/--params/--set, if any was named."""
    if args.preset is None and args.params is None and not args.overrides:
        return None
    from piston_vib_ros.commands.solve import params_from_args

    return float(params_from_args(args).clearance_m)
