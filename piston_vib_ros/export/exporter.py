"""`export_file`: an MCAP recording's topics into MDF4, CSV or MATLAB, chunk by chunk.

Two passes at most: topics whose type the bulk codec does not know (diagnostics, foreign
types) are read once to learn their columns (a flattened message's fields can vary), then
every chunk is decoded, turned into rows (export/columns.py) and handed to the sink
(export/writers.py). Memory holds one chunk at a time. The time master of every table is the
row's time (export/columns.py) in seconds from the file's first log time, which is also the
MDF start time; CSV and MAT carry the exact time as integer `stamp_ns` as well.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from piston_vib_ros import topics as contract
from piston_vib_ros.bag.run_params import parse_params_metadata
from piston_vib_ros.export.columns import TopicTable
from piston_vib_ros.export.source import Recording, RecordingError
from piston_vib_ros.export.writers import FORMATS, ExportError, RunDescription, make_sink, table_key

T = TypeVar("T")


@dataclass
class TopicReport:
    topic: str
    key: str
    messages: int = 0
    rows: int = 0
    bad: int = 0
    bad_reason: str = ""
    dropped_fields: list[str] = field(default_factory=list)


@dataclass
class ExportReport:
    written: list[Path] = field(default_factory=list)
    topics: list[TopicReport] = field(default_factory=list)
    empty_topics: list[str] = field(default_factory=list)
    drawings: list[str] = field(default_factory=list)  # piston/markers: left out unless named
    params_records: int = 0
    seconds: float = 0.0


def _select(rec: Recording, wanted: Sequence[str] | None) -> list[str]:
    if not wanted:
        return sorted(rec.topics)
    chosen = []
    for name in wanted:
        topic = name if name.startswith("/") else "/" + name
        if topic not in rec.topics:
            raise ExportError(
                f"no topic {name!r} in {rec.path} (it has: {', '.join(sorted(rec.topics)) or 'none'})", usage=True
            )
        chosen.append(topic)
    return list(dict.fromkeys(chosen))


def export_file(
    in_path: str | os.PathLike[str],
    out_path: str | os.PathLike[str],
    fmt: str,
    topics: Sequence[str] | None = None,
    *,
    joint_name: str = contract.DEFAULT_JOINT_NAME,
    recover: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> ExportReport:
    """Export `topics` (all if None) of `in_path` to `out_path` (a file; a directory for csv)."""
    if fmt not in FORMATS:
        raise ExportError(f"unknown format {fmt!r}: one of {', '.join(FORMATS)}", usage=True)
    t0 = time.perf_counter()
    out = Path(out_path)
    report = ExportReport()
    with Recording(in_path, recover=recover) as rec:
        selected = _select(rec, topics)
        if not topics:  # the viewers' drawing (MarkerArray) is no data for a bench tool: only when named
            report.drawings = [t for t in selected if rec.topics[t].type_name == contract.TYPE_MARKER_ARRAY]
            selected = [t for t in selected if t not in report.drawings]
        report.empty_topics = [t for t in selected if rec.topics[t].message_count == 0]
        selected = [t for t in selected if t not in report.empty_topics]
        if not selected:
            raise ExportError(f"{rec.path}: no messages on {'the chosen topics' if topics else 'any topic'}")
        try:
            params = [asdict(parse_params_metadata(r)) for r in rec.params_records()]
        except ValueError as exc:
            raise ExportError(f"{rec.path}: {exc}") from None
        report.params_records = len(params)
        tables = {t: TopicTable(t, rec.topics[t].type_name, joint_name) for t in selected}
        taken: set[str] = set()
        reports = {t: TopicReport(t, table_key(t, taken)) for t in selected}
        learn = [t for t in selected if not tables[t].bulk]
        total = rec.size * (2 if learn else 1)
        if learn:
            for chunk in rec.chunks(learn):
                tables[chunk.topic].learn(chunk)
                if progress is not None:
                    progress(rec.position, total)
        done_first = rec.size if learn else 0
        try:
            out.parent.mkdir(parents=True, exist_ok=True)  # as replay and plot do
        except OSError as exc:
            raise ExportError(f"cannot write {out}: {exc.strerror or exc}") from None
        sink = _write(out, make_sink, fmt, out)
        started: set[str] = set()
        try:
            for chunk in rec.chunks(selected):
                tr = reports[chunk.topic]
                tr.messages += chunk.log_time_ns.size + chunk.bad
                tr.bad += chunk.bad
                tr.bad_reason = tr.bad_reason or chunk.bad_reason
                table = tables[chunk.topic]
                rows = table.rows(chunk)
                if not len(rows):
                    continue
                if chunk.topic not in started:
                    assert table.columns is not None
                    _write(out, sink.begin, tr.key, chunk.topic, table.type_name, table.columns)
                    started.add(chunk.topic)
                time_s = ((rows.time_ns - rec.start_ns) * 1e-9).astype(np.float64)
                _write(out, sink.write, tr.key, time_s, rows.time_ns, list(rows.values.values()))
                tr.rows += len(rows)
                if progress is not None:
                    progress(done_first + rec.position, total)
            if not started:
                raise ExportError(f"{rec.path}: no message of the chosen topics could be decoded")
            if progress is not None:
                progress(total, total)  # everything read; the writer finishes the file now
            report.written = _write(out, sink.finish, RunDescription(str(rec.path), rec.start_ns, params))
        except BaseException:
            sink.abort()
            raise
        for t in selected:
            reports[t].dropped_fields = sorted(tables[t].dropped_fields)
        report.topics = [reports[t] for t in selected]
    report.seconds = time.perf_counter() - t0
    return report


def _write(out: Path, call: Callable[..., T], *args: Any) -> T:
    """`call(*args)` of the sink; a read-only or full place (OSError) is ExportError naming OUT."""
    try:
        return call(*args)
    except OSError as exc:
        raise ExportError(f"cannot write {out}: {exc.strerror or exc}") from None


__all__ = ["ExportError", "ExportReport", "RecordingError", "export_file"]
