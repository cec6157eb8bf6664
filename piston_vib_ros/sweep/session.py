"""One `piston-vib sweep` run over an output folder: check it, resume it, compute, finish it.

DIR/spec.yaml is the resolved spec of the sweep the folder holds. A run whose spec resolves to
something else (a value, a range, the preset's parameters, the method...) is refused, naming
what changed (`SessionError`): one folder, one sweep. The same spec resumes: only the cases
without a row in DIR/results.csv are computed (failed ones too with `retry_failed`). A sweep holds
DIR/.sweep.lock (an flock, released when its process ends however it ends): a second sweep on the
same folder meanwhile is refused, naming the first one's pid.
"""

from __future__ import annotations

import fcntl
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from piston_vib_core.errors import PistonVibError
from piston_vib_ros.sweep.cases import Case, CaseResult
from piston_vib_ros.sweep.engines import Engine
from piston_vib_ros.sweep.results import JournalError, ResultsJournal, columns, read_results, row_of
from piston_vib_ros.sweep.runner import Clock, RunCounts, run_cases
from piston_vib_ros.sweep.sampling import plan
from piston_vib_ros.sweep.spec import SweepSpec, dump_resolved, read_resolved, spec_changes

SPEC_FILE = "spec.yaml"
LOCK_FILE = ".sweep.lock"
RESULTS_FILE = "results.csv"
PLOTS_DIR = "plots"


class SessionError(PistonVibError):
    """The folder cannot take this sweep: one line, and the exit code (2: the user's to fix)."""

    def __init__(self, message: str, exit_code: int = 2):
        super().__init__(message)
        self.exit_code = exit_code


@dataclass
class Options:
    batch: int | None = None  # cases per task (None: automatic)
    retry_failed: bool = False
    plots: bool = True
    progress: bool = True


@dataclass
class Outcome:
    total: int
    before: int  # cases with a row when the run started (not recomputed)
    counts: RunCounts = field(default_factory=RunCounts)
    seconds: float = 0.0
    plots: list[Path] = field(default_factory=list)
    engine: str = ""
    sobol: Path | None = None  # DIR/sobol.csv of a saltelli sweep


