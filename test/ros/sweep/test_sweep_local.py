"""`piston-vib sweep` on local worker processes, as a real subprocess: rows, failures, resume rules, plots."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from sweep_util import environ, read_table, run_sweep, write_spec

import piston_vib_core as pv
from piston_vib_core.results.kpis import MODEL_KPIS, kpis

pytestmark = pytest.mark.slow

SPEC = {
    "preset": "moto_127cc",
    "model": "squeeze",
    "method": "time",
    "samples": 1000,
    "periods": 2,
    "set": {"film_model": "full", "clearance_m": 200e-6, "viscosity_pa_s": 3e-5},
    "vary": {"rpm": [2000, 5000, 6000], "crank_radius_m": [0.025, 0.03, 0.2]},  # 0.2 m: longer than the rod
}


def test_sweep_writes_a_row_per_case_failures_included_and_resumes_nothing_twice(
    tmp_path: Path, subprocess_env: dict[str, str]
) -> None:
    env = environ(subprocess_env)
    spec_path, out = write_spec(tmp_path, SPEC), tmp_path / "out"
    res = run_sweep(spec_path, out, "--workers", "2", env=env)
    assert res.returncode == 0, res.stderr
    assert "9 computed (6 ok, 3 failed)" in res.stdout and "Traceback" not in res.stderr
    header, rows = read_table(out / "results.csv")
    assert header == ["case", "key", "rpm", "crank_radius_m", *MODEL_KPIS["squeeze"], "status", "reason", "seconds"]
    assert [int(r[0]) for r in rows] == list(range(9))  # plan order once finished
    base = pv.load_preset("moto_127cc", film_model="full", clearance_m=200e-6, viscosity_pa_s=3e-5)
    slaps = 0
    for row in rows:
        values = dict(zip(header, row, strict=True))
        rpm, crank = float(values["rpm"]), float(values["crank_radius_m"])
        if crank == 0.2:
            assert values["status"] == "failed" and "rod_length_m" in values["reason"], values
            assert all(values[k] == "" for k in MODEL_KPIS["squeeze"])
            continue
        assert values["status"] == "ok" and values["reason"] == "" and float(values["seconds"]) > 0
        ref = kpis(pv.solve(base.replace(crank_radius_m=crank), model="squeeze", method="time", periods=2,
                            samples_per_period=1000, rpm=rpm))  # fmt: skip
        assert {k: float(values[k]) for k in ref} == ref  # repr() round-trips: equal, not close
        slaps += int(values["slap_count"])
    assert slaps > 0
    resolved = yaml.safe_load((out / "spec.yaml").read_text())
    assert resolved["vary"] == {"rpm": [2000.0, 5000.0, 6000.0], "crank_radius_m": [0.025, 0.03, 0.2]}
    assert resolved["solve_method"] == "time" and resolved["base_params"]["clearance_m"] == 200e-6
    plots = sorted(p.name for p in (out / "plots").iterdir())
    assert plots == ["heatmap_rpm__crank_radius_m.png", "kpis_vs_crank_radius_m.png", "kpis_vs_rpm.png"]
    for name in plots:
        data = (out / "plots" / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 30_000

    before = (out / "results.csv").read_bytes()
    again = run_sweep(spec_path, out, "--workers", "2", "--no-plots", env=env)
    assert again.returncode == 0 and "9 from an earlier run, 0 computed" in again.stdout, again.stdout
    assert (out / "results.csv").read_bytes() == before

    retry = run_sweep(spec_path, out, "--workers", "2", "--no-plots", "--retry-failed", env=env)
    assert retry.returncode == 0 and "3 computed (0 ok, 3 failed)" in retry.stdout, retry.stdout
    assert len(read_table(out / "results.csv")[1]) == 9
    before = (out / "results.csv").read_bytes()

    changed = write_spec(tmp_path, {**SPEC, "vary": {**SPEC["vary"], "rpm": [2000, 5500, 6000]}}, "changed.yaml")
    res = run_sweep(changed, out, "--workers", "2", env=env)
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert "holds a sweep of another spec (changed: vary.rpm)" in res.stderr
    assert (out / "results.csv").read_bytes() == before


def test_seed_periodic_default_and_lhs_with_a_fixed_batch(tmp_path: Path, subprocess_env: dict[str, str]) -> None:
    spec = {
        "vary": {
            "clearance_m": {"from": 1e-4, "to": 1e-3, "scale": "log"},
            "oil_temperature_c": {"from": 20, "to": 120},
        },
        "sample": {"kind": "lhs", "n": 30, "seed": 3},
    }
    out = tmp_path / "out"
    # Through cli.main in a fresh interpreter, to see what the local path loads: never dask.
    code = (
        "import sys; from piston_vib_ros.cli import main; rc = main(sys.argv[1:]); "
        "print('dask loaded:', any(m.split('.')[0] in ('dask', 'distributed') for m in sys.modules)); sys.exit(rc)"
    )
    args = ["sweep", str(write_spec(tmp_path, spec)), "--out", str(out), "--workers", "2", "--batch", "7", "--no-plots"]
    res = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                         env=environ(subprocess_env), timeout=120, check=False)  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert "dask loaded: False" in res.stdout
    header, rows = read_table(out / "results.csv")
    assert len(rows) == 30 and {r[header.index("status")] for r in rows} == {"ok"}
    assert yaml.safe_load((out / "spec.yaml").read_text())["solve_method"] == "exact"  # periodic = seed's exact
    row = dict(zip(header, rows[11], strict=True))
    sol = pv.solve(pv.load_preset("seed_127cc", clearance_m=float(row["clearance_m"]),
                                  oil_temperature_c=float(row["oil_temperature_c"])), method="exact")  # fmt: skip
    assert float(row["lateral_displacement_mean_m"]) == kpis(sol)["lateral_displacement_mean_m"]
    assert not math.isnan(float(row["eccentricity_max_abs"]))


def test_squeeze_periodic_is_the_default_and_an_unconverged_case_is_a_failed_row(
    tmp_path: Path, subprocess_env: dict[str, str]
) -> None:
    spec = {
        "preset": "moto_127cc",
        "model": "squeeze",  # method: periodic, the default
        "samples": 1000,
        "vary": {"rpm": [2000, 5000], "max_cycles": [2, 200]},
    }
    out = tmp_path / "out"
    res = run_sweep(write_spec(tmp_path, spec), out, "--workers", "2", "--no-plots", env=environ(subprocess_env))
    assert res.returncode == 0, res.stderr
    assert "4 computed (2 ok, 2 failed)" in res.stdout, res.stdout
    header, rows = read_table(out / "results.csv")
    for row in rows:
        values = dict(zip(header, row, strict=True))
        if values["max_cycles"] == "2":
            assert values["status"] == "failed"
            assert values["reason"].startswith("no periodic steady state (cycles 2, change "), values["reason"]
            continue
        assert values["status"] == "ok", values["reason"]
        sol = pv.solve(pv.load_preset("moto_127cc"), model="squeeze", method="periodic", samples_per_period=1000,
                       rpm=float(values["rpm"]))  # fmt: skip
        assert sol.info["periodic"]["converged"]
        assert {k: float(values[k]) for k in kpis(sol)} == kpis(sol)


def test_local_engine_hands_back_a_dead_workers_batches_and_goes_on() -> None:
    """A worker dies while a batch runs and the next submit comes before the next poll: no error,
    the old pool's batch comes back lost (to retry), the new batch on a fresh pool with results."""
    import os
    import signal

    from sweep_util import wait_for

    from piston_vib_ros.sweep.cases import Case, CaseSettings
    from piston_vib_ros.sweep.engines import LocalEngine

    settings = CaseSettings("seed", "exact", "step", 400, 1, None, pv.PistonParams().to_dict())
    long_batch = [Case(i, f"k{i}", {"clearance_m": 1e-4 + 1e-6 * i}) for i in range(400)]
    engine = LocalEngine(2)
    engine.start()
    try:
        engine.submit(0, settings, long_batch)
        os.kill(engine.worker_pids()[0], signal.SIGKILL)
        pool = engine._pool
        wait_for(lambda: bool(getattr(pool, "_broken", False)), 20, "the pool to notice")  # stdlib private
        engine.submit(1, settings, long_batch[:3])
        back = {}
        wait_for(lambda: back.update({f.token: f for f in engine.poll(0.2)}) or len(back) == 2, 60, "both batches")
    finally:
        engine.close()
    assert back[0].lost and back[0].results is None
    assert back[1].results is not None and [r.status for r in back[1].results] == ["ok"] * 3
    assert engine.pools_started == 2
