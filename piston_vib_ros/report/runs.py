"""Read a run for `piston-vib report`: a `solve` folder, a `sweep` folder or an MCAP recording.

- solve folder (summary.json + solution.csv): the last 720 deg against crank angle (inputs: the engine's
  cylinder pressure and crank torque from the run's parameters; outputs: forces, lateral motion and, for
  the secondary model, skirt ends, tilt, film and friction), slap events, the KPIs, validity warnings.
- sweep folder (spec.yaml + results.csv): each KPI against each varied quantity, the failed cases with
  their reasons.
- recording: read chunk by chunk (export/source.py, the exporters' reader): every series decimated to at
  most MAX_POINTS points as it streams (the page says so), never the whole file in memory; the last
  piston/cycle against crank angle, the cycle summaries' slaps and metrics, the last parameter record.
Anything unreadable raises RunError (one line; exit 2).
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from piston_vib_core.errors import PistonVibError
from piston_vib_core.params import DEFAULT_PRESET, ParameterError, from_mapping
from piston_vib_core.params_files import load_preset
from piston_vib_core.results.kpis import solve_kpi_names
from piston_vib_core.results.validity import ValidityMonitor
from piston_vib_ros import topics
from piston_vib_ros.report.content import F64, Figure, Report, Table, Trace, cycle_axis, fmt, with_gaps
from piston_vib_ros.report.units import engineering, label
from piston_vib_ros.resolution import coarse_note, gap_note, sample_spacing_deg, time_gaps

MAX_POINTS = 20_000  # per series of a recording, after decimation


class RunError(PistonVibError):
    """RUN cannot be reported (one line for the user)."""


def load_run(path: Path, preset: str | None = None) -> Report:
    if not path.exists():
        raise RunError(f"{path}: no such file or folder")
    if path.is_dir():
        if (path / "summary.json").is_file() and (path / "solution.csv").is_file():
            return solve_report(path, preset)
        if (path / "results.csv").is_file() and (path / "spec.yaml").is_file():
            return sweep_report(path, preset)
        raise RunError(
            f"{path}: neither a solve folder (summary.json, solution.csv) nor a sweep folder (spec.yaml, results.csv)"
        )
    return recording_report(path, preset)


# -- shared -------------------------------------------------------------------------------------------


def _series(name: str, x: F64, values: F64, breaks: np.ndarray | None = None) -> Trace:
    _, factor = engineering(name)
    y = np.asarray(values, np.float64) * factor
    if breaks is not None:
        x, y = with_gaps(x, y, breaks)
    return Trace(name, x, y)


def _figure(
    title: str, x_label: str, names: Sequence[str], x: F64, columns: Mapping[str, F64], **kw: Any
) -> Figure | None:
    present = [n for n in names if n in columns]
    if not present:
        return None
    units = {engineering(n)[0] for n in present}
    y_label = ", ".join(sorted(u for u in units if u)) or "-"
    breaks = kw.pop("breaks", None)
    traces = [_series(n, x, columns[n], breaks) for n in present]
    return Figure(title, x_label, f"[{y_label}]", traces, **kw)


def params_table(values: Mapping[str, Any], preset: str) -> Table:
    """The resolved parameters, those that differ from `preset` highlighted."""
    try:
        base = load_preset(preset).to_dict()
    except (ParameterError, OSError, ValueError) as exc:
        raise RunError(f"--preset {preset}: {exc}") from None
    rows, marks = [], []
    for name, value in values.items():
        unit, factor = engineering(name)
        shown = value * factor if isinstance(value, (int, float)) and not isinstance(value, bool) else value
        ref = base.get(name, "(not in the preset)")
        differs = name in base and not _same(value, ref)
        rows.append([name, fmt(shown), unit, fmt(value), fmt(ref)])
        marks.append(differs)
    n = sum(marks)
    return Table(f"Resolved parameters ({n} differ from preset {preset}, highlighted)",
                 ["parameter", "value", "unit", "SI value", f"preset {preset} (SI)"], rows, marks)  # fmt: skip


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        return math.isclose(float(a), float(b), rel_tol=1e-12, abs_tol=0.0)
    return bool(a == b)


def metrics_table(title: str, values: Mapping[str, Any]) -> Table:
    rows = []
    for name, value in values.items():
        if not isinstance(value, (int, float)) or isinstance(value, bool):
            continue
        unit, factor = engineering(name)
        rows.append([name, fmt(float(value) * factor), unit, fmt(float(value))])
    return Table(title, ["metric", "value", "unit", "SI value"], rows)


def slap_table(events: Sequence[Mapping[str, Any]]) -> Table:
    keys = ["crank_deg", "end", "side", "impact_velocity_m_per_s", "kinetic_energy_j", "t_s"]
    present = [k for k in keys if any(k in ev for ev in events)]
    header = [label(k) for k in present]
    rows = []
    for ev in events:
        row = []
        for k in present:
            v = ev.get(k, "")
            if isinstance(v, (int, float)) and not isinstance(v, bool) and k not in ("end", "side"):
                v = float(v) * engineering(k)[1]
            row.append(fmt(v))
        rows.append(row)
    return Table(f"Slap events ({len(events)})", header, rows, note="" if events else "no slap in this run")


def versions_table(made_by: str = "") -> Table:
    import platform
    from importlib import metadata

    rows = [["piston_vib_ros", _version("piston_vib_ros", metadata)], ["python", platform.python_version()]]
    for pkg in ("numpy", "scipy", "plotly", "mcap"):
        rows.append([pkg, _version(pkg, metadata)])
    if made_by:
        rows.append(["run made by", made_by])
    return Table("Versions (of this report's tools; the run's own where the run records them)", ["", "version"], rows)


def _version(pkg: str, metadata: Any) -> str:
    try:
        return str(metadata.version(pkg))
    except metadata.PackageNotFoundError:
        return "not installed"


def _validity(values: Mapping[str, Any], model: str, x: F64, y: F64, engine: bool) -> list[str]:
    try:
        params = from_mapping(dict(values))
    except (ParameterError, TypeError, ValueError):
        return []
    try:
        text = ValidityMonitor(params, model).update(x, y, engine)
    except (ValueError, KeyError):
        return []
    return [text] if text else []


# -- solve folder -------------------------------------------------------------------------------------

_OUTPUT_GROUPS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("Forces", ("Fx_N", "Fy_N", "F_side_N", "F_film_N", "F_contact_N")),
    ("Lateral motion", ("x_m", "e_top_m", "e_bottom_m")),
    ("Skirt tilt", ("tilt_rad",)),
    ("Thinnest film", ("h_min_m",)),
    ("Friction", ("F_friction_N",)),
    ("Friction power", ("P_friction_W",)),
)


def solve_report(folder: Path, preset: str | None) -> Report:
    try:
        summary = json.loads((folder / "summary.json").read_text())
        with open(folder / "solution.csv", newline="") as f:
            header = next(csv.reader(f))
        data = np.loadtxt(folder / "solution.csv", delimiter=",", skiprows=1, ndmin=2)
    except (OSError, ValueError, StopIteration) as exc:
        raise RunError(f"{folder}: unreadable solve output ({exc})") from None
    if data.shape[1] != len(header) or "theta_rad" not in header or not isinstance(summary, dict):
        raise RunError(f"{folder}/solution.csv: not a solve table (columns {', '.join(header[:6])} ...)")
    columns = {name: data[:, i] for i, name in enumerate(header)}
    model = str(summary.get("model", "seed"))
    report = Report(f"piston-vib solve: {model}, {summary.get('method', '')}", str(folder), "solve")
    theta = columns["theta_rad"]
    deg_all = np.degrees(theta)
    last = deg_all >= deg_all[-1] - 720.0  # the last 720 deg (all of a shorter run)
    cols = {k: v[last] for k, v in columns.items()}
    x, wraps = cycle_axis(cols["theta_rad"])
    spacing = float(np.median(np.diff(deg_all))) if deg_all.size > 1 else 0.0
    note = coarse_note(spacing)
    events = summary.get("slap_events") or (summary.get("cycle") or {}).get("slap_events") or []
    slap_x = [float(ev["crank_deg"]) % 720.0 for ev in events if "crank_deg" in ev]
    xl = "crank angle [deg CA]"
    engine = summary.get("excitation") == "engine"
    params = summary.get("params", {})
    if engine:
        inputs = _engine_inputs(params, cols["theta_rad"], float(summary.get("rpm", 0.0)))
        input_groups: tuple[tuple[str, tuple[str, ...]], ...] = (
            ("Input: cylinder pressure", ("pressure_pa",)),
            ("Input: crank torque", ("torque_n_m",)),
        )
        for title, names in input_groups:
            fig = _figure(title + " (from the run's parameters)", xl, names, x, inputs, breaks=wraps)
            if fig is not None:
                report.figures.append(fig)
    else:
        report.notes.append(f"excitation {summary.get('excitation', '?')}: no crank-angle inputs to show")
    for title, names in _OUTPUT_GROUPS:
        fig = _figure(title, xl, names, x, cols, breaks=wraps, events_x=slap_x, note=note)
        if fig is not None:
            report.figures.append(fig)
    report.tables.append(slap_table(events))
    report.tables.append(metrics_table("Cycle metrics (KPIs over the last period)", summary.get("kpis", {})))
    periodic = summary.get("periodic")
    if isinstance(periodic, dict) and not periodic.get("converged", True):
        report.warnings.append(
            f"periodic steady state not reached in {periodic.get('cycles')} cycles (change {periodic.get('change')})"
        )
    report.warnings += _validity(params, model, columns["x_m"], columns.get("y_m", columns["x_m"] * 0), engine)
    report.tables.append(params_table(params, preset or DEFAULT_PRESET))
    report.tables.append(versions_table())
    return report


def _engine_inputs(params: Mapping[str, Any], theta: F64, rpm: float) -> dict[str, F64]:
    from piston_vib_core.engine.cylinder_pressure import CylinderPressureModel
    from piston_vib_core.engine.piston_forces import CrankTrainModel, torque_from_pressure

    try:
        p = from_mapping(dict(params))
        pressure = CylinderPressureModel(p.cylinder_params()).pressure_pa(theta)
        omega = rpm * 2 * math.pi / 60
        torque = torque_from_pressure(CrankTrainModel.from_params(p), theta, omega, pressure)
    except (ParameterError, TypeError, ValueError):
        return {}
    return {"pressure_pa": np.asarray(pressure), "torque_n_m": np.asarray(torque)}


# -- sweep folder -------------------------------------------------------------------------------------


def sweep_report(folder: Path, preset: str | None) -> Report:
    from piston_vib_ros.sweep.spec import read_resolved

    try:
        spec = read_resolved((folder / "spec.yaml").read_text())
        with open(folder / "results.csv", newline="") as f:
            rows = list(csv.DictReader(f))
    except (OSError, ValueError, csv.Error) as exc:
        raise RunError(f"{folder}: unreadable sweep output ({exc})") from None
    if not isinstance(spec, dict) or not rows or "status" not in rows[0]:
        raise RunError(f"{folder}/results.csv: no sweep results")
    model = str(spec.get("model", "seed"))
    varied = [name for name in (spec.get("vary") or {})]
    cylinders = int((spec.get("base_params") or {}).get("cylinders", 1))
    kpis = [k for k in solve_kpi_names(model, cylinders) if k in rows[0]]
    ok = [r for r in rows if r["status"] == "ok"]
    failed = [r for r in rows if r["status"] != "ok"]
    engine = f" (an engine of {cylinders} cylinders)" if cylinders > 1 else ""
    report = Report(f"piston-vib sweep: {model}{engine}, {len(rows)} cases", str(folder), "sweep")
    for kpi in kpis:
        for q in varied:
            xs, x_label = _sweep_axis(q, [r.get(q) for r in ok])
            ys = np.array([_num(r.get(kpi)) for r in ok])
            trace = Trace(f"{kpi} ({len(ok)} cases)", xs, ys * engineering(kpi)[1], mode="markers")
            report.figures.append(Figure(f"{kpi} against {q}", x_label, label(kpi), [trace]))
    report.tables.append(
        Table(
            f"Failed cases ({len(failed)} of {len(rows)})",
            ["case", *varied, "reason"],
            [[r.get("case", ""), *(fmt(_num(r.get(q))) for q in varied), r.get("reason", "")] for r in failed],
            note="" if failed else "every case solved",
        )
    )
    table = metrics_table("KPIs over the sweep", {})
    for k in kpis:
        vals = [_num(r.get(k)) for r in ok]
        unit, factor = engineering(k)
        if vals:
            table.rows.append([f"{k} min / max", f"{min(vals) * factor:.6g} / {max(vals) * factor:.6g}", unit, ""])
    report.tables.append(table)
    if (folder / "sobol.csv").is_file():
        _sobol_part(report, folder / "sobol.csv")
    base = spec.get("params") or spec.get("set") or {}
    if isinstance(base, dict) and base:
        report.tables.append(params_table(base, preset or str(spec.get("preset") or DEFAULT_PRESET)))
    report.tables.append(versions_table())
    return report


def _sweep_axis(q: str, values: list[Any]) -> tuple[np.ndarray, str]:
    """A varied quantity's values as x and its axis label: numbers in engineering units, or the level's index
    for a quantity of named levels (firing_order, oil_grade, ...), the levels named in the label."""
    numbers = np.array([_num(v) for v in values])
    if np.isfinite(numbers).all():
        return numbers * engineering(q)[1], label(q)
    levels = list(dict.fromkeys(str(v) for v in values))
    index = np.array([float(levels.index(str(v))) for v in values])
    return index, f"{q} ({', '.join(f'{i}: {lv}' for i, lv in enumerate(levels))})"


def _sobol_part(report: Report, path: Path) -> None:
    """A saltelli sweep's Sobol indices: a bar figure per KPI (S1 and ST with their 95 % intervals), a table."""
    from piston_vib_ros.sweep.sobol import SOBOL_COLUMNS, read_sobol

    try:
        records = read_sobol(path)
    except (OSError, csv.Error, UnicodeDecodeError) as exc:
        raise RunError(f"{path}: unreadable ({exc})") from None
    if records and list(records[0]) != list(SOBOL_COLUMNS):
        raise RunError(f"{path}: not a table of Sobol indices (columns {', '.join(SOBOL_COLUMNS)})")
    by_kpi: dict[str, list[dict[str, str]]] = {}
    for r in records:
        by_kpi.setdefault(r.get("kpi", ""), []).append(r)
    for kpi, rs in by_kpi.items():
        if any(r.get("note") for r in rs):
            continue
        names = [r["quantity"] for r in rs]
        traces = [
            Trace(
                index,
                np.arange(len(rs), dtype=float),
                np.array([_num(r[index]) for r in rs]),
                mode="bars",
                categories=names,
                error=np.array([_num(r[f"{index}_conf"]) for r in rs]),
            )
            for index in ("S1", "ST")
        ]
        report.figures.append(Figure(f"Sobol indices of {kpi} (first order S1, total ST; 95 % intervals)",
                                     "varied quantity", "index [1]", traces))  # fmt: skip
    report.tables.append(
        Table(
            "Sobol indices (first order S1, total ST, +- half-width of the 95 % interval)",
            ["KPI", "quantity", "S1", "ST", "note"],
            [
                [
                    r.get("kpi", ""),
                    r.get("quantity", ""),
                    _pm(r.get("S1"), r.get("S1_conf")),
                    _pm(r.get("ST"), r.get("ST_conf")),
                    r.get("note", ""),
                ]
                for r in records
            ],
        )
    )


