# The source document's 127 cc motorcycle engine (Table 3) with the assumptions it leaves out.
# Loadable by piston_vib_core.load_preset("seed_127cc") and by ROS 2:
#   ros2 run piston_vib_ros piston_dynamics_node --ros-args --params-file config/seed_127cc.yaml
/**:
  ros__parameters:
    # Operating point: the source's step excitation turns once per step_period_s (600 rpm); it
    # states no speed, load or oil temperature for the engine excitation, so no `rpm` here (3000 rpm
    # unless told otherwise), the cylinder is the default full-load one (assumed), the oil below.
    # Table 3
    crank_inertia_kg_m2: 1.3e-3
    rod_length_m: 0.15
    crank_radius_m: 0.025
    mass_reciprocating_kg: 0.2   # mp: piston + pin, mass of the y equation (only the seed model reads it)
    rod_mass_kg: 0.35
    mass_lateral_kg: 0.33        # M: piston + pin + rings, mass of the x equation; the physical models'
                                 # piston assembly in both directions (one bookkeeping; the source's mp
                                 # leaves the rings out of y, the seed keeps that to reproduce the paper)
    rod_mass_ratio: 0.4          # j; not used by eq 32
    # Rod inertia (physical models only): left null, the two-mass value mr j (1 - j) L^2 = 1.89e-3 kg m^2
    clearance_m: 0.5e-3          # d; about 20x a real radial clearance (see the squeeze model)
    # Assumptions (not in the source):
    piston_radius_m: 0.02845     # 127 cc over a 50 mm stroke -> 56.9 mm bore
    skirt_length_m: 0.030
    oil_grade: SAE30             # the source's oil; temperature not given
    oil_temperature_c: 40.0      # -> 0.0903 Pa s
    # Section 10: the step excitation
    step_force_n: 5.0
    step_period_s: 0.1           # one crank revolution at 600 rpm
    # Eq 4-6: k = R F / y^2 with y = the stroke, alpha = the largest rod angle asin(rc/L)
    stiffness_ref_displacement_m: 0.05
    stiffness_angle_rad: 0.16744807921968935
    harmonics: 10                # section 11: n = 10
