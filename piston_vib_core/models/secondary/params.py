"""The validated parameter set the `secondary` model runs on (docs/secondary.md, section 2).

Every parameter is canonical: its spec (unit, meaning, range) is in `piston_vib_core.params.PARAM_SPECS`
(the model's own ones also in `SECONDARY_PARAM_SPECS`) and it is a `PistonParams` field, so it reaches
YAML presets, ROS parameters and `--set` like any other. `SecondaryParams` is the model's view of a
`PistonParams`: the fields it reads, with the viscosity and the rod inertia resolved to numbers
(`PistonParams.viscosity`, `PistonParams.rod_inertia_kg_m2`: null is the two-mass value mr j (1 - j) L^2),
and the rules that tie its geometry to the rest (the pin on the skirt, offsets inside the piston, the
barrel crown and the profile table on the skirt, ovality below twice the clearance, an odd grid) and its
options to each other (a finite inlet oil layer needs jfo, the table solver reynolds or gumbel, ...).
Build it with `SecondaryParams.from_piston_params(p, **changes)` (`make_stream(p, "secondary")` does);
a broken rule is a ParameterError naming the key.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ...core_types import CAVITATION_MODELS, F52_MODELS, FILM_FLOWS, FILM_SOLVERS, SKIRT_PROFILES
from ...params import (
    PARAM_SPECS,
    SECONDARY_NAMES,
    ParameterError,
    PistonParams,
    ProfileTable,
    check_profile_table,
)

TABLE_CAVITATION_MODELS = ("reynolds", "gumbel")
SECONDARY_PARAM_SPECS = {name: PARAM_SPECS[name] for name in SECONDARY_NAMES}
__all__ = [
    "CAVITATION_MODELS",
    "F52_MODELS",
    "FILM_FLOWS",
    "FILM_SOLVERS",
    "REUSED_FIELDS",
    "SECONDARY_PARAM_SPECS",
    "SKIRT_PROFILES",
    "SecondaryParams",
    "check_profile_table",
]

# The PistonParams fields of the other models the secondary reads (the viscosity is resolved from
# oil_grade/oil_temperature_c/viscosity_pa_s, the rod inertia from rod_inertia_cg_kg_m2).
REUSED_FIELDS = (
    "crank_radius_m",
    "rod_length_m",
    "piston_radius_m",
    "skirt_length_m",
    "clearance_m",
    "mass_lateral_kg",
    "rod_mass_kg",
    "rod_mass_ratio",
    "rod_inertia_cg_kg_m2",
    "crankcase_pressure_pa",
    "film_min_thickness_m",
    "dead_centre_window_rad",
    "periodic_tol_ratio",
    "max_cycles",
)


@dataclass(frozen=True)
class SecondaryParams:
    """Everything the `secondary` model runs on (SI units in the names; see the module docstring).

    The first block are `PistonParams` fields (same names, same meaning; `viscosity_pa_s` and
    `rod_inertia_cg_kg_m2` are the resolved values, never null); the rest are `SECONDARY_PARAM_SPECS`.
    Construction validates; `replace()` makes a validated copy.
    """

    crank_radius_m: float
    rod_length_m: float
    piston_radius_m: float
    skirt_length_m: float
    clearance_m: float
    mass_lateral_kg: float
    rod_mass_kg: float
    rod_mass_ratio: float
    rod_inertia_cg_kg_m2: float  # resolved: never null here
    viscosity_pa_s: float  # resolved: never null here
    crankcase_pressure_pa: float
    film_min_thickness_m: float
    dead_centre_window_rad: float
    periodic_tol_ratio: float
    max_cycles: int
    # the model's own
    pin_offset_m: float
    cg_offset_lateral_m: float
    cg_offset_axial_m: float
    skirt_top_from_pin_m: float
    piston_inertia_kg_m2: float
    skirt_profile: str
    skirt_barrel_crown_from_top_m: float
    skirt_barrel_drop_top_m: float
    skirt_barrel_drop_bottom_m: float
    skirt_profile_table: ProfileTable | None
    skirt_ovality_m: float
    skirt_arc_rad: float
    oil_film_inlet_m: float | None
    cavitation_model: str
    surface_roughness_m: float
    asperity_eta_beta_sigma: float
    asperity_sigma_over_beta: float
    composite_modulus_pa: float
    boundary_friction_coeff: float
    asperity_f52: str
    friction_reg_speed_m_s: float
    rod_lateral_inertia: bool
    tilt_locked: bool
    grid_circumferential: int
    grid_axial: int
    slap_arrival_gap_ratio: float
    slap_metric: str
    pin_friction_coefficient: float
    pin_radius_m: float
    integrator_tolerance_scale: float
    integrator_max_step_deg: float
    film_solver: str
    film_wedge: bool
    film_flow: str
    skirt_friction_in_dynamics: bool
    external_force_n: float
    external_moment_n_m: float

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name in ("viscosity_pa_s", "rod_inertia_cg_kg_m2") and value is None:
                raise ParameterError(f.name, value, "the resolved value: build with from_piston_params()")
            object.__setattr__(self, f.name, PARAM_SPECS[f.name].check(f.name, value))
        self._check_geometry()
        self._check_options()

    def _check_geometry(self) -> None:
        r, ls, c = self.piston_radius_m, self.skirt_length_m, self.clearance_m
        if self.rod_length_m <= self.crank_radius_m + abs(self.pin_offset_m):
            raise ParameterError(
                "rod_length_m", self.rod_length_m, "must exceed crank_radius_m + |pin_offset_m| (the rod must reach)"
            )
        if c >= r:
            raise ParameterError("clearance_m", c, f"must be below piston_radius_m = {r:g} m")
        if self.film_min_thickness_m >= c:
            raise ParameterError(
                "film_min_thickness_m", self.film_min_thickness_m, f"must be below clearance_m = {c:g} m"
            )
        if self.skirt_top_from_pin_m > ls:
            raise ParameterError(
                "skirt_top_from_pin_m",
                self.skirt_top_from_pin_m,
                f"the pin axis must lie on the skirt: at most skirt_length_m = {ls:g} m below its top edge",
            )
        for key in ("pin_offset_m", "cg_offset_lateral_m"):
            if abs(getattr(self, key)) >= r:
                raise ParameterError(key, getattr(self, key), f"must lie inside the piston: |value| < {r:g} m")
        if self.skirt_profile == "barrel" and self.skirt_barrel_crown_from_top_m > ls:
            raise ParameterError(
                "skirt_barrel_crown_from_top_m",
                self.skirt_barrel_crown_from_top_m,
                f"the barrel crown must lie on the skirt: in [0, {ls:g}] m",
            )
        if self.skirt_profile == "table":
            table = self.skirt_profile_table
            if table is None:
                raise ParameterError("skirt_profile_table", table, "needed when skirt_profile is table")
            if table[0][0] < 0.0 or table[-1][0] > ls:
                raise ParameterError(
                    "skirt_profile_table", [list(p) for p in table], f"z must lie on the skirt: in [0, {ls:g}] m"
                )
        if abs(self.skirt_ovality_m) >= 2.0 * c:
            raise ParameterError(
                "skirt_ovality_m", self.skirt_ovality_m, f"|value| must be below 2 clearance_m = {2 * c:g} m"
            )
        if self.grid_circumferential % 2 == 0:
            raise ParameterError(
                "grid_circumferential", self.grid_circumferential, "must be odd (a node on each pad's centre)"
            )

    def _check_options(self) -> None:
        cav = self.cavitation_model
        if self.oil_film_inlet_m is not None and cav != "jfo":
            raise ParameterError(
                "oil_film_inlet_m",
                self.oil_film_inlet_m,
                f"a finite inlet oil layer needs cavitation_model jfo (mass conserving), not {cav}; use null",
            )
        if self.film_solver == "table" and cav not in TABLE_CAVITATION_MODELS:
            raise ParameterError(
                "film_solver", self.film_solver, f"table needs cavitation_model reynolds or gumbel, not {cav}"
            )
        if self.film_flow == "circumferential_only" and self.full_circumference and cav != "none":
            raise ParameterError(
                "film_flow",
                self.film_flow,
                "circumferential_only on a full circumference leaves the pressure level free: "
                "needs cavitation_model none",
            )

    # --- derived values ---------------------------------------------------------------------------
    @property
    def full_circumference(self) -> bool:
        return self.skirt_arc_rad >= math.pi / 2 - 1e-12

    @property
    def viscosity(self) -> float:
        return self.viscosity_pa_s

    @property
    def piston_area_m2(self) -> float:
        return math.pi * self.piston_radius_m**2

    @property
    def rod_inertia_kg_m2(self) -> float:
        """I_r about the rod CG [kg m^2] (resolved by from_piston_params: null is mr j (1 - j) L^2)."""
        return self.rod_inertia_cg_kg_m2

    @property
    def skirt_bottom_from_pin_m(self) -> float:
        """zeta_b = zeta_t - l_s (negative: below the pin)."""
        return self.skirt_top_from_pin_m - self.skirt_length_m

    @property
    def cg_lateral_from_pin_m(self) -> float:
        """xi_g = X_g - d_p."""
        return self.cg_offset_lateral_m - self.pin_offset_m

    @property
    def displacement_m3(self) -> float:
        return 2.0 * self.crank_radius_m * self.piston_area_m2

    # --- construction -----------------------------------------------------------------------------
    @classmethod
    def from_piston_params(cls, p: PistonParams, **changes: Any) -> SecondaryParams:
        """The model's view of `p`, with `changes` (any PistonParams field) applied to `p` first."""
        if changes:
            p = p.replace(**changes)
        if p.viscosity_shear_model != "newtonian":
            raise ParameterError(
                "viscosity_shear_model",
                p.viscosity_shear_model,
                "the secondary model's film is newtonian (its Reynolds solver takes one viscosity): set newtonian",
            )
        values: dict[str, Any] = {f.name: getattr(p, f.name) for f in dataclasses.fields(cls)}
        values["viscosity_pa_s"] = p.viscosity
        values["rod_inertia_cg_kg_m2"] = p.rod_inertia_kg_m2
        return cls(**values)

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any], base: SecondaryParams) -> SecondaryParams:
        """`base` with `values` applied (SecondaryParams fields; unknown keys raise)."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - names)
        if unknown:
            raise ParameterError(
                unknown[0], values[unknown[0]], "unknown secondary parameter; known: " + ", ".join(sorted(names))
            )
        merged = dataclasses.asdict(base)
        merged.update(values)
        return cls(**merged)

    def replace(self, **changes: Any) -> SecondaryParams:
        return SecondaryParams.from_mapping(changes, base=self)

    def to_dict(self) -> dict[str, Any]:
        out = dataclasses.asdict(self)
        if self.skirt_profile_table is not None:
            out["skirt_profile_table"] = [list(p) for p in self.skirt_profile_table]
        return out


NEW_PARAM_NAMES: tuple[str, ...] = SECONDARY_NAMES
assert set(NEW_PARAM_NAMES) | set(REUSED_FIELDS) | {"viscosity_pa_s"} == {
    f.name for f in dataclasses.fields(SecondaryParams)
}, "SECONDARY_PARAM_SPECS and SecondaryParams disagree"
