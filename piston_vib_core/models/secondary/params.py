"""Parameters of the `secondary` model (docs/secondary.md, section 2).

`SECONDARY_PARAM_SPECS` holds a `ParamSpec` (unit, meaning, range) for every parameter the model adds
to the project's canonical set; `SecondaryParams` is the validated, frozen set the model runs on: the
reused `PistonParams` fields it needs (viscosity resolved to one number) plus the new ones. Build it
with `SecondaryParams.from_piston_params(p, **new_values)`.

`skirt_profile_table` is the one parameter `ParamSpec` cannot check: a list of [z_m, drop_m] pairs
(or the same numbers flattened, z0, d0, z1, d1, ..., the form a ROS double array takes); it is
checked by `check_profile_table` and stored as a tuple of pairs.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ...params import ParameterError, ParamSpec, PistonParams

SKIRT_PROFILES = ("barrel", "table", "none")
CAVITATION_MODELS = ("reynolds", "gumbel", "jfo", "none")
F52_MODELS = ("power_fit", "exact")
FILM_FLOWS = ("both", "axial_only", "circumferential_only")
FILM_SOLVERS = ("direct", "table")
TABLE_CAVITATION_MODELS = ("reynolds", "gumbel")

ProfileTable = tuple[tuple[float, float], ...]


def _pos(unit: str, description: str, **kw: Any) -> ParamSpec:
    return ParamSpec(unit, description, low=0.0, low_inclusive=False, **kw)


def _nonneg(unit: str, description: str, **kw: Any) -> ParamSpec:
    return ParamSpec(unit, description, low=0.0, **kw)


SECONDARY_PARAM_SPECS: dict[str, ParamSpec] = {
    "pin_offset_m": ParamSpec("m", "pin axis from the piston axis, + towards thrust (d_p)", low=-0.1, high=0.1),
    "cg_offset_lateral_m": ParamSpec(
        "m", "piston CG from the piston axis, + towards thrust (X_g; xi_g = X_g - d_p)", low=-0.1, high=0.1
    ),
    "cg_offset_axial_m": ParamSpec("m", "piston CG above the pin axis (zeta_g)", low=-1.0, high=1.0),
    "skirt_top_from_pin_m": _nonneg(
        "m", "skirt top edge above the pin axis (zeta_t); the pin lies on the skirt: <= skirt_length_m", high=1.0
    ),
    "piston_inertia_kg_m2": _pos(
        "kg m^2", "piston moment of inertia about its CG, axis parallel to the pin", high=10.0
    ),
    "skirt_profile": ParamSpec("", "axial skirt profile: barrel, table or none", kind=str, choices=SKIRT_PROFILES),
    "skirt_barrel_crown_from_top_m": _nonneg(
        "m", "barrel profile: distance of the largest diameter from the skirt top edge (s_c)", high=1.0
    ),
    "skirt_barrel_drop_top_m": _nonneg("m", "barrel profile: radial drop at the skirt top edge (d_t)", high=1e-3),
    "skirt_barrel_drop_bottom_m": _nonneg("m", "barrel profile: radial drop at the skirt bottom edge (d_b)", high=1e-3),
    "skirt_profile_table": ParamSpec(
        "m",
        "table profile: [[z_m, drop_m], ...] from the skirt top, z increasing, drop >= 0 (PCHIP between points)",
        kind=list,
        optional=True,
    ),
    "skirt_ovality_m": ParamSpec("m", "diametral ovality D(thrust axis) - D(pin axis) (D_ov)", low=-1e-3, high=1e-3),
    "skirt_arc_rad": ParamSpec(
        "rad",
        "half-angle of each skirt pad about the thrust and anti-thrust axes; pi/2 = full circumference",
        low=0.0,
        low_inclusive=False,
        high=math.pi / 2,
    ),
    "oil_film_inlet_m": _pos(
        "m", "oil layer met by the skirt's inlet edge (jfo only); null = fully flooded", high=1e-3, optional=True
    ),
    "cavitation_model": ParamSpec(
        "",
        "film cavitation: reynolds (Swift-Stieber), gumbel (half-Sommerfeld), jfo (mass conserving), none (tests)",
        kind=str,
        choices=CAVITATION_MODELS,
    ),
    "surface_roughness_m": _pos("m", "combined RMS roughness sigma = sqrt(s1^2 + s2^2)", high=1e-4),
    "asperity_eta_beta_sigma": _pos("", "Greenwood-Tripp: summit density x summit radius x sigma", high=1.0),
    "asperity_sigma_over_beta": _pos("", "Greenwood-Tripp: sigma / summit radius", high=1.0),
    "composite_modulus_pa": _pos("Pa", "composite modulus E*, 1/E* = (1-nu1^2)/E1 + (1-nu2^2)/E2", high=1e13),
    "boundary_friction_coeff": _nonneg("", "asperity (boundary) friction coefficient mu_b", high=2.0),
    "asperity_f52": ParamSpec(
        "", "Greenwood-Tripp F5/2: power_fit (4.4086e-5 (4 - l)^6.804) or exact", kind=str, choices=F52_MODELS
    ),
    "friction_reg_speed_m_s": _pos(
        "m/s", "speed of the tanh regularisation of sign(U) in boundary friction", high=10.0
    ),
    "rod_lateral_inertia": ParamSpec("", "include the rod's added lateral mass I_B / L^2 at the pin", kind=bool),
    "tilt_locked": ParamSpec("", "hold the tilt at 0 (one DOF: lateral translation only)", kind=bool),
    "grid_circumferential": ParamSpec(
        "", "film grid: nodes across each pad's arc (odd, >= 3)", kind=int, low=3, high=1001
    ),
    "grid_axial": ParamSpec("", "film grid: nodes along the skirt (>= 3)", kind=int, low=3, high=2001),
    "periodic_tol_ratio": _pos(
        "", "periodic steady state: max cycle-to-cycle change of e_t and e_b, over clearance_m", high=1.0
    ),
    "max_cycles": ParamSpec(
        "", "periodic steady state: cycles before giving up (with a warning)", kind=int, low=2, high=1000
    ),
    "slap_arrival_gap_ratio": _pos(
        "", "slap event: a skirt end arrives when the film on its side is <= this x clearance_m", high=10.0
    ),
    "film_solver": ParamSpec(
        "",
        "film forces: direct (Reynolds at every step) or table (tabulated, real time)",
        kind=str,
        choices=FILM_SOLVERS,
    ),
    # Test-only switches (verification cases); defaults are the physical model.
    "film_wedge": ParamSpec("", "test switch: keep the sliding (wedge) term of the Reynolds equation", kind=bool),
    "film_flow": ParamSpec(
        "", "test switch: both, axial_only or circumferential_only pressure flow", kind=str, choices=FILM_FLOWS
    ),
    "skirt_friction_in_dynamics": ParamSpec(
        "", "test switch: skirt friction acts on the secondary motion (false: output only)", kind=bool
    ),
    "external_force_n": ParamSpec(
        "N", "test load: constant lateral force at the pin, + towards thrust", low=-1e7, high=1e7
    ),
    "external_moment_n_m": ParamSpec(
        "N m", "test load: constant moment about the pin, + in the tilt sense", low=-1e6, high=1e6
    ),
}

# The PistonParams fields the model reads (viscosity resolved from oil_grade/oil_temperature_c/viscosity_pa_s).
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
)


def check_profile_table(key: str, value: Any) -> ProfileTable:
    """[[z_m, drop_m], ...] (or flat z0, d0, z1, d1, ...) -> tuple of pairs; ParameterError if malformed."""
    allowed = "a list of >= 2 [z_m, drop_m] pairs (or their flat list), z strictly increasing, drop >= 0 [m]"
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise ParameterError(key, value, allowed)
    items = list(value)
    if items and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in items):
        if len(items) % 2:
            raise ParameterError(key, value, allowed + " (a flat list needs an even length)")
        items = [items[i : i + 2] for i in range(0, len(items), 2)]
    pairs: list[tuple[float, float]] = []
    for row in items:
        if isinstance(row, (str, bytes)) or not isinstance(row, Sequence) or len(row) != 2:
            raise ParameterError(key, value, allowed)
        z, d = row
        if any(isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) for v in (z, d)):
            raise ParameterError(key, value, allowed)
        pairs.append((float(z), float(d)))
    if len(pairs) < 2:
        raise ParameterError(key, value, allowed)
    if any(d < 0.0 for _, d in pairs):
        raise ParameterError(key, value, allowed + " (a drop is negative)")
    if any(b[0] <= a[0] for a, b in itertools.pairwise(pairs)):
        raise ParameterError(key, value, allowed + " (z does not increase)")
    return tuple(pairs)


@dataclass(frozen=True)
class SecondaryParams:
    """Everything the `secondary` model runs on (SI units in the names).

    The first block are `PistonParams` fields (same names, same meaning; `viscosity_pa_s` is the resolved
    value, never null); the rest are `SECONDARY_PARAM_SPECS`. Defaults of the new fields are the 127 cc
    engine's (docs/secondary.md, section 2). Construction validates; `replace()` makes a validated copy.
    """

    crank_radius_m: float = 0.025
    rod_length_m: float = 0.15
    piston_radius_m: float = 0.02845
    skirt_length_m: float = 0.030
    clearance_m: float = 22e-6
    mass_lateral_kg: float = 0.33
    rod_mass_kg: float = 0.35
    rod_mass_ratio: float = 0.4
    rod_inertia_cg_kg_m2: float | None = None
    viscosity_pa_s: float = 9.31e-3
    crankcase_pressure_pa: float = 1.0e5
    film_min_thickness_m: float = 1e-6
    dead_centre_window_rad: float = 0.035
    # new
    pin_offset_m: float = 0.0
    cg_offset_lateral_m: float = 0.0
    cg_offset_axial_m: float = 0.004
    skirt_top_from_pin_m: float = 0.012
    piston_inertia_kg_m2: float = 1.3e-4
    skirt_profile: str = "barrel"
    skirt_barrel_crown_from_top_m: float = 0.0165
    skirt_barrel_drop_top_m: float = 20e-6
    skirt_barrel_drop_bottom_m: float = 10e-6
    skirt_profile_table: ProfileTable | None = None
    skirt_ovality_m: float = 0.0
    skirt_arc_rad: float = 0.873
    oil_film_inlet_m: float | None = None
    cavitation_model: str = "reynolds"
    surface_roughness_m: float = 0.5e-6
    asperity_eta_beta_sigma: float = 0.04
    asperity_sigma_over_beta: float = 1e-3
    composite_modulus_pa: float = 4.7e10
    boundary_friction_coeff: float = 0.1
    asperity_f52: str = "power_fit"
    friction_reg_speed_m_s: float = 0.01
    rod_lateral_inertia: bool = True
    tilt_locked: bool = False
    grid_circumferential: int = 17
    grid_axial: int = 25
    periodic_tol_ratio: float = 0.01
    max_cycles: int = 20
    slap_arrival_gap_ratio: float = 0.5
    film_solver: str = "direct"
    film_wedge: bool = True
    film_flow: str = "both"
    skirt_friction_in_dynamics: bool = True
    external_force_n: float = 0.0
    external_moment_n_m: float = 0.0

    def __post_init__(self) -> None:
        from ...params import PARAM_SPECS

        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name == "skirt_profile_table":
                if value is not None:
                    object.__setattr__(self, f.name, check_profile_table(f.name, value))
                continue
            spec = SECONDARY_PARAM_SPECS.get(f.name) or PARAM_SPECS[f.name]
            if f.name == "viscosity_pa_s" and value is None:
                raise ParameterError(f.name, value, "the resolved viscosity [Pa s]: use from_piston_params()")
            object.__setattr__(self, f.name, spec.check(f.name, value))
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
        """I_r about the rod CG; null means a uniform bar, m_r L^2 / 12."""
        if self.rod_inertia_cg_kg_m2 is None:
            return self.rod_mass_kg * self.rod_length_m**2 / 12.0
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
    def from_piston_params(cls, p: PistonParams, **new_values: Any) -> SecondaryParams:
        """The reused fields of `p` plus `new_values` (any SecondaryParams field; unknown keys raise)."""
        values: dict[str, Any] = {name: getattr(p, name) for name in REUSED_FIELDS}
        values["viscosity_pa_s"] = p.viscosity
        return cls.from_mapping({**values, **new_values})

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any], base: SecondaryParams | None = None) -> SecondaryParams:
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - names)
        if unknown:
            raise ParameterError(
                unknown[0], values[unknown[0]], "unknown secondary parameter; known: " + ", ".join(sorted(names))
            )
        merged = dataclasses.asdict(base) if base is not None else {}
        merged.update(values)
        return cls(**merged)

    def replace(self, **changes: Any) -> SecondaryParams:
        return SecondaryParams.from_mapping(changes, base=self)

    def to_dict(self) -> dict[str, Any]:
        out = dataclasses.asdict(self)
        if self.skirt_profile_table is not None:
            out["skirt_profile_table"] = [list(p) for p in self.skirt_profile_table]
        return out


NEW_PARAM_NAMES: tuple[str, ...] = tuple(SECONDARY_PARAM_SPECS)
assert set(NEW_PARAM_NAMES) | set(REUSED_FIELDS) | {"viscosity_pa_s"} == {
    f.name for f in dataclasses.fields(SecondaryParams)
}, "SECONDARY_PARAM_SPECS and SecondaryParams disagree"
