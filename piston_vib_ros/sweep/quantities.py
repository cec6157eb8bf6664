"""What a sweep can vary: every canonical parameter, and the engine excitation's operating point.

An engine's sweep (`cylinders` > 1 in its base) can also vary or set one cylinder's own value of a
parameter, `cylinder_K.NAME` (a per-cylinder override: NAME one of `CYLINDER_PARAM_NAMES`), with NAME's
unit and range.

The operating point is `rpm` (the engine excitation's constant speed) and the load, given as
one of `peak_pressure_pa` (the cycle's peak cylinder pressure) or `imep_pa` (its net indicated
mean effective pressure): the single-zone cylinder model's heat release is solved for the
target (`piston_vib_core.engine.load.heat_release_for_peak_pressure` / `_for_imep`).
Both apply to the engine excitation only.
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Mapping
from typing import Any

from piston_vib_core.params import (
    COMBUSTION_NAMES,
    CYLINDER_KEY,
    CYLINDER_PARAM_NAMES,
    OPERATING_POINT_SPECS,
    PARAM_NAMES,
    PARAM_SPECS,
    SECONDARY_NAMES,
    ParamSpec,
)

LOAD_QUANTITIES = ("peak_pressure_pa", "imep_pa")
OPERATING_SPECS: dict[str, ParamSpec] = {
    "rpm": OPERATING_POINT_SPECS["rpm"],  # default: the preset's (spec.py)
    "peak_pressure_pa": ParamSpec(
        "Pa", "peak cylinder pressure (load): heat release solved for it", low=0.0, low_inclusive=False, high=1e8
    ),
    "imep_pa": ParamSpec("Pa", "net IMEP (load): heat release solved for it", low=-1e7, high=1e8),
}
OPERATING_QUANTITIES: tuple[str, ...] = tuple(OPERATING_SPECS)
QUANTITIES: tuple[str, ...] = (*PARAM_NAMES, *OPERATING_QUANTITIES)

# Parameters the solve of a (model, excitation) never reads: varying one would give identical
# rows, so a spec that varies or sets it is refused (test_sweep_spec checks each entry).
_SQUEEZE_ONLY = (
    "film_model",
    "film_eccentricity_model",
    "film_min_thickness_m",
    "contact_stiffness_n_per_m",
    "contact_damping_n_s_per_m",
    "side_force_model",
    "rod_inertia_cg_kg_m2",
    "crankcase_pressure_pa",
    "dead_centre_window_rad",
)
_SEED_ONLY = ("stiffness_ref_displacement_m", "stiffness_angle_rad", "stiffness_x_n_per_m", "stiffness_y_n_per_m")
# squeeze parameters the secondary model does not read (it has its own film, contact and rigid rod)
_SQUEEZE_FILM = (
    "film_model",
    "film_eccentricity_model",
    "contact_stiffness_n_per_m",
    "contact_damping_n_s_per_m",
    "side_force_model",
)
NOT_READ: dict[tuple[str, str], tuple[str, ...]] = {
    ("seed", "step"): (*_SQUEEZE_ONLY, *COMBUSTION_NAMES, *SECONDARY_NAMES),
    ("seed", "engine"): ("step_period_s", *SECONDARY_NAMES),
    ("squeeze", "step"): (*_SEED_ONLY, "crankcase_pressure_pa", "dead_centre_window_rad", *COMBUSTION_NAMES,
                          *SECONDARY_NAMES),
    ("squeeze", "engine"): (*_SEED_ONLY, "step_force_n", "step_period_s", *SECONDARY_NAMES),
    ("secondary", "engine"): (*_SEED_ONLY, "step_force_n", "step_period_s", "mass_reciprocating_kg", *_SQUEEZE_FILM),
}  # fmt: skip

# Parameters read only when another one switches their feature on: (parameters, the switches,
# is it on for these base values, what to say). Varying or setting one while its feature is off and
# none of its switches is varied is refused too.
SWITCHED: tuple[tuple[tuple[str, ...], tuple[str, ...], Callable[[Mapping[str, Any]], bool], str], ...] = (
    (
        ("liner_expansion_per_k", "thermal_reference_temperature_c"),
        ("clearance_cold_m",),
        lambda p: p["clearance_cold_m"] is not None,
        "the thermal clearance is off (clearance_cold_m is null)",
    ),
    (
        ("liner_temperature_c",),  # also the film's temperature (film_temperature_source liner or mean)
        ("clearance_cold_m", "film_temperature_source"),
        lambda p: p["clearance_cold_m"] is not None or p["film_temperature_source"] != "oil",
        "the thermal clearance is off (clearance_cold_m is null) and the film is at oil_temperature_c "
        "(film_temperature_source oil)",
    ),
    (
        ("piston_expansion_per_k",),  # also the hot skirt profile's
        ("clearance_cold_m", "thermal_profile"),
        lambda p: p["clearance_cold_m"] is not None or p["thermal_profile"] == "linear",
        "the thermal clearance is off (clearance_cold_m is null) and so is the skirt's thermal_profile",
    ),
    (
        ("piston_temperature_c",),  # also the hot skirt profile's reference and the mean film temperature
        ("clearance_cold_m", "thermal_profile", "film_temperature_source"),
        lambda p: (
            p["clearance_cold_m"] is not None
            or p["thermal_profile"] == "linear"
            or p["film_temperature_source"] == "mean"
        ),
        "the thermal clearance is off (clearance_cold_m is null), so is the skirt's thermal_profile, and the "
        "film's temperature is not the mean (film_temperature_source)",
    ),
    (
        ("oil_temperature_c",),
        ("film_temperature_source",),
        lambda p: p["film_temperature_source"] == "oil",
        "the film's temperature is not the oil's (film_temperature_source)",
    ),
    (
        ("piston_temperature_top_c", "piston_temperature_bottom_c", "skirt_temperature_pin_delta_c"),
        ("thermal_profile",),
        lambda p: p["thermal_profile"] == "linear",
        "the skirt's thermal_profile is off",
    ),
    (
        ("skirt_modulus_pa", "skirt_wall_thickness_m"),
        ("skirt_compliance",),
        lambda p: p["skirt_compliance"] == "winkler",
        "the skirt is not winkler-elastic (skirt_compliance)",
    ),
    (
        ("jfo_scheme",),
        ("cavitation_model",),
        lambda p: p["cavitation_model"] == "jfo",
        "the film's cavitation_model is not jfo",
    ),
    (
        ("skirt_compliance_file",),
        ("skirt_compliance",),
        lambda p: p["skirt_compliance"] == "file",
        "the skirt's compliance is not read from a file (skirt_compliance)",
    ),
    (
        ("viscosity_hths_pa_s", "shear_thinning_critical_rate_per_s", "shear_thinning_exponent"),
        ("viscosity_shear_model",),
        lambda p: p["viscosity_shear_model"] == "cross",
        "the oil is newtonian (viscosity_shear_model)",
    ),
)
PERIODIC_ONLY = ("periodic_tol_ratio", "max_cycles")  # read by solve(method="periodic") only


def not_read(model: str, excitation: str, method: str) -> set[str]:
    """The parameters a solve of `model` under `excitation` by `method` never reads."""
    ignored = set(NOT_READ.get((model, excitation), ()))
    if method != "fourier":
        ignored.add("harmonics")
    if method != "periodic":
        ignored.update(PERIODIC_ONLY)
    return ignored


def not_read_from_inputs(model: str, cylinders: int = 1) -> set[str]:
    """The parameters `model` never reads when the crank inputs come from outside (replay of a
    recording, the live dynamics node): the engine's operating point is in the inputs, and so is a
    single cylinder's pressure, so its combustion settings are not read either. An engine
    (`cylinders` > 1, docs/engine.md) reads them: a cylinder without its own pressure topic runs on
    its modelled pressure."""
    unread = not_read(model, "engine", "replay")
    return unread if cylinders > 1 else unread | set(COMBUSTION_NAMES)


# The load given as a design quantity replaces the cylinder's heat release: not both.
HEAT_RELEASE = "heat_release_j"


def switched_off(name: str, base: Mapping[str, Any], varied: Collection[str]) -> str | None:
    """Why `name` is not read with these base parameters (its switch off and not varied), or None."""
    own = own_name(name)
    for names, switches, is_on, why in SWITCHED:
        if own in names and not any(s in varied for s in switches) and not is_on(base):
            return why
    return None


def own_name(name: str) -> str:
    """The parameter a quantity sets: NAME of a cylinder's `cylinder_K.NAME`, else the name itself."""
    match = CYLINDER_KEY.match(name)
    return match.group(2) if match else name


def cylinder_of(name: str) -> int | None:
    """K of `cylinder_K.NAME`, None for any other quantity."""
    match = CYLINDER_KEY.match(name)
    return int(match.group(1)) if match else None


def is_quantity(name: str) -> bool:
    """A quantity a sweep knows: QUANTITIES, or `cylinder_K.NAME` with NAME a per-cylinder parameter."""
    return name in QUANTITIES or (cylinder_of(name) is not None and own_name(name) in CYLINDER_PARAM_NAMES)


def spec_of(name: str) -> ParamSpec:
    """Unit and allowed range of a quantity (KeyError if it is none; a cylinder's: its parameter's)."""
    own = own_name(name)
    return OPERATING_SPECS[own] if own in OPERATING_SPECS else PARAM_SPECS[own]


def check_value(name: str, value: Any) -> Any:
    """`value` coerced to the quantity's type, or ParameterError naming it and the allowed range."""
    return spec_of(name).check(name, value)


def is_numeric(name: str) -> bool:
    spec = spec_of(name)
    return not spec.choices and spec.kind in (float, int)
