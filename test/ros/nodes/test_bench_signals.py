"""The bench simulator's physics: crank motion, torque from pressure, and the step mode."""

from __future__ import annotations

import math

import numpy as np
import pytest

import piston_vib_core as pv
from piston_vib_core.engine.kinematics import pin_acceleration_m_per_s2, rod_angle_rad
from piston_vib_core.engine.piston_forces import CrankTrainModel, torque_from_pressure
from piston_vib_core.models.seed import seed_forces, step_reaction_n
from piston_vib_core.params import PistonParams
from piston_vib_core.stream import make_stream
from piston_vib_ros.nodes.bench_signals import BenchSignals, CrankMotion

P = PistonParams()


def test_constant_speed_crank() -> None:
    sig = BenchSignals(P, "pressure", CrankMotion(rpm=3000.0))
    theta, omega, alpha = sig.crank(np.array([0.0, 0.01, 0.02]))
    np.testing.assert_allclose(theta, [0.0, 100 * math.pi * 0.01, 100 * math.pi * 0.02])
    np.testing.assert_allclose(omega, 100 * math.pi)
    np.testing.assert_array_equal(alpha, 0.0)


def test_cyclic_speed_variation_is_consistent_and_has_the_asked_swing() -> None:
    motion = CrankMotion(rpm=3000.0, speed_variation=0.1, speed_variation_order=0.5)
    sig = BenchSignals(P, "pressure", motion)
    t = np.linspace(0.0, 0.2, 200001)
    theta, omega, alpha = sig.crank(t)
    np.testing.assert_allclose(np.gradient(theta, t)[1:-1], omega[1:-1], rtol=1e-6)
    np.testing.assert_allclose(np.gradient(omega, t)[1:-1], alpha[1:-1], atol=1e-3 * np.abs(alpha).max())
    w0 = 100 * math.pi
    assert (omega.max() - omega.min()) / w0 == pytest.approx(0.1, rel=1e-4)
    # Once per 720 deg: the speed repeats after two revolutions.
    two_revs = 2 * 2 * math.pi / w0
    np.testing.assert_allclose(sig.crank(two_revs)[1], omega[0], rtol=1e-12)


def test_lumped_torque_is_the_textbook_two_mass_torque_with_the_variable_speed_terms() -> None:
    """Lumped rod, written out by hand: T = (Fg + m_rec a) rc sin(theta + phi) / cos(phi) -
    (1 - j) mr rc^2 alpha, m_rec = m_assembly + j mr, a with the alpha term of the pin."""
    sig = BenchSignals(P, "pressure", CrankMotion(rpm=4000.0, speed_variation=0.05))
    t = np.linspace(0.0, 0.03, 301)
    s = sig.at(t)
    theta, omega, alpha = sig.crank(t)
    assert np.abs(alpha).max() > 1e3  # the speed really varies
    area = math.pi * P.piston_radius_m**2
    gas = (s.pressure_pa - P.crankcase_pressure_pa) * area
    m_rec = P.mass_lateral_kg + P.rod_mass_ratio * P.rod_mass_kg
    acc = pin_acceleration_m_per_s2(theta, omega, P.crank_radius_m, P.rod_length_m, alpha)
    phi = rod_angle_rad(theta, P.crank_radius_m, P.rod_length_m)
    rotating = (1 - P.rod_mass_ratio) * P.rod_mass_kg * P.crank_radius_m**2 * alpha
    expected = (gas + m_rec * acc) * P.crank_radius_m * np.sin(theta + phi) / np.cos(phi) - rotating
    np.testing.assert_allclose(s.torque_n_m, expected, rtol=1e-12, atol=1e-9)
    assert np.isfinite(s.torque_n_m).all()


def test_torque_comes_from_the_parameters_crank_train() -> None:
    """Rigid rod with a measured inertia: the bench's torque is the node's crank-train torque."""
    params = P.replace(side_force_model="rigid_rod", rod_inertia_cg_kg_m2=0.9e-3, crankcase_pressure_pa=0.9e5)
    sig = BenchSignals(params, "pressure", CrankMotion(rpm=3000.0, speed_variation=0.08))
    t = np.linspace(0.0, 0.04, 401)
    s = sig.at(t)
    theta, omega, alpha = sig.crank(t)
    model = CrankTrainModel.from_params(params)
    np.testing.assert_array_equal(s.torque_n_m, torque_from_pressure(model, theta, omega, s.pressure_pa, alpha))
    assert sig.cylinder.params.crankcase_pressure_pa == 0.9e5  # one crankcase pressure for bench and node


