"""The `secondary` model: piston lateral translation and tilt on a Reynolds skirt film (docs/secondary.md).

Streaming: `SecondaryStream(params).process(t, theta, torque, omega, pressure)`. Offline:
`periodic_steady_state_secondary(lu2018_params(), LU2018_RPM, lu2018_pressure_pa)` returns the periodic
cycle's per-sample arrays (`.samples`) and its block (`.cycle`: slap events, TKE, FMEP, min film, ...).
"""

from .params import SECONDARY_PARAM_SPECS, SecondaryParams, check_profile_table
from .periodic import PeriodicResult, periodic_steady_state_secondary
from .presets import (
    LU2018_PEAK_PRESSURE_PA,
    LU2018_RPM,
    MOTO_127CC_RPM,
    lu2018_params,
    lu2018_pressure_model,
    lu2018_pressure_pa,
    moto_127cc_params,
    moto_127cc_pressure_model,
)
from .stream import EXTRA_KEYS, SecondaryStream
from .table import TableResolution, default_cache_dir

__all__ = [
    "EXTRA_KEYS",
    "LU2018_PEAK_PRESSURE_PA",
    "LU2018_RPM",
    "MOTO_127CC_RPM",
    "SECONDARY_PARAM_SPECS",
    "PeriodicResult",
    "SecondaryParams",
    "SecondaryStream",
    "TableResolution",
    "check_profile_table",
    "default_cache_dir",
    "lu2018_params",
    "lu2018_pressure_model",
    "lu2018_pressure_pa",
    "moto_127cc_params",
    "moto_127cc_pressure_model",
    "periodic_steady_state_secondary",
]
