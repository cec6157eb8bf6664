"""DIR/results.csv: the sweep's journal while it runs, its table when it is done.

One row per case: `case` (its index in the plan), `key` (stable key of its values), a column
per varied quantity under its own name, `heat_release_j` when the load is a quantity, the
model's KPIs (names with units, `piston_vib_core.results.kpis`), `status` (ok | failed), `reason` (why
it failed; for an ok case the solver's warnings), `seconds` (solve time of the case on its
worker). Floats are written as repr(), so they read back bit for bit.

Journal rules, so that an interrupted sweep loses nothing it wrote: rows are appended with one
write() each batch, then fsync(); on opening, a last line without its newline (a write cut by
power loss) is cut off, and the rows there are the cases already done. A finished sweep rewrites
the file in plan order through a temporary file and an atomic rename.
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from piston_vib_core.errors import PistonVibError
from piston_vib_ros.sweep.cases import Case, CaseResult
from piston_vib_ros.sweep.spec import SweepSpec

STATUS_COLUMNS = ("status", "reason", "seconds")


class JournalError(PistonVibError):
    """results.csv cannot be used (foreign header, broken rows, unwritable): one line."""


def columns(spec: SweepSpec) -> list[str]:
    cols = ["case", "key", *spec.varied]
    if spec.has_load:
        cols.append("heat_release_j")
    return [*cols, *spec.kpi_names, *STATUS_COLUMNS]


def _text(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    return str(value)


def row_of(spec: SweepSpec, case: Case, result: CaseResult) -> list[str]:
    row: list[Any] = [case.index, case.key, *(case.values[q] for q in spec.varied)]
    if spec.has_load:
        row.append(result.heat_release_j)
    row.extend(result.kpis.get(k) for k in spec.kpi_names)
    row.extend([result.status, result.reason, round(result.seconds, 6)])
    return [_text(v) for v in row]


def _csv_text(rows: Iterable[Sequence[str]]) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows(rows)
    return buf.getvalue()


class ResultsJournal:
    """Append-only results.csv with the rows already there (`rows`: key -> row)."""

    def __init__(self, path: Path, header: Sequence[str]):
        self.path = path
        self.header = list(header)
        self.rows: dict[str, list[str]] = {}
        self._fd: int | None = None

    @classmethod
    def open(cls, path: Path, header: Sequence[str]) -> ResultsJournal:
        journal = cls(path, header)
        try:
            if path.exists():
                journal._read_existing()
            else:
                journal._create()
            journal._fd = os.open(path, os.O_WRONLY | os.O_APPEND)
        except OSError as exc:
            raise JournalError(f"{path}: {exc.strerror}") from None
        return journal

    def _create(self) -> None:
        tmp = self.path.with_name(self.path.name + ".tmp")
        with open(tmp, "w") as fh:
            fh.write(_csv_text([self.header]))
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, self.path)

    def _read_existing(self) -> None:
        data = self.path.read_bytes()
        end = data.rfind(b"\n") + 1
        if end < len(data):  # a torn last line: drop it
            with open(self.path, "r+b") as fh:
                fh.truncate(end)
                os.fsync(fh.fileno())
            data = data[:end]
        lines = list(csv.reader(io.StringIO(data.decode())))
        if not lines or lines[0] != self.header:
            raise JournalError(f"{self.path}: its header is not this sweep's columns")
        key_at = self.header.index("key")
        for number, line in enumerate(lines[1:], start=2):
            if len(line) != len(self.header):
                raise JournalError(f"{self.path}: line {number} has {len(line)} fields, not {len(self.header)}")
            self.rows[line[key_at]] = line  # a later row of a key (a retry) replaces the earlier one

    def status(self, key: str) -> str | None:
        row = self.rows.get(key)
        return None if row is None else row[self.header.index("status")]

    def append(self, rows: Sequence[Sequence[str]]) -> None:
        """Write rows as one append and fsync them (raises JournalError on a full disk and the like)."""
        if not rows or self._fd is None:
            return
        data = _csv_text(rows).encode()
        try:
            written = os.write(self._fd, data)
            if written != len(data):
                raise OSError(28, "short write (disk full?)")
            os.fsync(self._fd)
        except OSError as exc:
            raise JournalError(f"{self.path}: {exc.strerror}") from None
        key_at = self.header.index("key")
        for row in rows:
            self.rows[row[key_at]] = list(row)

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def finalize(self, order: Sequence[str]) -> None:
        """Rewrite results.csv with one row per key of `order`, in that order (atomic rename)."""
        tmp = self.path.with_name(self.path.name + ".tmp")
        text = _csv_text([self.header, *(self.rows[k] for k in order if k in self.rows)])
        try:
            with open(tmp, "w") as fh:
                fh.write(text)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, self.path)
        except OSError as exc:
            raise JournalError(f"{self.path}: {exc.strerror}") from None


def read_results(path: Path) -> list[dict[str, str]]:
    """results.csv as a list of column -> text mappings (for plots and tests)."""
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))
