# The source's 127 cc air-cooled motorcycle single with realistic skirt clearance and oil state,
# for the `squeeze` model (the seed model runs on it too). Same crank train, piston and masses as
# seed_127cc.yaml, so the two presets compare the models on one engine.
#   piston_vib_core.load_preset("moto_127cc")
#   piston-vib solve --preset moto_127cc --model squeeze --out out/
#   ros2 run piston_vib_ros piston_dynamics_node --ros-args --params-file config/moto_127cc.yaml -p model:=squeeze
/**:
  ros__parameters:
    # Operating point: the source states no speed, so no `rpm` here (solve, a sweep and the bench
    # simulator run at 3000 rpm unless told otherwise); the load is the full-load cylinder below
    # (assumed), the oil temperature 110 C (assumed, see the oil below).
    # Crank train and masses: the source's Table 3 (see seed_127cc.yaml), one bookkeeping: the
    # piston assembly (piston + pin + rings, the source's M = 0.33 kg) moves laterally and axially,
    # so it is the lateral mass and the axial mass on the pin; the rod adds j mr at the small end.
    crank_inertia_kg_m2: 1.3e-3
    rod_length_m: 0.15
    crank_radius_m: 0.025
    mass_lateral_kg: 0.33        # piston assembly: lateral (x) and axial (on the pin) mass
    mass_reciprocating_kg: 0.33  # only the seed model's y equation reads it: the same assembly here
    rod_mass_kg: 0.35
    rod_mass_ratio: 0.4          # j: rod CG 0.4 L from the big end; 0.4 * 0.35 kg at the small end
    # Rod inertia about its CG: the two-mass value mr j (1 - j) L^2 = 1.89e-3 kg m^2 (the source
    # gives none; a rod is heavy at both eyes, so this is the consistent value; replace it with a
    # measured one, e.g. from a pendulum test, to make side_force_model rigid_rod matter).
    rod_inertia_cg_kg_m2: 1.89e-3
    piston_radius_m: 0.02845     # 56.9 mm bore
    skirt_length_m: 0.030        # l/R = 1.05: neither a short nor a long bearing
    # Skirt-liner clearance: radial, running. An aluminium piston in an iron-lined air-cooled
    # cylinder of ~57 mm bore is fitted with 0.03-0.05 mm diametral clearance, i.e. 15-25 um
    # radial; take 22 um (the source's 0.5 mm is 20x too large).
    clearance_m: 22.0e-6
    # Oil: a JASO MA 10W-40 (the usual grade for such bikes). An air-cooled single runs its sump at
    # 100-120 C, the liner near the skirt somewhat hotter; take 110 C -> 9.3 mPa s.
    oil_grade: SAE10W40
    oil_temperature_c: 110.0
    # Squeeze film: cavitated (the oil cannot carry tension on the unloaded side), exact
    # finite-length eccentricity factor, film held below 1 um (honed liner + machined skirt:
    # mixed lubrication starts at about that film thickness).
    film_model: half
    film_eccentricity_model: finite
    film_min_thickness_m: 1.0e-6
    # Penalty contact of skirt and liner once the clearance is used up
    contact_stiffness_n_per_m: 2.0e7
    contact_damping_n_s_per_m: 1000.0
    # Side force with the rod's rotary inertia (I_G above; with the two-mass value it equals lumped)
    side_force_model: rigid_rod
    crankcase_pressure_pa: 1.0e5
    dead_centre_window_rad: 0.035
    # The seed model's step excitation and eq 4-6 stiffness, as in seed_127cc.yaml
    step_force_n: 5.0
    step_period_s: 0.1
    stiffness_ref_displacement_m: 0.05
    stiffness_angle_rad: 0.16744807921968935
    harmonics: 10
    # Periodic steady state (solve --method periodic): x repeats within 1e-4 of the clearance
    periodic_tol_ratio: 1.0e-4
    max_cycles: 200
    # Thermal clearance and shear thinning: off (clearance_m above is the running clearance, the
    # viscosity the low-shear value). See docs/models.md to switch them on.
    viscosity_shear_model: newtonian
    # Engine excitation (solve --excitation engine, the bench simulator, a sweep's load): the
    # single-zone cylinder model at full load with best-torque burn phasing, CR 9 (46.2 bar at
    # 16.9 deg ATDC, IMEP 10.3 bar; cylinder_pressure.py)
    compression_ratio: 9.0
    compression_exponent: 1.32
    expansion_exponent: 1.26
    intake_pressure_pa: 1.0e5
    exhaust_pressure_pa: 1.05e5
    heat_release_j: 280.0
    intake_close_deg: -145.0
    burn_start_deg: -17.0
    burn_duration_deg: 50.0
    wiebe_a: 5.0
    wiebe_m: 2.0
    exhaust_open_deg: 130.0
    blowdown_deg: 70.0
    # The secondary model (docs/secondary.md): tilt and lateral motion on a Reynolds skirt film.
    # Piston axial geometry and inertia are assumptions for a 57 mm motorcycle piston (the source
    # gives none): pin 12 mm below the skirt top, CG 4 mm above the pin, I_p 1.3e-4 kg m^2.
    pin_offset_m: 0.0
    cg_offset_lateral_m: 0.0
    cg_offset_axial_m: 0.004
    skirt_top_from_pin_m: 0.012
    piston_inertia_kg_m2: 1.3e-4
    # Barrel skirt (assumed): crown 16.5 mm below the top edge, 20 um drop at the top, 10 um at the
    # bottom; pads of +-50 deg about the thrust and anti-thrust axes, no ovality.
    skirt_profile: barrel
    skirt_barrel_crown_from_top_m: 0.0165
    skirt_barrel_drop_top_m: 20.0e-6
    skirt_barrel_drop_bottom_m: 10.0e-6
    skirt_ovality_m: 0.0
    skirt_arc_rad: 0.873
    cavitation_model: reynolds   # fully flooded (oil_film_inlet_m left null)
    # Greenwood-Tripp asperity contact: honed liner and machined skirt, 0.5 um combined RMS,
    # Al on cast iron (E* 47 GPa); the summit parameters are the usual assumptions.
    surface_roughness_m: 0.5e-6
    asperity_eta_beta_sigma: 0.04
    asperity_sigma_over_beta: 1.0e-3
    composite_modulus_pa: 4.7e10
    boundary_friction_coeff: 0.1
    asperity_f52: power_fit
    friction_reg_speed_m_s: 0.01
    rod_lateral_inertia: true
    tilt_locked: false
    grid_circumferential: 17
    grid_axial: 25
    slap_arrival_gap_ratio: 0.5
    slap_metric: impact
    # frictionless pin (the variant with friction: docs/secondary.md); pin radius assumed
    pin_friction_coefficient: 0.0
    pin_radius_m: 0.007
    film_solver: direct          # table: the tabulated film (built once, cached on disk)
