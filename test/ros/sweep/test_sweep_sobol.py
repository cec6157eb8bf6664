"""Saltelli sweeps: the spec's refusals, the sample, Sobol indices against analytic values, sobol.csv, the report."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from sweep_util import environ, read_table, run_sweep, write_spec

from piston_vib_ros.sweep.cases import case_key
from piston_vib_ros.sweep.sampling import plan, saltelli_points
from piston_vib_ros.sweep.sobol import SOBOL_COLUMNS, read_sobol, sobol_indices
from piston_vib_ros.sweep.spec import SpecError, parse_spec

HERE = Path(".")
RANGES = {"step_force_n": {"from": 1.0, "to": 10.0}, "clearance_m": {"from": 1e-4, "to": 1e-3}}


def saltelli(n: int = 64, seed: int = 1, **changes: Any) -> Any:
    return parse_spec({"method": "exact", "vary": RANGES, "sample": {"kind": "saltelli", "n": n, "seed": seed},
                       **changes}, HERE)  # fmt: skip


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        (
            {"sample": {"kind": "saltelli", "n": 100}},
            "sample.n=100: saltelli sampling needs n a power of 2, at least 2 (64 or 128 would do)",
        ),
        (
            {"sample": {"kind": "saltelli", "n": 1}},
            "sample.n=1: saltelli sampling needs n a power of 2, at least 2 (2 would do)",
        ),
        ({"sample": {"kind": "saltelli"}}, "sample.n=None: saltelli sampling needs an integer n >= 1"),
        (
            {"vary": {**RANGES, "clearance_m": {"from": 1e-4, "to": 1e-3, "count": 4}}},
            "vary.clearance_m.count: does not apply to saltelli sampling (sample.n sets n (d + 2) cases for d "
            "quantities)",
        ),
        (
            {"vary": {**RANGES, "clearance_m": [1e-4, 2e-4]}},
            "vary.clearance_m: saltelli sampling needs a range {from: A, to: B}, not a list of values",
        ),
        (
            {"vary": {"clearance_m": RANGES["clearance_m"]}},
            "sample.kind=saltelli: Sobol indices need at least two varied quantities",
        ),
    ],
)
def test_a_bad_saltelli_spec_is_one_line_naming_it(changes: dict[str, Any], message: str) -> None:
    data = {"method": "exact", "vary": RANGES, "sample": {"kind": "saltelli", "n": 8}, **changes}
    with pytest.raises(SpecError) as err:
        parse_spec(data, HERE)
    assert str(err.value) == message and "\n" not in str(err.value)


def test_the_sample_is_salibs_saltelli_matrix_seeded_and_in_range() -> None:
    spec = saltelli(n=16, seed=3)
    points = saltelli_points(spec)
    assert len(points) == 16 * (2 + 2)  # n (d + 2): A, AB_1, AB_2, B per block
    f = np.array([p["step_force_n"] for p in points])
    c = np.array([p["clearance_m"] for p in points])
    assert f.min() >= 1.0 and f.max() <= 10.0 and c.min() >= 1e-4 and c.max() <= 1e-3
    # Saltelli's structure: AB_1 is A with the first column from B, AB_2 with the second.
    a, ab1, ab2, b = (np.array([[p["step_force_n"], p["clearance_m"]] for p in points[k::4]]) for k in range(4))
    assert np.array_equal(ab1[:, 0], b[:, 0]) and np.array_equal(ab1[:, 1], a[:, 1])
    assert np.array_equal(ab2[:, 0], a[:, 0]) and np.array_equal(ab2[:, 1], b[:, 1])
    assert [c.values for c in plan(spec)] == [c.values for c in plan(saltelli(n=16, seed=3))]
    assert [c.values for c in plan(spec)] != [c.values for c in plan(saltelli(n=16, seed=4))]
    assert len(plan(spec)) == len({case_key(p) for p in points})


def _rows(spec: Any, kpis: dict[str, Any]) -> dict[str, dict[str, str]]:
    rows = {}
    for values in saltelli_points(spec):
        row = {"status": "ok", **{k: repr(float(f(values))) for k, f in kpis.items()}}
        rows[case_key(values)] = row
    return rows


def test_indices_of_an_additive_function_are_its_variance_shares() -> None:
    """Y = u_f + 2 u_c over the unit ranges: S1 = ST = 1/5 and 4/5 (Var u = 1/12 each, weights 1 and 4)."""
    spec = saltelli(n=1024, seed=2)

    def unit(values: dict[str, float], q: str) -> float:
        low, high = RANGES[q]["from"], RANGES[q]["to"]
        return (values[q] - low) / (high - low)

    rows = _rows(spec, {"side_force_max_abs_n": lambda v: unit(v, "step_force_n") + 2 * unit(v, "clearance_m")})
    got = {r["quantity"]: r for r in sobol_indices(spec, rows) if r["kpi"] == "side_force_max_abs_n"}
    for q, share in (("step_force_n", 0.2), ("clearance_m", 0.8)):
        assert got[q]["S1"] == pytest.approx(share, abs=0.03) and got[q]["ST"] == pytest.approx(share, abs=0.03)
        assert 0 < got[q]["S1_conf"] < 0.1 and 0 < got[q]["ST_conf"] < 0.1
    # The KPIs this fake does not give are missing rows: no indices, and a note that says so.
    missing = [r for r in sobol_indices(spec, rows) if r["kpi"] == "eccentricity_mean"]
    assert all(
        r["S1"] is None and r["note"].startswith("4096 of 4096 sample rows failed or are missing") for r in missing
    )


def _by(records: list[dict[str, str]]) -> dict[tuple[str, str], dict[str, str]]:
    return {(r["kpi"], r["quantity"]): r for r in records}


@pytest.mark.slow
def test_a_saltelli_sweep_of_the_seed_model_reports_analytic_indices(
    tmp_path: Path, subprocess_env: dict[str, str]
) -> None:
    """Seed, step excitation: the side-force peak is step_force_n / 6 whatever the clearance, the mean
    eccentricity is the static displacement over the clearance whatever the step force. So each has
    S1 ~ ST ~ 1 for its own quantity and ST = 0 for the other."""
    spec = {"method": "exact", "samples": 400, "vary": RANGES, "sample": {"kind": "saltelli", "n": 64, "seed": 1}}
    out = tmp_path / "out"
    env = environ(subprocess_env)
    res = run_sweep(write_spec(tmp_path, spec), out, "--workers", "2", "--no-plots", env=env)
    assert res.returncode == 0, res.stderr
    assert "256 computed (256 ok, 0 failed)" in res.stdout and f"{out / 'sobol.csv'}" in res.stdout, res.stdout
    _, rows = read_table(out / "results.csv")
    assert len(rows) == 256
    records = read_sobol(out / "sobol.csv")
    assert list(records[0]) == list(SOBOL_COLUMNS)
    got = _by(records)
    for kpi, own, other in (("side_force_max_abs_n", "step_force_n", "clearance_m"),
                            ("eccentricity_mean", "clearance_m", "step_force_n")):  # fmt: skip
        mine, theirs = got[(kpi, own)], got[(kpi, other)]
        assert float(mine["S1"]) == pytest.approx(1.0, abs=0.1) and float(mine["ST"]) == pytest.approx(1.0, abs=0.1)
        assert abs(float(mine["ST"]) - 1.0) <= float(mine["ST_conf"])  # the exact value inside its interval
        assert abs(float(theirs["ST"])) < 1e-9 and abs(float(theirs["S1"])) < 1e-5
    assert all(r["note"] == "constant over the sample: no variance to apportion"
               for r in records if r["kpi"] == "lateral_displacement_mean_m")  # fmt: skip

    html = tmp_path / "report.html"
    rep = subprocess.run([sys.executable, "-m", "piston_vib_ros", "report", str(out), "-o", str(html)],
                         capture_output=True, text=True, env=env, timeout=120, check=False)  # fmt: skip
    assert rep.returncode == 0, rep.stderr
    page = html.read_text()
    assert "Sobol indices (first order S1, total ST" in page
    s1 = float(got[("side_force_max_abs_n", "step_force_n")]["S1"])
    assert f"{s1:.3f} +- " in page and page.count("Sobol indices of ") == 4  # the constant KPI has no figure
    assert not math.isnan(s1)
