"""Engine and oil parameters: one validated dataclass, YAML presets, one-by-one overrides.

Every field carries its SI unit in its name, and its default and spec (unit, description,
allowed range) where it is declared (`param`); `PARAM_SPECS`, read from the fields, is the single
source for validation here and for the ROS parameter descriptors in `piston_vib_ros`.

Presets are YAML files in `piston_vib_core/presets/` (the repository's `config/` points there).
A preset may be a plain mapping of canonical names, or a ROS 2 params file
(`/**: ros__parameters: {...}` or `<node>: ros__parameters: {...}`), so the same file serves
`load_preset()` and `--ros-args --params-file`.
"""

from __future__ import annotations

import dataclasses
import difflib
import itertools
import math
import os
import re
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from piston_vib_core.core_types import (
    CAVITATED_SHEAR,
    CAVITATION_MODELS,
    ECCENTRICITY_MODELS,
    F52_MODELS,
    FILM_FLOWS,
    FILM_MODELS,
    FILM_SOLVERS,
    FILM_TEMPERATURE_SOURCES,
    JFO_SCHEMES,
    SIDE_FORCE_MODELS,
    SKIRT_COMPLIANCES,
    SKIRT_PROFILES,
    SLAP_METRICS,
    THERMAL_PROFILES,
    VISCOSITY_SHEAR_MODELS,
)
from piston_vib_core.docstrings import SOURCE_PAPER, cites
from piston_vib_core.engine.cylinder_pressure import CylinderPressureParams
from piston_vib_core.errors import PistonVibError
from piston_vib_core.viscosity import (
    OIL_GRADES,
    TEMPERATURE_MAX_C,
    TEMPERATURE_MIN_C,
    ShearThinning,
    normalize_grade,
    oil_viscosity_pa_s,
)

DEFAULT_PRESET = "seed_127cc"

# The operating point a preset may state besides its physical parameters: the speed its source ran
# at. Not a field of PistonParams (the dynamics node and replay take the speed from their input's
# crank angle); solve, a sweep and the bench simulator run at it unless told otherwise. The load
# (heat_release_j and the other combustion settings) and oil_temperature_c are physical parameters.
DEFAULT_RPM = 3000.0


class ParameterError(PistonVibError, ValueError):
    """An invalid parameter: names the key, the value and what is allowed."""

    def __init__(self, key: str, value: object, allowed: str):
        self.key = key
        self.value = value
        self.allowed = allowed
        super().__init__(f"invalid parameter {key}={value!r}: {allowed}")


@dataclass(frozen=True)
class ParamSpec:
    """Unit, meaning and allowed range of one parameter."""

    unit: str
    description: str
    kind: type = float
    low: float | None = None
    high: float | None = None
    low_inclusive: bool = True
    high_inclusive: bool = True
    choices: tuple[str, ...] = ()
    optional: bool = False
    # A choice's spellings mapped onto its canonical one (raises KeyError for none of them), e.g.
    # "sae 30" -> "SAE30"; None: the choice is taken as written.
    normalize: Callable[[str], str] | None = None
    # A free-form text parameter (kind str, no choices): what it must look like; `normalize` turns
    # any accepted spelling (a YAML list too) into the canonical text or raises ValueError.
    form: str = ""

    def allowed(self) -> str:
        if self.choices:
            return "one of " + ", ".join(self.choices)
        if self.form:
            unit = f" [{self.unit}]" if self.unit else ""
            return self.form + unit + (", or null for the derived value" if self.optional else "")
        if self.kind is list:
            return PAIRS_ALLOWED + (", or null" if self.optional else "")
        if self.kind is int:
            text = "an integer"
        elif self.kind is bool:
            return "true or false"
        else:
            text = "a finite number"
        lo = "" if self.low is None else ("[" if self.low_inclusive else "(") + f"{self.low:g}"
        hi = "" if self.high is None else f"{self.high:g}" + ("]" if self.high_inclusive else ")")
        if lo or hi:
            text += f" in {lo or '(-inf'}, {hi or 'inf)'}"
        if self.unit:
            text += f" [{self.unit}]"
        if self.optional:
            text += ", or null for the derived value"
        return text

    def check(self, key: str, value: Any) -> Any:
        """Return `value` coerced to the field's type, or raise ParameterError."""
        if value is None and self.optional:
            return None
        if self.form:
            assert self.normalize is not None, "a free-form parameter needs its normalizer"
            try:
                return self.normalize(value)
            except (TypeError, ValueError):
                raise ParameterError(key, value, self.allowed()) from None
        if self.choices:
            if not isinstance(value, str):
                raise ParameterError(key, value, self.allowed())
            if self.normalize is not None:
                try:
                    return self.normalize(value)
                except KeyError:
                    raise ParameterError(key, value, self.allowed()) from None
            if value not in self.choices:
                raise ParameterError(key, value, self.allowed())
            return value
        if self.kind is bool:
            if not isinstance(value, bool):
                raise ParameterError(key, value, self.allowed())
            return value
        if self.kind is list:
            return check_profile_table(key, value)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(key, value, self.allowed())
        if self.kind is int:
            if isinstance(value, float) and not value.is_integer():
                raise ParameterError(key, value, self.allowed())
            value = int(value)
        else:
            value = float(value)
            if not math.isfinite(value):
                raise ParameterError(key, value, self.allowed())
        if self.low is not None and (value < self.low or (value == self.low and not self.low_inclusive)):
            raise ParameterError(key, value, self.allowed())
        if self.high is not None and (value > self.high or (value == self.high and not self.high_inclusive)):
            raise ParameterError(key, value, self.allowed())
        return value


ProfileTable = tuple[tuple[float, float], ...]
PAIRS_ALLOWED = (
    "a list of >= 2 [z_m, drop_m] pairs (or the same numbers flat: z0, d0, z1, d1, ...), z strictly increasing, "
    "drop >= 0 [m]"
)


def check_profile_table(key: str, value: Any) -> ProfileTable:
    """[[z_m, drop_m], ...] (or flat z0, d0, z1, d1, ..., the form a ROS double array takes) -> tuple of
    pairs; ParameterError naming `key` if malformed (the list-of-pairs kind of ParamSpec)."""
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise ParameterError(key, value, PAIRS_ALLOWED)
    items = list(value)
    if items and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in items):
        if len(items) % 2:
            raise ParameterError(key, value, PAIRS_ALLOWED + " (a flat list needs an even length)")
        items = [items[i : i + 2] for i in range(0, len(items), 2)]
    pairs: list[tuple[float, float]] = []
    for row in items:
        if isinstance(row, (str, bytes)) or not isinstance(row, Sequence) or len(row) != 2:
            raise ParameterError(key, value, PAIRS_ALLOWED)
        z, d = row
        if any(isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) for v in (z, d)):
            raise ParameterError(key, value, PAIRS_ALLOWED)
        pairs.append((float(z), float(d)))
    if len(pairs) < 2:
        raise ParameterError(key, value, PAIRS_ALLOWED)
    if any(d < 0.0 for _, d in pairs):
        raise ParameterError(key, value, PAIRS_ALLOWED + " (a drop is negative)")
    if any(b[0] <= a[0] for a, b in itertools.pairwise(pairs)):
        raise ParameterError(key, value, PAIRS_ALLOWED + " (z does not increase)")
    return tuple(pairs)


