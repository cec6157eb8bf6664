"""Figures (matplotlib, Agg backend: no display needed), one module per figure.

- `solution`: `piston-vib solve`'s figure (forces and displacements of a solved case vs time);
- `recording`: a recorded or replayed run (`piston-vib plot`) against time from the start of
  the run and against crank angle over the engine cycle;
- `engine`: the engine figure of a multi-cylinder engine (shaking forces and moments, reaction torque,
  side-force sum over the 720 deg cycle, slap energy per cylinder), for `solve` and `plot`;
- `secondary`: the secondary model's cycle figure (skirt ends, tilt, side force, friction, slaps),
  for `solve --model secondary` and for a recording's piston/secondary in `piston-vib plot`;
- `style`: what they share (size, fonts, units, displacement views, dead-centre marks).
"""
