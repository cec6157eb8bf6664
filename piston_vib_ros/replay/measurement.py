"""Bench measurement files as replay input: MDF4 or CSV channels mapped to the crank inputs.

    piston-vib replay --input FILE.mf4|FILE.csv --map theta_rad=CHANNEL[unit] torque_n_m=... \
        [omega_rad_s=...] [pressure_pa=...] [t_s=TIME_CHANNEL[unit]] -o OUT.mcap

Roles: theta_rad and torque_n_m are required, omega_rad_s (else derived from the angle) and
pressure_pa optional, t_s names the time channel (default: the MDF master of the angle's
channel group; in CSV the column named time, t, t_s, timestamp or Zeit, else the first one).
A unit in brackets overrides the file's; without either the value is refused (except time,
which is then seconds), so a trace in degrees is never taken for radians. Known units:
units.py (deg, rad, rpm, rad/s, bar, Pa, kPa, MPa, N m, N*m, ...).

MDF4 (asammdf, imported only here): channels by name (`NAME@GROUP` picks one of several
of the same name); physical values; a channel on another time base than the angle's is
interpolated linearly onto it; absolute time from the file's start time. CSV: delimiter
`,`, `;` or tab; units in the header (`p_cyl [bar]`, `p_cyl (bar)`) or in a second header
row; `;`-separated files may use a decimal comma; absolute time 0 + the time column.

Every problem is one MeasurementError line naming it (missing channel, unknown unit, a time
base that goes backwards, an unreadable file); `piston-vib replay` exits 2 with it. The
samples then go, as JointState and FluidPressure messages of a temporary MCAP file, through
the same replay (pipeline and writer) as a recording.
"""

from __future__ import annotations

import csv
import io
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from piston_vib_core.errors import PistonVibError
from piston_vib_ros import topics
from piston_vib_ros.units import UNITS, UnitError, normalise, to_si

ROLES = {"theta_rad": "angle", "omega_rad_s": "speed", "torque_n_m": "torque", "pressure_pa": "pressure", "t_s": "time"}
REQUIRED = ("theta_rad", "torque_n_m")
MDF_SUFFIXES = (".mf4", ".mdf", ".mf3", ".dat")
CSV_SUFFIXES = (".csv", ".txt", ".tsv")
_TIME_NAMES = ("time", "t", "t_s", "timestamp", "zeit", "time_s")
_SPEC = re.compile(r"^(?P<role>[A-Za-z_]+)=(?P<channel>.+?)(?:\[(?P<unit>[^\[\]]*)\])?$")


class MeasurementError(PistonVibError):
    """A measurement file or mapping that cannot be used (one line for the user)."""


@dataclass(frozen=True)
class Mapping:
    role: str
    channel: str
    unit: str | None  # None: take the file's


@dataclass
class Measurement:
    """Time-stamped SI samples of a measurement file."""

    stamp_ns: NDArray[np.int64]
    theta_rad: NDArray[np.float64]
    torque_n_m: NDArray[np.float64]
    omega_rad_s: NDArray[np.float64] | None = None
    pressure_pa: NDArray[np.float64] | None = None
    notes: list[str] = field(default_factory=list)  # conversions and interpolations made

    def __len__(self) -> int:
        return int(self.stamp_ns.size)


def parse_map(items: list[str]) -> dict[str, Mapping]:
    """`role=CHANNEL[unit]` items -> role: Mapping (raises MeasurementError)."""
    out: dict[str, Mapping] = {}
    for item in items:
        m = _SPEC.match(item.strip())
        if m is None:
            raise MeasurementError(f"--map {item!r}: expected ROLE=CHANNEL or ROLE=CHANNEL[unit]")
        role, channel, unit = m["role"], m["channel"].strip(), m["unit"]
        if role not in ROLES:
            raise MeasurementError(f"--map {item!r}: unknown role {role!r} (roles: {', '.join(ROLES)})")
        if role in out:
            raise MeasurementError(f"--map: {role} is mapped twice")
        if unit is not None:
            _factor(role, channel, unit)  # an unknown unit fails before the file is read
        out[role] = Mapping(role, channel, None if unit is None else unit.strip())
    missing = [r for r in REQUIRED if r not in out]
    if missing:
        raise MeasurementError(f"--map: {' and '.join(missing)} must be mapped (e.g. theta_rad=CA[deg])")
    return out


# A unit the channel's name ends with (time_ms, t_us, Zeit-ns, t.s): a time channel without a unit is
# seconds only when its name does not say otherwise.
_NAME_UNIT = re.compile(r"(?:^|[_\s.\-])(?P<unit>[a-zµ]+)$", re.IGNORECASE)


