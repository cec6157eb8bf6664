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
friction, slaps; plots/secondary.py).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from piston_vib_ros import topics
from piston_vib_ros.bag import BagError, BagReader, cdr, open_bag
from piston_vib_ros.bag.arrays import float64_arrays
from piston_vib_ros.commands import EXIT_FAILURE, CommandError
from piston_vib_ros.commands.outputs import OutputError, OutputSet
from piston_vib_ros.commands.replay_options import add_cycle_arguments, cycle_settings
from piston_vib_ros.commands.solve import add_param_arguments
from piston_vib_ros.plots.cycles import plot_cycles_table
from piston_vib_ros.plots.matching import CYCLE_FIELDS, bin_cycles, match_inputs
from piston_vib_ros.plots.recording import RecordedRun, plot_cycles, plot_time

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


def run(args: argparse.Namespace) -> int:
    clearance = _clearance(args)  # a bad --preset/--params fails before the file is read
    ns = None if args.namespace is None else "/" + args.namespace.strip("/") if args.namespace.strip("/") else ""
    try:
        with open_bag(args.file, recover=args.recover) as bag:
            wrench_ids = _topic_ids(bag, topics.WRENCH_TOPIC, topics.TYPE_WRENCH_STAMPED, ns)
            disp_ids = _topic_ids(bag, topics.DISPLACEMENT_TOPIC, topics.TYPE_VECTOR3_STAMPED, ns)
            batch_ids = _topic_ids(bag, topics.BATCH_OUT_TOPIC, topics.TYPE_FLOAT64_MULTI_ARRAY, ns)
            spaces = set(wrench_ids.values()) | set(disp_ids.values()) | set(batch_ids.values())
            if len(spaces) > 1:
                raise CommandError(
                    f"outputs under several namespaces ({', '.join(sorted(s or '/' for s in spaces))}): "
                    "choose one with --namespace",
                    exit_code=1,
                )
            if wrench_ids and disp_ids:
                w = _decode(bag, wrench_ids, topics.TYPE_WRENCH_STAMPED, ("force_x", "force_y"))
                d = _decode(bag, disp_ids, topics.TYPE_VECTOR3_STAMPED, ("x", "y"))
                n = min(w["stamp_ns"].size, d["stamp_ns"].size)
                data = {
                    "stamp_ns": w["stamp_ns"][:n],
                    "fx": w["force_x"][:n],
                    "fy": w["force_y"][:n],
                    "x": d["x"][:n],
                    "y": d["y"][:n],
                }
            elif batch_ids:
                data = _batch(bag, batch_ids)
            else:
                raise CommandError(
                    f"{args.file}: no dynamics outputs ({topics.WRENCH_TOPIC} + {topics.DISPLACEMENT_TOPIC} or "
                    f"{topics.BATCH_OUT_TOPIC}); replay the inputs first (piston-vib replay)",
                    exit_code=1,
                )
            if data["stamp_ns"].size == 0:
                raise CommandError(f"{args.file}: the output topics hold no messages", exit_code=1)
            space = next(iter(spaces))
            in_stamp, in_theta, in_pressure = _crank_angles(bag, space)
            cycle_fields, cycles = _recorded_cycles(
                bag, _topic_ids(bag, topics.CYCLE_TOPIC, topics.TYPE_FLOAT64_MULTI_ARRAY, space)
            )
            secondary = _secondary_cycle(bag, space, args.file.name)
    except BagError as exc:
        raise CommandError(str(exc)) from None

    out_dir = args.out or args.file.parent
    stem = args.file.name.removesuffix(".part").removesuffix(".mcap")
    run_data = RecordedRun(args.file.name, data["stamp_ns"], data["fx"], data["fy"], data["x"], data["y"])
    matched = match_inputs(run_data, in_stamp, in_theta, in_pressure)
    if args.cycle_deg is None:
        args.cycle_deg = 720.0 if matched.has_pressure else 360.0
    settings = cycle_settings(args)
    written = [out_dir / f"{stem}_time.png"]
    notes = []
    if not cycles and matched.samples >= 2 and settings.enabled:  # no piston/cycle in the file: bin here
        cycle_fields, cycles = CYCLE_FIELDS, bin_cycles(settings, matched)
        cycle_source = f"binned from the outputs ({settings.resolution_deg:g} deg bins)"
    else:
        cycle_source = f"{topics.CYCLE_TOPIC}"
    try:
        with OutputSet(out_dir) as outputs:
            plot_time(run_data, outputs.path(written[0].name), clearance)
            if matched.samples >= 2:
                how = "four-stroke: the file has cylinder pressure" if matched.has_pressure else "no cylinder pressure"
                written.append(out_dir / f"{stem}_crank_angle.png")
                notes.append(
                    plot_cycles(matched.run, outputs.path(written[-1].name), settings.cycle_deg, clearance, how)
                )
            else:
                notes.append("no crank inputs matching the outputs' stamps in the file: no crank-angle plot")
            if cycles:
                written.append(out_dir / f"{stem}_cycles.png")
                plot_cycles_table(
                    args.file.name, cycle_fields, cycles, cycle_source, outputs.path(written[-1].name), clearance
                )
            else:
                notes.append("no complete engine cycle in the file: no cycle plot")
            if secondary is not None:
                from piston_vib_ros.plots.secondary import draw_secondary_cycle

                written.append(out_dir / f"{stem}_secondary.png")
                draw_secondary_cycle(secondary, outputs.path(written[-1].name))
    except OutputError as exc:
        raise CommandError(str(exc), exit_code=EXIT_FAILURE) from None
    print("wrote " + ", ".join(str(p) for p in written))
    for note in notes:
        print(note)
    return 0


def _clearance(args: argparse.Namespace) -> float | None:
    """The clearance of the engine named by --preset/--params/--set, if any was named."""
    if args.preset is None and args.params is None and not args.overrides:
        return None
    from piston_vib_ros.commands.solve import params_from_args

    return float(params_from_args(args).clearance_m)