def _pos(unit: str, description: str, **kw: Any) -> ParamSpec:
    return ParamSpec(unit, description, low=0.0, low_inclusive=False, **kw)


def _nonneg(unit: str, description: str, **kw: Any) -> ParamSpec:
    return ParamSpec(unit, description, low=0.0, **kw)


def param(default: Any, spec: ParamSpec, group: str = "") -> Any:
    """A `PistonParams` field: its default and its spec (unit, meaning, allowed range) in one place.

    `group`: "combustion" for the engine excitation's cylinder (cylinder_pressure.CylinderPressureParams
    without the geometry, which comes from the crank train: what `solve --excitation engine`, the bench
    simulator and a sweep's load quantities use; angles in deg after the firing TDC), "secondary" for the
    `secondary` model's own (docs/secondary.md, section 2: the other models do not read them, the model
    checks their geometry against the rest when it is built), "" for the others.
    """
    return field(default=default, metadata={"spec": spec, "group": group})


LAYOUTS = ("inline", "v", "boxer")
MAX_CYLINDERS = 16
PITCH_PER_BORE = 1.2  # the derived cylinder pitch: bore spacing of 1.15-1.3 bores is usual
# A per-cylinder override: "cylinder_K.NAME" (a ROS params file's nested `cylinder_K: {NAME: ...}`
# flattens to it, `--set cylinder_3.clearance_m=60e-6` writes it).
CYLINDER_KEY = re.compile(r"^cylinder_(\d+)\.(.+)$")


def _numbers(value: Any, separators: str) -> list[Any]:
    """The items of a list, or of a text split at `separators` (parsed as numbers)."""
    if isinstance(value, int) and not isinstance(value, bool):
        return [value]
    if isinstance(value, str):
        items: list[Any] = [t for t in re.split(f"[{separators}\\s]+", value.strip()) if t]
        return [float(t) for t in items]
    if isinstance(value, (bytes, Mapping)) or not isinstance(value, Sequence):
        raise TypeError("not a list")
    return list(value)


def normalize_firing_order(value: Any) -> str:
    """A firing order as a list or text (1-3-4-2, 1,3,4,2, "1 3 4 2") -> "1-3-4-2" (numbers >= 1; that it
    is a permutation of the cylinders is checked with `cylinders`)."""
    items = _numbers(value, "-,")
    if not items:
        raise ValueError("empty")
    out = []
    for item in items:
        if isinstance(item, bool) or not isinstance(item, (int, float)) or not float(item).is_integer() or item < 1:
            raise ValueError("not a cylinder number")
        out.append(str(int(item)))
    return "-".join(out)


def normalize_path(value: Any) -> str:
    """A file's path as text (a leading ~ expanded); empty text is refused."""
    if not isinstance(value, str) or not value.strip():
        raise ValueError("not a path")
    return os.path.expanduser(value.strip())


def normalize_throws(value: Any) -> str:
    """Crank throw angles as a list or text (0,180,180,0) -> "0,180,180,0" (finite numbers)."""
    items = _numbers(value, ",")
    if not items:
        raise ValueError("empty")
    if any(isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) for v in items):
        raise ValueError("not a number")
    return ",".join(f"{float(v):.15g}" for v in items)


OPERATING_POINT_SPECS: dict[str, ParamSpec] = {
    "rpm": ParamSpec(
        "rpm",
        f"engine speed of the engine excitation and the bench simulator (whose step mode turns once per "
        f"step_period_s instead); a preset states its source's, else {DEFAULT_RPM:g}",
        low=1.0,
        high=30000.0,
    ),
}
OPERATING_POINT_NAMES: tuple[str, ...] = tuple(OPERATING_POINT_SPECS)


