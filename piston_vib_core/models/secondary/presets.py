"""The model's two engines as parameter mappings, and the Lu 2018 cylinder pressure (docs/secondary.md, s. 2, 9).

- `moto_127cc`: the project's `moto_127cc` preset plus `MOTO_127CC_SECONDARY_VALUES`.
- `lu2018`: a diesel of Lu et al. (2018), Shock and Vibration 2018, 3240469, Table 2, with the
  assumptions docs/secondary.md section 9 lists; `LU2018_PISTON_VALUES` are `PistonParams` fields,
  `LU2018_SECONDARY_VALUES` the new ones. Its cylinder pressure is a single-zone model
  (`lu2018_pressure_model`): absolute, compression ratio 17, polytropic exponent 1.35, 2.0 bar through
  intake and exhaust, closed from -180 to +180 deg, Wiebe burn (a = 5, exponent 3) from -12 deg over
  40 deg, the heat release scaled for a 15.0 MPa peak.

These mappings become YAML presets when the model is wired into the shared parameter machinery.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
from scipy.optimize import brentq

from ...cylinder_pressure import CylinderPressureModel, CylinderPressureParams
from ...params import PistonParams, from_mapping, load_preset
from .params import SecondaryParams

LU2018_RPM = 1680.0
MOTO_127CC_RPM = 3000.0

MOTO_127CC_SECONDARY_VALUES: dict[str, Any] = {
    "pin_offset_m": 0.0,
    "cg_offset_lateral_m": 0.0,
    "cg_offset_axial_m": 0.004,  # assumption
    "skirt_top_from_pin_m": 0.012,  # assumption
    "piston_inertia_kg_m2": 1.3e-4,  # assumption
    "skirt_profile": "barrel",  # assumption
    "skirt_barrel_crown_from_top_m": 0.0165,
    "skirt_barrel_drop_top_m": 20e-6,
    "skirt_barrel_drop_bottom_m": 10e-6,
    "skirt_ovality_m": 0.0,
    "skirt_arc_rad": 0.873,
    "oil_film_inlet_m": None,
    "cavitation_model": "reynolds",
    "surface_roughness_m": 0.5e-6,
    "asperity_eta_beta_sigma": 0.04,  # assumption
    "asperity_sigma_over_beta": 1e-3,  # assumption
    "composite_modulus_pa": 4.7e10,  # Al on cast iron
    "boundary_friction_coeff": 0.1,
    "asperity_f52": "power_fit",
    "friction_reg_speed_m_s": 0.01,
    "rod_lateral_inertia": True,
    "tilt_locked": False,
}

# PistonParams fields of the Lu 2018 engine (Table 2; rod CG 72 mm from the big end).
LU2018_PISTON_VALUES: dict[str, Any] = {
    "crank_radius_m": 0.072,
    "rod_length_m": 0.223,
    "piston_radius_m": 0.055,
    "skirt_length_m": 0.0828,
    "clearance_m": 50e-6,
    "mass_lateral_kg": 1.39,
    "mass_reciprocating_kg": 1.39,  # not used by `secondary` (mass_lateral_kg is both directions')
    "rod_mass_kg": 1.7,
    "rod_mass_ratio": 72.0 / 223.0,  # assumption: CG 72 mm from the big end
    "rod_inertia_cg_kg_m2": 0.017,
    "viscosity_pa_s": 0.0056,
    "film_min_thickness_m": 0.54e-6,
    "crankcase_pressure_pa": 1.0e5,
    "side_force_model": "rigid_rod",
    "stiffness_angle_rad": math.asin(0.072 / 0.223),
}

LU2018_SECONDARY_VALUES: dict[str, Any] = {
    "pin_offset_m": 0.0,
    "cg_offset_lateral_m": 0.0,
    "cg_offset_axial_m": 0.0373 - 0.0108,  # assumption: distances from the skirt top downwards
    "skirt_top_from_pin_m": 0.0373,  # assumption (same reading)
    "piston_inertia_kg_m2": 0.003,
    "skirt_profile": "barrel",  # assumption: the paper's baseline profile was not seen
    "skirt_barrel_crown_from_top_m": 0.045,  # assumption
    "skirt_barrel_drop_top_m": 30e-6,  # assumption
    "skirt_barrel_drop_bottom_m": 15e-6,  # assumption
    "skirt_ovality_m": 0.0,  # assumption
    "skirt_arc_rad": 1.047,  # assumption
    "oil_film_inlet_m": None,  # fully flooded (the paper: JFO with its own supply)
    "cavitation_model": "reynolds",
    "surface_roughness_m": 0.54e-6,
    "asperity_eta_beta_sigma": 0.04,  # assumption
    "asperity_sigma_over_beta": 1e-3,  # assumption
    "composite_modulus_pa": 7.9e10,  # assumption: the paper's E used as E*
    "boundary_friction_coeff": 0.1,
    "asperity_f52": "power_fit",
    "friction_reg_speed_m_s": 0.01,
    "rod_lateral_inertia": True,
    "tilt_locked": False,
}


def lu2018_piston_params() -> PistonParams:
    return from_mapping(LU2018_PISTON_VALUES)


def lu2018_params(**overrides: Any) -> SecondaryParams:
    """SecondaryParams of the Lu 2018 engine, with `overrides` (any SecondaryParams field) applied."""
    return SecondaryParams.from_piston_params(lu2018_piston_params(), **{**LU2018_SECONDARY_VALUES, **overrides})


def moto_127cc_params(**overrides: Any) -> SecondaryParams:
    """SecondaryParams of the project's moto_127cc preset plus its secondary values, with `overrides`."""
    return SecondaryParams.from_piston_params(load_preset("moto_127cc"), **{**MOTO_127CC_SECONDARY_VALUES, **overrides})


