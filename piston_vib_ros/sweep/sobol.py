"""DIR/sobol.csv of a saltelli sweep: first-order and total Sobol indices of each KPI per varied quantity.

The sample is SALib's Saltelli matrix (`sampling.saltelli_points`, rebuilt from the spec: it is seeded),
each row's KPI read from results.csv by the row's case key (a repeated row is one case). The indices are
`SALib.analyze.sobol.analyze` with its bootstrap confidence intervals (95 %, 100 resamples, seeded by the
spec's seed). A KPI with a failed case in the sample, or constant over it, gets no indices and a note
saying why (S1 and ST would be meaningless, not zero).

Columns: `kpi`, `quantity`, `S1`, `S1_conf`, `ST`, `ST_conf` (half-widths of the 95 % intervals), `note`.
"""

from __future__ import annotations

import csv
import io
import math
import os
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from piston_vib_ros.sweep.cases import case_key
from piston_vib_ros.sweep.sampling import saltelli_points
from piston_vib_ros.sweep.spec import SweepSpec

SOBOL_FILE = "sobol.csv"
SOBOL_COLUMNS = ("kpi", "quantity", "S1", "S1_conf", "ST", "ST_conf", "note")
CONF_LEVEL = 0.95
RESAMPLES = 100


def _kpi_value(row: Mapping[str, str] | None, kpi: str) -> float:
    if row is None or row.get("status") != "ok" or row.get(kpi, "") == "":
        return math.nan
    return float(row[kpi])


def sobol_indices(spec: SweepSpec, rows: Mapping[str, Mapping[str, str]]) -> list[dict[str, Any]]:
    """One record per (KPI, varied quantity): S1, S1_conf, ST, ST_conf (None with a note when not defined).

    `rows` maps a case key to its results.csv row (column -> text).
    """
    from SALib.analyze import sobol as sobol_analysis  # imported only by a saltelli sweep

    keys = [case_key(values) for values in saltelli_points(spec)]
    names = list(spec.varied)
    problem = {"num_vars": len(names), "names": names, "bounds": [[0.0, 1.0]] * len(names)}
    out: list[dict[str, Any]] = []
    for kpi in spec.kpi_names:
        y = np.array([_kpi_value(rows.get(k), kpi) for k in keys])
        note = ""
        failed = int(np.count_nonzero(~np.isfinite(y)))
        if failed:
            note = f"{failed} of {y.size} sample rows failed or are missing: no indices"
        elif float(np.ptp(y)) <= 1e-12 * max(1.0, float(np.max(np.abs(y)))):
            note = "constant over the sample: no variance to apportion"
        if note:
            out += [dict(kpi=kpi, quantity=q, S1=None, S1_conf=None, ST=None, ST_conf=None, note=note) for q in names]
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            res = sobol_analysis.analyze(
                problem,
                y,
                calc_second_order=False,
                num_resamples=RESAMPLES,
                conf_level=CONF_LEVEL,
                seed=int(spec.sample_seed or 0),
            )
        for j, q in enumerate(names):
            out.append(
                dict(
                    kpi=kpi,
                    quantity=q,
                    S1=float(res["S1"][j]),
                    S1_conf=float(res["S1_conf"][j]),
                    ST=float(res["ST"][j]),
                    ST_conf=float(res["ST_conf"][j]),
                    note="",
                )
            )
    return out


def _text(value: Any) -> str:
    return "" if value is None else repr(value) if isinstance(value, float) else str(value)


def write_sobol(path: Path, records: Sequence[Mapping[str, Any]]) -> None:
    """sobol.csv through a temporary file and an atomic rename (floats as repr)."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(SOBOL_COLUMNS)
    writer.writerows([_text(r[c]) for c in SOBOL_COLUMNS] for r in records)
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "w") as fh:
            fh.write(buf.getvalue())
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def read_sobol(path: Path) -> list[dict[str, str]]:
    """sobol.csv as column -> text mappings (the report reads it)."""
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))