@cites(SOURCE_PAPER)
@dataclass(frozen=True)
class PistonParams:
    """Engine, piston and oil parameters (SI units in the names).

    Defaults are the source's Table 3 plus the assumptions the README's `seed` section lists
    (piston radius 28.45 mm from 127 cc and a 50 mm stroke, skirt 30 mm, SAE 30 at 40 C).
    The fields after `harmonics` belong to the `squeeze` model (the seed model ignores them);
    their defaults are docs/models.md's (full film, 1 um minimum film, 2e7 N/m and
    1000 N s/m contact, lumped rod, 1 bar crankcase). Construction validates every field; use
    `replace()` to change some, `load_preset` or `load_params` to read a file.

    Parameters
    ----------
    (every field, from `PARAM_SPECS`: its type, default, meaning and allowed values with the unit)

    Raises
    ------
    ParameterError
        A value of the wrong type or outside its range, or fields that contradict each other,
        naming the key, the value and what is allowed.
    """

    crank_radius_m: float = param(0.025, _pos("m", "crank radius rc (half the stroke)", high=1.0))
    rod_length_m: float = param(
        0.15, _pos("m", "connecting-rod length L, pin to pin; must exceed the crank radius", high=5.0)
    )
    piston_radius_m: float = param(0.02845, _pos("m", "piston radius r (half the bore)", high=1.0))
    skirt_length_m: float = param(0.030, _pos("m", "skirt length l (axial length of the oil film)", high=1.0))
    clearance_m: float = param(
        0.5e-3,
        _pos(
            "m",
            "skirt-liner clearance d (radial, running); seed source: 0.5 mm. Null: derived from clearance_cold_m "
            "(needs it; a value given with clearance_cold_m must equal the derived one)",
            high=0.01,
            optional=True,
        ),
    )  # after construction always the running clearance (derived with clearance_cold_m)
    mass_lateral_kg: float = param(
        0.33,
        _pos(
            "kg",
            "M: the piston assembly (piston + pin + rings): its lateral mass in every model, and its axial mass in "
            "the physical ones (squeeze, the crank train, the bench simulator)",
            high=100.0,
        ),
    )
    mass_reciprocating_kg: float = param(
        0.2,
        _pos(
            "kg",
            "mp of the seed model's y equation (eq 32; the source's piston + pin without rings); the physical "
            "models do not use it (their axial mass is mass_lateral_kg)",
            high=100.0,
        ),
    )
    rod_mass_kg: float = param(0.35, _nonneg("kg", "connecting-rod mass mr", high=100.0))
    crank_inertia_kg_m2: float = param(
        1.3e-3, _nonneg("kg m^2", "crankshaft inertia Ic (not used by the seed's eq 32)", high=100.0)
    )
    rod_mass_ratio: float = param(
        0.4,
        ParamSpec(
            "",
            "j: share of rod mass lumped at the small end = rod CG distance from the big end / L (source: 0.4)",
            low=0.0,
            high=1.0,
        ),
    )
    oil_grade: str = param(
        "SAE30",
        ParamSpec(
            "",
            "oil grade for the viscosity fit",
            kind=str,
            choices=tuple(sorted(OIL_GRADES)),
            normalize=normalize_grade,
        ),
    )
    oil_temperature_c: float = param(
        40.0, ParamSpec("deg C", "oil temperature for the viscosity fit", low=TEMPERATURE_MIN_C, high=TEMPERATURE_MAX_C)
    )
    viscosity_pa_s: float | None = param(
        None,
        _pos("Pa s", "dynamic viscosity override (null: from oil grade and temperature)", high=10.0, optional=True),
    )
    film_temperature_source: str = param(
        "oil",
        ParamSpec(
            "",
            "temperature of the skirt-liner oil film, for its viscosity: oil (oil_temperature_c), liner "
            "(liner_temperature_c: the wall the film runs on) or mean (of liner_temperature_c and "
            "piston_temperature_c)",
            kind=str,
            choices=FILM_TEMPERATURE_SOURCES,
        ),
    )
    step_force_n: float = param(5.0, ParamSpec("N", "F0: amplitude of the step excitation", low=-1e7, high=1e7))
    step_period_s: float = param(0.1, _pos("s", "tau: period of the step excitation (one crank revolution)", high=1e3))
    stiffness_ref_displacement_m: float = param(
        0.05, _pos("m", "y in eq 4, k = R F / y^2 (source: the stroke 2 rc)", high=1.0)
    )
    stiffness_angle_rad: float = param(
        math.asin(0.025 / 0.15),
        ParamSpec(
            "rad", "alpha in eq 5-6 (kx = k sin alpha, ky = k cos alpha); default asin(rc/L)", low=0.0, high=math.pi / 2
        ),
    )
    stiffness_x_n_per_m: float | None = param(
        None, _nonneg("N/m", "kx override (null: eq 4-6)", high=1e12, optional=True)
    )
    stiffness_y_n_per_m: float | None = param(
        None, _nonneg("N/m", "ky override (null: eq 4-6)", high=1e12, optional=True)
    )
    harmonics: int = param(10, ParamSpec("", "n: Fourier harmonics of eq 35", kind=int, low=1, high=100000))
    # The engine: how many cylinders of this piston, rod and film, and how they sit on the crank
    # (docs/engine.md; `engine.cylinder_layout`). One cylinder is the single-cylinder case.
    cylinders: int = param(
        1, ParamSpec("", "number of cylinders (1: a single, the others ignore the engine settings)", kind=int, low=1,
                     high=MAX_CYLINDERS), group="engine"
    )  # fmt: skip
    layout: str = param(
        "inline",
        ParamSpec("", "cylinder arrangement: inline, v (two banks) or boxer (opposed)", kind=str, choices=LAYOUTS),
        group="engine",
    )
    bank_angle_deg: float | None = param(
        None,
        ParamSpec(
            "deg",
            "v layout only: angle between the banks (odd cylinders at +half, even at -half of it from the bisector)",
            low=0.0,
            low_inclusive=False,
            high=180.0,
            high_inclusive=False,
            optional=True,
        ),
        group="engine",
    )
    firing_order: str | None = param(
        None,
        ParamSpec(
            "",
            "the cylinders in firing order, each once, e.g. 1-3-4-2 (a list [1, 3, 4, 2] is read as well); null: "
            "1-2-...-N",
            kind=str,
            form="cylinder numbers 1..cylinders each once, joined by - (e.g. 1-3-4-2)",
            normalize=normalize_firing_order,
            optional=True,
        ),
        group="engine",
    )
    crank_throw_deg: str | None = param(
        None,
        ParamSpec(
            "deg",
            "crank pin angle of each cylinder's throw after cylinder 1's, in the sense of rotation, e.g. 0,180,180,0 "
            "(a list is read as well); null: the even-firing throws of the layout and firing order",
            kind=str,
            form="one finite angle per cylinder, joined by , (e.g. 0,180,180,0)",
            normalize=normalize_throws,
            optional=True,
        ),
        group="engine",
    )
    cylinder_pitch_m: float | None = param(
        None,
        _pos(
            "m",
            "distance between neighbouring cylinders (v, boxer: between rows of two) along the crank axis; null: "
            f"{PITCH_PER_BORE:g} x the bore",
            high=10.0,
            optional=True,
        ),
        group="engine",
    )
    # The `squeeze` model (docs/models.md); the seed model ignores these.
    film_model: str = param(
        "full",
        ParamSpec(
            "", "squeeze film: full (360 deg) or half (cavitated, negative pressure cut)", kind=str, choices=FILM_MODELS
        ),
    )
    film_eccentricity_model: str = param(
        "finite",
        ParamSpec(
            "",
            "eccentricity factor C(e)/C0: finite (Reynolds solved for this l/R) or short (closed form)",
            kind=str,
            choices=ECCENTRICITY_MODELS,
        ),
    )
    film_min_thickness_m: float = param(
        1e-6, _pos("m", "film thickness below which the film factor is held (roughness; mixed lubrication)", high=1e-3)
    )
    contact_stiffness_n_per_m: float = param(
        2e7, _pos("N/m", "penalty stiffness of skirt-liner contact (|x| > clearance)", high=1e12)
    )
    contact_damping_n_s_per_m: float = param(
        1000.0, _nonneg("N s/m", "damping of skirt-liner contact while it is compressed", high=1e9)
    )
    side_force_model: str = param(
        "lumped",
        ParamSpec(
            "",
            "side force: lumped (two-mass rod) or rigid_rod (with the rod's rotary inertia)",
            kind=str,
            choices=SIDE_FORCE_MODELS,
        ),
    )
    rod_inertia_cg_kg_m2: float | None = param(
        None,
        _nonneg(
            "kg m^2",
            "rod moment of inertia about its CG (null: the two-mass value mr j (1 - j) L^2, consistent with the "
            "rod's mass split)",
            high=100.0,
            optional=True,
        ),
    )
    crankcase_pressure_pa: float = param(
        1.0e5, _nonneg("Pa", "pressure under the piston; gas force = (p - this) * area", high=1e8)
    )
    dead_centre_window_rad: float = param(
        0.035, _pos("rad", "half-width of the TDC/BDC zone where the pin force from torque is regularised", high=0.5)
    )
    # Periodic steady state of the streaming physical models (solve(..., method="periodic")).
    periodic_tol_ratio: float = param(
        1e-4,
        _pos(
            "",
            "periodic steady state: stop when the lateral motion changes by at most this share of the clearance from "
            "one cycle to the next (squeeze: x; secondary: both skirt ends, e_top and e_bottom)",
            high=1.0,
        ),
    )
    max_cycles: int = param(
        200, ParamSpec("", "periodic steady state: most cycles to run before giving up", kind=int, low=2, high=1e5)
    )
    # Thermal clearance (off while clearance_cold_m is null): running = cold + R (a_l dT_l - a_p dT_p).
    clearance_cold_m: float | None = param(
        None,
        _pos(
            "m",
            "radial skirt-liner clearance cold, at thermal_reference_temperature_c (null: off, clearance_m is the "
            "running clearance)",
            high=0.01,
            optional=True,
        ),
    )
    piston_temperature_c: float = param(
        150.0, ParamSpec("deg C", "piston skirt temperature (thermal clearance)", low=-50.0, high=500.0)
    )
    liner_temperature_c: float = param(
        110.0, ParamSpec("deg C", "liner temperature at the skirt (thermal clearance)", low=-50.0, high=500.0)
    )
    piston_expansion_per_k: float = param(
        21e-6, _nonneg("1/K", "linear expansion coefficient of the piston skirt (Al-Si alloy about 21e-6)", high=1e-3)
    )
    liner_expansion_per_k: float = param(
        11e-6, _nonneg("1/K", "linear expansion coefficient of the liner (grey cast iron about 11e-6)", high=1e-3)
    )
    thermal_reference_temperature_c: float = param(
        20.0, ParamSpec("deg C", "temperature at which clearance_cold_m holds", low=-50.0, high=100.0)
    )
    # Shear thinning of the oil in the squeeze model's film (off: newtonian).
    viscosity_shear_model: str = param(
        "newtonian",
        ParamSpec(
            "",
            "oil viscosity vs shear rate: newtonian (the low-shear value) or cross (Cross law down to the HTHS value)",
            kind=str,
            choices=VISCOSITY_SHEAR_MODELS,
        ),
    )
    viscosity_hths_pa_s: float | None = param(
        None,
        _pos(
            "Pa s",
            "high-temperature high-shear viscosity at 150 C and 1e6 1/s (null: the grade's SAE J300 minimum)",
            high=1.0,
            optional=True,
        ),
    )
    shear_thinning_critical_rate_per_s: float = param(
        1e6,
        _pos(
            "1/s",
            "Cross law: shear rate of half the thinning at 150 C (shifted with viscosity at other temperatures)",
            high=1e10,
        ),
    )
    shear_thinning_exponent: float = param(1.0, _pos("", "Cross law exponent m", high=2.0))
    # The engine excitation's cylinder: the single-zone model's defaults (cylinder_pressure.py).
    compression_ratio: float = param(
        9.0, ParamSpec("", "geometric compression ratio", low=1.0, low_inclusive=False, high=100.0), group="combustion"
    )
    compression_exponent: float = param(
        1.32,
        ParamSpec("", "polytropic exponent of compression", low=1.0, low_inclusive=False, high=2.0),
        group="combustion",
    )
    expansion_exponent: float = param(
        1.26,
        ParamSpec("", "polytropic exponent of the burned gas' expansion", low=1.0, low_inclusive=False, high=2.0),
        group="combustion",
    )
    intake_pressure_pa: float = param(
        1.0e5,
        _nonneg("Pa", "cylinder pressure through intake and at intake valve closing (absolute)", high=1e8),
        group="combustion",
    )
    exhaust_pressure_pa: float = param(
        1.05e5, _nonneg("Pa", "cylinder pressure through the exhaust stroke (absolute)", high=1e8), group="combustion"
    )
    heat_release_j: float = param(
        280.0, _nonneg("J", "net heat release per cycle (0: motored); the load", high=1e7), group="combustion"
    )
    intake_close_deg: float = param(
        -145.0,
        ParamSpec("deg", "intake valve closing: compression starts here", low=-180.0, high=0.0, high_inclusive=False),
        group="combustion",
    )
    burn_start_deg: float = param(
        -17.0, ParamSpec("deg", "start of the Wiebe burn", low=-180.0, high=360.0), group="combustion"
    )
    burn_duration_deg: float = param(50.0, _pos("deg", "Wiebe burn duration", high=360.0), group="combustion")
    wiebe_a: float = param(5.0, _pos("", "Wiebe efficiency factor a", high=100.0), group="combustion")
    wiebe_m: float = param(
        2.0, _nonneg("", "Wiebe form factor m (the exponent is m + 1)", high=20.0), group="combustion"
    )
    exhaust_open_deg: float = param(
        130.0, _pos("deg", "exhaust valve opening: blowdown starts here", high=360.0), group="combustion"
    )
    blowdown_deg: float = param(
        70.0, _pos("deg", "blowdown to the exhaust pressure lasts this long", high=360.0), group="combustion"
    )
    # The secondary model (docs/secondary.md, section 2): the source's piston (the 127 cc engine's
    # assumptions); presets set their own.
    pin_offset_m: float = param(
        0.0,
        ParamSpec("m", "pin axis from the piston axis, + towards thrust (d_p)", low=-0.1, high=0.1),
        group="secondary",
    )
    cg_offset_lateral_m: float = param(
        0.0,
        ParamSpec("m", "piston CG from the piston axis, + towards thrust (X_g; xi_g = X_g - d_p)", low=-0.1, high=0.1),
        group="secondary",
    )
    cg_offset_axial_m: float = param(
        0.004, ParamSpec("m", "piston CG above the pin axis (zeta_g)", low=-1.0, high=1.0), group="secondary"
    )
    skirt_top_from_pin_m: float = param(
        0.012,
        _nonneg(
            "m", "skirt top edge above the pin axis (zeta_t); the pin lies on the skirt: <= skirt_length_m", high=1.0
        ),
        group="secondary",
    )
    piston_inertia_kg_m2: float = param(
        1.3e-4,
        _pos("kg m^2", "piston moment of inertia about its CG, axis parallel to the pin", high=10.0),
        group="secondary",
    )
    skirt_profile: str = param(
        "barrel",
        ParamSpec("", "axial skirt profile: barrel, table or none", kind=str, choices=SKIRT_PROFILES),
        group="secondary",
    )
    skirt_barrel_crown_from_top_m: float = param(
        0.0165,
        _nonneg("m", "barrel profile: distance of the largest diameter from the skirt top edge (s_c)", high=1.0),
        group="secondary",
    )
    skirt_barrel_drop_top_m: float = param(
        20e-6, _nonneg("m", "barrel profile: radial drop at the skirt top edge (d_t)", high=1e-3), group="secondary"
    )
    skirt_barrel_drop_bottom_m: float = param(
        10e-6, _nonneg("m", "barrel profile: radial drop at the skirt bottom edge (d_b)", high=1e-3), group="secondary"
    )
    skirt_profile_table: ProfileTable | None = param(  # noqa: RUF009 - a field specifier, as field()
        None,
        ParamSpec(
            "m",
            "table profile: [[z_m, drop_m], ...] from the skirt top (PCHIP between the points); as a ROS parameter the "
            "flat list z0, d0, z1, d1, ...",
            kind=list,
            optional=True,
        ),
        group="secondary",
    )
    skirt_ovality_m: float = param(
        0.0,
        ParamSpec("m", "diametral ovality D(thrust axis) - D(pin axis) (D_ov)", low=-1e-3, high=1e-3),
        group="secondary",
    )
    skirt_arc_rad: float = param(
        0.873,
        ParamSpec(
            "rad",
            "half-angle of each skirt pad about the thrust and anti-thrust axes; pi/2 = full circumference",
            low=0.0,
            low_inclusive=False,
            high=math.pi / 2,
        ),
        group="secondary",
    )
    oil_film_inlet_m: float | None = param(
        None,
        _pos("m", "oil layer met by the skirt's inlet edge (jfo only); null = fully flooded", high=1e-3, optional=True),
        group="secondary",
    )
    cavitation_model: str = param(
        "reynolds",
        ParamSpec(
            "",
            "film cavitation: reynolds (Swift-Stieber), gumbel (half-Sommerfeld), jfo (mass conserving), none (tests)",
            kind=str,
            choices=CAVITATION_MODELS,
        ),
        group="secondary",
    )
    jfo_scheme: str = param(
        "mass_conserving",
        ParamSpec(
            "",
            "jfo's film fraction over a step: mass_conserving (solved with the pressure at the step's end, "
            "backward Euler, a complementarity problem: oil is conserved to round-off) or explicit (advanced from "
            "the step's start and clipped to [0, 1], the oil lost at the clip not accounted for)",
            kind=str,
            choices=JFO_SCHEMES,
        ),
        group="secondary",
    )
    cavitated_shear: str = param(
        "model",
        ParamSpec(
            "",
            "viscous shear where the film is cavitated: film_fraction (only the oil there shears: jfo's film "
            "fraction, for reynolds and gumbel h_r / h downstream of the rupture), full (the whole gap), model "
            "(jfo film_fraction, the others full)",
            kind=str,
            choices=CAVITATED_SHEAR,
        ),
        group="secondary",
    )
    thermal_profile: str = param(
        "off",
        ParamSpec(
            "",
            "hot skirt shape: off (the cold profile) or linear (skirt temperature linear from its top edge to its "
            "bottom edge, each radius grown by R a_p (T(z) - piston_temperature_c): clearance_m holds where "
            "T(z) = piston_temperature_c)",
            kind=str,
            choices=THERMAL_PROFILES,
        ),
        group="secondary",
    )
    piston_temperature_top_c: float = param(
        170.0,
        ParamSpec("deg C", "skirt temperature at its top edge (thermal_profile linear)", low=-50.0, high=500.0),
        group="secondary",
    )
    piston_temperature_bottom_c: float = param(
        130.0,
        ParamSpec("deg C", "skirt temperature at its bottom edge (thermal_profile linear)", low=-50.0, high=500.0),
        group="secondary",
    )
    skirt_temperature_pin_delta_c: float = param(
        0.0,
        ParamSpec(
            "deg C",
            "thermal ovality (thermal_profile linear): how much hotter the skirt is on its pin axis than on its "
            "thrust axis (the pin bosses' metal); the hot ovality is skirt_ovality_m - 2 R a_p x this",
            low=-200.0,
            high=200.0,
        ),
        group="secondary",
    )
    skirt_compliance: str = param(
        "none",
        ParamSpec(
            "",
            "elastic skirt: none (rigid), winkler (every point of the skirt recedes by p R^2 / (E t) under the film "
            "pressure p: the membrane compliance of a ring of wall thickness t) or file (a compliance matrix "
            "exported by an FE tool, skirt_compliance_file); needs film_solver direct",
            kind=str,
            choices=SKIRT_COMPLIANCES,
        ),
        group="secondary",
    )
    skirt_modulus_pa: float = param(
        7.0e10,
        _pos("Pa", "Young's modulus E of the skirt's alloy (skirt_compliance winkler)", high=1e13),
        group="secondary",
    )
    skirt_wall_thickness_m: float = param(
        3.0e-3,
        _pos("m", "wall thickness t of the skirt (skirt_compliance winkler)", high=0.1),
        group="secondary",
    )
    skirt_compliance_file: str | None = param(
        None,
        ParamSpec(
            "",
            "the skirt's compliance matrix exported by an FE tool (skirt_compliance file): a CSV file, one row per "
            "FE node: vt_rad, z_m, then the node's row of the matrix [m/N] (docs/secondary.md, section 4.4)",
            kind=str,
            form="a path to a CSV file",
            normalize=normalize_path,
            optional=True,
        ),
        group="secondary",
    )
    surface_roughness_m: float = param(
        0.5e-6, _pos("m", "combined RMS roughness sigma = sqrt(s1^2 + s2^2)", high=1e-4), group="secondary"
    )
    asperity_eta_beta_sigma: float = param(
        0.04, _pos("", "Greenwood-Tripp: summit density x summit radius x sigma", high=1.0), group="secondary"
    )
    asperity_sigma_over_beta: float = param(
        1e-3, _pos("", "Greenwood-Tripp: sigma / summit radius", high=1.0), group="secondary"
    )
    composite_modulus_pa: float = param(
        4.7e10, _pos("Pa", "composite modulus E*, 1/E* = (1-nu1^2)/E1 + (1-nu2^2)/E2", high=1e13), group="secondary"
    )
    boundary_friction_coeff: float = param(
        0.1, _nonneg("", "asperity (boundary) friction coefficient mu_b", high=2.0), group="secondary"
    )
    asperity_f52: str = param(
        "power_fit",
        ParamSpec(
            "", "Greenwood-Tripp F5/2: power_fit (4.4086e-5 (4 - l)^6.804) or exact", kind=str, choices=F52_MODELS
        ),
        group="secondary",
    )
    friction_reg_speed_m_s: float = param(
        0.01,
        _pos("m/s", "speed of the tanh regularisation of sign(U) in boundary friction", high=10.0),
        group="secondary",
    )
    rod_lateral_inertia: bool = param(
        True, ParamSpec("", "include the rod's added lateral mass I_B / L^2 at the pin", kind=bool), group="secondary"
    )
    tilt_locked: bool = param(
        False, ParamSpec("", "hold the tilt at 0 (one DOF: lateral translation only)", kind=bool), group="secondary"
    )
    grid_circumferential: int = param(
        17,
        ParamSpec("", "film grid: nodes across each pad's arc (odd, >= 3)", kind=int, low=3, high=1001),
        group="secondary",
    )
    grid_axial: int = param(
        25, ParamSpec("", "film grid: nodes along the skirt (>= 3)", kind=int, low=3, high=2001), group="secondary"
    )
    slap_arrival_gap_ratio: float = param(
        0.5,
        _pos("", "slap event: a skirt end arrives when the film on its side is <= this x clearance_m", high=10.0),
        group="secondary",
    )
    pin_friction_coefficient: float = param(
        0.0,
        _nonneg(
            "",
            "pin bearing friction coefficient mu_pin: a moment mu_pin |F_pin| r_pin on the tilt against the piston's "
            "rotation relative to the rod (0: a frictionless pin)",
            high=1.0,
        ),
        group="secondary",
    )
    pin_radius_m: float = param(
        0.007, _pos("m", "piston pin radius r_pin (the pin friction's arm)", high=0.1), group="secondary"
    )
    slap_metric: str = param(
        "impact",
        ParamSpec(
            "",
            "slap events: impact (velocity and effective-mass energy when the end's film falls to "
            "slap_arrival_gap_ratio x clearance_m, located between samples) or traverse_peak (the peak speed of "
            "each crossing that ends on a thin film)",
            kind=str,
            choices=SLAP_METRICS,
        ),
        group="secondary",
    )
    integrator_tolerance_scale: float = param(
        1.0,
        ParamSpec(
            "",
            "scales the integrator's absolute tolerances (1: 1e-4 c on e_p, 1e-4 c / l_s on the tilt, times omega on "
            "the rates); the same for solve and the live node; other values for convergence studies",
            low=0.0,
            low_inclusive=False,
            high=1000.0,
        ),
        group="secondary",
    )
    integrator_max_step_deg: float = param(
        0.5,
        ParamSpec(
            "deg",
            "longest integrator step in crank angle (virtual points between coarser samples); 0.5 resolves the "
            "drive; the same for solve and the live node",
            low=0.0,
            low_inclusive=False,
            high=30.0,
        ),
        group="secondary",
    )
    film_solver: str = param(
        "direct",
        ParamSpec(
            "",
            "film forces: direct (Reynolds at every step) or table (tabulated once per geometry, cached on disk; the "
            "faster)",
            kind=str,
            choices=FILM_SOLVERS,
        ),
        group="secondary",
    )
    # Test-only switches (verification cases); the defaults are the physical model.
    film_wedge: bool = param(
        True,
        ParamSpec("", "test switch: keep the sliding (wedge) term of the Reynolds equation", kind=bool),
        group="secondary",
    )
    film_flow: str = param(
        "both",
        ParamSpec(
            "", "test switch: both, axial_only or circumferential_only pressure flow", kind=str, choices=FILM_FLOWS
        ),
        group="secondary",
    )
    skirt_friction_in_dynamics: bool = param(
        True,
        ParamSpec("", "test switch: skirt friction acts on the secondary motion (false: output only)", kind=bool),
        group="secondary",
    )
    external_force_n: float = param(
        0.0,
        ParamSpec("N", "test load: constant lateral force at the pin, + towards thrust", low=-1e7, high=1e7),
        group="secondary",
    )
    external_moment_n_m: float = param(
        0.0,
        ParamSpec("N m", "test load: constant moment about the pin, + in the tilt sense", low=-1e6, high=1e6),
        group="secondary",
    )

    # Per-cylinder overrides, ((cylinder, name, value), ...) sorted: given as "cylinder_K.NAME" keys
    # (`from_mapping`, `to_dict`); not in PARAM_SPECS (a parameter of one cylinder, not of the engine).
    cylinder_overrides: tuple[tuple[int, str, Any], ...] = field(default=(), metadata={"spec": None, "group": ""})

    def __post_init__(self) -> None:
        given_clearance = self.clearance_m
        for name, spec in PARAM_SPECS.items():
            object.__setattr__(self, name, spec.check(name, getattr(self, name)))
        if self.clearance_cold_m is None:
            if self.clearance_m is None:
                raise ParameterError("clearance_m", None, "null (derived) needs clearance_cold_m")
        else:
            running = self.thermal_clearance_m()
            if not 0.0 < running < min(self.piston_radius_m, 0.01):
                raise ParameterError(
                    "clearance_cold_m",
                    self.clearance_cold_m,
                    f"gives a running clearance of {running:.4g} m at piston {self.piston_temperature_c:g} C and "
                    f"liner {self.liner_temperature_c:g} C; it must stay in (0, min(piston_radius_m, 0.01 m))",
                )
            if given_clearance is not None and not math.isclose(float(given_clearance), running, rel_tol=1e-9):
                raise ParameterError(
                    "clearance_m",
                    given_clearance,
                    f"clearance_cold_m is set, so the running clearance is derived ({running:.6g} m); leave "
                    f"clearance_m out or null (ROS: {-1.0:g})",
                )
            object.__setattr__(self, "clearance_m", running)
        if self.rod_length_m <= self.crank_radius_m:
            raise ParameterError(
                "rod_length_m", self.rod_length_m, f"must exceed crank_radius_m = {self.crank_radius_m:g} m"
            )
        if self.film_temperature_source != "oil" and self.viscosity_pa_s is None:
            t = self.film_temperature_c
            if not TEMPERATURE_MIN_C <= t <= TEMPERATURE_MAX_C:
                key = "liner_temperature_c"
                if self.film_temperature_source == "mean":  # the one farther beyond the fit's range
                    key = max(
                        ("liner_temperature_c", "piston_temperature_c"),
                        key=lambda n: max(TEMPERATURE_MIN_C - getattr(self, n), getattr(self, n) - TEMPERATURE_MAX_C),
                    )
                raise ParameterError(
                    key,
                    getattr(self, key),
                    f"gives a film temperature of {t:g} C (film_temperature_source {self.film_temperature_source}), "
                    f"outside the viscosity fit's [{TEMPERATURE_MIN_C:g}, {TEMPERATURE_MAX_C:g}] C",
                )
        if self.viscosity_shear_model != "newtonian":
            try:
                self.shear_thinning  # noqa: B018 - validates the law's parameters
            except ValueError as exc:
                raise ParameterError("viscosity_hths_pa_s", self.viscosity_hths_pa_s, str(exc)) from None
        if self.clearance_m >= self.piston_radius_m:
            raise ParameterError(
                "clearance_m", self.clearance_m, f"must be below piston_radius_m = {self.piston_radius_m:g} m"
            )
        if self.film_min_thickness_m >= self.clearance_m:
            raise ParameterError(
                "film_min_thickness_m", self.film_min_thickness_m, f"must be below clearance_m = {self.clearance_m:g} m"
            )
        try:
            self.cylinder_params()
        except ValueError as exc:  # the cylinder model's own rules ("name=value: ...")
            key = str(exc).split("=", 1)[0]
            key = key if key in COMBUSTION_SPECS else "burn_start_deg"
            raise ParameterError(key, getattr(self, key), str(exc).split(": ", 1)[-1]) from None
        self._check_engine()

    def _check_engine(self) -> None:
        """The engine description's own rules and every per-cylinder override (one line each)."""
        n = self.cylinders
        if self.layout == "v" and self.bank_angle_deg is None:
            raise ParameterError("bank_angle_deg", None, "layout=v needs the angle between its banks")
        if self.layout != "v" and self.bank_angle_deg is not None:
            raise ParameterError(
                "bank_angle_deg", self.bank_angle_deg, f"applies to layout=v only (this is {self.layout})"
            )
        if self.layout != "inline" and n < 2:
            raise ParameterError("layout", self.layout, "a v or boxer engine needs cylinders >= 2")
        if self.firing_order is not None:
            order = [int(c) for c in self.firing_order.split("-")]
            if sorted(order) != list(range(1, n + 1)):
                raise ParameterError(
                    "firing_order", self.firing_order, f"must name each of the cylinders 1..{n} exactly once"
                )
        if self.crank_throw_deg is not None and len(self.crank_throw_deg.split(",")) != n:
            raise ParameterError("crank_throw_deg", self.crank_throw_deg, f"needs one angle per cylinder ({n})")
        overrides = []
        for item in self.cylinder_overrides:
            k, name, value = item
            key = f"cylinder_{k}.{name}"
            if not 1 <= k <= n:
                raise ParameterError(key, value, f"no cylinder {k}: cylinders={n}")
            if name not in PARAM_SPECS:
                raise UnknownParameterError(key, value, [f"cylinder_{k}.{p}" for p in CYLINDER_PARAM_NAMES])
            if name not in CYLINDER_PARAM_NAMES:
                raise ParameterError(key, value, "an engine parameter: the same for every cylinder")
            overrides.append((k, name, _checked_override(key, name, value)))
        keys = [(k, name) for k, name, _ in overrides]
        if len(set(keys)) != len(keys):
            k, name = next(x for x in keys if keys.count(x) > 1)
            raise ParameterError(f"cylinder_{k}.{name}", None, "given twice")
        object.__setattr__(self, "cylinder_overrides", tuple(sorted(overrides, key=lambda o: (o[0], o[1]))))
        for k in sorted({k for k, _, _ in overrides}):
            self.cylinder(k)  # the cylinder's own parameters must hold together too

    def cylinder(self, k: int) -> PistonParams:
        """Cylinder `k`'s own parameters (1-based): this engine's piston, rod and film with its overrides,
        as a single cylinder (the engine settings at their defaults), so `solve` runs it as one."""
        if not 1 <= k <= self.cylinders:
            raise ParameterError("cylinder", k, f"no cylinder {k}: cylinders={self.cylinders}")
        single: dict[str, Any] = {name: None for name in ENGINE_NAMES} | {"cylinders": 1, "layout": "inline"}
        own = {name: value for c, name, value in self.cylinder_overrides if c == k}
        base = dataclasses.replace(self, cylinder_overrides=(), **single) if self.cylinders > 1 or own else self
        if not own:
            return base
        prefix = f"cylinder_{k}."
        try:
            return from_mapping(own, base=base)
        except ParameterError as exc:
            raise ParameterError(prefix + exc.key, exc.value, exc.allowed) from None

    def cylinder_params(self) -> CylinderPressureParams:
        """The engine excitation's cylinder: the combustion settings above on this crank train's geometry."""
        return CylinderPressureParams(
            bore_m=2.0 * self.piston_radius_m,
            stroke_m=2.0 * self.crank_radius_m,
            rod_length_m=self.rod_length_m,
            crankcase_pressure_pa=self.crankcase_pressure_pa,
            **{name: getattr(self, name) for name in COMBUSTION_NAMES},
        )

    def thermal_clearance_m(self) -> float:
        """Running radial clearance from the cold one: c_cold + R (a_l (T_l - T_ref) - a_p (T_p - T_ref)) [m].

        Bore and piston grow by D a dT each; the radial clearance by half the difference. The
        film radius is not changed (0.3 % at most). Raises if clearance_cold_m is not set.
        """
        if self.clearance_cold_m is None:
            raise ValueError("clearance_cold_m is not set: clearance_m is the running clearance")
        ref = self.thermal_reference_temperature_c
        growth = self.liner_expansion_per_k * (self.liner_temperature_c - ref) - self.piston_expansion_per_k * (
            self.piston_temperature_c - ref
        )
        return self.clearance_cold_m + self.piston_radius_m * growth

    @property
    def rod_inertia_kg_m2(self) -> float:
        """Rod inertia about its CG in use [kg m^2]: the override, else the two-mass value mr j (1 - j) L^2."""
        if self.rod_inertia_cg_kg_m2 is not None:
            return self.rod_inertia_cg_kg_m2
        j = self.rod_mass_ratio
        return self.rod_mass_kg * j * (1.0 - j) * self.rod_length_m**2

    @property
    def shear_thinning(self) -> ShearThinning | None:
        """The Cross law of the oil in use (None when viscosity_shear_model is newtonian)."""
        if self.viscosity_shear_model == "newtonian":
            return None
        return ShearThinning.for_grade(
            self.oil_grade,
            self.film_temperature_c,
            self.viscosity_hths_pa_s,
            self.shear_thinning_critical_rate_per_s,
            self.shear_thinning_exponent,
        )

    @property
    def film_temperature_c(self) -> float:
        """The film's temperature [deg C] its viscosity is taken at (`film_temperature_source`)."""
        source = self.film_temperature_source
        if source == "liner":
            return self.liner_temperature_c
        if source == "mean":
            return 0.5 * (self.liner_temperature_c + self.piston_temperature_c)
        return self.oil_temperature_c

    def film_temperature_entry(self) -> dict[str, float]:
        """{"film_temperature_c": ...} for a summary's coefficients, or {} when viscosity_pa_s overrides it."""
        return {"film_temperature_c": self.film_temperature_c} if self.viscosity_pa_s is None else {}

    @property
    def viscosity(self) -> float:
        """Dynamic viscosity in use [Pa s]: the override, else the grade at the film's temperature."""
        if self.viscosity_pa_s is not None:
            return self.viscosity_pa_s
        return oil_viscosity_pa_s(self.oil_grade, self.film_temperature_c)

    @property
    def piston_area_m2(self) -> float:
        return math.pi * self.piston_radius_m**2

    def replace(self, **changes: Any) -> PistonParams:
        """A validated copy with `changes` applied (unknown keys raise ParameterError)."""
        return from_mapping(changes, base=self)

    def to_dict(self) -> dict[str, Any]:
        """Field -> value, plain YAML/JSON types (the profile table as a list of [z_m, drop_m] lists)."""
        out = dataclasses.asdict(self)
        del out["cylinder_overrides"]
        if self.skirt_profile_table is not None:
            out["skirt_profile_table"] = [list(pair) for pair in self.skirt_profile_table]
        for k, name, value in self.cylinder_overrides:
            plain = [list(pair) for pair in value] if name == "skirt_profile_table" and value is not None else value
            out[f"cylinder_{k}.{name}"] = plain
        return out


