"""Newton-Euler of the secondary motion: kinematics, rod terms, the squeeze-model limit (docs/secondary.md s. 3)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_secondary_common import engine_samples, geometry_g

import piston_vib_core as pv
from piston_vib_core.engine.piston_forces import CrankTrainModel, forces_from_pressure, forces_from_torque, kinematics
from piston_vib_core.models.secondary.dynamics import (
    MassProperties,
    crank_train,
    drive_terms,
    primary_kinematics,
    rod_lateral_mass_kg,
    rod_side_force_n,
)
from piston_vib_core.models.secondary.point_drive import PointDrive
from piston_vib_core.models.secondary.presets import lu2018_params, moto_127cc_params, moto_127cc_pressure_model
from piston_vib_core.models.secondary.stream import SecondaryStream
from piston_vib_core.models.squeeze import SqueezeStream


def test_kinematics_with_pin_offset_against_finite_differences() -> None:
    p = lu2018_params(pin_offset_m=1.5e-3)
    w0, al = 150.0, 400.0  # varying speed

    def theta(t: np.ndarray) -> np.ndarray:
        return 0.3 + w0 * t + 0.5 * al * t * t

    t = np.linspace(0.0, 0.05, 2001)
    dt = 1e-6
    k = primary_kinematics(p, theta(t), w0 + al * t, al)
    ys = [primary_kinematics(p, theta(t + s * dt), w0 + al * (t + s * dt), al) for s in (-1, 1)]
    u_fd = (ys[1].y_pin_m - ys[0].y_pin_m) / (2 * dt)
    a_fd = (ys[1].y_pin_m - 2 * k.y_pin_m + ys[0].y_pin_m) / dt**2
    phi = np.arcsin(k.sin_phi)
    phis = [np.arcsin(y.sin_phi) for y in ys]
    np.testing.assert_allclose(k.u_m_per_s, u_fd, rtol=1e-6, atol=1e-6 * np.abs(u_fd).max())
    np.testing.assert_allclose(k.a_pin_m_per_s2, a_fd, rtol=1e-3, atol=1e-3 * np.abs(a_fd).max())
    np.testing.assert_allclose(k.phi_dot_rad_s, (phis[1] - phis[0]) / (2 * dt), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(k.phi_ddot_rad_s2, (phis[1] - 2 * phi + phis[0]) / dt**2, rtol=1e-3, atol=1e-2 * w0)
    # L sin(phi) = rc sin(th) + d_p
    np.testing.assert_allclose(p.rod_length_m * k.sin_phi, p.crank_radius_m * np.sin(theta(t)) + 1.5e-3, atol=1e-15)


def test_without_offset_the_core_kinematics() -> None:
    p = lu2018_params()
    th = np.linspace(-2 * math.pi, 2 * math.pi, 721)
    k = primary_kinematics(p, th, 176.0, 50.0)
    model = CrankTrainModel.from_params(pv.from_mapping({"crank_radius_m": 0.072, "rod_length_m": 0.223}))
    core = kinematics(model, th, 176.0, 50.0)
    np.testing.assert_allclose(k.y_pin_m, core.y_pin_m, rtol=1e-14)
    np.testing.assert_allclose(k.u_m_per_s, core.v_pin_m_per_s, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(k.a_pin_m_per_s2, core.a_pin_m_per_s2, rtol=1e-10, atol=1e-9)


@pytest.mark.parametrize("pin_offset_m", [0.0, 1.5e-3, -0.8e-3])
def test_point_drive_gives_the_vectorised_drive_terms_bit_for_bit(pin_offset_m: float) -> None:
    """step()'s plain-float drive (point_drive) against primary_kinematics + drive_terms + forces_from_torque."""
    p = moto_127cc_params(pin_offset_m=pin_offset_m)
    rng = np.random.default_rng(7)
    n = 4000
    th = rng.uniform(-4 * math.pi, 4 * math.pi, n)
    th[:8] = [0.0, math.pi, -math.pi, 0.5 * math.pi, 1e-12, -1e-9, 2 * math.pi, 3.0]  # dead centres and near them
    w = rng.uniform(-50.0, 900.0, n)
    al = rng.uniform(-2e4, 2e4, n)
    gas = rng.uniform(-2e3, 4e4, n)
    torque = rng.uniform(-80.0, 150.0, n)
    mass = MassProperties.from_params(p)
    kin_crank, torque_crank = crank_train(p), crank_train(p, pin_offset=False)
    kin = primary_kinematics(p, th, w, al, kin_crank)
    drv = drive_terms(p, mass, kin, gas)
    fg = forces_from_torque(torque_crank, th, w, torque, al).gas_force_n
    pd = PointDrive(p, mass, kin_crank, torque_crank)
    sn, cs = np.sin(th).tolist(), np.cos(th).tolist()
    got = np.array([pd.drive(sn[i], cs[i], float(w[i]), float(al[i]), float(gas[i])) for i in range(n)])
    want = np.column_stack([drv.force_n, drv.moment_n_m, drv.tan_phi, drv.u_m_per_s, drv.m12_kg_m,
                            kin.a_pin_m_per_s2, drv.rod_side_force_n, kin.y_pin_m])  # fmt: skip
    np.testing.assert_array_equal(got, want)
    got_fg = [pd.gas_from_torque(sn[i], cs[i], float(w[i]), float(al[i]), float(torque[i])) for i in range(n)]
    np.testing.assert_array_equal(np.array(got_fg), fg)