def _factor(role: str, channel: str, unit: str | None) -> float:
    quantity = ROLES[role]
    if unit is None or not normalise(unit):
        if quantity == "time":
            said = _NAME_UNIT.search(channel)
            if said and said["unit"].lower() in UNITS["time"] and said["unit"].lower() != "s":
                raise MeasurementError(
                    f"channel {channel!r} ({role}) has no unit but its name says {said['unit']}: give the unit, "
                    f"e.g. {role}={channel}[{said['unit'].lower()}] (without one, time is read as seconds)"
                )
            return 1.0
        raise MeasurementError(
            f"channel {channel!r} ({role}) has no unit: give one in --map, e.g. {role}={channel}"
            f"[{next(iter(UNITS[quantity]))}] (known: {', '.join(UNITS[quantity])})"
        )
    try:
        return to_si(quantity, unit)
    except UnitError as exc:
        raise MeasurementError(f"channel {channel!r} ({role}): {exc}") from None


def _check_time(t: NDArray[np.float64], what: str) -> None:
    if not np.isfinite(t).all():
        i = int(np.flatnonzero(~np.isfinite(t))[0])
        raise MeasurementError(f"{what}: time is not a number at sample {i}")
    back = np.flatnonzero(np.diff(t) < 0)
    if back.size:
        i = int(back[0])
        raise MeasurementError(
            f"{what}: time goes backwards at sample {i + 1} ({float(t[i])!r} s, then {float(t[i + 1])!r} s)"
        )


def read_measurement(path: str | os.PathLike[str], mapping: dict[str, Mapping]) -> Measurement:
    """The mapped channels of an MDF4 or CSV file as SI samples (raises MeasurementError)."""
    path = Path(path)
    if not path.is_file():
        raise MeasurementError(f"{path}: no such file")
    suffix = path.suffix.lower()
    if suffix in MDF_SUFFIXES:
        columns, start_ns, notes = _read_mdf(path, mapping)
    elif suffix in CSV_SUFFIXES:
        columns, start_ns, notes = _read_csv(path, mapping)
    else:
        raise MeasurementError(f"{path}: not a measurement file this reads (MDF: .mf4 .mdf; CSV: .csv .txt .tsv)")
    t = columns.pop("t_s")
    if t.size == 0:
        raise MeasurementError(f"{path}: the mapped channels hold no samples")
    stamp = start_ns + np.rint(t * 1e9).astype(np.int64)
    return Measurement(
        stamp,
        columns["theta_rad"],
        columns["torque_n_m"],
        columns.get("omega_rad_s"),
        columns.get("pressure_pa"),
        notes,
    )


# -- MDF4 ---------------------------------------------------------------------------------------
def _read_mdf(path: Path, mapping: dict[str, Mapping]) -> tuple[dict[str, NDArray[np.float64]], int, list[str]]:
    from asammdf import MDF

    try:
        mdf = MDF(path)
    except Exception as exc:  # asammdf reports broken files with assorted exceptions
        raise MeasurementError(f"{path}: not a readable MDF file ({exc})") from None
    notes: list[str] = []
    try:
        signals = {role: _mdf_signal(mdf, path, m) for role, m in mapping.items()}
        start = mdf.header.start_time
        start_ns = int(getattr(mdf.header, "abs_time", 0)) or int(start.timestamp() * 1e9)
    finally:
        mdf.close()
    master = signals["theta_rad"][0]  # the angle's time base; other channels are brought onto it
    base_name = f"{mapping['theta_rad'].channel} (its master)"
    base_t = master
    if "t_s" in signals:  # a channel whose values are the time, on the angle's base
        m = mapping["t_s"]
        t_master, t_values, t_unit = signals.pop("t_s")
        base_t = _on_master(t_master, t_values, master, path, m.channel, notes)
        base_t = base_t * _factor("t_s", m.channel, m.unit if m.unit is not None else t_unit)
        base_name = m.channel
    _check_time(base_t, f"{path}: channel {base_name!r}")
    out: dict[str, NDArray[np.float64]] = {"t_s": base_t}
    for role, (t, values, unit) in signals.items():
        m = mapping[role]
        factor = _factor(role, m.channel, m.unit if m.unit is not None else unit)
        out[role] = _on_master(t, values, master, path, m.channel, notes) * factor
        if factor != 1.0:
            notes.append(f"{m.channel} [{m.unit if m.unit is not None else unit}] -> {role}")
    return out, start_ns, notes


