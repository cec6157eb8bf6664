"""Replay a recorded run through the solver: crank inputs in, a new MCAP with inputs and outputs.

Reads the crank inputs of IN (crank/joint_state, crank/angle + crank/torque, crank/batch,
cylinder/pressure: whichever the file has, under one namespace), pushes them through the same
pipeline as the live dynamics node with the given parameters, and writes OUT with the inputs
as recorded and the node's outputs (piston/force, piston/wrench, piston/displacement,
piston/velocity; piston/batch for batched input; piston/markers for the viewers, rate-limited as the
node's, see --marker-*), each output logged at its input's log time.
An engine (a preset or --set with cylinders > 1, docs/engine.md) is replayed as an engine node runs
it: every cylinder from the one crank, each on its recorded cylinder_K/pressure or else its modelled
pressure, its outputs under cylinder_K/, and the block's loads on engine/forces
(replay/engine_replay.py); --cycle-offset-deg says where cylinder 1 fires on the recorded angle.
OUT appears only when complete: it is written as OUT.part and renamed at the end; on any
failure, Ctrl-C or SIGTERM nothing is left behind. A run in which no sample was solved (e.g.
a --joint-name the file does not have) is an error (exit 1) and writes nothing. Missing
folders of OUT are created. A truncated IN (no footer) is refused unless --recover.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from piston_vib_core.params import ParameterError
from piston_vib_core.results.validity import WARNING_PREFIX
from piston_vib_core.stream import MODELS
from piston_vib_ros import topics
from piston_vib_ros.bag import BagError
from piston_vib_ros.commands import EXIT_FAILURE, EXIT_USAGE, CommandError
from piston_vib_ros.commands.progress import Progress
from piston_vib_ros.commands.replay_options import (
    add_cycle_arguments,
    add_measurement_arguments,
    cycle_settings,
    measurement_input,
)
from piston_vib_ros.commands.solve import add_param_arguments, check_overrides, params_from_args
from piston_vib_ros.settings import DYNAMICS, PAIRING_SETTINGS, pairing_settings

MARKER_OPTIONS = ("marker_rate_hz", "marker_magnification", "marker_frame_id")  # the node's settings
HELP = "recompute a recorded run with new parameters into a new MCAP file"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("input", type=Path, nargs="?", metavar="IN.mcap", help="recorded run (or --input FILE)")
    add_measurement_arguments(parser)
    add_cycle_arguments(parser)
    parser.add_argument("-o", "--output", type=Path, required=True, metavar="OUT.mcap", help="file to write")
    add_param_arguments(parser)
    parser.add_argument("--model", choices=MODELS, default="seed", help="solver model (default seed)")
    parser.add_argument("--namespace", default=None, help="namespace of the inputs if the file has several")
    parser.add_argument("--joint-name", default=None, help=f"JointState joint (default {topics.DEFAULT_JOINT_NAME})")
    parser.add_argument("--frame-id", default=topics.DEFAULT_FRAME_ID, help="frame_id of the stamped outputs")
    for name in (*MARKER_OPTIONS, *PAIRING_SETTINGS):
        setting = DYNAMICS[name]
        default = f"{setting.default:g}" if setting.kind is float else setting.default
        help_text = f"{setting.spec.description} (default {default})"
        parser.add_argument("--" + name.replace("_", "-"), type=setting.kind, default=setting.default, help=help_text)
    parser.add_argument("--max-gap-s", type=float, default=0.5, help="gap that restarts the state [s] (default 0.5)")
    parser.add_argument("--compression", choices=("none", "zstd"), default="none", help="chunk compression of OUT")
    parser.add_argument("--recover", action="store_true", help="replay the complete chunks of a truncated IN")
    parser.add_argument("--quiet", action="store_true", help="no progress bar and no summary")


def run(args: argparse.Namespace) -> int:
    with measurement_input(args):  # --input FILE: args.input is a temporary crank recording of it
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    from piston_vib_ros.replay.engine import ReplayError, replay_file  # loads rclpy's message modules: only when needed
    from piston_vib_ros.sweep.quantities import not_read_from_inputs

    # the recorded inputs are the excitation: the engine's operating point (and one cylinder's pressure
    # model) are not read
    params = params_from_args(args)
    ignored = not_read_from_inputs(args.model, params.cylinders)
    check_overrides(
        args.overrides, ignored, f"replay with the {args.model} model (the inputs come from the file)", params
    )
    from piston_vib_ros.markers.output import MarkerSettings

    try:
        values = [DYNAMICS[name].check(name, getattr(args, name)) for name in MARKER_OPTIONS]
        pairing = pairing_settings({name: DYNAMICS[name].check(name, getattr(args, name)) for name in PAIRING_SETTINGS})
    except ParameterError as exc:
        raise CommandError(f"--{exc.key.replace('_', '-')} {exc.value!r}: must be {exc.allowed}") from None
    markers = MarkerSettings(*values)
    if not args.max_gap_s > 0:
        raise CommandError(f"--max-gap-s must be > 0, got {args.max_gap_s}")
    if args.output.resolve() == args.input.resolve():
        raise CommandError("the output must not be the input file")
    if args.output.is_dir():
        raise CommandError(f"{args.output} is a folder: give a file name, e.g. {args.output / 'replayed.mcap'}")
    try:
        args.output.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CommandError(f"cannot write {args.output}: {exc.strerror}", exit_code=EXIT_FAILURE) from None
    progress = Progress("replay", not args.quiet, "MB/s")
    try:
        report = replay_file(
            args.input,
            args.output,
            params,
            args.model,
            namespace=args.namespace,
            joint_name=args.joint_name,
            frame_id=args.frame_id,
            max_gap_s=args.max_gap_s,
            pairing=pairing,
            compression=args.compression,
            recover=args.recover,
            progress=progress,
            cycles=cycle_settings(args),
            markers=markers,
        )
    except BagError as exc:
        raise CommandError(str(exc), exit_code=EXIT_USAGE) from None
    except ReplayError as exc:
        raise CommandError(f"{args.input}: {exc}", exit_code=exc.exit_code) from None
    finally:
        progress.close()
    # a result that cannot be right is said even with --quiet (one line; the pipeline's monitor)
    for event in (e for e in report.events if e.startswith(WARNING_PREFIX)):
        print(f"warning: {event}", file=sys.stderr)
    report.events[:] = [e for e in report.events if not e.startswith(WARNING_PREFIX)]
    if not args.quiet:
        rate = report.input_messages / max(report.seconds, 1e-9)
        print(
            f"replayed {report.input_messages} input messages ({', '.join(report.input_topics)}) in "
            f"{report.seconds:.2f} s ({rate:,.0f} msg/s): {report.accepted} of {report.samples} samples solved, "
            f"{report.output_messages} output messages"
            + (f" and {report.marker_messages} piston/markers" if report.marker_messages else "")
            + f" -> {args.output}"
        )
        if report.dropped:
            print("dropped: " + ", ".join(f"{k} {v}" for k, v in sorted(report.dropped.items())))
        for event in report.events[:5]:
            print(f"event: {event}")
        if len(report.events) > 5:
            print(f"... and {len(report.events) - 5} more events")
    return 0