def test_rod_terms_in_their_limits() -> None:
    th = np.linspace(0, 4 * math.pi, 361)
    at_pin = lu2018_params(rod_mass_ratio=1.0, rod_inertia_cg_kg_m2=0.0)
    k = primary_kinematics(at_pin, th, 176.0)
    np.testing.assert_allclose(rod_side_force_n(at_pin, k), -1.7 * k.tan_phi * k.a_pin_m_per_s2, rtol=1e-9, atol=1e-9)
    at_crank = lu2018_params(rod_mass_ratio=0.0, rod_inertia_cg_kg_m2=0.0)
    np.testing.assert_allclose(rod_side_force_n(at_crank, primary_kinematics(at_crank, th, 176.0)), 0.0, atol=1e-9)
    lu = lu2018_params()
    assert rod_lateral_mass_kg(lu) == pytest.approx(0.519, abs=1e-3)
    assert rod_lateral_mass_kg(lu.replace(rod_lateral_inertia=False)) == 0.0
    m = MassProperties.from_params(lu)
    assert m.impact_mass_kg(lu.skirt_top_from_pin_m) == pytest.approx(1.605, abs=1e-3)
    assert m.impact_mass_kg(lu.skirt_bottom_from_pin_m) == pytest.approx(0.553, abs=1e-3)
    off = MassProperties.from_params(lu.replace(cg_offset_lateral_m=2e-3))
    assert off.m12(0.3) != off.m21  # not symmetric when xi_g tan(phi) != 0


def test_side_force_equals_the_core_rigid_rod_side_force() -> None:
    p = lu2018_params(rod_lateral_inertia=False)
    base = pv.from_mapping({"crank_radius_m": 0.072, "rod_length_m": 0.223, "mass_lateral_kg": 1.39,
                            "rod_mass_kg": 1.7, "rod_mass_ratio": 72 / 223, "rod_inertia_cg_kg_m2": 0.017,
                            "piston_radius_m": 0.055, "side_force_model": "rigid_rod", "clearance_m": 50e-6,
                            "film_min_thickness_m": 0.54e-6})  # fmt: skip
    th = np.linspace(-2 * math.pi, 2 * math.pi, 1441)
    pressure = 1e5 + 5e6 * np.exp(-(th**2) / 0.1)
    core = forces_from_pressure(CrankTrainModel.from_params(base), th, 176.0, pressure, 20.0)
    k = primary_kinematics(p, th, 176.0, 20.0)
    drv = drive_terms(p, MassProperties.from_params(p), k, (pressure - 1e5) * math.pi * 0.055**2)
    np.testing.assert_allclose(drv.force_n, core.side_force_n, rtol=1e-10, atol=1e-8 * np.abs(core.side_force_n).max())


def test_c1_tilt_creep_under_a_pure_moment() -> None:
    p = geometry_g(
        cavitation_model="none", skirt_top_from_pin_m=0.0828 / 2, cg_offset_axial_m=0.0, cg_offset_lateral_m=0.0,
        external_moment_n_m=0.1, grid_circumferential=33, grid_axial=49,
    )  # fmt: skip
    bracket = 0.0828**3 / 12 - 0.055 * 0.0828**2 / 2 / math.tanh(0.0828 / 0.11) + 0.055**2 * 0.0828
    c_bb = 12 * math.pi * 0.0056 * 0.055**3 / 50e-6**3 * bracket
    assert c_bb == pytest.approx(476.459, rel=1e-5)
    assert math.pi * 0.0056 * 0.055 * 0.0828**5 / (60 * 50e-6**3) == pytest.approx(502.10, rel=1e-4)
    s = SecondaryStream(p)
    t = np.linspace(0.0, 0.1, 11)
    out = s.process(t, np.zeros(11), np.zeros(11), np.zeros(11), np.full(11, 1e5))
    assert out.extra["tilt_rad"][-1] == pytest.approx(2.0988e-5, rel=0.005)
    assert abs(out.x_m[-1]) < 1e-6 * 50e-6


@pytest.mark.slow
def test_reduction_to_the_squeeze_model() -> None:
    """tilt locked, no offsets, massless rod, no friction, no wedge, straight full skirt, full film."""
    moto = pv.load_preset("moto_127cc")
    sq = moto.replace(mass_reciprocating_kg=moto.mass_lateral_kg, rod_mass_kg=0.0, side_force_model="lumped",
                      film_model="full", film_eccentricity_model="finite")  # fmt: skip
    sec = moto_127cc_params(tilt_locked=True, pin_offset_m=0.0, cg_offset_lateral_m=0.0, rod_mass_kg=0.0,
                            rod_inertia_cg_kg_m2=0.0, skirt_friction_in_dynamics=False, film_wedge=False,
                            skirt_profile="none", skirt_ovality_m=0.0, skirt_arc_rad=math.pi / 2,
                            cavitation_model="none")  # fmt: skip
    e = engine_samples(3000.0, 1080.0, 0.5, moto_127cc_pressure_model().pressure_pa, start_deg=0.0)
    zeros = np.zeros(e["t"].size)
    a = SqueezeStream(sq).process(e["t"], e["theta"], zeros, e["omega"], e["pressure"])
    b = SecondaryStream(sec).process(e["t"], e["theta"], zeros, e["omega"], e["pressure"])
    c = moto.clearance_m
    assert np.abs(b.extra["h_min_m"]).min() > 4 * 0.5e-6 and np.abs(b.x_m).max() / c < 0.9
    np.testing.assert_allclose(b.fx_n, a.fx_n, rtol=1e-9, atol=1e-9 * np.abs(a.fx_n).max())  # the same side force
    # the two film solvers' C(e) differ by 0.2 % here (17 x 25 FV against the extrapolated table)
    film_share = 0.003 * np.abs(a.x_m).max()
    assert np.abs(b.x_m - a.x_m).max() < 1e-3 * c + film_share
    assert np.abs(b.extra["tilt_rad"]).max() == 0.0
