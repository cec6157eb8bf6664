"""Units: the unit of each of our layout labels, and conversion of bench units to SI.

Our layout labels carry their unit in a suffix (`Fx_N`, `x_m`, `vx_m_per_s`, `theta_rad`,
`omega_rad_s`, `torque_n_m`, `pressure_pa`, `t_s`, `crank_deg`); `unit_of_label` turns that into
the unit string an MDF or CSV reader shows ("N", "m", "m/s", ...).

Bench files use other units; `to_si(quantity, unit)` gives the factor to SI for the usual ones,
spelled as indicating systems and test-bench software write them. Units are matched exactly
(case matters: "mPa" is not "MPa"); only the aliases listed here are known, anything else is
an error naming it, so that a trace in an unexpected unit is never taken as SI.
"""

from __future__ import annotations

import math

from piston_vib_core.errors import PistonVibError

# suffix -> unit; longest suffixes first so "_m_per_s" wins over "_s"
_LABEL_SUFFIXES = (
    ("_rad_per_s2", "rad/s^2"),
    ("_m_per_s2", "m/s^2"),
    ("_rad_per_s", "rad/s"),
    ("_m_per_s", "m/s"),
    ("_rad_s", "rad/s"),
    ("_n_m", "N m"),
    ("_N_m", "N m"),
    ("_pa", "Pa"),
    ("_Pa", "Pa"),
    ("_deg", "deg"),
    ("_rad", "rad"),
    ("_W", "W"),
    ("_w", "W"),
    ("_J", "J"),
    ("_j", "J"),
    ("_N", "N"),
    ("_m", "m"),
    ("_s", "s"),
)


def unit_of_label(label: str) -> str:
    """The unit a layout label's suffix names ("" if it names none)."""
    for suffix, unit in _LABEL_SUFFIXES:
        if label.endswith(suffix) and len(label) > len(suffix):
            return unit
    return ""


_DEG = math.pi / 180.0
_RPM = 2.0 * math.pi / 60.0
# quantity -> {unit as written -> factor to SI}
UNITS: dict[str, dict[str, float]] = {
    "angle": {"rad": 1.0, "deg": _DEG, "°": _DEG, "degCA": _DEG, "°CA": _DEG, "deg CA": _DEG, "°KW": _DEG},
    "speed": {
        "rad/s": 1.0,
        "rpm": _RPM,
        "RPM": _RPM,
        "1/min": _RPM,
        "min^-1": _RPM,
        "min-1": _RPM,
        "r/min": _RPM,
        "U/min": _RPM,
        "deg/s": _DEG,
        "°/s": _DEG,
    },
    "torque": {"N m": 1.0, "N*m": 1.0, "Nm": 1.0, "N.m": 1.0, "N·m": 1.0, "kN m": 1e3, "kN*m": 1e3, "kNm": 1e3},
    "pressure": {
        "Pa": 1.0,
        "hPa": 1e2,
        "kPa": 1e3,
        "MPa": 1e6,
        "bar": 1e5,
        "mbar": 1e2,
        "psi": 6894.757293168361,
    },
    "time": {"s": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "ns": 1e-9},
}


class UnitError(PistonVibError, ValueError):
    """A unit that is not one of the known spellings of the quantity's units."""


def normalise(unit: str) -> str:
    """Surrounding blanks and brackets off, inner runs of blanks to one: "[ N  m ]" -> "N m"."""
    text = unit.strip()
    if len(text) >= 2 and text[0] + text[-1] in ("[]", "()", "{}"):
        text = text[1:-1]
    return " ".join(text.split())


def to_si(quantity: str, unit: str) -> float:
    """Factor that turns a value of `quantity` in `unit` into SI (raises UnitError)."""
    known = UNITS[quantity]
    factor = known.get(normalise(unit))
    if factor is None:
        raise UnitError(f"unknown {quantity} unit {unit!r} (known: {', '.join(known)})")
    return factor
