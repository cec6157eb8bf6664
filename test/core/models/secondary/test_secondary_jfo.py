"""jfo's film fraction solved with the pressure (`ReynoldsSolver.fill_step`, `jfo_scheme: mass_conserving`):
the complementarity, the limit of a short step, a closed form of starved transport, and the oil balance of
a step and of an engine cycle against the explicit scheme (docs/secondary.md, section 4.2)."""

from __future__ import annotations

import numpy as np
import pytest
from test_secondary_common import engine_samples

from piston_vib_core.models.secondary.film import DirectFilm
from piston_vib_core.models.secondary.periodic import close_cycle_block, engine_cycle
from piston_vib_core.models.secondary.presets import (
    LU2018_RPM,
    lu2018_params,
    lu2018_pressure_pa,
    moto_127cc_params,
    moto_127cc_pressure_model,
)
from piston_vib_core.models.secondary.reynolds import ReynoldsSolver
from piston_vib_core.models.secondary.stream import SecondaryStream

C = lu2018_params().clearance_m
MOTO_P = moto_127cc_pressure_model().pressure_pa
COARSE = {"grid_circumferential": 9, "grid_axial": 13}
STATE = (0.4 * C, -0.6 * C, 0.004, -0.002, 8.0)  # e_t, e_b [m], their rates [m/s], U [m/s]


def _solver(**kw: object) -> ReynoldsSolver:
    return ReynoldsSolver(lu2018_params(cavitation_model="jfo", **{**COARSE, **kw}))  # type: ignore[arg-type]


def _film(s: ReynoldsSolver, e_t: float, e_b: float) -> np.ndarray:
    return np.maximum(s.grid.film_at_nodes(e_t, e_b), s.h_floor)


def _march(s: ReynoldsSolver, steps: int, dt: float, theta: np.ndarray | None = None, u: float = STATE[4]):
    """fill_step along a skirt moving at STATE's rates; yields each step."""
    e_t, e_b, v_t, v_b, _ = STATE
    theta = np.ones(s.grid.n) if theta is None else theta
    for _ in range(steps):
        h0 = _film(s, e_t, e_b)
        e_t, e_b = e_t + dt * v_t, e_b + dt * v_b
        step = s.fill_step(theta, h0, e_t, e_b, u, dt)
        theta = step.theta
        yield step


@pytest.mark.parametrize("h_oil", [None, 2e-6])
def test_each_step_is_complementary_and_conserves_the_oil_it_moves(h_oil: float | None) -> None:
    s = _solver(oil_film_inlet_m=h_oil)
    free = ~s.grid.fixed
    for step in _march(s, 120, 2e-5):
        p, theta = step.pressure_pa, step.theta
        assert step.converged and step.negative == 0
        assert p.min() >= 0.0 and theta[free].min() >= 0.0 and theta.max() <= 1.0
        assert np.abs(p * (1.0 - theta)).max() == 0.0  # pressure only where the gap is full
        # oil into the free nodes across their boundary = the change of what they hold
        assert abs(step.inflow_m3 - step.storage_m3) < 1e-9 * step.throughput_m3
    assert theta[free].min() < 0.9  # the test reached cavitated nodes
    if h_oil is not None:  # starved: the interior just downstream of the inlet holds the inlet's layer
        assert theta[free & (s.grid.j == 1)].max() < 0.5


def test_a_short_step_gives_the_swift_stieber_film_of_the_stage_solve_to_first_order() -> None:
    s = _solver()
    e_t, e_b, v_t, v_b, u = STATE
    ref = s.solve(e_t, e_b, v_t, v_b, u, theta=np.ones(s.grid.n), basis=False).pressure_pa
    h0 = _film(s, e_t, e_b)
    errors = []
    for dt in (1e-6, 1e-7, 1e-8):
        step = s.fill_step(np.ones(s.grid.n), h0, e_t + dt * v_t, e_b + dt * v_b, u, dt)
        errors.append(float(np.abs(step.pressure_pa - ref).max() / ref.max()))
    assert errors[-1] < 1e-5
    assert errors[0] / errors[1] == pytest.approx(10.0, rel=0.05)
    assert errors[1] / errors[2] == pytest.approx(10.0, rel=0.05)


def test_a_starved_parallel_film_carries_the_inlet_layer_through_unchanged() -> None:
    """A centred straight skirt (h = c everywhere), sliding: no pressure, and the oil the inlet edge brings,
    U h_oil / 2 per unit width, fills every node to theta = h_oil / c once the liner has passed the skirt a
    few times; the implicit upwind transport reaches that state exactly."""
    h_oil = 0.3 * C
    for u in (6.0, -6.0):
        straight = {"skirt_profile": "none", "skirt_ovality_m": 0.0, "film_flow": "axial_only"}
        s = ReynoldsSolver(lu2018_params(cavitation_model="jfo", oil_film_inlet_m=h_oil, **straight, **COARSE))
        theta = np.ones(s.grid.n)
        h = _film(s, 0.0, 0.0)
        dt = 4.0 * s.grid.dz_m / abs(u)  # Courant number 4: stable, being implicit
        for _ in range(200):
            step = s.fill_step(theta, h, 0.0, 0.0, u, dt)
            theta = step.theta
        free = ~s.grid.fixed
        assert np.abs(theta[free] - h_oil / C).max() < 1e-9
        assert step.pressure_pa.max() == 0.0
        # the steady flux through the film: in at the inlet edge and out at the outlet edge, each U h_oil / 2 w
        width = float(s.grid.width_m[s.grid.j == 0].sum())
        assert step.throughput_m3 == pytest.approx(2.0 * dt * abs(u) * h_oil / 2.0 * width, rel=1e-9)


