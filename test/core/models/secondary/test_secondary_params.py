"""Parameters of the `secondary` model: specs, construction from PistonParams, bad geometry (docs/secondary.md s. 2)."""

from __future__ import annotations

import dataclasses
import math

import pytest

import piston_vib_core as pv
from piston_vib_core.models.secondary.params import (
    REUSED_FIELDS,
    SECONDARY_PARAM_SPECS,
    SecondaryParams,
    check_profile_table,
)
from piston_vib_core.models.secondary.presets import (
    LU2018_PEAK_PRESSURE_PA,
    lu2018_params,
    lu2018_pressure_model,
    moto_127cc_params,
)
from piston_vib_core.params import PARAM_NAMES, PARAM_SPECS, SECONDARY_NAMES, ParameterError, ParamSpec

NEW_NAMES = [
    "pin_offset_m",
    "cg_offset_lateral_m",
    "cg_offset_axial_m",
    "skirt_top_from_pin_m",
    "piston_inertia_kg_m2",
    "skirt_profile",
    "skirt_barrel_crown_from_top_m",
    "skirt_barrel_drop_top_m",
    "skirt_barrel_drop_bottom_m",
    "skirt_profile_table",
    "skirt_ovality_m",
    "skirt_arc_rad",
    "oil_film_inlet_m",
    "cavitation_model",
    "cavitated_shear",
    "jfo_scheme",
    "thermal_profile",
    "piston_temperature_top_c",
    "piston_temperature_bottom_c",
    "skirt_temperature_pin_delta_c",
    "skirt_compliance",
    "skirt_modulus_pa",
    "skirt_wall_thickness_m",
    "skirt_compliance_file",
    "surface_roughness_m",
    "asperity_eta_beta_sigma",
    "asperity_sigma_over_beta",
    "composite_modulus_pa",
    "boundary_friction_coeff",
    "asperity_f52",
    "friction_reg_speed_m_s",
    "rod_lateral_inertia",
    "tilt_locked",
    "grid_circumferential",
    "grid_axial",
    "slap_arrival_gap_ratio",
    "slap_metric",
    "pin_friction_coefficient",
    "pin_radius_m",
    "integrator_tolerance_scale",
    "integrator_max_step_deg",
    "film_solver",
    "film_wedge",
    "film_flow",
    "skirt_friction_in_dynamics",
    "external_force_n",
    "external_moment_n_m",
]


def test_every_new_parameter_is_canonical_with_a_spec() -> None:
    assert set(SECONDARY_PARAM_SPECS) == set(NEW_NAMES) == set(SECONDARY_NAMES)
    assert set(NEW_NAMES) <= set(PARAM_NAMES)  # PistonParams fields: YAML, ROS parameters, --set
    assert all(SECONDARY_PARAM_SPECS[n] is PARAM_SPECS[n] for n in NEW_NAMES)
    assert all(isinstance(s, ParamSpec) and s.description for s in SECONDARY_PARAM_SPECS.values())
    # a PistonParams: every field declared once, there; what the model reads is canonical
    names = [f.name for f in dataclasses.fields(SecondaryParams)]
    assert names == [f.name for f in dataclasses.fields(pv.PistonParams)]
    assert set(REUSED_FIELDS) <= set(PARAM_SPECS)
    # the defaults (the source's piston) make a valid secondary model of the default engine
    assert SecondaryParams.from_piston_params(pv.PistonParams()).skirt_top_from_pin_m == 0.012


