"""Table sinks for `piston-vib export`: MDF4 (asammdf), CSV, MATLAB (scipy.io), each streamed.

A sink gets, per topic, its columns once (`begin`) and then rows chunk by chunk (`write`: the
time master [s from the file start] and one float64 array per column), and `finish(meta)` with
the run's description. Nothing under the final name exists until `finish` succeeds; `abort`
removes what was written. Memory stays bounded by a chunk:
- MDF4: asammdf keeps appended samples in its temporary file, `save` copies them block-wise;
- CSV: rows go straight to the files;
- MAT: columns go to raw temporary files, copied block by block into the file at the end
  (export/matfile.py), since a MAT v5 variable's size precedes its data.
asammdf is imported by the MDF sink only, so nothing else loads it.
"""

from __future__ import annotations

import contextlib
import csv
import datetime as dt
import os
import re
import shutil
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from piston_vib_core.errors import PistonVibError
from piston_vib_ros.export.columns import Column

F64 = NDArray[np.float64]
FORMATS = ("mf4", "csv", "mat")


class ExportError(PistonVibError):
    """An export that cannot be done (one line for the user); `usage`: the request was wrong."""

    def __init__(self, message: str, usage: bool = False):
        super().__init__(message)
        self.usage = usage


@dataclass
class RunDescription:
    """What the file says about the run: source file, start time, parameters."""

    source: str
    start_ns: int
    params: list[dict[str, Any]] = field(default_factory=list)  # RunParams as dicts, file order

    def text(self) -> str:
        start = dt.datetime.fromtimestamp(self.start_ns // 1_000_000_000, tz=dt.UTC)
        return f"piston_vib export of {self.source}; start {start:%Y-%m-%d %H:%M:%S} UTC (+{self.start_ns % 10**9} ns)"


class Sink(Protocol):
    def begin(self, key: str, topic: str, type_name: str, columns: list[Column]) -> None: ...

    def write(self, key: str, time_s: F64, stamp_ns: NDArray[np.int64], values: list[F64]) -> None: ...

    def finish(self, run: RunDescription) -> list[Path]: ...

    def abort(self) -> None: ...


def table_key(topic: str, taken: set[str]) -> str:
    """A file name and identifier for a topic's table: /ns/piston/wrench -> ns_piston_wrench."""
    base = re.sub(r"\W", "_", topic.strip("/")) or "root"
    if not re.match(r"[A-Za-z]", base):
        base = "t_" + base
    key, k = base, 2
    while key in taken:
        key, k = f"{base}_{k}", k + 1
    taken.add(key)
    return key


def _field_names(columns: list[Column]) -> list[str]:
    """MATLAB struct field names (identifiers, unique, <= 63 characters) for the columns."""
    taken = {"time", "stamp_ns", "units", "topic", "type", "names"}
    out = []
    for c in columns:
        base = re.sub(r"\W", "_", c.name)
        if not re.match(r"[A-Za-z]", base):
            base = "c_" + base
        base = base[:58]
        name, k = base, 2
        while name in taken:
            name, k = f"{base}_{k}", k + 1
        taken.add(name)
        out.append(name)
    return out


# -- MDF4 ---------------------------------------------------------------------------------------
class MdfSink:
    """One channel group per topic: master `time` [s], channels named and united as the columns."""

    def __init__(self, path: Path):
        from asammdf import MDF

        self.path = path
        self._tmp_dir = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))
        self._mdf = MDF(version="4.10", temporary_folder=str(self._tmp_dir))
        self._groups: dict[str, int] = {}
        self._pending: dict[str, tuple[str, str, list[Column]]] = {}

    def begin(self, key: str, topic: str, type_name: str, columns: list[Column]) -> None:
        self._pending[key] = (topic, type_name, columns)

    def write(self, key: str, time_s: F64, stamp_ns: NDArray[np.int64], values: list[F64]) -> None:
        from asammdf import Signal

        if key in self._groups:
            self._mdf.extend(self._groups[key], [(time_s, None), *((v, None) for v in values)])
            return
        topic, type_name, columns = self._pending.pop(key)
        signals = [
            Signal(v, time_s, name=c.name, unit=c.unit, comment=f"{topic} {c.name}")
            for c, v in zip(columns, values, strict=True)
        ]
        self._mdf.append(signals, acq_name=topic, comment=f"{topic} ({type_name})", common_timebase=True)
        self._groups[key] = len(self._mdf.groups) - 1

    def finish(self, run: RunDescription) -> list[Path]:
        header = self._mdf.header
        start = run.start_ns - run.start_ns % 1000
        header.start_time = dt.datetime.fromtimestamp(start // 10**9, tz=dt.UTC).replace(
            microsecond=start % 10**9 // 1000
        )
        header.abs_time = run.start_ns  # exact to the ns (the datetime above holds us)
        header.comment = _hd_comment(run)
        tmp = self._tmp_dir / "out.mf4"
        try:
            self._mdf.save(tmp, overwrite=True, compression=0)
            self._mdf.close()
            os.replace(tmp, self.path)
        except OSError as exc:
            raise ExportError(f"cannot write {self.path}: {exc.strerror or exc}") from None
        finally:
            shutil.rmtree(self._tmp_dir, ignore_errors=True)
        return [self.path]

    def abort(self) -> None:
        with contextlib.suppress(Exception):
            self._mdf.close()
        shutil.rmtree(self._tmp_dir, ignore_errors=True)


