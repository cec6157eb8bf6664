"""Results that cannot be right: when a model runs outside its range of validity, say why, once.

The `seed` model (the source's) is two linear spring-mass-dampers whose springs come from a
work-energy estimate (eq 4-6), not from anything that holds the piston: nothing keeps its
lateral x inside the skirt-liner clearance or its reciprocating y inside the stroke, and it
was built for the source's 5 N step. So a seed run is flagged when
- |x| exceeds the clearance (the skirt would be inside the liner; the source's own step case
  puts it 3.2 cm off centre, 64 times the 0.5 mm clearance),
- |y| exceeds the stroke 2 rc (the piston would leave the cylinder), or
- it is fed engine excitation (cylinder pressure: gas forces of kN on a spring of a few N/m
  give y of metres).
The `squeeze` model is physical within its clearance (a contact law takes over beyond it) and
its y is the exact pin kinematics: nothing to flag.

`ValidityMonitor` follows a stream (the node, replay) or a whole solution (solve) and returns
its warning the first time something is out of range, then stays quiet for that run.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from piston_vib_core.params import PistonParams

WARNING_PREFIX = "model outside its range of validity"


class ValidityMonitor:
    """Largest |x| and |y| so far and whether engine excitation came; one warning per run."""

    def __init__(self, params: PistonParams, model: str):
        self.params = params
        self.model = model
        self.max_abs_x_m = 0.0
        self.max_abs_y_m = 0.0
        self.engine_excitation = False
        self.warned = False

    def update(self, x_m: ArrayLike, y_m: ArrayLike, engine_excitation: bool = False) -> str | None:
        """Take more outputs; the warning (one line) the first time the run is out of range."""
        if self.model != "seed" or self.warned:
            return None
        x, y = np.asarray(x_m, dtype=float), np.asarray(y_m, dtype=float)
        if x.size:
            self.max_abs_x_m = max(self.max_abs_x_m, float(np.nanmax(np.abs(x))))
        if y.size:
            self.max_abs_y_m = max(self.max_abs_y_m, float(np.nanmax(np.abs(y))))
        self.engine_excitation = self.engine_excitation or engine_excitation
        reasons = self.reasons()
        if not reasons:
            return None
        self.warned = True
        return (
            f"{WARNING_PREFIX} (seed): {'; '.join(reasons)}. The seed's springs are the source's "
            "work-energy estimate, not restoring forces: use the squeeze model for physical motion"
        )

    def update_one(self, x_m: float, y_m: float, engine_excitation: bool = False) -> str | None:
        """`update` for one sample, plain floats (the node's per-message path: no numpy)."""
        if self.model != "seed" or self.warned:
            return None
        ax, ay = abs(x_m), abs(y_m)
        if ax <= self.params.clearance_m and ay <= 2.0 * self.params.crank_radius_m and not engine_excitation:
            self.max_abs_x_m, self.max_abs_y_m = max(self.max_abs_x_m, ax), max(self.max_abs_y_m, ay)
            return None
        return self.update([x_m], [y_m], engine_excitation)

    def reasons(self) -> list[str]:
        p = self.params
        out = []
        if self.max_abs_x_m > p.clearance_m:
            ratio = self.max_abs_x_m / p.clearance_m
            reach, clearance = format_length(self.max_abs_x_m), format_length(p.clearance_m)
            out.append(f"|x| reaches {reach}, {ratio:.3g}x the clearance {clearance}")
        stroke = 2.0 * p.crank_radius_m
        if self.max_abs_y_m > stroke:
            out.append(f"|y| reaches {format_length(self.max_abs_y_m)}, beyond the stroke {format_length(stroke)}")
        if self.engine_excitation:
            out.append("it is fed engine excitation (cylinder pressure); it was built for the source's step")
        return out


def format_length(value_m: float, digits: int = 3) -> str:
    """A length in the unit an engineer reads at once: m (>= 1 m), mm (>= 0.1 mm), um, nm."""
    a = abs(value_m)
    for size, unit in ((1.0, "m"), (1e-4, "mm"), (1e-7, "um")):
        if a >= size:
            scale = 1e-3 if unit == "mm" else 1e-6 if unit == "um" else 1.0
            return f"{value_m / scale:.{digits}g} {unit}"
    return f"{value_m * 1e9:.{digits}g} nm"