def _on_master(
    t: NDArray[np.float64], values: NDArray[np.float64], master: NDArray[np.float64], path: Path, name: str, notes: list
) -> NDArray[np.float64]:
    """`values` sampled at `t`, at the times `master` (linear; NaN outside: dropped and counted)."""
    if t.size == master.size and np.array_equal(t, master):
        return values
    _check_time(t, f"{path}: channel {name!r}")
    notes.append(f"{name} interpolated onto the angle's time base")
    return np.interp(master, t, values, left=np.nan, right=np.nan)


def _mdf_signal(mdf: object, path: Path, m: Mapping) -> tuple[NDArray[np.float64], NDArray[np.float64], str]:
    name, _, group = m.channel.partition("@")
    where = mdf.whereis(name)  # type: ignore[attr-defined]
    if not where:
        names = sorted({ch.name for g in mdf.groups for ch in g.channels})  # type: ignore[attr-defined]
        shown = ", ".join(names[:15]) + (f", ... ({len(names)} channels)" if len(names) > 15 else "")
        raise MeasurementError(f"{path}: no channel {name!r} ({m.role}); it has: {shown}")
    if group:
        if not group.isdigit() or int(group) not in {g for g, _ in where}:
            raise MeasurementError(f"{path}: channel {name!r} is not in group {group} (groups: {_groups(where)})")
        where = tuple(w for w in where if w[0] == int(group))
    elif len({g for g, _ in where}) > 1:
        raise MeasurementError(
            f"{path}: channel {name!r} is in several groups ({_groups(where)}): choose one as {name}@GROUP"
        )
    g, i = where[0]
    try:
        sig = mdf.get(name, group=g, index=i)  # type: ignore[attr-defined]
        values = np.asarray(sig.samples, np.float64)
    except (TypeError, ValueError) as exc:
        raise MeasurementError(f"{path}: channel {name!r} is not numeric ({exc})") from None
    except Exception as exc:
        raise MeasurementError(f"{path}: channel {name!r} cannot be read ({exc})") from None
    return np.asarray(sig.timestamps, np.float64), values, str(sig.unit or "")


def _groups(where: tuple[tuple[int, int], ...]) -> str:
    return ", ".join(str(g) for g in sorted({g for g, _ in where}))


# -- CSV ----------------------------------------------------------------------------------------
_UNIT_IN_NAME = re.compile(r"^(?P<name>.*?)\s*(?:\[(?P<b>[^\[\]]*)\]|\((?P<p>[^()]*)\))\s*$")


def _split_name(text: str) -> tuple[str, str]:
    m = _UNIT_IN_NAME.match(text.strip())
    if m is None:
        return text.strip(), ""
    return m["name"].strip(), (m["b"] if m["b"] is not None else m["p"]).strip()


def _is_number(text: str, decimal_comma: bool) -> bool:
    s = text.strip()
    if decimal_comma:
        s = s.replace(",", ".")
    try:
        float(s)
    except ValueError:
        return s == ""
    return True