@dataclass
class Session:
    """A sweep bound to its folder: `prepare()` then `run(engine)`; `journal` holds what is written."""

    spec: SweepSpec
    out: Path
    options: Options = field(default_factory=Options)
    cases: list[Case] = field(default_factory=list)
    journal: ResultsJournal | None = None
    _lock_fd: int | None = None

    def _lock(self) -> None:
        """Hold DIR/.sweep.lock for this process's lifetime (SessionError if another sweep holds it)."""
        path = self.out / LOCK_FILE
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"
            os.close(fd)
            raise SessionError(
                f"{self.out}: another sweep is running on this folder (pid {holder}); wait for it to end or give "
                "another --out"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        self._lock_fd = fd

    def prepare(self) -> list[Case]:
        """Check or create the folder, open the journal; returns the cases still to compute."""
        self.cases = plan(self.spec)
        resolved = read_resolved(dump_resolved(self.spec.resolved()))  # as a round trip reads it
        spec_path, results_path = self.out / SPEC_FILE, self.out / RESULTS_FILE
        try:
            self.out.mkdir(parents=True, exist_ok=True)
            if self._lock_fd is None:
                self._lock()
            if spec_path.exists():
                changed = spec_changes(read_resolved(spec_path.read_text()), resolved)
                if changed:
                    shown = ", ".join(changed[:6]) + (", ..." if len(changed) > 6 else "")
                    raise SessionError(
                        f"{self.out} holds a sweep of another spec (changed: {shown}); "
                        "give a new --out, or remove that folder"
                    )
            elif results_path.exists():
                raise SessionError(f"{results_path} exists without {SPEC_FILE}: not a sweep folder; give a new --out")
            else:
                _write_atomic(
                    spec_path, "# piston-vib sweep: the resolved spec of this folder\n" + dump_resolved(resolved)
                )
            self.journal = ResultsJournal.open(results_path, columns(self.spec))
        except OSError as exc:
            raise SessionError(f"cannot write to {self.out}: {exc.strerror}", exit_code=1) from None
        except JournalError as exc:
            raise SessionError(str(exc), exit_code=1) from None
        planned = {c.key for c in self.cases}
        foreign = [k for k in self.journal.rows if k not in planned]
        if foreign:
            raise SessionError(f"{results_path} holds case {foreign[0]} that this spec does not plan")
        todo = []
        for case in self.cases:
            status = self.journal.status(case.key)
            if status is None or (status == "failed" and self.options.retry_failed):
                todo.append(case)
        return todo

    def run(self, todo: list[Case], engine: Engine | None, describe: Callable[[], str] = lambda: "") -> Outcome:
        """Compute `todo` on `engine` (started here, closed here; aborted on any interrupt)."""
        assert self.journal is not None, "prepare() first"
        journal = self.journal
        outcome = Outcome(total=len(self.cases), before=len(self.cases) - len(todo))
        clock = Clock()
        bar = None
        try:
            if todo:
                if engine is None:
                    raise SessionError("no engine to run the cases on", exit_code=1)
                engine.start()
                outcome.engine = describe()
                bar = _progress_bar(outcome.total, outcome.before, len(todo), self.options.progress)
                done_failed = sum(
                    1 for k in journal.rows if journal.status(k) == "failed" and not self.options.retry_failed
                )

                def on_rows(ok: int, failed: int) -> None:
                    nonlocal done_failed
                    done_failed += failed
                    if bar is not None:
                        bar.set_postfix_str(f"failed {done_failed}", refresh=False)
                        bar.update(ok + failed)

                def row(case: Case, result: CaseResult) -> list[str]:
                    return row_of(self.spec, case, result)

                outcome.counts = run_cases(
                    self.spec.settings, todo, engine, journal, row, on_rows=on_rows, batch=self.options.batch
                )
                engine.close()
        except JournalError as exc:  # a full disk, a folder made read-only: what is written stays
            if engine is not None:
                engine.abort()
            journal.close()
            raise SessionError(str(exc), exit_code=1) from None
        except BaseException:  # Ctrl-C, SIGTERM, an engine failure: end the workers, keep the journal
            if engine is not None:
                engine.abort()
            journal.close()
            raise
        finally:
            if bar is not None:
                bar.close()
        journal.close()
        try:
            journal.finalize([c.key for c in self.cases])
        except JournalError as exc:
            raise SessionError(str(exc), exit_code=1) from None
        outcome.seconds = clock()
        rows = {r["key"]: r for r in read_results(self.out / RESULTS_FILE)}
        if self.spec.sample_kind == "saltelli":
            from piston_vib_ros.sweep.sobol import SOBOL_FILE, sobol_indices, write_sobol

            outcome.sobol = self.out / SOBOL_FILE
            try:
                write_sobol(outcome.sobol, sobol_indices(self.spec, rows))
            except OSError as exc:
                raise SessionError(f"cannot write {outcome.sobol}: {exc.strerror}", exit_code=1) from None
        if self.options.plots:
            from piston_vib_ros.sweep.plots import plot_sweep

            outcome.plots = plot_sweep(self.spec, self.cases, rows, self.out / PLOTS_DIR)
        return outcome

    def written(self) -> int:
        return 0 if self.journal is None else len(self.journal.rows)

    def failed(self) -> int:
        j = self.journal
        return 0 if j is None else sum(1 for k in j.rows if j.status(k) == "failed")


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "w") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:  # a full disk, an interrupt: no spec.yaml.tmp left behind
        tmp.unlink(missing_ok=True)
        raise


def _progress_bar(total: int, before: int, todo: int, enabled: bool) -> Any:
    """Cases done (of all), failed, rate and time left, on stderr; None when quiet or not a TTY."""
    if not enabled or not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=before, unit="case", file=sys.stderr, dynamic_ncols=True, smoothing=0.1)
