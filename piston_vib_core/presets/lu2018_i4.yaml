# An inline-4 of the `secondary` model's validation piston (lu2018.yaml: the diesel of Lu, Li, Wang,
# Liu, Zhang and Mueller (2018), "The analysis of secondary motion and lubrication performance of
# piston considering the piston skirt profile", Shock and Vibration 2018, 3240469): four of its
# cylinders, piston, rod, film and cylinder pressure on a flat crank, at its 1680 rpm (docs/engine.md).
# Every parameter below the engine block is lu2018.yaml's, unchanged (test/test_engine_params.py
# holds them equal). Assumptions (the paper runs one cylinder):
#   - flat (180 deg) crank, throws 0, 180, 180, 0 deg, firing 1-3-4-2, even firing (180 deg apart);
#   - bore spacing 132 mm, 1.2 x the 110 mm bore (usual for a diesel of this size);
#   - every cylinder the same: no per-cylinder override (add one as cylinder_K.NAME, e.g.
#     `cylinder_3: {clearance_m: 60.0e-6}`), each fired by the same pressure, phased by the order;
#   - the crankshaft balanced in itself (counterweights for its own webs and pins), no balance shafts.
#   piston-vib solve --preset lu2018_i4 --model squeeze --method periodic --samples 720 --out out/
/**:
  ros__parameters:
    # The engine (assumptions above)
    cylinders: 4
    layout: inline
    firing_order: "1-3-4-2"
    crank_throw_deg: "0,180,180,0"
    cylinder_pitch_m: 0.132
    # Operating point (Table 2): 1680 rpm; the load is the 15.0 MPa peak below (assumed), the oil
    # 100 C. solve, a sweep and the bench simulator run at this speed unless told otherwise.
    rpm: 1680.0
    # Crank train (Table 2): crank radius 72 mm, rod 223 mm, rod CG 72 mm from the big end
    # (assumption: measured from the big end; from the small end it would sit at 68 % of L).
    crank_radius_m: 0.072
    rod_length_m: 0.223
    crank_inertia_kg_m2: 2.0
    rod_mass_kg: 1.7
    rod_mass_ratio: 0.32286995515695066   # 72 / 223
    rod_inertia_cg_kg_m2: 0.017          # Table 2 (about the CG: radius of gyration 100 mm)
    side_force_model: rigid_rod
    mass_lateral_kg: 1.39                # piston assembly, both directions
    mass_reciprocating_kg: 1.39          # only the seed model's y equation reads it
    # Piston and skirt: 55 mm = the bore radius (assumption), skirt 82.8 mm, 50 um radial clearance
    # at the barrel crown
    piston_radius_m: 0.055
    skirt_length_m: 0.0828
    clearance_m: 50.0e-6
    # Oil: SAE 10W-40 at 100 C, 5.6 mPa s (Table 2's value, used as given)
    oil_grade: SAE10W40
    oil_temperature_c: 100.0
    viscosity_pa_s: 0.0056
    film_min_thickness_m: 0.54e-6        # the combined roughness
    crankcase_pressure_pa: 1.0e5
    dead_centre_window_rad: 0.035
    # Cylinder pressure (assumption: the paper's trace was not seen): single zone, CR 17,
    # polytropic 1.35 throughout, 2 bar through intake and exhaust, closed from -180 to +180 deg
    # (the exhaust opens at BDC and blows down at once), Wiebe burn from 12 deg BTDC over 40 deg
    # (a = 5, m = 2), heat release for a 15.0 MPa peak (at 11.5 deg ATDC; motored TDC 9.17 MPa).
    compression_ratio: 17.0
    compression_exponent: 1.35
    expansion_exponent: 1.35
    intake_pressure_pa: 2.0e5
    exhaust_pressure_pa: 2.0e5
    heat_release_j: 3855.76
    intake_close_deg: -180.0
    burn_start_deg: -12.0
    burn_duration_deg: 40.0
    wiebe_a: 5.0
    wiebe_m: 2.0
    exhaust_open_deg: 180.0
    blowdown_deg: 1.0e-6
    # Secondary model: distances measured from the skirt top downwards (assumption): pin 37.3 mm
    # below the top, CG 10.8 mm below the top, i.e. 26.5 mm above the pin; inertia 0.003 kg m^2
    pin_offset_m: 0.0
    cg_offset_lateral_m: 0.0
    cg_offset_axial_m: 0.0265
    skirt_top_from_pin_m: 0.0373
    piston_inertia_kg_m2: 0.003
    # Skirt profile and pads (assumption: the paper's baseline profile was not seen): barrel,
    # crown 45 mm below the top, 30 um drop at the top, 15 um at the bottom; pads of +-60 deg
    skirt_profile: barrel
    skirt_barrel_crown_from_top_m: 0.045
    skirt_barrel_drop_top_m: 30.0e-6
    skirt_barrel_drop_bottom_m: 15.0e-6
    skirt_ovality_m: 0.0
    skirt_arc_rad: 1.047
    # Fully flooded Swift-Stieber film (the paper: JFO with average flow factors)
    cavitation_model: reynolds
    # Contact: roughness 0.54 um combined (Table 2), E 79 GPa used as E* (assumption), summit
    # parameters assumed
    surface_roughness_m: 0.54e-6
    asperity_eta_beta_sigma: 0.04
    asperity_sigma_over_beta: 1.0e-3
    composite_modulus_pa: 7.9e10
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
    pin_radius_m: 0.02
    film_solver: direct
    # Periodic steady state: both skirt ends repeat within 1e-4 of the clearance
    periodic_tol_ratio: 1.0e-4
    max_cycles: 200
    # The squeeze model on this engine (not validated): cavitated film, penalty contact
    film_model: half
    film_eccentricity_model: finite
    contact_stiffness_n_per_m: 2.0e7
    contact_damping_n_s_per_m: 1000.0
    # The seed model's step and eq 4-6 (kept consistent, not meaningful for this engine)
    step_force_n: 5.0
    step_period_s: 0.0714285714285714    # one revolution at 840 rpm
    stiffness_ref_displacement_m: 0.144
    stiffness_angle_rad: 0.32876028326224893   # asin(rc / L)
    harmonics: 10