def _read_csv(path: Path, mapping: dict[str, Mapping]) -> tuple[dict[str, NDArray[np.float64]], int, list[str]]:
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError:
        text = path.read_text(encoding="latin-1")  # bench software often writes ANSI code pages
    except OSError as exc:
        raise MeasurementError(f"{path}: cannot be read ({exc.strerror})") from None
    lines = text.splitlines()
    if not lines:
        raise MeasurementError(f"{path}: empty file")
    head = lines[0]
    delim = max((";", "\t", ","), key=head.count) if any(d in head for d in ";\t,") else ","
    rows = list(csv.reader(io.StringIO("\n".join(lines[:3])), delimiter=delim))
    decimal_comma = delim != "," and any("," in c for r in rows[1:] for c in r)
    names_units = [_split_name(c) for c in rows[0]]
    names = [n for n, _ in names_units]
    units = [u for _, u in names_units]
    skip = 1
    if len(rows) > 1 and rows[1] and not all(_is_number(c, decimal_comma) for c in rows[1]):
        units = [normalise(c) or u for c, u in zip(rows[1], units, strict=False)] + units[len(rows[1]) :]
        skip = 2
    notes: list[str] = []
    index = {n: k for k, n in enumerate(names)}
    lowered: dict[str, int] = {}
    for k, n in enumerate(names):
        lowered.setdefault(n.lower(), k)  # the first column of a name wins

    def column(m: Mapping) -> int:
        if m.channel in index:
            return index[m.channel]
        shown = ", ".join(names[:15]) + (", ..." if len(names) > 15 else "")
        raise MeasurementError(f"{path}: no column {m.channel!r} ({m.role}); it has: {shown}")

    cols = {role: column(m) for role, m in mapping.items()}
    if "t_s" not in cols:
        cols["t_s"] = next((lowered[n] for n in _TIME_NAMES if n in lowered), 0)
    body = "\n".join(lines[skip:])
    if not body.strip():  # numpy would warn and return nothing
        raise MeasurementError(f"{path}: no rows of numbers below the header")
    if decimal_comma:
        body = body.replace(",", ".")
    try:
        data = np.loadtxt(
            io.StringIO(body), delimiter=delim, usecols=sorted(set(cols.values())), ndmin=2, dtype=np.float64
        )
    except ValueError as exc:
        raise MeasurementError(f"{path}: not a table of numbers below the header ({exc})") from None
    where = {k: j for j, k in enumerate(sorted(set(cols.values())))}
    out: dict[str, NDArray[np.float64]] = {}
    for role, k in cols.items():
        m = mapping.get(role, Mapping(role, names[k], None))
        unit = m.unit if m.unit is not None else units[k]
        factor = _factor(role, names[k], unit)
        out[role] = data[:, where[k]] * factor
        if factor != 1.0:
            notes.append(f"{names[k]} [{unit}] -> {role}")
    _check_time(out["t_s"], f"{path}: column {names[cols['t_s']]!r}")
    return out, 0, notes


# -- as a crank recording -----------------------------------------------------------------------
def write_crank_bag(
    meas: Measurement, path: str | os.PathLike[str], joint_name: str = topics.DEFAULT_JOINT_NAME
) -> int:
    """The samples as crank/joint_state (and cylinder/pressure, each just before its sample).

    Log time = stamp. Returns the number of messages written.
    """
    from piston_vib_ros.bag import BulkWriter
    from piston_vib_ros.bag.cdr import encode_records, fluid_pressure_layout, joint_state_layout

    n = len(meas)
    has_omega = meas.omega_rad_s is not None
    js = joint_state_layout("", [joint_name], 1, 1 if has_omega else 0, 1).trimmed()
    block = 100_000
    written = 0
    with BulkWriter(path) as writer:
        jid = writer.add_channel("/" + topics.JOINT_STATE_TOPIC, topics.TYPE_JOINT_STATE)
        pid = (
            writer.add_channel("/" + topics.PRESSURE_TOPIC, topics.TYPE_FLUID_PRESSURE)
            if meas.pressure_pa is not None
            else 0
        )
        for lo in range(0, n, block):
            sl = slice(lo, min(n, lo + block))
            stamps = meas.stamp_ns[sl]
            k = stamps.size
            values: dict[str, object] = {
                "stamp_ns": stamps,
                "position": meas.theta_rad[sl],
                "effort": meas.torque_n_m[sl],
            }
            if has_omega:
                assert meas.omega_rad_s is not None
                values["velocity"] = meas.omega_rad_s[sl]
            rows = encode_records(js, jid, stamps, values)
            chans = [np.full(k, jid, np.uint16)]
            if meas.pressure_pa is not None:
                fp = fluid_pressure_layout("")
                prow = encode_records(
                    fp, pid, stamps, {"stamp_ns": stamps, "fluid_pressure": meas.pressure_pa[sl], "variance": 0.0}
                )
                rows = np.concatenate((prow, rows), axis=1)  # each sample: its pressure, then its JointState
                chans = [np.full(k, pid, np.uint16), chans[0]]
            size = rows.shape[1]
            starts = np.arange(k, dtype=np.int64)[:, None] * size
            offsets = starts if len(chans) == 1 else np.concatenate((starts, starts + prow.shape[1]), axis=1)
            times = np.repeat(stamps, len(chans))
            writer.write_records(rows.reshape(-1), offsets.reshape(-1), np.stack(chans, axis=1).reshape(-1), times)
            written += k * len(chans)
        if writer.error:
            raise MeasurementError(f"cannot write {path}: {writer.error}")
    return written


def describe(meas: Measurement) -> str:
    """One line: samples, span, rate."""
    n = len(meas)
    span = (int(meas.stamp_ns[-1]) - int(meas.stamp_ns[0])) * 1e-9 if n else 0.0
    rate = (n - 1) / span if span > 0 else math.nan
    return f"{n} samples over {span:.3f} s ({rate:,.0f} Hz)"
