"""Linear single-DOF solvers: exact streaming steps, Fourier and piecewise-harmonic periodic responses."""