# The parameter table, read from the fields (each spec written once, beside its default).
PARAM_SPECS: dict[str, ParamSpec] = {
    f.name: f.metadata["spec"] for f in dataclasses.fields(PistonParams) if f.metadata["spec"] is not None
}
PARAM_NAMES: tuple[str, ...] = tuple(PARAM_SPECS)
ENGINE_SPECS: dict[str, ParamSpec] = {
    f.name: f.metadata["spec"] for f in dataclasses.fields(PistonParams) if f.metadata["group"] == "engine"
}
ENGINE_NAMES: tuple[str, ...] = tuple(ENGINE_SPECS)
# What a per-cylinder override may change: everything but the engine description.
CYLINDER_PARAM_NAMES: tuple[str, ...] = tuple(name for name in PARAM_NAMES if name not in ENGINE_SPECS)
COMBUSTION_SPECS: dict[str, ParamSpec] = {
    f.name: f.metadata["spec"] for f in dataclasses.fields(PistonParams) if f.metadata["group"] == "combustion"
}
COMBUSTION_NAMES: tuple[str, ...] = tuple(COMBUSTION_SPECS)
SECONDARY_SPECS: dict[str, ParamSpec] = {
    f.name: f.metadata["spec"] for f in dataclasses.fields(PistonParams) if f.metadata["group"] == "secondary"
}
SECONDARY_NAMES: tuple[str, ...] = tuple(SECONDARY_SPECS)
assert not set(OPERATING_POINT_SPECS) & set(PARAM_SPECS), "an operating point is also a parameter"


