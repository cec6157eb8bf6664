"""The single-zone cylinder pressure model against PHYSICS.md section 5 and closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from piston_vib_core.cylinder_pressure import CylinderPressureModel, CylinderPressureParams, cycle_angle_deg

DEG = np.arange(-360.0, 360.0, 0.01)


def _peak(model: CylinderPressureModel) -> tuple[float, float]:
    p = model.pressure_pa(np.radians(DEG))
    i = int(np.argmax(p))
    return float(p[i]), float(DEG[i])


def test_default_engine_is_the_124cc_single() -> None:
    p = CylinderPressureParams()
    assert p.displacement_m3 * 1e6 == pytest.approx(124.1, abs=0.1)
    assert p.clearance_volume_m3 * 1e6 == pytest.approx(124.1 / 8, abs=0.02)


def test_full_load_peaks_near_50_bar_about_10_deg_after_tdc() -> None:
    peak_pa, at_deg = _peak(CylinderPressureModel())
    assert peak_pa / 1e5 == pytest.approx(50.0, abs=2.0)
    assert at_deg == pytest.approx(10.0, abs=3.0)


def test_motored_cycle_peaks_at_tdc_near_17_bar_as_the_polytrope() -> None:
    model = CylinderPressureModel(CylinderPressureParams(heat_release_j=0.0))
    peak_pa, at_deg = _peak(model)
    assert at_deg == pytest.approx(0.0, abs=0.02)
    # Closed form: p_bdc * CR^n (IVC at BDC, exact slider-crank volumes).
    assert peak_pa == pytest.approx(1.0e5 * 9.0**1.3, rel=1e-9)
    assert peak_pa / 1e5 == pytest.approx(17.0, abs=1.0)


def test_wiebe_convention_exponent_is_m_plus_one() -> None:
    model = CylinderPressureModel()
    p = model.params
    # x_b = 1 - exp(-a u^3) with a = 5, m = 2: at u = 1 it is 1 - e^-5; at u = 0.5, 1 - exp(-5/8).
    assert model.burn_fraction(p.burn_start_deg + p.burn_duration_deg) == pytest.approx(1.0 - math.exp(-5.0))
    assert model.burn_fraction(p.burn_start_deg + 0.5 * p.burn_duration_deg) == pytest.approx(1.0 - math.exp(-5.0 / 8))
    assert model.burn_fraction(p.burn_start_deg - 1.0) == 0.0
    # The rate integrates to the fraction.
    d = np.linspace(p.burn_start_deg, p.burn_start_deg + 2 * p.burn_duration_deg, 20001)
    integral = np.trapezoid(model.burn_rate_per_deg(d), d)
    assert integral == pytest.approx(float(model.burn_fraction(d[-1])), rel=1e-6)


def test_closed_cylinder_obeys_the_single_zone_energy_balance() -> None:
    """dp/dpsi = -n p/V dV/dpsi + (n - 1)/V Q dx_b/dpsi, checked by central differences."""
    model = CylinderPressureModel()
    p = model.params
    n, h = p.polytropic_exponent, 0.01
    d = np.arange(-150.0, 120.0, 0.7)
    dp = (model.pressure_pa(np.radians(d + h)) - model.pressure_pa(np.radians(d - h))) / (2 * h)
    v = model.volume_m3(np.radians(d))
    dv = (model.volume_m3(np.radians(d + h)) - model.volume_m3(np.radians(d - h))) / (2 * h)
    rhs = -n * model.pressure_pa(np.radians(d)) / v * dv + (n - 1) / v * p.heat_release_j * model.burn_rate_per_deg(d)
    scale = np.abs(dp).max()
    assert np.abs(dp - rhs).max() < 2e-3 * scale


def test_gas_exchange_and_periodicity() -> None:
    model = CylinderPressureModel()
    p = model.params
    assert model.pressure_pa(np.radians(-270.0)) == pytest.approx(p.intake_pressure_pa)
    assert model.pressure_pa(np.radians(270.0)) == pytest.approx(p.exhaust_pressure_pa)
    psi = np.radians(np.array([-100.0, 5.0, 10.0, 150.0]))
    np.testing.assert_allclose(model.pressure_pa(psi + 4 * math.pi), model.pressure_pa(psi), rtol=1e-12)
    np.testing.assert_allclose(model.pressure_pa(psi - 8 * math.pi), model.pressure_pa(psi), rtol=1e-12)
    # Continuous where the valves act: BDC before compression, end of blowdown.
    for edge in (-180.0, p.exhaust_open_deg, p.exhaust_open_deg + p.blowdown_deg):
        lo, hi = model.pressure_pa(np.radians([edge - 1e-6, edge + 1e-6]))
        assert lo == pytest.approx(hi, rel=1e-5)
    np.testing.assert_allclose(cycle_angle_deg(np.radians([360.0, -360.0, 719.0])), [-360.0, -360.0, -1.0], atol=1e-9)


def test_pressure_is_positive_finite_and_gas_force_uses_net_pressure() -> None:
    model = CylinderPressureModel()
    p = model.pressure_pa(np.radians(DEG))
    assert np.isfinite(p).all() and (p > 0).all()
    force = model.gas_force_n(np.radians(10.0))
    expected = (model.pressure_pa(np.radians(10.0)) - 1.0e5) * model.params.piston_area_m2
    assert force == pytest.approx(expected)


@pytest.mark.parametrize(
    "change",
    [
        {"compression_ratio": 1.0},
        {"polytropic_exponent": 1.0},
        {"bore_m": -1.0},
        {"heat_release_j": math.nan},
        {"burn_start_deg": -200.0},
        {"exhaust_open_deg": 330.0},
        {"rod_length_m": 0.02},
    ],
)
def test_invalid_parameters_are_refused(change: dict[str, float]) -> None:
    with pytest.raises(ValueError, match=next(iter(change))):
        CylinderPressureParams(**change)
