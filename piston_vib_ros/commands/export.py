"""Export a recording to the formats of test benches: MDF4 (ASAM), CSV or MATLAB.

    piston-vib export IN.mcap -o OUT --format mf4|csv|mat [--topics T ...]

MDF4 (through asammdf): one channel group per topic, named after it, master `time` [s] from
the file's first log time (the MDF start time), one channel per field named as the graph's
layouts name it (Fx_N, x_m, theta_rad, ...) with its physical unit, the run's parameters in
the file comment (common_properties). CSV: OUT is a folder with one file per topic (header
`time [s],stamp_ns,Fx_N [N],...`, floats written exactly) and parameters.yaml (a ROS params
file of the run). MATLAB (scipy.io, v5): one struct per topic (time, stamp_ns, a column per
channel, units, names, topic, type), plus `run` and `parameters`. See docs/export.md.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from piston_vib_ros import topics
from piston_vib_ros.commands import EXIT_FAILURE, EXIT_USAGE, CommandError
from piston_vib_ros.commands.progress import Progress

HELP = "MCAP recording to MDF4 (.mf4), CSV or MATLAB (.mat), as benches read them"
FORMATS = ("mf4", "csv", "mat")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("input", type=Path, metavar="IN.mcap", help="recorded or replayed run")
    parser.add_argument("-o", "--output", type=Path, required=True, metavar="OUT", help="file (a folder for csv)")
    parser.add_argument("--format", choices=FORMATS, default=None, help="default: from OUT's suffix")
    parser.add_argument("--topics", nargs="+", default=None, metavar="TOPIC", help="topics to export (default all)")
    parser.add_argument("--joint-name", default=topics.DEFAULT_JOINT_NAME, help="JointState joint of the crank")
    parser.add_argument("--recover", action="store_true", help="export the complete chunks of a truncated IN")
    parser.add_argument("--quiet", action="store_true", help="no progress bar and no summary")


def _format(args: argparse.Namespace) -> str:
    if args.format:
        return str(args.format)
    suffix = args.output.suffix.lower().lstrip(".")
    if suffix in ("mf4", "mdf"):
        return "mf4"
    if suffix == "mat":
        return "mat"
    if suffix in ("", "csv"):
        return "csv"
    raise CommandError(f"cannot tell the format from {args.output.name!r}: give --format mf4|csv|mat")


def run(args: argparse.Namespace) -> int:
    from piston_vib_ros.export.exporter import ExportError, RecordingError, export_file

    fmt = _format(args)
    if args.output.resolve() == args.input.resolve():
        raise CommandError("the output must not be the input file")
    if fmt == "csv" and args.output.exists() and not args.output.is_dir():
        raise CommandError(f"{args.output} is a file: csv export writes a folder")
    if fmt != "csv" and args.output.is_dir():
        raise CommandError(f"{args.output} is a folder: {fmt} export writes a file")
    progress = Progress("export", not args.quiet)
    try:
        report = export_file(
            args.input,
            args.output,
            fmt,
            args.topics,
            joint_name=args.joint_name,
            recover=args.recover,
            progress=progress,
        )
    except RecordingError as exc:  # missing, not MCAP, truncated, corrupt: the scheme's usage errors
        raise CommandError(str(exc), exit_code=EXIT_USAGE) from None
    except ExportError as exc:
        raise CommandError(str(exc), exit_code=EXIT_USAGE if exc.usage else EXIT_FAILURE) from None
    finally:
        progress.close()
    if not args.quiet:
        rows = sum(t.rows for t in report.topics)
        msgs = sum(t.messages for t in report.topics)
        print(
            f"exported {msgs} messages ({rows} rows) of {len(report.topics)} topics in {report.seconds:.2f} s "
            f"-> {', '.join(str(p) for p in report.written)}"
        )
        print(f"parameters: {report.params_records} record(s)" if report.params_records else "parameters: none in file")
        for t in report.topics:
            if t.bad:
                print(f"{t.topic}: {t.bad} undecodable message(s) skipped ({t.bad_reason})")
            if t.dropped_fields:
                print(f"{t.topic}: fields absent from its first messages not exported: {', '.join(t.dropped_fields)}")
        if report.empty_topics:
            print(f"no messages, not exported: {', '.join(report.empty_topics)}")
        if report.drawings:
            print(f"drawings for the viewers, not exported (name them with --topics): {', '.join(report.drawings)}")
    return 0
