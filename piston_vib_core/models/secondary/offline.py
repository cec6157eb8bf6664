"""What an offline solve of the `secondary` model reports beyond the common Solution (solve.py).

`SOLUTION_COLUMNS`: the per-sample outputs solution.csv adds after its six common columns (units in
the names; x_m there is the pin's lateral displacement e_p, Fx_N the side force, Fy_N the pin force).
`secondary_coefficients`: the derived constants summary.json lists under `coefficients`.
"""

from __future__ import annotations

from .dynamics import rod_lateral_mass_kg
from .elastic import winkler_compliance_m_per_pa
from .reynolds import squeeze_c0_n_s_per_m
from .stream import SecondaryStream

SOLUTION_COLUMNS = (
    "crank_angle_deg",
    "e_top_m",
    "e_bottom_m",
    "tilt_rad",
    "e_top_rate_m_per_s",
    "e_bottom_rate_m_per_s",
    "tilt_rate_rad_per_s",
    "h_min_m",
    "h_min_deformed_m",
    "skirt_deflection_max_m",
    "F_film_N",
    "M_film_N_m",
    "W_thrust_N",
    "W_anti_N",
    "F_contact_N",
    "M_contact_N_m",
    "p_contact_max_Pa",
    "F_friction_N",
    "F_friction_viscous_N",
    "F_friction_boundary_N",
    "M_friction_N_m",
    "P_friction_W",
    "K_s_J",
    "F_gas_N",
    "U_m_per_s",
)


def secondary_coefficients(stream: SecondaryStream) -> dict[str, float]:
    """Derived constants of the stream's parameters (SI)."""
    p = stream.params
    zt, zb = p.skirt_top_from_pin_m, p.skirt_bottom_from_pin_m
    return (
        {
            "viscosity_pa_s": p.viscosity,
            "running_ovality_m": p.running_ovality_m,
            "c0_n_s_per_m": squeeze_c0_n_s_per_m(p.piston_radius_m, p.skirt_length_m, p.clearance_m, p.viscosity),
            "running_clearance_m": p.clearance_m,
            "piston_assembly_mass_kg": p.mass_lateral_kg,
            "rod_inertia_cg_kg_m2": p.rod_inertia_kg_m2,
            "rod_lateral_mass_kg": rod_lateral_mass_kg(p),
            "impact_mass_top_kg": stream.mass.impact_mass_kg(zt),
            "impact_mass_bottom_kg": stream.mass.impact_mass_kg(zb),
            "skirt_bottom_from_pin_m": zb,
            "displacement_m3": p.displacement_m3,
            "film_grid_nodes_per_pad": float(stream.grid.nv * stream.grid.nz),
        }
        | p.film_temperature_entry()
        | ({"skirt_compliance_m_per_pa": winkler_compliance_m_per_pa(p)} if p.skirt_compliance == "winkler" else {})
    )