def _parameters_section() -> str:
    """PistonParams' numpydoc Parameters entries, one per field, from PARAM_SPECS (not written twice)."""
    lines = []
    for f in dataclasses.fields(PistonParams):
        if f.name == "cylinder_overrides":
            lines.append("    cylinder_overrides : tuple of (int, str, value), default ()")
            lines.append(
                "        Per-cylinder values of the other parameters, (cylinder, name, value); written as keys "
                "cylinder_K.NAME in a mapping, a params file or --set (docs/engine.md)."
            )
            continue
        spec = PARAM_SPECS[f.name]
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[operator]
        kind = "str" if spec.choices else spec.kind.__name__
        lines.append(f"    {f.name} : {kind}{', optional' if spec.optional else ''}, default {default!r}")
        lines.append(f"        {spec.description[:1].upper()}{spec.description[1:]}; {spec.allowed()}.")
    return "\n".join(lines)


PistonParams.__doc__ = (PistonParams.__doc__ or "").replace(
    "    (every field, from `PARAM_SPECS`: its type, default, meaning and allowed values with the unit)",
    _parameters_section(),
)


def nearest_name(key: str, known: Iterable[str]) -> str | None:
    """The known name closest to a misspelled `key` (difflib), or None if nothing is close. A dotted
    key (an old nested name such as cylinder.burn_start) is matched by its last part first."""
    names = list(known)
    for candidate in ([key.rsplit(".", 1)[1]] if "." in key else []) + [key]:
        close = difflib.get_close_matches(candidate, names, n=1, cutoff=0.6)
        if close:
            return close[0]
    return None


