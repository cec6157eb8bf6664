"""One HTML page to send: a `solve` folder, a `sweep` folder or an MCAP recording, with interactive figures.

`piston-vib report RUN -o report.html`: ONE self-contained file (plotly.js and the styles inline; it
opens with no network): the run's inputs and the model's outputs against crank angle over the 720 deg
cycle (a recording: against time, decimated for display, and its last piston/cycle against crank
angle), slap events as a table and as dotted lines on the figures, the cycle metrics, validity warnings,
the resolved parameters (those that differ from --preset highlighted) and the versions; a sweep's page
has each KPI against each varied quantity and the failed cases with their reasons. Figures in
engineering units (um, bar, kN, deg CA, mJ), the SI names kept. report.py's loaders are
piston_vib_ros/report/runs.py. RUN that is not one of these, or unreadable: one line, exit 2; the page is
written as OUT.part and renamed, so nothing half-written is left under OUT (exit 1 if it cannot be written).
"""

from __future__ import annotations

import argparse
import contextlib
import os
from pathlib import Path

from piston_vib_ros.commands import EXIT_FAILURE, CommandError

HELP = "one self-contained HTML report of a solve folder, a sweep folder or a recording"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run", type=Path, metavar="RUN", help="a solve folder, a sweep folder or an MCAP recording")
    parser.add_argument("-o", "--output", type=Path, required=True, metavar="OUT.html", help="the page to write")
    parser.add_argument(
        "--preset", default=None, help="preset the parameters are compared with (default: the sweep's, else seed_127cc)"
    )


def run(args: argparse.Namespace) -> int:
    from piston_vib_ros.report.page import render  # plotly: only in this command
    from piston_vib_ros.report.runs import RunError, load_run

    out: Path = args.output
    if out.is_dir():
        raise CommandError(f"{out} is a folder: give a file name, e.g. {out / 'report.html'}")
    try:
        report = load_run(args.run, args.preset)
    except RunError as exc:
        raise CommandError(str(exc)) from None
    page = render(report)
    part = out.with_name(out.name + ".part")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        part.write_text(page, encoding="utf-8")
        os.replace(part, out)
    except OSError as exc:
        with contextlib.suppress(OSError):
            part.unlink()
        raise CommandError(f"cannot write {out}: {exc.strerror or exc}", exit_code=EXIT_FAILURE) from None
    except BaseException:
        with contextlib.suppress(OSError):
            part.unlink()
        raise
    print(f"{out}: {len(report.figures)} figures, {len(report.tables)} tables ({report.kind} {args.run})")
    return 0
