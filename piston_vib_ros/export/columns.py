"""Messages as table rows: the column names, units and values an export writes per topic.

Names come from the graph's contract (piston_vib_ros/topics.py): the Float64MultiArray layouts
name their own fields (`piston/force`: Fx_N, Fy_N; `piston/batch`, `crank/batch`,
`piston/secondary`: the rows' fields; `piston/cycle_summary`: its block's row, the slap events
after it are left out, their count and largest impact are columns of the row), JointState's
crank joint becomes theta_rad, omega_rad_s, torque_n_m (the batch input's
names), Vector3Stamped and WrenchStamped get the names their topic means (`piston/displacement`
x_m, y_m, z_m; `piston/velocity` vx_m_per_s, ...; `piston/wrench` Fx_N ... Tz_N_m). Units follow
from the names' suffixes (units.py). Any other type is flattened: every numeric field
by its path (`status.level`), a fixed list element by index; DiagnosticArray by status name and
key (`piston_dynamics: dynamics/samples_accepted`), numeric values only.

A row's time is the sample's own: the header stamp of a stamped message, the `t_s` column of a
batch row (the same clock as header stamps: the node takes it as the stamp), otherwise the
log time. The columns of a topic are fixed by its first messages; a later message with other
fields fills the columns it has (NaN in the rest) and its extra fields are counted as dropped.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from piston_vib_ros import topics
from piston_vib_ros.export.source import Group, TopicChunk
from piston_vib_ros.units import unit_of_label

F64 = NDArray[np.float64]
_VECTOR_NAMES = {
    topics.DISPLACEMENT_TOPIC: ("x_m", "y_m", "z_m"),
    topics.VELOCITY_TOPIC: ("vx_m_per_s", "vy_m_per_s", "vz_m_per_s"),
}
_WRENCH_NAMES = ("Fx_N", "Fy_N", "Fz_N", "Tx_N_m", "Ty_N_m", "Tz_N_m")
_WRENCH_FIELDS = ("force_x", "force_y", "force_z", "torque_x", "torque_y", "torque_z")
_FLOAT64_NAMES = {topics.ANGLE_TOPIC: "theta_rad", topics.TORQUE_TOPIC: "torque_n_m"}
_EXTRA_UNITS = {"variance_pa2": "Pa^2"}
JOINT_COLUMNS = (("position", "theta_rad"), ("velocity", "omega_rad_s"), ("effort", "torque_n_m"))


@dataclass(frozen=True)
class Column:
    name: str
    unit: str


@dataclass
class Rows:
    """A chunk's rows of one topic: time [ns since the epoch] and values by column name."""

    time_ns: NDArray[np.int64]
    values: dict[str, F64]

    def __len__(self) -> int:
        return int(self.time_ns.size)


def meaning(topic: str) -> str:
    """The contract's relative name a topic stands for ("" if none): /ns/piston/wrench -> piston/wrench."""
    for name in (*topics.INPUT_TOPICS, *topics.ALL_OUTPUT_TOPICS):
        if topic == "/" + name or topic.endswith("/" + name):
            return name
    return topics.DIAGNOSTICS_TOPIC if topic == topics.DIAGNOSTICS_TOPIC else ""


def _stamp(values: dict[str, NDArray[Any]]) -> NDArray[np.int64]:
    return np.asarray(values["sec"], np.int64) * 1_000_000_000 + np.asarray(values["nanosec"], np.int64)


def _matrix(values: dict[str, NDArray[Any]], name: str, n: int) -> F64:
    """A value field as (messages, count) float64."""
    if name not in values:
        return np.empty((n, 0))
    arr = np.asarray(values[name], np.float64)
    return arr.reshape(n, -1)


# -- per-type conversion of one layout group: (time per row, columns) ----------------------------
Converted = tuple[NDArray[np.int64], dict[str, F64], NDArray[np.intp]]  # time, columns, row -> message


def _joint_state(g: Group, log: NDArray[np.int64], ctx: TopicTable) -> Converted:
    n = g.index.size
    names = [str(x) for x in g.info.get("names", [])]  # type: ignore[attr-defined]
    cols: dict[str, F64] = {}
    for fld, crank_name in JOINT_COLUMNS:
        m = _matrix(g.values, fld, n)
        for k in range(min(m.shape[1], len(names))):
            crank = names[k] == ctx.joint_name or len(names) == 1
            cols[crank_name if crank else f"{names[k]}_{fld}"] = m[:, k]
    return _stamp(g.values), cols, np.arange(n)


