"""Run a design sweep: many steady-state solves over parameters and operating points.

    piston-vib sweep SPEC.yaml --out DIR [--workers N | --dask ADDRESS | --dask local]

SPEC.yaml names the engine (preset or params file), the model and method, and what to vary
(lists, or ranges sampled as a grid, a Latin hypercube, a Sobol sequence or a Saltelli sample, whose
Sobol indices go to DIR/sobol.csv); see docs/sweep.md.
Each case is one solve; its KPIs (the same as `piston-vib solve` puts in summary.json) are a row
of DIR/results.csv, written as soon as it is back. DIR/spec.yaml holds the resolved spec,
DIR/plots/ each KPI against each varied quantity and a heat map for each pair on a grid.

A case that fails is a row with its reason and the sweep goes on. Interrupted (Ctrl-C, SIGTERM,
a killed worker), the same command resumes: only the missing cases run. Exit codes: 0 done
(failed cases included), 2 bad spec or folder, 1 cannot run or write, 130 / 143 interrupted
by SIGINT / SIGTERM.
"""

from __future__ import annotations

import argparse
import re
import signal
import sys
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING

from piston_vib_ros.commands import CommandError, Terminated

if TYPE_CHECKING:  # the sweep package (and numpy, scipy) load only when the command runs
    from piston_vib_ros.sweep.engines import Engine
    from piston_vib_ros.sweep.session import Session

ADDRESS = re.compile(r"^([a-z0-9+]+://)?[^\s/:]+:\d+$|^[a-z]+://\[[0-9a-fA-F:]+\]:\d+$")
HELP = "sweep parameters and operating points: many steady-state solves, results.csv and plots"


def _on_sigterm(signum: int, frame: FrameType | None) -> None:
    raise Terminated()


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("spec", type=Path, metavar="SPEC.yaml", help="the sweep's spec (docs/sweep.md)")
    parser.add_argument("--out", type=Path, required=True, help="output folder (resumes the sweep it holds)")
    engine = parser.add_mutually_exclusive_group()
    engine.add_argument("--workers", type=int, default=None, help="local worker processes (default: the core count)")
    engine.add_argument(
        "--dask", metavar="ADDRESS", default=None, help="a dask.distributed scheduler (tcp://HOST:PORT), or 'local'"
    )
    parser.add_argument(
        "--dask-workers", type=int, default=None, help="workers of --dask local (default: the core count)"
    )
    parser.add_argument("--batch", type=int, default=None, help="cases per task (default: about 0.2 s of work)")
    parser.add_argument("--retry-failed", action="store_true", help="also recompute the cases that failed before")
    parser.add_argument("--no-plots", action="store_true", help="do not write DIR/plots/")
    parser.add_argument("--dry-run", action="store_true", help="check the spec, print the cases, compute nothing")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bar")


def _engine(args: argparse.Namespace) -> Engine:
    from piston_vib_ros.sweep.engines import DaskEngine, LocalEngine, default_workers

    if args.dask is not None:
        if args.dask_workers is not None and args.dask != "local":
            raise CommandError("--dask-workers: applies to --dask local only")
        workers = args.dask_workers if args.dask_workers is not None else default_workers()
        if workers < 1:
            raise CommandError(f"--dask-workers must be >= 1, got {workers}")
        if args.dask != "local" and not ADDRESS.match(args.dask):
            raise CommandError(f"--dask {args.dask}: not a scheduler address (tcp://HOST:PORT) nor 'local'")
        return DaskEngine(None if args.dask == "local" else args.dask, workers)
    if args.dask_workers is not None:
        raise CommandError("--dask-workers: applies to --dask local only")
    cores = default_workers()
    workers = args.workers if args.workers is not None else cores
    if workers < 1:
        raise CommandError(f"--workers must be >= 1, got {workers}")
    if workers > cores:  # more processes than cores only share them (and each holds the solver's memory)
        print(f"note: --workers {workers} capped to {cores}, the cores this process may use", file=sys.stderr)
        workers = cores
    return LocalEngine(workers)


def run(args: argparse.Namespace) -> int:
    from piston_vib_ros.sweep.engines import EngineError
    from piston_vib_ros.sweep.sampling import sobol_note
    from piston_vib_ros.sweep.session import RESULTS_FILE, Options, Session, SessionError
    from piston_vib_ros.sweep.spec import SpecError, load_spec

    if args.batch is not None and args.batch < 1:
        raise CommandError(f"--batch must be >= 1, got {args.batch}")
    try:
        spec = load_spec(args.spec)
    except SpecError as exc:
        raise CommandError(f"{args.spec}: {exc}") from None
    engine = _engine(args)
    note = sobol_note(spec)
    if note:
        print(note, file=sys.stderr)
    options = Options(
        batch=args.batch, retry_failed=args.retry_failed, plots=not args.no_plots, progress=not args.quiet
    )
    session = Session(spec, args.out, options)
    if args.dry_run:
        from piston_vib_ros.sweep.sampling import plan

        cases = plan(spec)
        print(f"{len(cases)} cases of {spec.model} ({spec.settings.solve_method}), varying {', '.join(spec.varied)}")
        for case in cases[:10]:
            print(f"  {case.index}: " + ", ".join(f"{k}={v!r}" for k, v in case.values.items()))
        if len(cases) > 10:
            print(f"  ... ({len(cases) - 10} more)")
        return 0
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        todo = session.prepare()
        outcome = session.run(todo, engine if todo else None, engine.describe)
    except SessionError as exc:
        raise CommandError(str(exc), exit_code=exc.exit_code) from None
    except EngineError as exc:
        raise CommandError(f"{exc}; {_resume_hint(session, args)}", exit_code=1) from None
    except (KeyboardInterrupt, Terminated) as exc:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)  # a second SIGTERM must not cut the message
        what = "SIGTERM" if isinstance(exc, Terminated) else "SIGINT"
        print(f"piston-vib sweep: interrupted ({what}); {_resume_hint(session, args)}", file=sys.stderr)
        return 143 if isinstance(exc, Terminated) else 130
    finally:
        signal.signal(signal.SIGTERM, previous)
    c = outcome.counts
    parts = [f"{outcome.total} cases"]
    if outcome.before:
        parts.append(f"{outcome.before} from an earlier run")
    parts.append(
        f"{c.computed} computed ({c.ok} ok, {c.failed} failed" + (f", {c.retried} retried" if c.retried else "") + ")"
    )
    where = f" on {outcome.engine}" if outcome.engine else ""
    print(f"sweep: {', '.join(parts)} in {outcome.seconds:.1f} s{where}")
    failed = session.failed()
    if failed:
        print(f"sweep: {failed} failed cases: see status and reason in {args.out / RESULTS_FILE}")
    plots = f", {len(outcome.plots)} plots in {args.out / 'plots'}" if outcome.plots else ""
    sobol = f", {outcome.sobol}" if outcome.sobol else ""
    print(f"wrote {args.out / RESULTS_FILE}, {args.out / 'spec.yaml'}{sobol}{plots}")
    return 0


def _resume_hint(session: Session, args: argparse.Namespace) -> str:
    total = len(session.cases)
    if session.journal is None:
        return "no case was computed"
    return (
        f"{session.written()} of {total} cases are in {args.out / 'results.csv'} "
        f"({session.failed()} failed); run the same command to resume"
    )