def test_from_piston_params_takes_the_reused_fields_and_resolves_viscosity_and_rod_inertia() -> None:
    base = pv.load_preset("moto_127cc")
    p = SecondaryParams.from_piston_params(base, pin_offset_m=0.5e-3)
    assert isinstance(p, pv.PistonParams) and p.viscosity_pa_s == base.viscosity_pa_s
    assert p.viscosity == pytest.approx(base.viscosity) and p.viscosity == pytest.approx(9.309e-3, rel=1e-3)
    hotter = p.replace(oil_temperature_c=base.oil_temperature_c + 20.0)  # the grade's viscosity follows
    assert isinstance(hotter, SecondaryParams) and hotter.viscosity < 0.8 * p.viscosity
    assert hotter.replace(oil_temperature_c=base.oil_temperature_c) == p
    assert p.crank_radius_m == base.crank_radius_m and p.clearance_m == 22e-6 and p.pin_offset_m == 0.5e-3
    assert p.rod_inertia_kg_m2 == 1.89e-3  # moto_127cc states it
    null = SecondaryParams.from_piston_params(base, rod_inertia_cg_kg_m2=None)
    assert null.rod_inertia_kg_m2 == pytest.approx(0.35 * 0.4 * 0.6 * 0.15**2)  # null: the two-mass value
    with pytest.raises(ParameterError, match="unknown parameter"):
        SecondaryParams.from_piston_params(base, bore_m=0.1)
    with pytest.raises(ParameterError, match="newtonian") as info:
        SecondaryParams.from_piston_params(base, viscosity_shear_model="cross")
    assert info.value.key == "viscosity_shear_model"


def test_presets_carry_the_documented_values() -> None:
    lu = lu2018_params()
    assert lu.skirt_top_from_pin_m == 0.0373 and lu.cg_offset_axial_m == pytest.approx(0.0265)
    assert lu.rod_mass_ratio == pytest.approx(72 / 223) and lu.rod_inertia_kg_m2 == 0.017
    assert lu.composite_modulus_pa == 7.9e10 and lu.film_min_thickness_m == 0.54e-6
    peak, at_deg = lu2018_pressure_model().peak()
    assert peak == pytest.approx(LU2018_PEAK_PRESSURE_PA, rel=1e-4) and at_deg == pytest.approx(11.5, abs=0.1)
    motored = pv.load_preset("lu2018", heat_release_j=0.0).cylinder_params()
    from piston_vib_core.engine.cylinder_pressure import CylinderPressureModel

    assert CylinderPressureModel(motored).peak()[0] == pytest.approx(9.165e6, rel=1e-3)  # motored TDC
    moto = moto_127cc_params()
    assert moto.skirt_arc_rad == 0.873 and moto.composite_modulus_pa == 4.7e10


@pytest.mark.parametrize(
    ("changes", "key", "fragment"),
    [
        ({"skirt_top_from_pin_m": 0.09}, "skirt_top_from_pin_m", "on the skirt"),
        ({"skirt_barrel_crown_from_top_m": 0.1}, "skirt_barrel_crown_from_top_m", "on the skirt"),
        ({"pin_offset_m": 0.06}, "pin_offset_m", "inside the piston"),
        ({"skirt_arc_rad": 1.6}, "skirt_arc_rad", "1.5708"),
        ({"skirt_arc_rad": 0.0}, "skirt_arc_rad", "(0"),
        ({"surface_roughness_m": -1e-7}, "surface_roughness_m", "(0"),
        ({"skirt_barrel_drop_top_m": -1e-6}, "skirt_barrel_drop_top_m", "[0"),
        ({"skirt_profile": "table"}, "skirt_profile_table", "needed"),
        (
            {"skirt_profile": "table", "skirt_profile_table": [[0.0, 1e-6], [0.05, -1e-6]]},
            "skirt_profile_table",
            "negative",
        ),
        (
            {"skirt_profile": "table", "skirt_profile_table": [[0.0, 1e-6], [0.0, 2e-6]]},
            "skirt_profile_table",
            "increase",
        ),
        ({"skirt_profile": "table", "skirt_profile_table": [[0.0, 1e-6, 3.0]]}, "skirt_profile_table", "pairs"),
        (
            {"skirt_profile": "table", "skirt_profile_table": [[0.0, 1e-6], [0.2, 0.0]]},
            "skirt_profile_table",
            "on the skirt",
        ),
        ({"skirt_profile": "table", "skirt_profile_table": "0 1e-6"}, "skirt_profile_table", "pairs"),
        ({"oil_film_inlet_m": 3e-6}, "oil_film_inlet_m", "jfo"),
        ({"oil_film_inlet_m": 3e-6, "cavitation_model": "gumbel"}, "oil_film_inlet_m", "jfo"),
        ({"film_solver": "table", "cavitation_model": "jfo"}, "film_solver", "reynolds or gumbel"),
        ({"grid_circumferential": 16}, "grid_circumferential", "odd"),
        ({"cavitation_model": "elrod"}, "cavitation_model", "one of"),
        ({"skirt_arc_rad": math.pi / 2, "film_flow": "circumferential_only"}, "film_flow", "cavitation_model none"),
        ({"film_min_thickness_m": 60e-6}, "film_min_thickness_m", "clearance_m"),
        ({"max_cycles": 1}, "max_cycles", "[2"),
    ],
)
def test_geometry_that_cannot_be_raises_naming_key_and_value(changes: dict, key: str, fragment: str) -> None:
    with pytest.raises(ParameterError) as info:
        lu2018_params(**changes)
    assert info.value.key == key and fragment in str(info.value)
    assert repr(info.value.value) in str(info.value) or key == "skirt_profile_table"