def _pm(value: Any, conf: Any) -> str:
    v, c = _num(value), _num(conf)
    return f"{v:.3f} +- {c:.3f}" if math.isfinite(v) else ""


def _num(text: Any) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        return math.nan


# -- recording ---------------------------------------------------------------------------------------

_SERIES_TOPICS: dict[str, tuple[str, ...]] = {
    topics.JOINT_STATE_TOPIC: ("theta_rad", "omega_rad_s", "torque_n_m"),
    topics.PRESSURE_TOPIC: ("fluid_pressure",),
    topics.DISPLACEMENT_TOPIC: ("x_m", "y_m"),
    topics.WRENCH_TOPIC: ("Fx_N", "Fy_N"),
    topics.SECONDARY_TOPIC: ("e_top_m", "e_bottom_m", "tilt_rad", "h_min_m", "F_friction_N"),
}


def recording_report(path: Path, preset: str | None) -> Report:
    from piston_vib_ros.bag.run_params import parse_params_metadata
    from piston_vib_ros.export.columns import TopicTable
    from piston_vib_ros.export.source import Recording, RecordingError

    try:
        rec = Recording(path)
    except (RecordingError, OSError) as exc:
        raise RunError(str(exc)) from None
    report = Report(f"recording {path.name}", str(path), "recording")
    with rec:
        by_meaning: dict[str, str] = {}
        for topic in rec.topics:
            for name in (*_SERIES_TOPICS, topics.CYCLE_TOPIC, topics.CYCLE_SUMMARY_TOPIC):
                if topic == "/" + name or topic.endswith("/" + name):
                    by_meaning.setdefault(name, topic)
        if not by_meaning:
            raise RunError(f"{path}: no topic of the piston_vib graph in this recording")
        stride = {m: max(1, math.ceil(rec.topics[t].message_count / MAX_POINTS)) for m, t in by_meaning.items()}
        kept: dict[str, dict[str, list[F64]]] = {m: {} for m in by_meaning}
        seen = dict.fromkeys(by_meaning, 0)
        extremes = {"x_m": 0.0, "y_m": 0.0}
        last_cycle: tuple[list[str], F64] | None = None
        summaries: list[dict[str, float]] = []
        spacings: list[float] = []  # crank angle between samples [deg], per joint-state chunk
        slaps: list[dict[str, float]] = []
        tables = {m: TopicTable(t, rec.topics[t].type_name) for m, t in by_meaning.items()}
        wanted = {t: m for m, t in by_meaning.items()}
        try:
            for chunk in rec.chunks(wanted):
                meaning = wanted[chunk.topic]
                if meaning == topics.CYCLE_TOPIC:
                    last_cycle = _last_cycle(chunk) or last_cycle
                    continue
                if meaning == topics.CYCLE_SUMMARY_TOPIC:
                    s, e = _summaries(chunk)
                    summaries += s
                    slaps += e
                    continue
                rows = tables[meaning].rows(chunk)
                n = len(rows)
                if meaning == topics.JOINT_STATE_TOPIC and "theta_rad" in rows.values and n > 1:
                    spacings.append(sample_spacing_deg(np.degrees(rows.values["theta_rad"])))  # before decimation
                if meaning == topics.DISPLACEMENT_TOPIC:
                    for k in extremes:
                        if k in rows.values and n:
                            extremes[k] = max(extremes[k], float(np.nanmax(np.abs(rows.values[k]))))
                step = stride[meaning]
                take = (np.arange(n) + seen[meaning]) % step == 0
                seen[meaning] += n
                store = kept[meaning]
                store.setdefault("t", []).append(rows.time_ns[take])
                for name, col in rows.values.items():
                    store.setdefault(name, []).append(col[take])
        except RecordingError as exc:
            raise RunError(str(exc)) from None
        records = rec.params_records()
        t0 = rec.start_ns
    decimated = [m for m in by_meaning if stride[m] > 1 and m in _SERIES_TOPICS]
    if decimated:
        report.notes.append(
            "decimated for display: "
            + ", ".join(f"{by_meaning[m]} every {stride[m]}th message" for m in decimated)
            + f" (at most {MAX_POINTS} points per series; the file holds them all)"
        )
    xl = "time [s]"
    finite = [d for d in spacings if math.isfinite(d)]
    spacing = float(np.median(finite)) if finite else math.nan
    for meaning, names in _SERIES_TOPICS.items():
        if meaning not in kept or "t" not in kept[meaning]:
            continue
        store = kept[meaning]
        if not store:
            continue
        cols = {k: np.concatenate(v) for k, v in store.items()}
        t = (cols.pop("t") - t0) * 1e-9
        if meaning == topics.PRESSURE_TOPIC and "fluid_pressure" in cols:
            cols["pressure_pa"] = cols.pop("fluid_pressure")
            names = ("pressure_pa",)
        title = ("Input: " if meaning in topics.INPUT_TOPICS else "Output: ") + by_meaning[meaning]
        gaps = time_gaps(t)
        note = "; ".join(n for n in (gap_note(t, gaps), coarse_note(spacing)) if n)
        fig = _figure(title, xl, [n for n in names if n != "theta_rad"], t, cols, breaks=gaps, note=note)
        if fig is not None:
            report.figures.append(fig)
    if last_cycle is not None:
        fields, table = last_cycle
        cyc = {f: table[:, i] for i, f in enumerate(fields)}
        if "crank_deg" in cyc:
            x = cyc["crank_deg"]
            slap_x = [float(ev["crank_deg"]) % 720.0 for ev in slaps if "crank_deg" in ev]
            for title, names in _OUTPUT_GROUPS:
                fig = _figure(f"Last cycle ({topics.CYCLE_TOPIC}): {title}", "crank angle [deg CA]", names, x, cyc,
                              events_x=slap_x, note=coarse_note(sample_spacing_deg(x)))  # fmt: skip
                if fig is not None:
                    report.figures.append(fig)
    report.tables.append(slap_table(slaps))
    if summaries:
        report.tables.append(metrics_table(f"Cycle metrics (last of {len(summaries)} cycle summaries)", summaries[-1]))
    values: dict[str, Any] = {}
    model, source = "", ""
    if records:
        run = parse_params_metadata(records[-1])
        values, model, source = run.values, run.model, run.source
        report.warnings += _validity(values, model, np.array([extremes["x_m"]]), np.array([extremes["y_m"]]),
                                     topics.PRESSURE_TOPIC in by_meaning)  # fmt: skip
        report.tables.append(params_table(values, preset or DEFAULT_PRESET))
    else:
        report.notes.append("the recording holds no piston_vib.params record: parameters unknown")
    report.tables.append(versions_table(f"{source} ({model})" if source else ""))
    return report


def _last_cycle(chunk: Any) -> tuple[list[str], F64] | None:
    for g in reversed(chunk.groups):
        dims = g.info.get("dims") or []
        if len(dims) >= 2 and "data" in g.values:
            rows, width = int(dims[0][1]), int(dims[1][1])
            label_text = dims[1][0].decode() if isinstance(dims[1][0], bytes) else str(dims[1][0])
            data = np.asarray(g.values["data"], np.float64)[-1]
            return label_text.split(","), data[: rows * width].reshape(rows, width)
    return None


def _summaries(chunk: Any) -> tuple[list[dict[str, float]], list[dict[str, float]]]:
    from piston_vib_ros.replay.secondary_outputs import parse_cycle_summary

    out: list[dict[str, float]] = []
    events: list[dict[str, float]] = []
    for g in chunk.groups:
        dims = g.info.get("dims") or []
        labels = [d[0].decode() if isinstance(d[0], bytes) else str(d[0]) for d in dims]
        sizes = [int(d[1]) for d in dims]
        for data in np.asarray(g.values.get("data", np.empty((0, 0))), np.float64):
            try:
                s, e = parse_cycle_summary(labels, sizes, data)
            except ValueError:
                continue
            out.append(s)
            events += e
    return out, events
