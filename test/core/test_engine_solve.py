"""solve() and `piston-vib solve` for an engine of several cylinders (issue 22)."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import piston_vib_core as pv
from piston_vib_core.engine.cylinder_layout import CylinderLayout
from piston_vib_core.engine.cylinder_pressure import CylinderPressureModel
from piston_vib_core.engine.kinematics import pin_force_n, torque_from_pin_force_n_m
from piston_vib_core.engine.shaking import ENGINE_COLUMNS
from piston_vib_core.engine_solve import solve_engine
from piston_vib_core.params_files import load_preset

EXE = Path(sys.prefix) / "bin" / "piston-vib"
ARRAYS = ("t_s", "theta_rad", "fx_n", "fy_n", "x_m", "y_m", "vx_m_per_s", "vy_m_per_s")


def assert_same_solution(a: pv.Solution, b: pv.Solution) -> None:
    for name in ARRAYS:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert a.extra.keys() == b.extra.keys()
    for name in a.extra:
        assert np.array_equal(a.extra[name], b.extra[name]), name
    assert (a.model, a.method, a.params, a.info, a.coefficients) == (
        b.model,
        b.method,
        b.params,
        b.info,
        b.coefficients,
    )


@pytest.mark.parametrize(("model", "method"), [("seed", "exact"), ("squeeze", "time"), ("squeeze", "periodic")])
@pytest.mark.filterwarnings("ignore::piston_vib_core.time_domain.SteadyStateWarning")  # 3 cycles: not converged
def test_one_cylinder_through_the_engine_path_is_the_single_cylinder_result_bit_for_bit(
    model: str, method: str, tmp_path: Path
) -> None:
    p = load_preset("moto_127cc", max_cycles=3)
    options = {"method": method, "harmonics": None, "periods": 2, "samples_per_period": 400, "heat_release_j": None}
    single = pv.solve(p, model=model, excitation="engine", rpm=3000.0, **options)
    through = solve_engine(p, pv.solve, model=model, excitation="engine", rpm=3000.0, **options)
    assert through.engine is not None and len(through.engine.cylinders) == 1
    assert_same_solution(through.engine.cylinders[0], single)
    assert_same_solution(through, single)
    single.write_csv(tmp_path / "single.csv")
    through.engine.cylinders[0].write_csv(tmp_path / "engine.csv")
    assert (tmp_path / "single.csv").read_bytes() == (tmp_path / "engine.csv").read_bytes()
    out = through.engine.outputs
    window = slice(single.t_s.size - 400, None)  # the KPI window: the steady cycle
    assert np.array_equal(out["T_reaction_N_m"], -single.extra["torque_n_m"][window])
    assert np.array_equal(out["F_side_sum_N"], single.fx_n[window])


def test_each_cylinder_is_its_own_single_solve_and_the_engine_sums_them_by_firing_phase() -> None:
    """An inline-4 (seed model, exact) with cylinder 2 under a smaller load and cylinder 3 on another
    clearance: every cylinder's solution equals a single solve of its parameters, the reaction torque is
    minus the sum of the crank torques from each cylinder's own pressure at its phase (evaluated here with
    the kinematics module's lumped-rod torque), and the side forces add up the same way."""
    n = 720
    p = load_preset(
        "seed_127cc",
        cylinders=4,
        firing_order="1-3-4-2",
        **{"cylinder_2.heat_release_j": 150.0, "cylinder_3.clearance_m": 0.3e-3},
    )
    sol = pv.solve(p, model="seed", excitation="engine", rpm=2400.0, samples_per_period=n)
    engine = sol.engine
    assert engine is not None and len(engine.cylinders) == 4
    for k, cylinder in enumerate(engine.cylinders, start=1):
        assert_same_solution(cylinder, pv.solve(p.cylinder(k), excitation="engine", rpm=2400.0, samples_per_period=n))
    assert engine.cylinders[2].params.clearance_m == 0.3e-3 and engine.cylinders[1].params.heat_release_j == 150.0
    layout = CylinderLayout.from_params(p)
    theta = engine.outputs["theta_rad"]
    assert np.allclose(theta, np.arange(n) * 4 * math.pi / n, rtol=0, atol=1e-12)
    omega = 2 * math.pi * 2400 / 60
    torque_sum = np.zeros(n)
    side_sum = np.zeros(n)
    for k in range(1, 5):
        own = p.cylinder(k)
        psi = theta - math.radians(layout.firing_phase_deg[k - 1])  # its cycle angle
        gas = (CylinderPressureModel(own.cylinder_params()).pressure_pa(psi) - own.crankcase_pressure_pa) * (
            math.pi * own.piston_radius_m**2
        )
        m_rec = own.mass_lateral_kg + own.rod_mass_ratio * own.rod_mass_kg
        fp = pin_force_n(gas, psi, omega, m_rec, own.crank_radius_m, own.rod_length_m)
        torque_sum += torque_from_pin_force_n_m(fp, psi, own.crank_radius_m, own.rod_length_m)
        lead = round((-layout.firing_phase_deg[k - 1]) * n / 720) % n
        side_sum += np.roll(engine.cylinders[k - 1].fx_n, -lead)
    scale = np.abs(torque_sum).max()
    np.testing.assert_allclose(engine.outputs["T_reaction_N_m"], -torque_sum, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(engine.outputs["F_side_sum_N"], side_sum, rtol=0, atol=1e-12 * np.abs(side_sum).max())
    summary = sol.summary()
    assert summary["params"] == p.to_dict() and summary["params"]["cylinder_3.clearance_m"] == 0.3e-3
    block = summary["engine"]
    for name in ENGINE_COLUMNS[2:]:
        values = engine.outputs[name]
        assert block["peak"][name] == float(np.abs(values).max())
        assert block["rms"][name] == pytest.approx(float(np.sqrt(np.mean(values**2))), rel=1e-12)
    assert [c["params_overridden"] for c in block["per_cylinder"]] == [
        {},
        {"heat_release_j": 150.0},
        {"clearance_m": 0.3e-3},
        {},
    ]
    assert block["per_cylinder"][2]["kpis"] == engine.cylinders[2].kpis()
    assert block["hardest_slap_cylinder"] is None  # the seed model has no slap
    json.dumps(summary)


def test_the_engine_refuses_the_step_and_a_grid_that_misses_a_firing_phase() -> None:
    p = load_preset("moto_v2_90")  # cylinder 2 fires 270 deg after cylinder 1
    with pytest.raises(ValueError, match=r"^excitation='step': an engine of 2 cylinders runs under the engine"):
        pv.solve(p, model="seed", excitation="step")
    with pytest.raises(ValueError, match=r"^samples_per_period=300: cylinder 2 fires 270 deg after the first.*of 8$"):
        pv.solve(p, model="seed", excitation="engine", samples_per_period=300)


def test_cli_writes_the_engine_files(tmp_path: Path, subprocess_env: dict[str, str]) -> None:
    out = tmp_path / "out"
    args = ["--preset", "lu2018_i4", "--model", "seed", "--samples", "720"]
    res = subprocess.run(
        [str(EXE), "solve", *args, "--out", str(out)], capture_output=True, text=True, env=subprocess_env, timeout=600
    )
    assert res.returncode == 0, res.stderr
    assert res.stdout.splitlines()[0] == "speed: 1680 rpm (preset lu2018_i4)"
    assert "engine: 4 cylinders, inline, firing 1-3-4-2 (throws 0, 180, 180, 0 deg); seed/exact" in res.stdout
    names = sorted(str(path.relative_to(out)) for path in out.rglob("*"))
    assert names == [
        "cylinder_1",
        "cylinder_1/solution.csv",
        "cylinder_2",
        "cylinder_2/solution.csv",
        "cylinder_3",
        "cylinder_3/solution.csv",
        "cylinder_4",
        "cylinder_4/solution.csv",
        "engine.csv",
        "engine.png",
        "summary.json",
    ]  # nothing partial left
    assert (out / "engine.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with open(out / "engine.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    assert tuple(rows[0]) == ENGINE_COLUMNS
    table = np.array(rows[1:], dtype=float)
    assert table.shape == (720, len(ENGINE_COLUMNS))
    expect = pv.solve(load_preset("lu2018_i4"), model="seed", rpm=1680.0, samples_per_period=720)
    assert expect.engine is not None
    for i, name in enumerate(ENGINE_COLUMNS):
        assert np.array_equal(table[:, i], expect.engine.outputs[name]), name  # repr round-trips
    summary = json.loads((out / "summary.json").read_text())
    assert summary["engine"]["firing_order"] == [1, 3, 4, 2] and summary["rpm"] == 1680.0
    assert set(summary["engine"]["peak"]) == set(ENGINE_COLUMNS[2:]) == set(summary["engine"]["rms"])
    single = (out / "cylinder_1" / "solution.csv").read_text().splitlines()
    assert single[0] == "t_s,theta_rad,Fx_N,Fy_N,x_m,y_m" and len(single) == 721


@pytest.mark.slow
def test_the_cylinder_with_the_widest_clearance_is_named_the_hardest_slapper() -> None:
    """The secondary model (the squeeze model does not slap on these engines): lu2018_i4 with cylinder 3 at
    80 um instead of 50 um; its slaps carry the most transverse kinetic energy, and summary.json says so."""
    p = load_preset("lu2018_i4", **{"cylinder_3.clearance_m": 80e-6})
    sol = pv.solve(p, model="secondary", method="time", periods=1, rpm=1680.0, samples_per_period=720)
    assert sol.engine is not None
    block = sol.summary()["engine"]
    energy = [c.kpis()["transverse_kinetic_energy_j"] for c in sol.engine.cylinders]
    assert energy[2] > 2 * max(energy[0], energy[1], energy[3]) > 0.0
    assert energy[0] == energy[1] == energy[3]  # equal cylinders: one solve, the same slaps
    assert (block["hardest_slap_cylinder"], block["hardest_slap_tied_with"]) == (3, [])
    assert block["hardest_slap_by"] == "transverse_kinetic_energy_j"
    cycle = block["per_cylinder"][2]["cycle"]  # the model's own cycle block, per cylinder
    assert len(cycle["slap_events"]) == block["per_cylinder"][2]["kpis"]["slap_count"] > 0
    json.dumps(block)


def test_an_engines_kpis_name_the_block_and_every_cylinder_with_their_units() -> None:
    from piston_vib_core.engine.shaking import OUTPUT_COLUMNS
    from piston_vib_core.results.kpis import engine_kpi_names, kpi_higher_is_worse, kpi_names, kpi_unit

    sol = pv.solve(pv.load_preset("lu2018_i4"), model="squeeze", rpm=1680.0, samples_per_period=360)
    assert sol.engine is not None
    values = sol.engine.kpis()
    names = engine_kpi_names("squeeze", 4)
    assert list(values) == list(names)
    summary = sol.summary()["engine"]
    for load in OUTPUT_COLUMNS:
        assert values[f"peak_{load}"] == summary["peak"][load] and values[f"rms_{load}"] == summary["rms"][load]
    for entry in summary["per_cylinder"]:
        assert {f"cylinder_{entry['cylinder']}.{k}": v for k, v in entry["kpis"].items()}.items() <= values.items()
    assert len(names) == 2 * len(OUTPUT_COLUMNS) + 4 * len(kpi_names("squeeze"))
    assert kpi_unit("peak_M_shake_x_N_m") == "N m" and kpi_unit("rms_F_side_sum_N") == "N"
    assert kpi_unit("cylinder_3.min_film_m") == "m" and kpi_unit("side_force_max_abs_n") == "N"
    assert not kpi_higher_is_worse("cylinder_2.min_film_m") and kpi_higher_is_worse("peak_F_shake_z_N")
    with pytest.raises(KeyError):
        kpi_unit("cylinder_3.nonsense")