class UnknownParameterError(ParameterError):
    """A key that names no parameter: says which known name is nearest."""

    def __init__(self, key: str, value: object, known: Iterable[str]):
        known = sorted(known)
        hint = nearest_name(key, known)
        allowed = f"did you mean {hint}?" if hint else "known: " + ", ".join(known)
        super().__init__(key, value, allowed)
        self.args = (f"unknown parameter {key}={value!r}: {allowed}",)


def from_mapping(values: Mapping[str, Any], base: PistonParams | None = None) -> PistonParams:
    """PistonParams from `base` (default: the dataclass defaults) with `values` applied."""
    values = flatten_cylinder_keys(values)
    unknown = sorted(k for k in set(values) - set(PARAM_NAMES) if not CYLINDER_KEY.match(k))
    if unknown:
        raise UnknownParameterError(unknown[0], values[unknown[0]], PARAM_NAMES)
    merged = (base or PistonParams()).to_dict()
    merged.update(values)
    overrides = []
    for key in [k for k in merged if CYLINDER_KEY.match(k)]:
        match = CYLINDER_KEY.match(key)
        assert match is not None
        overrides.append((int(match.group(1)), match.group(2), merged.pop(key)))
    merged["cylinder_overrides"] = tuple(overrides)
    # With a cold clearance the running one is derived: re-derive it unless given in `values`;
    # a running clearance given alone switches the thermal clearance off.
    if merged.get("clearance_cold_m") is not None and "clearance_m" not in values:
        merged["clearance_m"] = None
    elif values.get("clearance_m") is not None and "clearance_cold_m" not in values:
        merged["clearance_cold_m"] = None
    return PistonParams(**merged)


def flatten_cylinder_keys(values: Mapping[str, Any]) -> dict[str, Any]:
    """`cylinder_K: {NAME: value}` (a plain YAML file's nesting) -> `cylinder_K.NAME: value`; other keys kept."""
    out: dict[str, Any] = {}
    for key, value in values.items():
        if isinstance(value, Mapping) and re.fullmatch(r"cylinder_\d+", str(key)):
            out.update({f"{key}.{name}": v for name, v in value.items()})
        else:
            out[key] = value
    return out


def _checked_override(key: str, name: str, value: Any) -> Any:
    """An override's value checked by parameter `name`'s spec, its error naming `key` (the override's full name)."""
    try:
        return PARAM_SPECS[name].check(name, value)
    except ParameterError as exc:
        raise ParameterError(key, exc.value, exc.allowed) from None
