"""The model's two engines, from the project's presets, and their cylinder pressures (docs/secondary.md).

- `moto_127cc` (presets/moto_127cc.yaml): the source's 127 cc single with the secondary model's
  assumptions, at 3000 rpm full load (the engine excitation's single-zone cylinder, CR 9).
- `lu2018` (presets/lu2018.yaml): the diesel of Lu et al. (2018), Shock and Vibration 2018, 3240469,
  Table 2, with the assumptions the preset and docs/secondary.md list, at 1680 rpm. Its cylinder
  pressure is the preset's combustion settings on the engine excitation's single-zone model:
  absolute, compression ratio 17, polytropic 1.35, 2.0 bar through intake and exhaust, closed from -180
  to +180 deg, Wiebe burn (a = 5, m = 2) from -12 deg over 40 deg, heat release 3855.76 J for a
  15.0 MPa peak.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

from piston_vib_core.engine.cylinder_pressure import CylinderPressureModel

from ...params_files import load_preset
from .params import SecondaryParams

LU2018_RPM = 1680.0
MOTO_127CC_RPM = 3000.0
LU2018_PEAK_PRESSURE_PA = 15.0e6  # what the preset's heat release is for


def lu2018_params(**overrides: Any) -> SecondaryParams:
    """SecondaryParams of the lu2018 preset, with `overrides` (any PistonParams field) applied."""
    return SecondaryParams.from_piston_params(load_preset("lu2018"), **overrides)


def moto_127cc_params(**overrides: Any) -> SecondaryParams:
    """SecondaryParams of the moto_127cc preset, with `overrides` (any PistonParams field) applied."""
    return SecondaryParams.from_piston_params(load_preset("moto_127cc"), **overrides)


@functools.cache
def lu2018_pressure_model() -> CylinderPressureModel:
    """The lu2018 preset's cylinder (its combustion settings on its geometry)."""
    return CylinderPressureModel(load_preset("lu2018").cylinder_params())


def lu2018_pressure_pa(cycle_angle_rad: Any) -> np.ndarray:
    """Absolute cylinder pressure [Pa] of the lu2018 preset at the cycle angle [rad] after firing TDC."""
    return np.asarray(lu2018_pressure_model().pressure_pa(cycle_angle_rad))


@functools.cache
def moto_127cc_pressure_model() -> CylinderPressureModel:
    """The moto_127cc preset's cylinder: full load, best-torque burn, CR 9 (cylinder_pressure.py)."""
    return CylinderPressureModel(load_preset("moto_127cc").cylinder_params())
