# A design study of the squeeze model on the moto_127cc engine (docs/sweep.md): side force,
# eccentricity and the thinnest film over the speed and load map, for three clearances. Its
# slap KPIs are in the table too, but the flooded skirt does not slap in this preset's own case
# (README): to study slap, take the secondary model on lu2018, which slaps at its 1680 rpm.
#   piston-vib sweep docs/sweep_example.yaml --out sweep_out/      (5 x 3 x 3 = 45 cases)
preset: moto_127cc
model: squeeze
method: periodic      # the default: cycles until the motion repeats (periodic_tol_ratio, max_cycles)
samples: 1000         # per 720 deg cycle: 0.72 deg
set:
  oil_temperature_c: 130.0
vary:
  rpm: {from: 2000, to: 8000, count: 5}
  peak_pressure_pa: [30.0e+5, 50.0e+5, 70.0e+5]
  clearance_m: {from: 22.0e-6, to: 200.0e-6, count: 3, scale: log}
