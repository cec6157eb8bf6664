"""Thermal clearance and high-shear viscosity: off by default (today's numbers), closed forms when on."""

from __future__ import annotations

import math

import numpy as np
import pytest

import piston_vib_core as pv
from piston_vib_core.params import ParameterError, from_mapping
from piston_vib_core.stream import make_stream
from piston_vib_core.time_domain import engine_excitation
from piston_vib_core.viscosity import HTHS_J300_MIN_PA_S, ShearThinning, oil_viscosity_pa_s
from piston_vib_ros.nodes import ros_params

MOTO = pv.load_preset("moto_127cc")
HOT = {"clearance_cold_m": 40e-6, "piston_expansion_per_k": 15e-6, "piston_temperature_c": 120.0,
       "liner_temperature_c": 100.0}  # fmt: skip


def _run(params: pv.PistonParams) -> pv.StreamOutput:
    exc = engine_excitation(params, 3000.0, 2, 2000)
    return make_stream(params, "squeeze").process(
        exc["t_s"], exc["theta_rad"], exc["torque_n_m"], exc["omega_rad_s"], exc["pressure_pa"]
    )


def test_both_are_off_by_default_and_change_nothing() -> None:
    for p in (pv.PistonParams(), MOTO):
        assert p.clearance_cold_m is None and p.viscosity_shear_model == "newtonian" and p.shear_thinning is None
    assert MOTO.clearance_m == 22e-6  # the running clearance as given
    # The shear-thinning path with a law that does not thin (HTHS above the low-shear value)
    # multiplies the film by exactly 1: bit-identical to the Newtonian stream.
    flat = MOTO.replace(viscosity_shear_model="cross", viscosity_hths_pa_s=0.5)
    assert flat.shear_thinning is not None and flat.shear_thinning.ratio == 1.0
    a, b = _run(MOTO), _run(flat)
    np.testing.assert_array_equal(a.x_m, b.x_m)
    np.testing.assert_array_equal(a.extra["film_damping_n_s_per_m"], b.extra["film_damping_n_s_per_m"])
    # A cold clearance that grows to exactly the old running one gives the old run (to rounding).
    same = MOTO.replace(clearance_cold_m=22e-6, piston_expansion_per_k=0.0, liner_expansion_per_k=0.0)
    assert same.clearance_m == 22e-6
    np.testing.assert_array_equal(_run(same).x_m, a.x_m)


def test_running_clearance_is_cold_plus_bore_growth_minus_piston_growth() -> None:
    p = MOTO.replace(**HOT)
    r = MOTO.piston_radius_m
    bore_growth = 2 * r * 11e-6 * (100.0 - 20.0)  # D a (T - T_ref), diametral
    piston_growth = 2 * r * 15e-6 * (120.0 - 20.0)
    assert p.clearance_m == pytest.approx(40e-6 + (bore_growth - piston_growth) / 2, rel=1e-12)
    assert p.clearance_m == pytest.approx(22.36e-6, rel=1e-3)  # lands near the preset's 22 um
    # The film sees the running clearance: C0 ~ c^-3.
    c_cold = make_stream(MOTO.replace(clearance_m=40e-6), "squeeze").c0_n_s_per_m  # type: ignore[attr-defined]
    c_hot = make_stream(p, "squeeze").c0_n_s_per_m  # type: ignore[attr-defined]
    assert c_hot / c_cold == pytest.approx((40e-6 / p.clearance_m) ** 3, rel=1e-12)
    # Hotter piston: less clearance, re-derived by replace(); a running clearance alone turns it off.
    hotter = p.replace(piston_temperature_c=130.0)
    assert hotter.clearance_m == pytest.approx(p.clearance_m - r * 15e-6 * 10.0, rel=1e-12)
    off = p.replace(clearance_m=30e-6)
    assert off.clearance_cold_m is None and off.clearance_m == 30e-6
    # Round trip of the resolved values.
    assert from_mapping(p.to_dict()) == p


def test_thermal_clearance_errors_name_the_parameter() -> None:
    with pytest.raises(ParameterError, match=r"clearance_cold_m.*running clearance of -"):
        MOTO.replace(clearance_cold_m=10e-6)  # the Al skirt at 150 C outgrows the iron bore at 110 C
    with pytest.raises(ParameterError, match=r"clearance_m.*derived"):
        MOTO.replace(clearance_m=30e-6, **HOT)
    with pytest.raises(ParameterError, match=r"null \(derived\) needs clearance_cold_m"):
        MOTO.replace(clearance_m=None)
    # ROS: -1 selects the derived value.
    assert ros_params.from_ros_value("clearance_m", -1.0) is None
    assert ros_params.with_changes(MOTO, {**HOT, "clearance_m": -1.0}).clearance_m == pytest.approx(22.36e-6, rel=1e-3)


def test_hths_values_are_the_sae_j300_minimums() -> None:
    assert HTHS_J300_MIN_PA_S == {
        "SAE30": 2.9e-3, "SAE40": 3.7e-3, "SAE5W30": 2.9e-3, "SAE10W40": 3.5e-3, "SAE20W50": 3.7e-3,
    }  # fmt: skip