def test_jfo_alone_accepts_a_finite_inlet_layer_and_tables_take_both_forms() -> None:
    p = lu2018_params(cavitation_model="jfo", oil_film_inlet_m=3e-6)
    assert p.oil_film_inlet_m == 3e-6
    pairs = check_profile_table("t", [[0.0, 2e-6], [0.04, 0.0], [0.0828, 1e-6]])
    flat = check_profile_table("t", [0.0, 2e-6, 0.04, 0.0, 0.0828, 1e-6])
    assert pairs == flat == ((0.0, 2e-6), (0.04, 0.0), (0.0828, 1e-6))
    q = lu2018_params(skirt_profile="table", skirt_profile_table=[0.0, 2e-6, 0.0828, 0.0])
    assert q.to_dict()["skirt_profile_table"] == [[0.0, 2e-6], [0.0828, 0.0]]
    assert q.replace(skirt_arc_rad=1.0).skirt_profile_table == q.skirt_profile_table


def test_a_linear_skirt_temperature_tapers_the_hot_profile() -> None:
    """thermal_profile linear: each radius grows by R a_p (T(z) - T_p), T linear from the top edge to the bottom."""
    import numpy as np

    from piston_vib_core.models.secondary.geometry import SkirtProfile
    from piston_vib_core.models.secondary.stream import SecondaryStream
    from piston_vib_core.models.secondary.table import TableResolution, table_key

    base = moto_127cc_params(film_solver="direct", grid_circumferential=5, grid_axial=7)
    hot = base.replace(thermal_profile="linear", piston_temperature_top_c=160.0, piston_temperature_bottom_c=140.0)
    z = np.linspace(0.0, base.skirt_length_m, 31)
    k = base.piston_radius_m * base.piston_expansion_per_k  # 5.97e-7 m/K on moto_127cc
    t_z = 160.0 + (140.0 - 160.0) * z / base.skirt_length_m
    extra = SkirtProfile(hot).drop_m(z) - SkirtProfile(base).drop_m(z)
    np.testing.assert_allclose(extra, k * (base.piston_temperature_c - t_z), rtol=1e-12, atol=1e-18)
    assert extra[0] == pytest.approx(-10 * k) and extra[-1] == pytest.approx(10 * k)  # hotter top: thinner film
    # a uniform skirt at piston_temperature_c is the cold shape exactly, and its table is the same table
    t_p = base.piston_temperature_c
    even = base.replace(thermal_profile="linear", piston_temperature_top_c=t_p, piston_temperature_bottom_c=t_p)
    assert np.array_equal(SkirtProfile(even).drop_m(z), SkirtProfile(base).drop_m(z))
    res = TableResolution()
    assert "thermal_drop_m" not in table_key(base, res) and table_key(hot, res)["thermal_drop_m"][0] < 0
    # the cycle block's min_centred_gap_m: the hot skirt's smallest centred gap, on the barrel its crown's
    # when cold, on a straight skirt the hotter edge's
    assert SecondaryStream(base).cycles.min_centred_gap == base.clearance_m
    straight = hot.replace(skirt_profile="none")
    assert SecondaryStream(straight).cycles.min_centred_gap == pytest.approx(base.clearance_m - 10 * k, rel=1e-12)
    # a skirt so hot that its gap closes is refused, naming the hotter edge
    with pytest.raises(ParameterError, match="close the gap") as info:
        base.replace(thermal_profile="linear", piston_temperature_top_c=150.0, piston_temperature_bottom_c=190.0)
    assert info.value.key == "piston_temperature_bottom_c"