def _hd_comment(run: RunDescription) -> str:
    """MDF4 HDcomment: text, and the parameters as common_properties trees (one per record)."""
    root = ET.Element("HDcomment")
    ET.SubElement(root, "TX").text = run.text()
    common = ET.SubElement(root, "common_properties")
    ET.SubElement(common, "e", name="source_file").text = run.source
    ET.SubElement(common, "e", name="start_ns").text = str(run.start_ns)
    for k, rec in enumerate(run.params):
        tree = ET.SubElement(common, "tree", name="parameters" if k == 0 else f"parameters_{k}")
        for name, value in _param_items(rec):
            ET.SubElement(tree, "e", name=name).text = value
    return ET.tostring(root, encoding="unicode")


def _param_items(rec: dict[str, Any]) -> list[tuple[str, str]]:
    items = [("model", str(rec["model"])), ("source", str(rec["source"])), ("valid_from_ns", str(rec["valid_from_ns"]))]
    items += [
        (k, "null" if v is None else repr(v) if isinstance(v, float) else str(v)) for k, v in rec["values"].items()
    ]
    return items


# -- CSV ----------------------------------------------------------------------------------------
class CsvSink:
    """One file per topic in a directory: header `time [s],stamp_ns,<name> [<unit>],...`."""

    def __init__(self, path: Path):
        self.path = path
        try:
            path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ExportError(f"cannot create {path}: {exc.strerror or exc}") from None
        self._files: dict[str, tuple[Path, Any]] = {}

    def begin(self, key: str, topic: str, type_name: str, columns: list[Column]) -> None:
        part = self.path / f"{key}.csv.part"
        try:
            f = open(part, "w", newline="", encoding="utf-8")  # noqa: SIM115 - closed in finish/abort
        except OSError as exc:
            raise ExportError(f"cannot write {part}: {exc.strerror or exc}") from None
        self._files[key] = (part, f)
        names = ["time [s]", "stamp_ns"] + [f"{c.name} [{c.unit}]" if c.unit else c.name for c in columns]
        csv.writer(f).writerow(names)

    def write(self, key: str, time_s: F64, stamp_ns: NDArray[np.int64], values: list[F64]) -> None:
        _, f = self._files[key]
        # %r of a float is its shortest exact form: a reader gets back the very value recorded
        line = ",".join(["%r", "%d"] + ["%r"] * len(values)) + "\n"
        rows = zip(time_s.tolist(), stamp_ns.tolist(), *(v.tolist() for v in values), strict=True)
        try:
            f.write("".join([line % row for row in rows]))
        except OSError as exc:
            raise ExportError(f"cannot write {self.path}: {exc.strerror or exc}") from None

    def finish(self, run: RunDescription) -> list[Path]:
        out = []
        try:
            for key, (part, f) in self._files.items():
                f.close()
                final = self.path / f"{key}.csv"
                os.replace(part, final)
                out.append(final)
            if run.params:
                params_file = self.path / "parameters.yaml"
                params_file.write_text(_params_yaml(run), encoding="utf-8")
                out.append(params_file)
        except OSError as exc:
            raise ExportError(f"cannot write {self.path}: {exc.strerror or exc}") from None
        return out

    def abort(self) -> None:
        for part, f in self._files.values():
            with contextlib.suppress(OSError):
                f.close()
                part.unlink()