def _float64(g: Group, log: NDArray[np.int64], ctx: TopicTable) -> Converted:
    name = _FLOAT64_NAMES.get(ctx.meaning, "data")
    return log[g.index], {name: np.asarray(g.values["data"], np.float64)}, np.arange(g.index.size)


def _fluid_pressure(g: Group, log: NDArray[np.int64], ctx: TopicTable) -> Converted:
    cols = {
        "pressure_pa": np.asarray(g.values["fluid_pressure"], np.float64),
        "variance_pa2": np.asarray(g.values["variance"], np.float64),
    }
    return _stamp(g.values), cols, np.arange(g.index.size)


def _vector3(g: Group, log: NDArray[np.int64], ctx: TopicTable) -> Converted:
    names = _VECTOR_NAMES.get(ctx.meaning, ("x", "y", "z"))
    cols = {name: np.asarray(g.values[axis], np.float64) for name, axis in zip(names, "xyz", strict=True)}
    return _stamp(g.values), cols, np.arange(g.index.size)


def _wrench(g: Group, log: NDArray[np.int64], ctx: TopicTable) -> Converted:
    cols = {name: np.asarray(g.values[f], np.float64) for name, f in zip(_WRENCH_NAMES, _WRENCH_FIELDS, strict=True)}
    return _stamp(g.values), cols, np.arange(g.index.size)


def _multi_array(g: Group, log: NDArray[np.int64], ctx: TopicTable) -> Converted:
    n = g.index.size
    dims = list(g.info.get("dims", []))  # type: ignore[call-overload]
    offset = int(g.info.get("data_offset", 0))  # type: ignore[call-overload]
    data = _matrix(g.values, "data", n)[:, offset:]
    labels = [str(d[0]) for d in dims]
    # a table in the first two dims (rows, fields); more dims after it (piston/cycle_summary's events) are
    # a second table the row layout does not cover
    fields = labels[1 if len(labels) >= 2 else 0].split(",") if labels else []
    if len(dims) >= 2 and len(fields) == int(dims[1][1]) and int(dims[0][1]) * len(fields) <= data.shape[1]:
        rows, width = int(dims[0][1]), len(fields)
    elif len(dims) == 1 and len(fields) == int(dims[0][1]) and len(fields) <= data.shape[1]:
        rows, width = 1, len(fields)
    else:  # no layout we know: one row per message, one column per element
        rows, width = 1, data.shape[1]
        fields = [f"data_{k}" for k in range(width)]
    table = data[:, : rows * width].reshape(n * rows, width)
    cols = {name: table[:, k].copy() for k, name in enumerate(fields)}
    owner = np.repeat(np.arange(n), rows)
    # a row's t_s is its stamp in seconds (the node's rule for batches), else the message's log time
    time = np.rint(cols["t_s"] * 1e9).astype(np.int64) if "t_s" in cols else np.repeat(log[g.index], rows)
    return time, cols, owner


_BULK: dict[str, Callable[[Group, NDArray[np.int64], TopicTable], Converted]] = {
    topics.TYPE_JOINT_STATE: _joint_state,
    topics.TYPE_FLOAT64: _float64,
    topics.TYPE_FLUID_PRESSURE: _fluid_pressure,
    topics.TYPE_VECTOR3_STAMPED: _vector3,
    topics.TYPE_WRENCH_STAMPED: _wrench,
    topics.TYPE_FLOAT64_MULTI_ARRAY: _multi_array,
}


# -- any other type: flattened message by message ------------------------------------------------
def _is_number(v: Any) -> bool:
    return (isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)) or isinstance(v, bool)


def _fields(msg: Any) -> list[str]:
    slots = getattr(msg, "__slots__", None)
    if slots:
        return [s for s in slots if not s.startswith("_")]
    return [k for k in vars(msg) if not k.startswith("_")] if hasattr(msg, "__dict__") else []


def _flatten(msg: Any, prefix: str, out: dict[str, float]) -> None:
    for name in _fields(msg):
        value = getattr(msg, name)
        path = f"{prefix}{name}"
        if _is_number(value):
            out[path] = float(value)
        elif isinstance(value, (list, tuple, np.ndarray)) or type(value).__name__ == "array":
            for k, item in enumerate(value):
                if _is_number(item):
                    out[f"{path}_{k}"] = float(item)
                elif _fields(item):
                    _flatten(item, f"{path}_{k}.", out)
        elif _fields(value) and name != "stamp":
            _flatten(value, f"{path}.", out)