@pytest.mark.parametrize("grade", sorted(HTHS_J300_MIN_PA_S))
def test_cross_law_hits_hths_at_150c_and_1e6_per_s(grade: str) -> None:
    law150 = ShearThinning.for_grade(grade, 150.0, critical_rate_150c_per_s=3e5, exponent=0.8)
    mu150 = oil_viscosity_pa_s(grade, 150.0)
    hths = HTHS_J300_MIN_PA_S[grade]
    assert mu150 * float(law150.factor(1e6)) == pytest.approx(min(hths, mu150), rel=1e-12)
    assert float(law150.factor(0.0)) == 1.0
    assert float(law150.factor(1e15)) == pytest.approx(law150.ratio, rel=1e-6)
    # Time-temperature superposition: at 110 C the same thinning happens at a rate lower by mu(110)/mu(150).
    law110 = ShearThinning.for_grade(grade, 110.0, critical_rate_150c_per_s=3e5, exponent=0.8)
    shift = mu150 / oil_viscosity_pa_s(grade, 110.0)
    assert float(law110.factor(2e5 * shift)) == pytest.approx(float(law150.factor(2e5)), rel=1e-12)


def test_cross_law_closed_form_for_m_1() -> None:
    """m = 1, g_c = 1e6: HTHS = (mu_low + mu_high) / 2 at 150 C, so r = 2 HTHS / mu_low - 1."""
    law = ShearThinning.for_grade("SAE10W40", 150.0)
    mu = oil_viscosity_pa_s("SAE10W40", 150.0)
    assert law.ratio == pytest.approx(2 * 3.5e-3 / mu - 1, rel=1e-12)
    with pytest.raises(ValueError, match="cannot be reached"):
        ShearThinning.for_grade("SAE10W40", 150.0, hths_pa_s=1.0e-3)
    with pytest.raises(ParameterError, match="viscosity_hths_pa_s"):
        MOTO.replace(viscosity_shear_model="cross", viscosity_hths_pa_s=1.0e-3)


def test_squeeze_film_thins_with_the_sliding_shear_rate() -> None:
    """The film damping per sample is the Newtonian one times the Cross factor at |U| / c."""
    thin = MOTO.replace(viscosity_shear_model="cross")
    exc = engine_excitation(thin, 3000.0, 1, 2000)
    out = make_stream(thin, "squeeze").process(
        exc["t_s"], exc["theta_rad"], exc["torque_n_m"], exc["omega_rad_s"], exc["pressure_pa"]
    )
    stream = make_stream(thin, "squeeze")
    u = out.vy_m_per_s  # the pin's sliding speed
    factor = thin.shear_thinning.factor(u / thin.clearance_m)  # type: ignore[union-attr]
    newtonian = stream.film.damping_n_s_per_m(out.x_m / thin.clearance_m, out.vx_m_per_s)  # type: ignore[attr-defined]
    np.testing.assert_allclose(out.extra["film_damping_n_s_per_m"], newtonian * factor, rtol=1e-12)
    assert factor.min() < 0.93 and factor.max() == pytest.approx(1.0, abs=1e-3)  # 1 at the dead centres
    # Less damping: the skirt moves further than with the low-shear oil.
    base = _run(MOTO)
    assert np.abs(_run(thin).x_m).max() > np.abs(base.x_m).max()
    assert math.isfinite(float(np.abs(out.x_m).max()))


def test_the_film_viscosity_at_the_liner_or_the_mean_temperature() -> None:
    """film_temperature_source: the grade's viscosity (and its Cross law) at the liner's temperature, or at the
    mean of liner and piston, instead of oil_temperature_c; a given viscosity_pa_s still wins."""
    base = MOTO.replace(oil_temperature_c=80.0, liner_temperature_c=120.0, piston_temperature_c=160.0)
    grade = base.oil_grade
    assert base.viscosity == oil_viscosity_pa_s(grade, 80.0)  # oil: as before
    liner = base.replace(film_temperature_source="liner")
    assert liner.film_temperature_c == 120.0 and liner.viscosity == oil_viscosity_pa_s(grade, 120.0)
    mean = base.replace(film_temperature_source="mean")
    assert mean.film_temperature_c == 140.0 and mean.viscosity == oil_viscosity_pa_s(grade, 140.0)
    assert mean.viscosity < liner.viscosity < base.viscosity  # hotter, thinner
    assert liner.replace(viscosity_pa_s=0.02).viscosity == 0.02
    cross = liner.replace(viscosity_shear_model="cross")
    assert cross.shear_thinning == ShearThinning.for_grade(grade, 120.0)  # its g_c shifted to the film's 120 C
    assert cross.shear_thinning != ShearThinning.for_grade(grade, 80.0)
    # the model runs on it: the liner source at 120 C is the oil at 120 C, bit for bit
    a, b = _run(liner), _run(base.replace(oil_temperature_c=120.0))
    np.testing.assert_array_equal(a.x_m, b.x_m)
    assert np.abs(a.x_m - _run(base).x_m).max() > 1e-7  # and differs from the oil at 80 C
    with pytest.raises(ParameterError, match="outside the viscosity fit") as info:
        base.replace(film_temperature_source="liner", liner_temperature_c=260.0)
    assert info.value.key == "liner_temperature_c"
    with pytest.raises(ParameterError, match="film temperature of 205 C") as info:
        base.replace(film_temperature_source="mean", piston_temperature_c=300.0, liner_temperature_c=110.0)
    assert info.value.key == "piston_temperature_c"  # the one beyond the fit's range
    with pytest.raises(ParameterError, match="film_temperature_source"):
        base.replace(film_temperature_source="crankcase")
    coefficients = pv.solve(liner, model="squeeze", method="time", samples_per_period=200, periods=1).coefficients
    assert coefficients["film_temperature_c"] == 120.0
    assert coefficients["viscosity_pa_s"] == pytest.approx(liner.viscosity, rel=1e-12)