LU2018_PEAK_PRESSURE_PA = 15.0e6


def _lu2018_pressure_params(heat_release_j: float) -> CylinderPressureParams:
    p = LU2018_PISTON_VALUES
    return CylinderPressureParams(
        bore_m=2.0 * p["piston_radius_m"],
        stroke_m=2.0 * p["crank_radius_m"],
        rod_length_m=p["rod_length_m"],
        compression_ratio=17.0,
        polytropic_exponent=1.35,
        intake_pressure_pa=2.0e5,
        exhaust_pressure_pa=2.0e5,
        heat_release_j=heat_release_j,
        burn_start_deg=-12.0,
        burn_duration_deg=40.0,
        wiebe_a=5.0,
        wiebe_m=2.0,
        # Closed until BDC, then at once back to 2 bar (the section's assumption): a blowdown of 1e-6 deg.
        exhaust_open_deg=180.0,
        blowdown_deg=1e-6,
        crankcase_pressure_pa=p["crankcase_pressure_pa"],
    )


def _peak_pa(model: CylinderPressureModel) -> float:
    deg = np.linspace(-30.0, 60.0, 9001)
    return float(model.closed_pressure_pa(deg).max())


@functools.lru_cache(maxsize=2)
def lu2018_pressure_model(peak_pa: float = LU2018_PEAK_PRESSURE_PA) -> CylinderPressureModel:
    """The single-zone Lu 2018 pressure, its heat release solved for the peak `peak_pa` [Pa]."""
    q = brentq(lambda q: _peak_pa(CylinderPressureModel(_lu2018_pressure_params(q))) - peak_pa, 0.0, 2e4, xtol=1e-3)
    return CylinderPressureModel(_lu2018_pressure_params(q))


def lu2018_pressure_pa(cycle_angle_rad: Any) -> np.ndarray:
    """Absolute cylinder pressure [Pa] of the Lu 2018 preset at the cycle angle [rad] after firing TDC."""
    return np.asarray(lu2018_pressure_model().pressure_pa(cycle_angle_rad))


def moto_127cc_pressure_model() -> CylinderPressureModel:
    """The single-zone full-load pressure the project's engine excitation uses for moto_127cc (CR 9)."""
    p = load_preset("moto_127cc")
    return CylinderPressureModel(
        CylinderPressureParams(
            bore_m=2.0 * p.piston_radius_m,
            stroke_m=2.0 * p.crank_radius_m,
            rod_length_m=p.rod_length_m,
            crankcase_pressure_pa=p.crankcase_pressure_pa,
        )
    )