def test_a_hotter_pin_axis_makes_the_hot_skirt_rounder() -> None:
    """Thermal ovality (thermal_profile linear): a skirt hotter by dT on its pin axis than on its thrust axis grows
    2 R a_p dT more across the pin: the hot ovality is skirt_ovality_m - 2 R a_p dT, in the film's thickness, its
    table and the coefficients; off, the temperature changes nothing."""
    import numpy as np

    from piston_vib_core.models.secondary.geometry import SkirtGeometry
    from piston_vib_core.models.secondary.offline import secondary_coefficients
    from piston_vib_core.models.secondary.stream import SecondaryStream
    from piston_vib_core.models.secondary.table import TableResolution, table_key

    base = moto_127cc_params(film_solver="direct", grid_circumferential=5, grid_axial=7, skirt_ovality_m=20e-6)
    k = 2.0 * base.piston_radius_m * base.piston_expansion_per_k  # 1.19e-6 m/K on moto_127cc
    assert base.replace(skirt_temperature_pin_delta_c=10.0).running_ovality_m == 20e-6  # thermal_profile off
    hot = base.replace(thermal_profile="linear", skirt_temperature_pin_delta_c=10.0)
    assert hot.running_ovality_m == pytest.approx(20e-6 - 10.0 * k, rel=1e-12)
    z = np.linspace(0.0, base.skirt_length_m, 9)
    geom = SkirtGeometry.from_params(hot)
    np.testing.assert_allclose(  # across the pin (vt = 90 deg) the film is half the hot ovality thicker
        geom.base_m(np.full(z.size, np.pi / 2), z) - geom.base_m(np.zeros(z.size), z),
        0.5 * hot.running_ovality_m, rtol=1e-9,
    )  # fmt: skip
    # the same film as a skirt ground to the hot ovality: same table key, same motion
    same = hot.replace(skirt_temperature_pin_delta_c=0.0, skirt_ovality_m=hot.running_ovality_m)
    res = TableResolution()
    assert table_key(hot, res) == table_key(same, res) != table_key(hot.replace(skirt_temperature_pin_delta_c=0.0), res)
    w = 2 * np.pi * 3000 / 60
    t = np.arange(60) * np.radians(2.0) / w
    args = (t, w * t - np.pi, np.zeros(t.size), np.full(t.size, w), np.full(t.size, 2e6))
    a, b = SecondaryStream(hot).process(*args), SecondaryStream(same).process(*args)
    np.testing.assert_array_equal(a.x_m, b.x_m)
    assert secondary_coefficients(SecondaryStream(hot))["running_ovality_m"] == hot.running_ovality_m
    # a pin axis so hot that the hot ovality reaches 2 c is refused, naming the temperature
    with pytest.raises(ParameterError, match="hot ovality") as info:
        base.replace(thermal_profile="linear", skirt_temperature_pin_delta_c=-40.0)
    assert info.value.key == "skirt_temperature_pin_delta_c"
