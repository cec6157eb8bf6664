"""The single-zone cylinder pressure model against docs/models.md and closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

from piston_vib_core.engine.cylinder_pressure import CylinderPressureModel, CylinderPressureParams, cycle_angle_deg
from piston_vib_core.engine.kinematics import pin_position_m

DEG = np.arange(-360.0, 360.0, 0.01)


def _peak(model: CylinderPressureModel) -> tuple[float, float]:
    p = model.pressure_pa(np.radians(DEG))
    i = int(np.argmax(p))
    return float(p[i]), float(DEG[i])


def test_default_engine_is_the_124cc_single() -> None:
    p = CylinderPressureParams()
    assert p.displacement_m3 * 1e6 == pytest.approx(124.1, abs=0.1)
    assert p.clearance_volume_m3 * 1e6 == pytest.approx(124.1 / 8, abs=0.02)


def test_default_burn_is_phased_for_best_torque() -> None:
    """50 % burned at 8-10 deg after firing TDC: the Wiebe closed form psi_s + dpsi (ln 2 / a)^(1/(m+1))
    and a root of the model's own burn fraction agree."""
    model = CylinderPressureModel()
    p = model.params
    ca50 = p.burn_start_deg + p.burn_duration_deg * (math.log(2.0) / p.wiebe_a) ** (1.0 / (p.wiebe_m + 1.0))
    root = brentq(
        lambda d: float(model.burn_fraction(d)) - 0.5, p.burn_start_deg, p.burn_start_deg + p.burn_duration_deg
    )
    assert root == pytest.approx(ca50, abs=1e-9)
    assert 8.0 <= ca50 <= 10.0


def test_full_load_peak_pressure_angle_and_imep() -> None:
    """The figures the README gives for the default (and bench) case, and the IMEP against an
    independent quadrature: trapezoid rule of p over V from the kinematics, on another grid."""
    model = CylinderPressureModel()
    peak_pa, at_deg = _peak(model)
    assert (peak_pa, at_deg) == pytest.approx(model.peak(), abs=0.02)
    assert 40e5 < peak_pa < 55e5 and 12.0 < at_deg < 20.0  # MBT puts the peak 15-17 deg ATDC
    p = model.params
    deg = np.linspace(-360.0, 360.0, 288_001)
    volume = p.clearance_volume_m3 + p.piston_area_m2 * (
        p.crank_radius_m + p.rod_length_m - pin_position_m(np.radians(deg), p.crank_radius_m, p.rod_length_m)
    )
    imep = np.trapezoid(model.pressure_pa(np.radians(deg)), volume) / p.displacement_m3
    assert model.imep_pa() == pytest.approx(imep, rel=1e-5)
    assert 9e5 < imep < 12e5  # a 125 cc single at full load
    # Motored: compression and expansion on the same polytrope, so only the gas exchange is left.
    motored = CylinderPressureModel(p.replace(heat_release_j=0.0))
    assert abs(motored.imep_pa()) < 0.1e5


def test_motored_cycle_is_the_compression_polytrope_from_ivc() -> None:
    """p V^n_c = p_ivc V_ivc^n_c from IVC to the exhaust opening, to rounding; p = p_intake before IVC."""
    model = CylinderPressureModel(CylinderPressureParams(heat_release_j=0.0))
    p = model.params
    v_ivc = float(model.volume_m3(math.radians(p.intake_close_deg)))
    closed = np.arange(p.intake_close_deg, p.exhaust_open_deg, 0.37)
    pv_n = model.pressure_pa(np.radians(closed)) * model.volume_m3(np.radians(closed)) ** p.compression_exponent
    np.testing.assert_allclose(pv_n, p.intake_pressure_pa * v_ivc**p.compression_exponent, rtol=1e-12)
    before = np.arange(-359.0, p.intake_close_deg, 1.0)
    np.testing.assert_array_equal(model.pressure_pa(np.radians(before)), p.intake_pressure_pa)
    peak_pa, at_deg = _peak(model)
    assert at_deg == pytest.approx(0.0, abs=0.02)
    assert peak_pa == pytest.approx(p.intake_pressure_pa * (v_ivc / p.clearance_volume_m3) ** 1.32, rel=1e-9)
    assert peak_pa / 1e5 == pytest.approx(16.7, abs=0.1)  # IVC 35 deg after BDC: CR_eff 8.4 instead of 9


def test_expansion_after_the_burn_is_the_expansion_polytrope() -> None:
    """Once the charge has burned (x_b = 1 - 1e-13 at u = 1.8) p V^n_e stays constant until the
    exhaust opens (1e-6: the tabulated integrals)."""
    model = CylinderPressureModel()
    p = model.params
    late = np.arange(p.burn_start_deg + 1.8 * p.burn_duration_deg, p.exhaust_open_deg, 0.5)
    pv_n = model.pressure_pa(np.radians(late)) * model.volume_m3(np.radians(late)) ** p.expansion_exponent
    np.testing.assert_allclose(pv_n, pv_n[0], rtol=1e-6)


def test_one_exponent_and_ivc_at_bdc_give_the_closed_form() -> None:
    """n_c = n_e = n, IVC at BDC: p V^n = p_bdc V_bdc^n + (n - 1) Q int V^(n-1) dx_b, the
    integral by adaptive quadrature (scipy quad) instead of the model's table."""
    n = 1.3
    model = CylinderPressureModel(
        CylinderPressureParams(compression_exponent=n, expansion_exponent=n, intake_close_deg=-180.0)
    )
    p = model.params
    v_bdc = float(model.volume_m3(math.pi))
    for deg in (-60.0, 0.0, 9.0, 25.0, 60.0, 120.0):
        integral, _ = quad(
            lambda d: float(model.volume_m3(math.radians(d))) ** (n - 1) * float(model.burn_rate_per_deg(d)),
            p.burn_start_deg,
            max(deg, p.burn_start_deg),
            epsabs=0.0,
            epsrel=1e-12,
            limit=200,
        )
        closed = (p.intake_pressure_pa * v_bdc**n + (n - 1) * p.heat_release_j * integral) / float(
            model.volume_m3(math.radians(deg))
        ) ** n
        assert float(model.pressure_pa(math.radians(deg))) == pytest.approx(closed, rel=2e-6)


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
    """dp/dpsi = -n p/V dV/dpsi + (n - 1)/V Q dx_b/dpsi with n = n_c + (n_e - n_c) x_b, by central differences."""
    model = CylinderPressureModel()
    p = model.params
    h = 0.01
    d = np.arange(p.intake_close_deg + 1.0, 120.0, 0.7)
    n = p.compression_exponent + (p.expansion_exponent - p.compression_exponent) * model.burn_fraction(d)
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
    for edge in (p.intake_close_deg, p.exhaust_open_deg, p.exhaust_open_deg + p.blowdown_deg):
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
        {"compression_exponent": 1.0},
        {"expansion_exponent": math.inf},
        {"intake_close_deg": 10.0},
        {"intake_close_deg": -200.0},
        {"bore_m": -1.0},
        {"heat_release_j": math.nan},
        {"burn_start_deg": -200.0},
        {"burn_start_deg": -150.0},  # before the intake valve closes
        {"exhaust_open_deg": 330.0},
        {"rod_length_m": 0.02},
    ],
)
def test_invalid_parameters_are_refused(change: dict[str, float]) -> None:
    with pytest.raises(ValueError, match=next(iter(change))):
        CylinderPressureParams(**change)
