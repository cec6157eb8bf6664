"""The skirt film against closed forms and limits: docs/secondary.md section 8 (cases a, b, d, e, f)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_secondary_common import assert_jacobians_match_finite_differences, geometry_g, lu_periodic

from piston_vib_core.models.secondary.film import DirectFilm
from piston_vib_core.models.secondary.friction import rupture_film_fraction
from piston_vib_core.models.secondary.reynolds import squeeze_c0_n_s_per_m
from piston_vib_core.params import ParameterError

C, LS, R, MU = 50e-6, 0.0828, 0.055, 0.0056
C0 = 12 * math.pi * MU * R**3 / C**3 * (LS - 2 * R * math.tanh(LS / (2 * R)))
SLIDER = {"film_flow": "axial_only", "skirt_profile": "table", "skirt_profile_table": [[0.0, C], [LS, 0.0]]}


def film(**kw: object) -> DirectFilm:
    return DirectFilm(geometry_g(**{"cavitation_model": "none", **kw}))


def slider_pressure(z: np.ndarray, u: float = 10.0, k: float = 1.0, h0: float = C) -> np.ndarray:
    h_in = (1 + k) * h0
    h = h0 + k * h0 * (1 - z / LS)
    hm = 2 * h0 * h_in / (h0 + h_in)
    return 6 * MU * u * LS / (k * h0) * ((1 / h - 1 / h_in) - 0.5 * hm * (1 / h**2 - 1 / h_in**2))


def test_a_pure_squeeze_matches_c0_and_its_cavitated_shares() -> None:
    assert pytest.approx(3.58407e6, rel=1e-5) == C0
    assert squeeze_c0_n_s_per_m(0.02845, 0.030, 22e-6, 9.3094e-3) == pytest.approx(1.89896e6, rel=1e-5)
    out = film().stage1(0.0, 0.0, 0.01, 0.01, 0.0)
    f_h, m_h = out[0], out[1]
    assert f_h == pytest.approx(-C0 * 0.01, rel=0.01)  # production grid 17 x 25: 0.15 % low
    assert m_h == pytest.approx(f_h * (0.0373 - LS / 2), rel=1e-9)  # the load acts at mid-skirt
    assert out[2] + out[3] == pytest.approx(-C0, rel=0.01)  # the Jacobian: dF/de_p' = -C0
    gumbel = film(cavitation_model="gumbel").stage1(0.0, 0.0, 0.01, 0.01, 0.0)[0]
    assert gumbel / (-C0 * 0.01) == pytest.approx(0.5, abs=0.002)
    reynolds = film(cavitation_model="reynolds").stage1(0.0, 0.0, 0.01, 0.01, 0.0)[0]
    assert reynolds / (-C0 * 0.01) == pytest.approx(0.518, abs=0.002)  # regression (no closed form)


def test_b_inclined_slider_load_peak_and_diverging_gap() -> None:
    w_closed = 6 * MU * 10 * LS**2 / C**2 * (math.log(2.0) - 2.0 / 3.0)
    assert w_closed == pytest.approx(24399.8, rel=1e-5)
    f = film(**SLIDER, skirt_arc_rad=1.0)
    out = f.stage1(0.0, 0.0, 0.0, 0.0, 10.0)
    d = f.details()
    assert d.load_thrust_n == pytest.approx(w_closed * 2 * R * 1.0, rel=0.005)
    assert d.load_anti_n == pytest.approx(d.load_thrust_n, rel=1e-12) and abs(out[0]) < 1e-6 * d.load_thrust_n
    p = f._sol1.pressure_pa  # type: ignore[union-attr]
    z = f.grid.z
    assert p.max() == pytest.approx(4.6368e5, rel=0.002) and z[np.argmax(p)] == pytest.approx(2 * LS / 3, abs=1e-9)
    line = (f.grid.block == 0) & (f.grid.i == 0)
    np.testing.assert_allclose(p[line], slider_pressure(z[line]), rtol=0.01, atol=1e-3 * p.max())
    for cav in ("gumbel", "reynolds"):
        g = film(**SLIDER, skirt_arc_rad=1.0, cavitation_model=cav)
        g.stage1(0.0, 0.0, 0.0, 0.0, -10.0)
        assert g._sol1 is not None and np.all(g._sol1.pressure_pa == 0.0)  # diverging: no film pressure


def test_b_tilted_straight_skirt_is_the_same_slider_on_the_thrust_centre_line() -> None:
    beta = -C / LS
    p_tilt = geometry_g(cavitation_model="none", film_flow="axial_only", skirt_arc_rad=1.0)
    e_p = C - C - p_tilt.skirt_bottom_from_pin_m * beta
    e_t, e_b = e_p + p_tilt.skirt_top_from_pin_m * beta, e_p + p_tilt.skirt_bottom_from_pin_m * beta
    tilted = DirectFilm(p_tilt)
    tilted.stage1(e_t, e_b, 0.0, 0.0, 10.0)
    prof = film(**SLIDER, skirt_arc_rad=1.0)
    prof.stage1(0.0, 0.0, 0.0, 0.0, 10.0)
    line = (tilted.grid.block == 0) & (tilted.grid.i == 0)
    pt, pp = tilted._sol1.pressure_pa[line], prof._sol1.pressure_pa[line]  # type: ignore[union-attr]
    np.testing.assert_allclose(pt, pp, rtol=1e-9, atol=1e-9 * pp.max())


@pytest.mark.parametrize(("radius", "nodes", "ratio"), [(0.055, 17, 0.55), (0.2, 57, 0.87), (1.0, 289, 0.97)])
@pytest.mark.slow
def test_b_with_both_flows_the_pad_load_tends_to_the_one_dimensional_slider(
    radius: float, nodes: int, ratio: float
) -> None:
    f = film(**{**SLIDER, "film_flow": "both"}, skirt_arc_rad=1.0, piston_radius_m=radius, grid_circumferential=nodes)
    f.stage1(0.0, 0.0, 0.0, 0.0, 10.0)
    w_closed = 6 * MU * 10 * LS**2 / C**2 * (math.log(2.0) - 2.0 / 3.0)
    assert f.details().load_thrust_n / (w_closed * 2 * radius) == pytest.approx(ratio, abs=0.006)


@pytest.mark.parametrize("eps", [0.0, 0.5])
def test_e_one_flow_direction_gives_the_short_and_long_bearing(eps: float) -> None:
    short = math.pi * MU * R * LS**3 / C**3 * (1 + 2 * eps**2) / (1 - eps**2) ** 2.5
    long = 12 * math.pi * MU * R**3 * LS / C**3 * (1 - eps**2) ** -1.5
    assert math.pi * MU * R * LS**3 / C**3 == pytest.approx(4.39422e6, rel=1e-5)
    assert 12 * math.pi * MU * R**3 * LS / C**3 == pytest.approx(2.32663e7, rel=1e-5)
    f_ax = film(film_flow="axial_only").stage1(eps * C, eps * C, 0.01, 0.01, 0.0)[0]
    f_ci = film(film_flow="circumferential_only").stage1(eps * C, eps * C, 0.01, 0.01, 0.0)[0]
    assert f_ax == pytest.approx(-short * 0.01, rel=0.005)
    assert f_ci == pytest.approx(-long * 0.01, rel=0.005)
    assert short > C0 and long > C0  # C0 lies below both


def _orders(cav: str, grids: list[tuple[int, int]]) -> tuple[float, float]:
    fa, mc = [], []
    for nv, nz in grids:
        f = film(cavitation_model=cav, grid_circumferential=nv, grid_axial=nz, skirt_top_from_pin_m=LS / 2)
        fa.append(f.stage1(0.0, 0.0, 0.01, 0.01, 0.0)[0])
        mc.append(f.stage1(0.0, 0.0, 0.01 * LS / 2, -0.01 * LS / 2, 0.0)[1])
    order = [math.log2(abs(x[0] - x[1]) / abs(x[1] - x[2])) for x in (fa, mc)]
    return order[0], order[1]


@pytest.mark.slow
def test_f_mesh_convergence_order() -> None:
    oa, oc = _orders("none", [(17, 25), (33, 49), (65, 97)])
    assert oa >= 1.9 and oc >= 1.9
    ra, _ = _orders("reynolds", [(9, 13), (17, 25), (33, 49)])
    assert ra >= 1.0  # free boundary: first order at least (measured 1.58)


@pytest.mark.parametrize("cav", ["none", "reynolds"])
def test_d_per_sample_dissipation_identity(cav: str) -> None:
    """integral(h_f^3 |grad p|^2 / 12 mu dA) = -(F_h e_p' + M_h beta') - (U/2) integral(p dh_f/dz dA)."""
    p = geometry_g(cavitation_model=cav, grid_circumferential=33, grid_axial=49, skirt_arc_rad=1.0)
    f = DirectFilm(p)
    e_t, e_b, v_t, v_b, u = 0.3 * C, -0.5 * C, 0.01, -0.004, 8.0
    out = f.stage1(e_t, e_b, v_t, v_b, u)
    sol, g = f._sol1, f.grid
    assert sol is not None
    zt, ls = p.skirt_top_from_pin_m, p.skirt_length_m
    beta_dot = (v_t - v_b) / ls
    work = out[0] * (v_t - zt * beta_dot) + out[1] * beta_dot
    # independent quadrature: gradients at cell centres from their four nodes
    nv, nz = g.nv, g.nz
    diss = 0.0
    wedge = 0.0
    for b in range(g.n_blocks):
        sel = g.block == b
        pp = sol.pressure_pa[sel].reshape(nz, nv)
        vt = g.vt[sel].reshape(nz, nv)[0]
        z = g.z[sel].reshape(nz, nv)[:, 0]
        vc, zc = 0.5 * (vt[1:] + vt[:-1]), 0.5 * (z[1:] + z[:-1])
        dpx = (pp[:-1, 1:] + pp[1:, 1:] - pp[:-1, :-1] - pp[1:, :-1]) / (2 * R * g.dvt_rad)
        dpz = (pp[1:, :-1] + pp[1:, 1:] - pp[:-1, :-1] - pp[:-1, 1:]) / (2 * g.dz_m)
        hc = np.maximum(g.geom.film_m(vc[None, :], zc[:, None], e_t, e_b), p.film_min_thickness_m)
        diss += 2 * float(np.sum(hc**3 * (dpx**2 + dpz**2))) * R * g.dvt_rad * g.dz_m / (12 * MU)
        # wedge work: p at nodes times the analytic dh_f/dz (zero where the film is clipped)
        hn = g.geom.film_m(vt[None, :], z[:, None], e_t, e_b)
        dhdz = np.where(hn > p.film_min_thickness_m, (e_t - e_b) / ls * np.cos(vt)[None, :], 0.0)
        wedge += float(np.sum(pp * dhdz * g.weight[sel].reshape(nz, nv)))
    rhs = -work - 0.5 * u * wedge
    assert diss > 0 and diss / rhs == pytest.approx(1.0, abs=0.02)


def test_adjoint_jacobians_match_finite_differences() -> None:
    assert_jacobians_match_finite_differences(
        DirectFilm(geometry_g(cavitation_model="reynolds", skirt_profile="barrel", skirt_arc_rad=1.047))
    )


@pytest.mark.slow
def test_doubling_the_grid_moves_film_outputs_by_less_than_one_percent_of_their_cycle_maxima() -> None:
    """At states of the converged Lu cycle: 17 x 25 against 33 x 49 nodes per pad.

    The film moment about the pin is a small difference of the two pads' large moments (its cycle maximum is
    3 N m against a load of 12.7 kN at an arm of l_s / 2); at fixed states it is held to 1 % of that capacity,
    max |F_h| l_s / 2. Over a whole cycle docs/secondary.md section 8 reports the doubling for all three.
    """
    from piston_vib_core.models.secondary.presets import lu2018_params

    res = lu_periodic("direct", slap_metric="traverse_peak")  # the run test_secondary_lu2018 shares
    s = res.samples
    base = DirectFilm(lu2018_params())
    fine = DirectFilm(lu2018_params(grid_circumferential=33, grid_axial=49))
    idx = np.linspace(0, s["t_s"].size - 1, 16).astype(int).tolist()
    diffs = [0.0, 0.0, 0.0]
    for i in idx:
        args = tuple(
            float(s[k][i])
            for k in ("e_top_m", "e_bottom_m", "e_top_rate_m_per_s", "e_bottom_rate_m_per_s", "U_m_per_s")
        )
        a, b = base.stage1(*args), fine.stage1(*args)
        for n, j in enumerate((0, 1, 6)):
            diffs[n] = max(diffs[n], abs(a[j] - b[j]))
    f_max = float(np.abs(s["F_film_N"]).max())
    assert diffs[0] < 0.01 * f_max
    assert diffs[1] < 0.01 * f_max * LS / 2
    assert diffs[2] < 0.01 * float(np.abs(s["F_friction_viscous_N"]).max())


def test_film_fraction_downstream_of_a_rupture_is_the_flux_it_carries() -> None:
    """A diverging slider (h from C at the inlet to 2C): every interior node cavitates and carries the
    inlet's Couette flux, q_c = C / h, so the Couette shear is integral(C / h^2) against integral(1 / h):
    1/2 against ln 2 (cavitated_shear film_fraction against full)."""
    out = {}
    for shear in ("full", "film_fraction", "model"):
        f = film(**SLIDER, skirt_arc_rad=1.0, cavitation_model="reynolds", cavitated_shear=shear)
        f.stage1(0.0, 0.0, 0.0, 0.0, -10.0)  # the liner moves toward z = 0: inlet at the thin end z = LS
        out[shear] = f.details().friction_viscous_n
        if shear == "film_fraction":
            sol, g = f._sol1, f.grid
            assert sol is not None and np.all(sol.pressure_pa == 0.0)
            q = rupture_film_fraction(g, sol, -10.0)
            interior = ~g.fixed
            np.testing.assert_allclose(q[interior], C / sol.h_f_m[interior], rtol=1e-12)
            assert np.all(q[g.fixed] == 1.0) and 0.5 < q.min() < 0.55
    assert out["model"] == out["full"]  # reynolds: the default is the full film
    ratio = out["film_fraction"] / out["full"]
    assert ratio == pytest.approx(0.5 / math.log(2.0), rel=0.02)  # the edges' half cells hold q_c = 1
    # converging (U > 0): a full film, nothing cavitated, the same shear either way
    conv = [
        film(**SLIDER, skirt_arc_rad=1.0, cavitation_model="reynolds", cavitated_shear=s).stage1(0, 0, 0, 0, 10.0)[6]
        for s in ("full", "film_fraction")
    ]
    assert conv[0] == pytest.approx(conv[1], rel=1e-12) and conv[0] != 0.0  # (the full film's solve may be compiled)


def test_jfo_shear_follows_its_own_film_fraction_unless_told_full() -> None:
    out = {}
    for shear in ("model", "film_fraction", "full"):
        f = film(**SLIDER, skirt_arc_rad=1.0, cavitation_model="jfo", cavitated_shear=shear)
        f.theta = np.full(f.grid.n, 0.5)  # half-filled everywhere (the inlet edge is set by the solve)
        out[shear] = f.stage1(0.0, 0.0, 0.0, 0.0, -10.0)[6]
    assert out["model"] == out["film_fraction"]  # the default: jfo's own fraction
    assert abs(out["full"]) > 1.5 * abs(out["model"])


def test_the_table_refuses_the_film_fraction_it_cannot_hold() -> None:
    with pytest.raises(ParameterError, match="film_solver direct") as info:
        geometry_g(film_solver="table", cavitated_shear="film_fraction")
    assert info.value.key == "cavitated_shear"