@pytest.mark.parametrize("rod", ["lumped", "rigid_rod"])
def test_torque_alone_reproduces_the_pressure_driven_side_force(rod: str) -> None:
    """The bench's torque fed without pressure gives the squeeze model the side force the pressure
    gives it, within 0.1 % of the peak, with a 10 % cyclic speed variation (alpha from omega)."""
    params = pv.load_preset("moto_127cc").replace(side_force_model=rod, rod_inertia_cg_kg_m2=1.2e-3)
    sig = BenchSignals(params, "pressure", CrankMotion(rpm=3000.0, speed_variation=0.1))
    t = np.arange(8000) * 5e-6 * 5  # 25 us steps over two cycles
    s = sig.at(t)
    wrapped = np.mod(s.theta_rad, 2 * math.pi)
    with_p = make_stream(params, "squeeze").process(t, wrapped, s.torque_n_m, s.omega_rad_s, s.pressure_pa)
    torque_only = make_stream(params, "squeeze").process(t, wrapped, s.torque_n_m, s.omega_rad_s)
    side_p, side_t = with_p.extra["side_force_n"], torque_only.extra["side_force_n"]
    peak = np.abs(side_p).max()
    assert peak > 300.0
    assert np.abs(side_t - side_p).max() < 1e-3 * peak
    np.testing.assert_allclose(torque_only.x_m, with_p.x_m, rtol=0, atol=1e-3 * np.abs(with_p.x_m).max())


def test_pressure_mode_uses_the_engines_geometry_and_fires() -> None:
    fired = BenchSignals(P, "pressure")
    motored = BenchSignals(P, "motored")
    assert fired.cylinder.params.bore_m == pytest.approx(2 * P.piston_radius_m)
    assert fired.cylinder.params.stroke_m == pytest.approx(2 * P.crank_radius_m)
    assert fired.cylinder.params.rod_length_m == P.rod_length_m
    assert motored.cylinder.params.heat_release_j == 0.0 and fired.cylinder.params.heat_release_j > 0.0
    psi = np.radians(np.arange(-360.0, 360.0, 0.1))
    # Motored: the compression polytrope from IVC, p_ivc (V_ivc / V_c)^n_c at TDC.
    c = motored.cylinder.params
    v_ivc = float(motored.cylinder.volume_m3(math.radians(c.intake_close_deg)))
    tdc = c.intake_pressure_pa * (v_ivc / c.clearance_volume_m3) ** c.compression_exponent
    assert motored.cylinder.pressure_pa(psi).max() == pytest.approx(tdc, rel=1e-9)
    assert 30e5 < fired.cylinder.pressure_pa(psi).max() < 60e5


def test_step_mode_torque_gives_the_seed_model_the_step_reaction() -> None:
    sig = BenchSignals(P, "step")
    t = np.arange(0, 3000) / 10000.0  # 10 kHz over three step periods
    s = sig.at(t)
    assert s.pressure_pa is None
    np.testing.assert_allclose(s.theta_rad, 2 * math.pi * t / P.step_period_s)
    fx, fy = seed_forces(s.theta_rad, s.torque_n_m, P)
    phi = rod_angle_rad(s.theta_rad, P.crank_radius_m, P.rod_length_m)
    reaction = step_reaction_n(t, P)
    dead = np.abs(np.sin(s.theta_rad)) < 1e-6  # dead centres: T = 0 there
    assert dead.sum() == 6  # theta = 0 and pi of each period
    # At theta = 0 the step is on but no finite torque gives R = F0 there: that sample is late.
    at_tdc = dead & (np.cos(s.theta_rad) > 0)
    assert at_tdc.sum() == 3 and (reaction[at_tdc] == P.step_force_n).all() and (fy[at_tdc] == 0).all()
    np.testing.assert_allclose(fx[~dead], (reaction * np.sin(phi))[~dead], atol=1e-9)
    np.testing.assert_allclose(fy[~dead], (reaction * np.cos(phi))[~dead], atol=1e-9)
    assert (s.torque_n_m[dead] == 0).all()


@pytest.mark.parametrize(
    "kwargs", [{"rpm": 0.0}, {"rpm": math.inf}, {"speed_variation": 1.0}, {"speed_variation_order": 0.0}]
)
def test_invalid_motion_is_refused(kwargs: dict[str, float]) -> None:
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        CrankMotion(**kwargs)


def test_unknown_mode_is_refused() -> None:
    with pytest.raises(ValueError, match="mode"):
        BenchSignals(P, "fired")


def test_an_engine_gives_each_cylinders_pressure_and_the_sum_of_their_torques() -> None:
    from piston_vib_core.engine.engine_stream import EngineCylinders

    params = pv.load_preset("lu2018_i4")
    sig = BenchSignals(params, "pressure", CrankMotion(1680.0, 0.05, 2.0))
    t = np.linspace(0.0, 0.2, 401)
    s = sig.at(t)
    assert s.pressure_pa is None and s.cylinder_pressures_pa is not None and len(s.cylinder_pressures_pa) == 4
    engine = EngineCylinders(params, "seed")
    theta, omega, alpha = CrankMotion(1680.0, 0.05, 2.0).at(t)
    for k, p in enumerate(s.cylinder_pressures_pa):
        np.testing.assert_array_equal(p, engine.model_pressures_pa(theta)[k])
        assert p.max() > 30e5  # each cylinder fires in the 0.2 s (5.6 revolutions)
    torques = engine.torques_n_m(theta, omega, s.cylinder_pressures_pa, alpha)
    np.testing.assert_allclose(s.torque_n_m, np.sum(torques, axis=0), rtol=1e-12, atol=1e-9)
