"""The engine excitation's load as a design quantity: the heat release for a target peak pressure or IMEP.

The engine excitation's cylinder (`engine_excitation.EngineExcitation`: the single-zone model of
`cylinder_pressure` with the engine's geometry) takes its load as the net heat release
`heat_release_j`. A design study states load as peak cylinder pressure or IMEP; these functions
solve for the heat release that gives them, with the model's own `peak()` and `imep_pa()`
(on a 0.05 deg grid):

- `heat_release_for_imep`: p is affine in the heat release at every angle for a fired cycle
  (the closed cylinder's p V^n is, and the blowdown blend is linear in it), so IMEP is too:
  two evaluations at positive heat releases give the answer; it is checked, and Brent's method
  takes over should the model not be affine.
- `heat_release_for_peak_pressure`: the peak is non-decreasing in the heat release (a max of
  non-decreasing functions): bracketed by doubling, Brent's method.
Both return a heat release whose target is met to 1e-9 relative, or raise ValueError for a
target below what the least load gives (the motored cycle), beyond any load, or in a jump of the
model (the motored cycle's IMEP lies below the least fired one's: no heat release gives a target
between them).
"""

from __future__ import annotations

import math
from collections.abc import Callable

from scipy.optimize import brentq

from piston_vib_core.engine.cylinder_pressure import CylinderPressureModel, CylinderPressureParams
from piston_vib_core.params import PistonParams

GRID_STEP_DEG = 0.05
TOLERANCE = 1e-9  # relative, on the target
_MAX_HEAT_RELEASE_J = 1e7


def engine_cylinder_params(params: PistonParams, heat_release_j: float | None = None) -> CylinderPressureParams:
    """The cylinder of the engine excitation of `params` (its geometry and combustion settings), at
    `heat_release_j` [J] (None: the parameter heat_release_j)."""
    cylinder = params.cylinder_params()
    return cylinder if heat_release_j is None else cylinder.replace(heat_release_j=heat_release_j)


def peak_pressure_pa(cylinder: CylinderPressureParams) -> float:
    """Peak cylinder pressure [Pa] of the cycle (0.05 deg grid)."""
    return CylinderPressureModel(cylinder).peak(GRID_STEP_DEG)[0]


def imep_pa(cylinder: CylinderPressureParams) -> float:
    """Net IMEP [Pa] of the cycle (0.05 deg grid, pumping loop included)."""
    return CylinderPressureModel(cylinder).imep_pa(GRID_STEP_DEG)


def _check_target(name: str, target: float) -> None:
    if not math.isfinite(target):
        raise ValueError(f"{name}={target!r}: must be a finite number")


def _met(value: float, target: float) -> bool:
    return abs(value - target) <= TOLERANCE * max(abs(target), 1.0)


def _brent(excess: Callable[[float], float], start: float, name: str, target: float) -> float:
    """Root of excess(q) on [0, high], high doubled from `start` until excess(high) >= 0."""
    high = max(start, 1.0)
    while excess(high) < 0.0:
        high *= 2.0
        if high > _MAX_HEAT_RELEASE_J:
            raise ValueError(f"{name}={target:g} Pa: not reached by any heat release")
    return float(brentq(excess, 0.0, high, xtol=1e-12, rtol=1e-12))


def heat_release_for_imep(cylinder: CylinderPressureParams, target_pa: float) -> float:
    """The `heat_release_j` [J] at which the net IMEP is `target_pa` (the other fields of `cylinder` kept)."""
    _check_target("imep_pa", target_pa)

    def imep(q: float) -> float:
        return imep_pa(cylinder.replace(heat_release_j=q))

    q1 = max(cylinder.heat_release_j, 1.0)
    i1, i2 = imep(q1), imep(2.0 * q1)
    slope = (i2 - i1) / q1
    least = imep(0.0)  # the motored cycle
    if target_pa < least and not _met(target_pa, least):
        raise ValueError(f"imep_pa={target_pa:g} Pa: below the motored IMEP {least:.4g} Pa of this engine")
    q = max(0.0, q1 + (target_pa - i1) / slope)
    if _met(imep(q), target_pa):
        return q
    q = _brent(lambda x: imep(x) - target_pa, q1, "imep_pa", target_pa)  # not affine after all
    if not _met(imep(q), target_pa):  # Brent found a jump, not a root: the motored and the fired cycle differ
        raise ValueError(
            f"imep_pa={target_pa:g} Pa: no heat release gives it (the IMEP jumps from {least:.4g} Pa motored to "
            f"{imep(q):.4g} Pa at the least firing)"
        )
    return q


def heat_release_for_peak_pressure(cylinder: CylinderPressureParams, target_pa: float) -> float:
    """The `heat_release_j` [J] at which the cycle's peak pressure is `target_pa`."""
    _check_target("peak_pressure_pa", target_pa)

    def excess(q: float) -> float:
        return peak_pressure_pa(cylinder.replace(heat_release_j=q)) - target_pa

    motored = excess(0.0) + target_pa
    if target_pa < motored and not _met(target_pa, motored):
        raise ValueError(f"peak_pressure_pa={target_pa:g} Pa: below the motored peak {motored:.4g} Pa of this engine")
    if _met(target_pa, motored):
        return 0.0
    q = _brent(excess, cylinder.heat_release_j, "peak_pressure_pa", target_pa)
    if not _met(excess(q) + target_pa, target_pa):
        raise ValueError(f"peak_pressure_pa={target_pa:g} Pa: no heat release gives it (the peak jumps past it)")
    return q
