"""Engineering units for figures and tables (um, bar, kN, deg CA, mJ); files keep SI and the SI names.

The SI unit of a name comes from its suffix (units.py, `unit_of_label`, or `kpis.kpi_unit`);
`engineering(name)` gives the unit a reader expects on a page and the factor from SI to it.
"""

from __future__ import annotations

from piston_vib_core.results.kpis import kpi_unit
from piston_vib_ros.units import unit_of_label

# SI unit -> (unit on the page, factor from SI)
_ENGINEERING = {
    "m": ("um", 1e6),
    "N": ("kN", 1e-3),
    "Pa": ("bar", 1e-5),
    "J": ("mJ", 1e3),
    "rad": ("mrad", 1e3),
    "deg": ("deg CA", 1.0),
}
# lengths that are not lateral motion: shown in mm
_MM = ("y_m", "y_min_m", "y_max_m", "y_swing_m", "crank_radius_m", "rod_length_m", "piston_radius_m",
       "skirt_length_m", "skirt_top_from_pin_m")  # fmt: skip
_PLAIN = ("theta_rad",)  # angles shown as they are (the crank angle is on the x axis in deg CA)


def si_unit(name: str) -> str:
    """A KPI's unit (a cylinder's `cylinder_K.` KPI and an engine's block loads too), else its label's."""
    try:
        return kpi_unit(name)
    except KeyError:
        return unit_of_label(name)


def engineering(name: str) -> tuple[str, float]:
    """(unit on the page, factor from SI) for the quantity `name` (SI unit from its suffix)."""
    if name in _MM:
        return "mm", 1e3
    unit = si_unit(name)
    if name in _PLAIN or unit not in _ENGINEERING:
        return ("" if unit == "1" else unit), 1.0
    return _ENGINEERING[unit]


def label(name: str) -> str:
    """`name [unit]` with the engineering unit (the SI name kept, so a reader finds it in the files)."""
    unit, _ = engineering(name)
    return f"{name} [{unit}]" if unit else name