def _flatten_diagnostics(msg: Any, out: dict[str, float]) -> None:
    for status in getattr(msg, "status", []):
        name = str(getattr(status, "name", ""))
        level = getattr(status, "level", 0)
        out[f"{name}/level"] = float(level[0] if isinstance(level, (bytes, bytearray)) else level)
        for kv in getattr(status, "values", []):
            try:
                value = float(kv.value)
            except (TypeError, ValueError):
                continue
            if math.isfinite(value):
                out[f"{name}/{kv.key}"] = value


def flatten_message(type_name: str, msg: Any) -> dict[str, float]:
    """Numeric leaves of a decoded message by path (the header stamp is the row's time, not a column)."""
    out: dict[str, float] = {}
    if type_name == topics.TYPE_DIAGNOSTIC_ARRAY:
        _flatten_diagnostics(msg, out)
    else:
        _flatten(msg, "", out)
    return out


def message_stamp_ns(msg: Any) -> int | None:
    stamp = getattr(getattr(msg, "header", None), "stamp", None)
    if stamp is None:
        return None
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


@dataclass
class TopicTable:
    """Turns a topic's chunks into rows with a fixed column set (the first messages' fields)."""

    topic: str
    type_name: str
    joint_name: str = topics.DEFAULT_JOINT_NAME
    columns: list[Column] | None = None
    dropped_fields: set[str] = field(default_factory=set)
    meaning: str = ""

    def __post_init__(self) -> None:
        self.meaning = meaning(self.topic)

    @property
    def bulk(self) -> bool:
        return self.type_name in _BULK

    def learn(self, chunk: TopicChunk) -> None:
        """Pass 1 for flattened types: every field any message has becomes a column."""
        names = [] if self.columns is None else [c.name for c in self.columns]
        seen = set(names)
        for msg in chunk.messages:
            for key in flatten_message(self.type_name, msg):
                if key not in seen:
                    seen.add(key)
                    names.append(key)
        self.columns = [Column(n, self._unit(n)) for n in names]

    def _unit(self, name: str) -> str:
        if name in _EXTRA_UNITS:
            return _EXTRA_UNITS[name]
        return unit_of_label(name) if self.bulk else ""

    def rows(self, chunk: TopicChunk) -> Rows:
        if self.bulk:
            time, cols = self._bulk_rows(chunk)
        else:
            time, cols = self._message_rows(chunk)
        if self.columns is None:
            self.columns = [Column(n, self._unit(n)) for n in cols]
        n = time.size
        values: dict[str, F64] = {}
        for c in self.columns:
            values[c.name] = cols.pop(c.name) if c.name in cols else np.full(n, np.nan)
        self.dropped_fields.update(cols)
        return Rows(time, values)

    def _bulk_rows(self, chunk: TopicChunk) -> tuple[NDArray[np.int64], dict[str, F64]]:
        convert = _BULK[self.type_name]
        parts = [(g, convert(g, chunk.log_time_ns, self)) for g in chunk.groups]
        if len(parts) == 1:
            return parts[0][1][0], parts[0][1][1]
        # several layouts in one chunk: rows back in file order, columns by name
        keys: list[str] = []
        for _, (_, cols, _) in parts:
            keys += [k for k in cols if k not in keys]
        order = np.argsort(np.concatenate([g.index[owner] for g, (_, _, owner) in parts]), kind="stable")
        time = np.concatenate([t for _, (t, _, _) in parts])[order]
        merged = {}
        for k in keys:
            merged[k] = np.concatenate(
                [cols[k] if k in cols else np.full(t.size, np.nan) for _, (t, cols, _) in parts]
            )[order]
        return time, merged

    def _message_rows(self, chunk: TopicChunk) -> tuple[NDArray[np.int64], dict[str, F64]]:
        n = len(chunk.messages)
        flat = [flatten_message(self.type_name, m) for m in chunk.messages]
        time = np.asarray(
            [
                s if (s := message_stamp_ns(m)) is not None else int(t)
                for m, t in zip(chunk.messages, chunk.log_time_ns.tolist(), strict=True)
            ],
            np.int64,
        ).reshape(n)
        keys: list[str] = [] if self.columns is None else [c.name for c in self.columns]
        for f in flat:
            keys += [k for k in f if k not in keys]
        return time, {k: np.array([f.get(k, np.nan) for f in flat], np.float64) for k in keys}