def _params_yaml(run: RunDescription) -> str:
    """The first record as a ROS params file (loadable by --params-file); later ones as comments."""
    import yaml

    first = run.params[0]
    body = {"/**": {"ros__parameters": {"model": first["model"], **first["values"]}}}
    head = f"# parameters of {run.source} ({first['source']}); valid from log time {first['valid_from_ns']} ns\n"
    tail = "".join(
        f"# changed at log time {rec['valid_from_ns']} ns: "
        + ", ".join(f"{k}={v!r}" for k, v in rec["values"].items() if v != first["values"].get(k))
        + "\n"
        for rec in run.params[1:]
    )
    return head + yaml.safe_dump(body, sort_keys=False) + tail


# -- MATLAB -------------------------------------------------------------------------------------
class MatSink:
    """One struct per topic: time [s], stamp_ns, one column vector per channel, units, topic, type."""

    def __init__(self, path: Path):
        self.path = path
        self._tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))
        self._tables: dict[str, dict[str, Any]] = {}

    def begin(self, key: str, topic: str, type_name: str, columns: list[Column]) -> None:
        names = _field_names(columns)
        self._tables[key] = {"topic": topic, "type": type_name, "columns": columns, "fields": names, "rows": 0}
        for name in ("time", "stamp_ns", *names):
            (self._tmp / f"{key}.{name}").touch()

    def write(self, key: str, time_s: F64, stamp_ns: NDArray[np.int64], values: list[F64]) -> None:
        t = self._tables[key]
        t["rows"] += time_s.size
        for name, arr in zip(("time", "stamp_ns", *t["fields"]), (time_s, stamp_ns, *values), strict=True):
            with open(self._tmp / f"{key}.{name}", "ab") as f:
                f.write(np.ascontiguousarray(arr).tobytes())

    def finish(self, run: RunDescription) -> list[Path]:
        from piston_vib_ros.export.matfile import ColumnFile, MatWriter

        part = self._tmp / "out.mat"
        try:
            with open(part, "wb") as f:
                mat = MatWriter(f)
                names: set[str] = {"run", "parameters"}
                for key, t in self._tables.items():
                    st: dict[str, Any] = {"topic": t["topic"], "type": t["type"]}
                    st["time"] = ColumnFile(self._tmp / f"{key}.time", "<f8")
                    st["stamp_ns"] = ColumnFile(self._tmp / f"{key}.stamp_ns", "<i8")
                    for name in t["fields"]:
                        st[name] = ColumnFile(self._tmp / f"{key}.{name}", "<f8")
                    units = {name: c.unit for name, c in zip(t["fields"], t["columns"], strict=True)}
                    st["units"] = {"time": "s", "stamp_ns": "ns", **units}
                    st["names"] = {name: c.name for name, c in zip(t["fields"], t["columns"], strict=True)}
                    try:
                        mat.write(_mat_name(key, names), st)
                    except ValueError as exc:
                        raise ExportError(f"{t['topic']}: {exc}; export it as --format mf4 or csv") from None
                mat.write("run", {"source": run.source, "start_ns": np.int64(run.start_ns), "description": run.text()})
                if run.params:
                    mat.write("parameters", _mat_params(run.params[0]))
            os.replace(part, self.path)
        except OSError as exc:
            raise ExportError(f"cannot write {self.path}: {exc.strerror or exc}") from None
        finally:
            shutil.rmtree(self._tmp, ignore_errors=True)
        return [self.path]

    def abort(self) -> None:
        shutil.rmtree(self._tmp, ignore_errors=True)


def _mat_name(key: str, taken: set[str]) -> str:
    """A MATLAB variable name (<= 63 characters) for a table: the key, or its end if longer."""
    base = key if len(key) <= 60 else "t_" + key[-58:].lstrip("_")
    name, k = base, 2
    while name in taken:
        name, k = f"{base}_{k}", k + 1
    taken.add(name)
    return name


def _mat_params(rec: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {
        "model": rec["model"],
        "source": rec["source"],
        "valid_from_ns": np.int64(rec["valid_from_ns"]),
    }
    for k, v in rec["values"].items():
        out[k] = np.nan if v is None else v  # MATLAB has no null: derived values are NaN
    return out


def make_sink(fmt: str, path: Path) -> Sink:
    if fmt == "mf4":
        return MdfSink(path)
    if fmt == "csv":
        return CsvSink(path)
    if fmt == "mat":
        return MatSink(path)
    raise ExportError(f"unknown format {fmt!r}: one of {', '.join(FORMATS)}", usage=True)