def test_a_closing_half_filled_gap_keeps_its_oil_only_in_the_mass_conserving_scheme() -> None:
    """Pure squeeze closing a half-filled gap: the nodes fill up and pressure forms. The explicit update
    overshoots theta = 1 and clips it (oil lost); solved with the pressure, the balance holds to round-off."""
    closing = (0.0, 0.0, 0.02, 0.02, 0.0)  # both ends towards thrust at 20 mm/s, no sliding
    balances = {}
    for scheme in ("mass_conserving", "explicit"):
        f = DirectFilm(lu2018_params(cavitation_model="jfo", jfo_scheme=scheme, **COARSE))
        f.theta = np.full(f.grid.n, 0.5)
        free = ~f.grid.fixed
        e, dt = 0.0, 2e-5
        while e < 0.7 * C:  # the thrust side's gap below half the clearance: its oil fills it
            f.stage1(e, e, *closing[2:])
            e += dt * closing[2]
            f.accept(dt, e, e, 0.0)
        f.stage1(e, e, *closing[2:])
        assert f.theta is not None and f.theta[free].max() == 1.0 and f.details().max_pressure_pa > 0.0
        assert f.oil_throughput_m3 > 0.0  # pressure pushes oil out across the edges
        balances[scheme] = abs(f.oil_residual_m3) / f.oil_throughput_m3
    assert balances["mass_conserving"] < 1e-12
    assert balances["explicit"] > 1e-3


def _one_cycle(scheme: str) -> dict[str, object]:
    p = lu2018_params(cavitation_model="jfo", jfo_scheme=scheme, **COARSE)
    ex = engine_cycle(LU2018_RPM, lu2018_pressure_pa, 360)
    stream = SecondaryStream(p)
    first = ex.cycle(0)
    stream.process(first.t_s, first.theta_rad, first.torque_n_m, first.omega_rad_s, first.pressure_pa)
    return close_cycle_block(stream, ex.cycle(1), 0)


@pytest.mark.slow
def test_an_engine_cycle_balances_its_oil_to_1e_6_of_the_throughput() -> None:
    """The issue's check on lu2018 (jfo, flooded, 9 x 13 nodes, the first cycle from rest): inflow - outflow -
    storage over the cycle within 1e-6 of the oil through the film; the explicit scheme misses it."""
    kept = _one_cycle("mass_conserving")
    assert kept["film_mass_balance_ratio"] is not None and kept["film_mass_balance_ratio"] < 1e-6
    lost = _one_cycle("explicit")
    assert lost["film_mass_balance_ratio"] is not None and lost["film_mass_balance_ratio"] > 1e-5
    # flooded, the two schemes move the skirt alike
    assert kept["fmep_pa"] == pytest.approx(lost["fmep_pa"], rel=0.01)
    assert kept["max_tilt_rad"] == pytest.approx(lost["max_tilt_rad"], rel=0.02)


def test_the_balance_is_reported_for_jfo_only() -> None:
    assert SecondaryStream(lu2018_params(cavitation_model="jfo", **COARSE)).cycles.mass_balance
    assert not SecondaryStream(lu2018_params(**COARSE)).cycles.mass_balance


def test_the_mass_conserving_stream_is_chunk_invariant_and_step_gives_process() -> None:
    """The film fraction, its step's end state and the oil balance are carried between calls: chunks of 1 and
    7 and one sample at a time by step() give the outputs of one call, bit for bit."""
    p = moto_127cc_params(cavitation_model="jfo", oil_film_inlet_m=8e-6, **COARSE)
    e = engine_samples(3000.0, 60.0, 2.0, MOTO_P, start_deg=-10.0)  # 2 deg samples: virtual points too
    n = e["t"].size

    def run(chunk: int) -> tuple[list[np.ndarray], SecondaryStream]:
        s = SecondaryStream(p)
        outs = []
        for i in range(0, n, chunk):
            j = min(n, i + chunk)
            o = s.process(e["t"][i:j], e["theta"][i:j], np.zeros(j - i), e["omega"][i:j], e["pressure"][i:j])
            outs.append(np.column_stack([o.fx_n, o.x_m, o.extra["tilt_rad"], o.extra["F_film_N"]]))
        return outs, s

    whole, ref = run(10**6)
    assert ref.film.oil_throughput_m3 > 0.0  # type: ignore[attr-defined]
    for chunk in (1, 7):
        part, s = run(chunk)
        np.testing.assert_array_equal(np.concatenate(part), whole[0], err_msg=f"chunks of {chunk}")
        assert s.film.oil_residual_m3 == ref.film.oil_residual_m3  # type: ignore[attr-defined]
        assert np.array_equal(s.film.theta, ref.film.theta)  # type: ignore[attr-defined]
    st = SecondaryStream(p)
    fx = [st.step(float(e["t"][i]), float(e["theta"][i]), 0.0, float(e["omega"][i]), float(e["pressure"][i]))[0]
          for i in range(n)]  # fmt: skip
    np.testing.assert_array_equal(np.array(fx), whole[0][:, 0])
