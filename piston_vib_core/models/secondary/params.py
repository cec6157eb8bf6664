"""The validated parameter set the `secondary` model runs on (docs/secondary.md, section 2).

Every parameter is canonical: its spec (unit, meaning, range) is in `piston_vib_core.params.PARAM_SPECS`
(the model's own ones also in `SECONDARY_PARAM_SPECS`) and it is a `PistonParams` field, so it reaches
YAML presets, ROS parameters and `--set` like any other. `SecondaryParams` is a `PistonParams` (its
fields, declared there once) that also holds the rules that tie the model's geometry to the rest (the
pin on the skirt, offsets inside the piston, the barrel crown and the profile table on the skirt,
ovality below twice the clearance, an odd grid) and its options to each other (a finite inlet oil
layer needs jfo, the table solver reynolds or gumbel, ...).

The model reads the viscosity and the rod inertia resolved (`viscosity`, `rod_inertia_kg_m2`: a null
field is the oil grade's value at the oil temperature, the two-mass value mr j (1 - j) L^2). Build it
with `SecondaryParams.from_piston_params(p, **changes)` (`make_stream(p, "secondary")` does); a broken
rule is a ParameterError naming the key.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from ...core_types import CAVITATION_MODELS, F52_MODELS, FILM_FLOWS, FILM_SOLVERS, SKIRT_PROFILES
from ...params import (
    PARAM_SPECS,
    SECONDARY_NAMES,
    ParameterError,
    PistonParams,
    check_profile_table,
)
from .compliance_file import read_compliance_csv

TABLE_CAVITATION_MODELS = ("reynolds", "gumbel")
ELASTIC_CAVITATION_MODELS = ("reynolds", "none")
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
# oil_grade/viscosity_pa_s at the film's temperature (film_temperature_source), the rod inertia from
# rod_inertia_cg_kg_m2).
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
class SecondaryParams(PistonParams):
    """A `PistonParams` the `secondary` model can run on (see the module docstring).

    Its fields are PistonParams' own, declared there once; construction adds the model's rules
    (geometry, options). The model reads the REUSED_FIELDS and SECONDARY_PARAM_SPECS, and the
    resolved `viscosity` and `rod_inertia_kg_m2` (properties: a null field is the oil grade's value
    at the oil temperature, the two-mass inertia). `replace()` makes a validated copy.
    """

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.viscosity_shear_model != "newtonian":
            raise ParameterError(
                "viscosity_shear_model",
                self.viscosity_shear_model,
                "the secondary model's film is newtonian (its Reynolds solver takes one viscosity): set newtonian",
            )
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
        if self.thermal_profile == "linear":
            k = r * self.piston_expansion_per_k
            hot = max(("piston_temperature_top_c", "piston_temperature_bottom_c"), key=lambda n: getattr(self, n))
            thinnest = c + k * (self.piston_temperature_c - getattr(self, hot))
            if thinnest <= self.film_min_thickness_m:
                raise ParameterError(
                    hot,
                    getattr(self, hot),
                    f"the hot skirt would close the gap there (clearance {thinnest:.3g} m, at most "
                    f"film_min_thickness_m): lower it or raise piston_temperature_c = {self.piston_temperature_c:g} C",
                )
        if abs(self.skirt_ovality_m) >= 2.0 * c:
            raise ParameterError(
                "skirt_ovality_m", self.skirt_ovality_m, f"|value| must be below 2 clearance_m = {2 * c:g} m"
            )
        if abs(self.running_ovality_m) >= 2.0 * c:
            raise ParameterError(
                "skirt_temperature_pin_delta_c",
                self.skirt_temperature_pin_delta_c,
                f"gives a hot ovality of {self.running_ovality_m:.4g} m: |value| must stay below 2 clearance_m = "
                f"{2 * c:g} m",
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
        if self.film_solver == "table" and self.cavitated_shear == "film_fraction":
            raise ParameterError(
                "cavitated_shear",
                self.cavitated_shear,
                "film_fraction needs film_solver direct: the table holds the full film's Couette integrals",
            )
        if self.film_solver == "table" and cav not in TABLE_CAVITATION_MODELS:
            raise ParameterError(
                "film_solver", self.film_solver, f"table needs cavitation_model reynolds or gumbel, not {cav}"
            )
        if self.skirt_compliance != "none":
            if self.film_solver != "direct":
                raise ParameterError(
                    "film_solver",
                    self.film_solver,
                    f"skirt_compliance {self.skirt_compliance} needs film_solver direct: the table holds a rigid "
                    "skirt's film, linear in the velocities, and an elastic one is not",
                )
            if cav not in ELASTIC_CAVITATION_MODELS:
                raise ParameterError(
                    "cavitation_model",
                    cav,
                    f"skirt_compliance {self.skirt_compliance} needs cavitation_model reynolds or none: gumbel clips "
                    "a pressure the skirt has already yielded to, and jfo's film-fraction balance would need the "
                    "rate of the deformation",
                )
        if self.skirt_compliance == "file":
            if self.skirt_compliance_file is None:
                raise ParameterError("skirt_compliance_file", None, "needed when skirt_compliance is file")
            read_compliance_csv(self.skirt_compliance_file)  # a bad file is named now, not at the first solve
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
    def running_ovality_m(self) -> float:
        """The hot skirt's diametral ovality D_ov [m]: skirt_ovality_m (cold) less the pin axis's extra growth
        2 R a_p dT_pin when thermal_profile is linear (docs/secondary.md, section 2)."""
        if self.thermal_profile == "off":
            return self.skirt_ovality_m
        growth = 2.0 * self.piston_radius_m * self.piston_expansion_per_k * self.skirt_temperature_pin_delta_c
        return self.skirt_ovality_m - growth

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
        """`p` as the model's parameters, with `changes` (any PistonParams field) applied to `p` first."""
        if changes:
            p = PistonParams.replace(p, **changes)  # the plain copy: a SecondaryParams' own replace is this
        return cls(**{f.name: getattr(p, f.name) for f in dataclasses.fields(PistonParams)})

    def replace(self, **changes: Any) -> SecondaryParams:
        return SecondaryParams.from_piston_params(self, **changes)
