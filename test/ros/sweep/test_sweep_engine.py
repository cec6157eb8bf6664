"""`piston-vib sweep` of an engine, as a real subprocess: the inline-4 preset with one cylinder's clearance and
the firing order varied; its rows are the block's loads and every cylinder's KPIs, its plots and report
per cylinder too."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from mcap_util import run_cli
from sweep_util import environ, read_table, run_sweep, write_spec

import piston_vib_core as pv
from piston_vib_core.engine.shaking import OUTPUT_COLUMNS
from piston_vib_core.params_files import operating_point, preset_path
from piston_vib_core.results.kpis import engine_kpi_names, kpi_names

pytestmark = pytest.mark.slow

CLEARANCES = [40e-6, 80e-6]
ORDERS = ["1-3-4-2", "1-2-4-3"]
SPEC = {
    "preset": "lu2018_i4",
    "model": "squeeze",
    "samples": 360,
    "vary": {"firing_order": ORDERS, "cylinder_3.clearance_m": CLEARANCES},
}


def test_an_engine_sweep_gives_the_block_and_every_cylinder_per_case(
    tmp_path: Path, subprocess_env: dict[str, str]
) -> None:
    env = environ(subprocess_env)
    out = tmp_path / "out"
    res = run_sweep(write_spec(tmp_path, SPEC), out, "--workers", "2", env=env, timeout_s=600)
    assert res.returncode == 0, res.stderr
    assert "4 computed (4 ok, 0 failed)" in res.stdout
    header, rows = read_table(out / "results.csv")
    names = list(engine_kpi_names("squeeze", 4))
    assert header == ["case", "key", "firing_order", "cylinder_3.clearance_m", *names, "status", "reason", "seconds"]
    assert len(names) == 2 * len(OUTPUT_COLUMNS) + 4 * len(kpi_names("squeeze"))
    table = {(r[2], float(r[3])): dict(zip(header, r, strict=True)) for r in rows}
    assert set(table) == {(o, c) for o in ORDERS for c in CLEARANCES}

    # each row is the engine solve of its case (the core, called here without the sweep's plumbing) at the
    # preset's own speed and by the periodic method, as the sweep runs it
    rpm = operating_point(preset_path("lu2018_i4"))["rpm"]
    assert rpm == 1680.0
    for (order, clearance), row in table.items():
        params = pv.load_preset("lu2018_i4").replace(firing_order=order, **{"cylinder_3.clearance_m": clearance})
        block = pv.solve(params, model="squeeze", method="periodic", samples_per_period=360, rpm=rpm).engine.summary()
        for load in OUTPUT_COLUMNS:  # the loads that cancel are zero to rounding (1e-11 N): compared as zero
            assert float(row[f"peak_{load}"]) == pytest.approx(block["peak"][load], rel=1e-9, abs=1e-6)
            assert float(row[f"rms_{load}"]) == pytest.approx(block["rms"][load], rel=1e-9, abs=1e-6)
        for entry in block["per_cylinder"]:
            for kpi, value in entry["kpis"].items():
                assert float(row[f"cylinder_{entry['cylinder']}.{kpi}"]) == pytest.approx(value, rel=1e-9, abs=1e-15)

    def column(name: str, order: str) -> list[float]:
        return [float(table[order, c][name]) for c in CLEARANCES]

    # only cylinder 3 changed: its film differs, cylinder 1 is the same cylinder in both cases
    a, b = column("cylinder_3.min_film_m", ORDERS[0])
    assert abs(a - b) > 1e-6
    for kpi in kpi_names("squeeze"):
        first, second = column(f"cylinder_1.{kpi}", ORDERS[0])
        assert first == second, kpi
    # a flat-crank inline-4 fires either order on the same throws (0, 180, 180, 0): every load and every
    # cylinder's own cycle are the same, so the rows of the two orders agree
    for name in names:
        assert column(name, ORDERS[0]) == pytest.approx(column(name, ORDERS[1]), rel=1e-9, abs=1e-6), name
    assert all(math.isfinite(float(table[ORDERS[0], c]["peak_F_shake_z_N"])) for c in CLEARANCES)

    # plots: the block's figure and each cylinder's, per varied quantity, and the heat maps alike
    plots = sorted(p.name for p in (out / "plots").iterdir())
    for suffix in ["", *(f"_cylinder_{k}" for k in range(1, 5))]:
        assert f"kpis_vs_firing_order{suffix}.png" in plots and f"kpis_vs_cylinder_3.clearance_m{suffix}.png" in plots
        assert f"heatmap_firing_order__cylinder_3.clearance_m{suffix}.png" in plots

    # the report: every KPI against each varied quantity, the named levels on their axis
    page = tmp_path / "report.html"
    proc = run_cli("report", str(out), "-o", str(page))
    assert proc.returncode == 0, proc.stderr
    html = page.read_text()
    assert "an engine of 4 cylinders" in html
    assert "cylinder_3.min_film_m against cylinder_3.clearance_m" in html
    assert "firing_order (0: 1-3-4-2, 1: 1-2-4-3)" in html
    assert html.count(" against firing_order") >= len(names)
    assert np.isfinite([float(r[header.index("peak_T_reaction_N_m")]) for r in rows]).all()
