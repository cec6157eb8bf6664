"""Where each cylinder of a multi-cylinder engine sits, and when it fires (docs/engine.md).

Frame of the engine: x along the crank axis (cylinder 1 at the smallest x), z along the cylinder
axis of an inline engine (v and boxer: the bisector of the banks), y = z x x; the crank turns
positively about +x. Angles in the y-z plane are measured from z in that sense, so a direction at
angle a is (0, -sin a, cos a).

- Banks: inline, every cylinder at 0; v, odd cylinders at +bank_angle_deg / 2 and even ones at
  -bank_angle_deg / 2; boxer, odd at +90 deg, even at -90 deg (beta_c).
- Throws: gamma_c, the crank pin angle of cylinder c's throw after cylinder 1's; cylinder c's crank
  angle from its own top dead centre is theta_c = theta + gamma_c - (beta_c - beta_1) + offset, the
  offset putting theta = 0 at the firing TDC of the first cylinder of the firing order.
- Firing: cylinder c's cycle angle (from its firing TDC, what its pressure follows) is
  psi_c = theta - phi_c, phi_c in [0, 720) deg its firing phase; psi_c = theta_c (mod 360) always.
  Given the throws, the first cylinder of the firing order fires at phi = 0 and each next one at the
  first of its top dead centres after the previous firing; not given, the throws are those of the
  even-firing engine: phi = k 720 / N for the k-th of the firing order (from 0).
- Positions along x: inline, cylinder c at (c - (N + 1) / 2) pitch; v and boxer, cylinders 2r - 1
  and 2r share row r (the pairs of a V share a crank pin position along the axis) at (r - (R + 1) / 2)
  pitch, R the number of rows. The block point (moments) is x = 0, midway along the crank axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from piston_vib_core.params import PITCH_PER_BORE, ParameterError, PistonParams

FloatArray = NDArray[np.float64]
_PHASE_TOL_DEG = 1e-9


@dataclass(frozen=True)
class CylinderLayout:
    """Per cylinder (index c - 1): bank angle, throw, crank angle offset, firing phase, position."""

    layout: str
    firing_order: tuple[int, ...]
    bank_deg: tuple[float, ...]  # beta_c: the cylinder axis from z
    throw_deg: tuple[float, ...]  # gamma_c: crank pin angle after cylinder 1's
    crank_offset_deg: tuple[float, ...]  # theta_c = theta + this (mod 360): the crank from the cylinder's own TDC
    firing_phase_deg: tuple[float, ...]  # phi_c in [0, 720): psi_c = theta - phi_c
    x_m: tuple[float, ...]  # position along the crank axis from the block point

    @property
    def cylinders(self) -> int:
        return len(self.bank_deg)

    @classmethod
    def from_params(cls, params: PistonParams) -> CylinderLayout:
        """The layout `params` describe (cylinders, layout, bank_angle_deg, firing_order, crank_throw_deg,
        cylinder_pitch_m)."""
        n = params.cylinders
        order = (
            tuple(range(1, n + 1))
            if params.firing_order is None
            else tuple(int(c) for c in params.firing_order.split("-"))
        )
        half = {"inline": 0.0, "v": 0.5 * (params.bank_angle_deg or 0.0), "boxer": 90.0}[params.layout]
        bank = tuple(0.0 if params.layout == "inline" else (half if c % 2 else -half) for c in range(1, n + 1))
        first = order[0] - 1
        if params.crank_throw_deg is None:  # even firing: the k-th of the order fires at k 720 / N
            phase = [0.0] * n
            for k, c in enumerate(order):
                phase[c - 1] = k * 720.0 / n
            # psi_c = theta_c (mod 360): gamma_c - gamma_first = (beta_c - beta_first) - phi_c
            rel = [((bank[i] - bank[first]) - phase[i]) % 360.0 for i in range(n)]
            throw = tuple(_mod360(r - rel[0]) for r in rel)  # after cylinder 1's
        else:
            throw = tuple(float(v) for v in params.crank_throw_deg.split(","))
            phase = _phases_from_throws(order, bank, throw)
        offset = tuple(
            _mod360((throw[i] - throw[first]) - (bank[i] - bank[first])) for i in range(n)
        )  # theta_c - theta at the first cylinder's firing TDC (theta = 0)
        pitch = (
            params.cylinder_pitch_m
            if params.cylinder_pitch_m is not None
            else PITCH_PER_BORE * 2.0 * params.piston_radius_m
        )
        if params.layout == "inline":
            x = tuple((c - 0.5 * (n + 1)) * pitch for c in range(1, n + 1))
        else:
            rows = (n + 1) // 2
            x = tuple(((c + 1) // 2 - 0.5 * (rows + 1)) * pitch for c in range(1, n + 1))
        return cls(params.layout, order, bank, throw, offset, tuple(phase), x)

    def axis(self, c: int) -> FloatArray:
        """Unit vector along cylinder c's axis, away from the crank (1-based)."""
        b = math.radians(self.bank_deg[c - 1])
        return np.array([0.0, -math.sin(b), math.cos(b)])

    def lateral(self, c: int) -> FloatArray:
        """Unit vector towards cylinder c's thrust side (the models' + x: the crank pin's side at theta_c = -90 deg)."""
        b = math.radians(self.bank_deg[c - 1])
        return np.array([0.0, math.cos(b), math.sin(b)])

    def shift_samples(self, c: int, samples_per_cycle: int, start_deg: float) -> int:
        """j0 such that sample (i + j0) mod n of cylinder c's own cycle (psi = start_deg + j 720 / n) is at engine
        theta = i 720 / n; ValueError unless its firing phase and start fall on that grid."""
        step = 720.0 / samples_per_cycle
        lead = (-self.firing_phase_deg[c - 1] - start_deg) / step
        if abs(lead - round(lead)) > 1e-6:
            raise ValueError(
                f"samples_per_period={samples_per_cycle}: cylinder {c} fires {self.firing_phase_deg[c - 1]:g} deg "
                f"after the first, not a whole number of samples (720/{samples_per_cycle} deg); choose a multiple of "
                f"{_grid_multiple(self.firing_phase_deg)}"
            )
        return round(lead) % samples_per_cycle


def _mod360(deg: float) -> float:
    out = deg % 360.0
    return 0.0 if abs(out) < _PHASE_TOL_DEG or abs(out - 360.0) < _PHASE_TOL_DEG else out


def _phases_from_throws(order: tuple[int, ...], bank: tuple[float, ...], throw: tuple[float, ...]) -> list[float]:
    """phi_c: the first of the order at 0, each next at the first of its TDCs after the previous firing."""
    first = order[0] - 1
    phase = [0.0] * len(order)
    previous = 0.0
    for c in order[1:]:
        offset = (throw[c - 1] - throw[first]) - (bank[c - 1] - bank[first])  # theta_c - theta
        wait = _mod360(-offset - previous)  # TDC of c when theta + offset = 0 (mod 360)
        previous += wait if wait > 0.0 else 360.0
        phase[c - 1] = previous
    if previous >= 720.0 - _PHASE_TOL_DEG:
        raise ParameterError(
            "firing_order",
            "-".join(map(str, order)),
            "with these crank_throw_deg the cylinders do not all fire within one 720 deg cycle",
        )
    return phase


def _grid_multiple(phases: tuple[float, ...]) -> int:
    """The least samples per cycle that put every firing phase on the grid (up to 7200)."""
    for n in range(2, 7201, 2):
        if all(abs(p * n / 720.0 - round(p * n / 720.0)) < 1e-6 for p in phases):
            return n
    return 7200
