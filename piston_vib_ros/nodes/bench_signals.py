"""What the bench simulator measures: crank angle, speed, torque and cylinder pressure vs time.

Pure numpy (no rclpy), vectorised over sample times t [s] from the start of the run.

Crank motion, cylinder pressure and torque come from the core's `engine_excitation` (one
implementation for the bench and the offline solves):

- "pressure": theta = w0 t + A sin(W t) with the optional cyclic speed variation
  (`CrankMotion`), cylinder pressure from the single-zone model with the engine's own geometry
  and the given combustion settings, torque from that pressure through the crank train the
  parameters describe (lumped or rigid rod, `side_force_model`; piston assembly mass; rod
  inertia; with the variable-speed terms), the same model the dynamics node inverts;
- "motored": the same with no heat release;
- "step": the source's step excitation (section 10): theta = 2 pi t / tau (rpm is ignored; one
  revolution per step_period_s), reaction R = F0 in the first half of each period, 0 in the
  second, published as the torque that makes the seed model's eq 25 give R back,
  T = R rc / sin(theta) (seed_model.equivalent_torque_n_m). Where sin(theta) = 0 (theta = 0,
  the start of each period) no finite torque does that: T = 0 there, so the seed's R is 0 at
  that one sample and the rising edge starts a sample late. No pressure in this mode (the
  seed would subtract p A from Fy).

An engine (`cylinders` > 1, docs/engine.md) turns one crank: its torque is the sum of its cylinders'
(each from its own pressure, phased by the firing order, through its crank train, with the variable-
speed terms: `engine.engine_stream.EngineCylinders`); it has no one cylinder pressure (`pressure_pa`
None) but each cylinder's (`cylinder_pressures_pa`), and no step mode.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from piston_vib_core.engine.cylinder_pressure import CylinderPressureParams
from piston_vib_core.engine.engine_stream import EngineCylinders
from piston_vib_core.engine.excitation import CrankMotion, EngineExcitation
from piston_vib_core.models.seed import equivalent_torque_n_m, step_reaction_n
from piston_vib_core.params import PistonParams

FloatArray = NDArray[np.float64]
MODES = ("pressure", "motored", "step")
_SIN_ZERO = 1e-6  # |sin theta| below this counts as a dead centre in step mode
__all__ = ["MODES", "BenchSample", "BenchSignals", "CrankMotion"]


@dataclass
class BenchSample:
    """Arrays over the requested times."""

    theta_rad: FloatArray  # unwrapped
    omega_rad_s: FloatArray
    torque_n_m: FloatArray
    pressure_pa: FloatArray | None  # None in step mode and for an engine
    cylinder_pressures_pa: list[FloatArray] | None = None  # an engine's, one per cylinder


class BenchSignals:
    """Crank angle, speed, torque and pressure of the simulated bench at times t [s]."""

    def __init__(
        self,
        params: PistonParams,
        mode: str = "pressure",
        motion: CrankMotion | None = None,
        cylinder: CylinderPressureParams | None = None,
    ):
        if mode not in MODES:
            raise ValueError(f"mode={mode!r}: one of {', '.join(MODES)}")
        self.params = params
        self.mode = mode
        self.motion = motion or CrankMotion()
        self.cylinders: EngineCylinders | None = None
        if params.cylinders > 1:
            if mode == "step" or cylinder is not None:
                raise ValueError(
                    f"mode={mode}: an engine of {params.cylinders} cylinders runs on its cylinders' pressures"
                )
            fired = params if mode != "motored" else params.replace(heat_release_j=0.0)
            self.cylinders = EngineCylinders(fired, "seed")
            params = params.cylinder(1)  # the crank motion's and the first cylinder's, for what reads one
        self.engine = EngineExcitation(params, self.motion, cylinder, fired=mode != "motored")
        self.cylinder = self.engine.cylinder

    def crank(self, t_s: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(theta [rad] unwrapped, omega [rad/s], alpha [rad/s^2]) at t [s]."""
        t = np.asarray(t_s, dtype=float)
        if self.mode == "step":
            w = 2 * math.pi / self.params.step_period_s
            return w * t, np.full(t.shape, w), np.zeros(t.shape)
        return self.motion.at(t)

    def at(self, t_s: ArrayLike) -> BenchSample:
        t = np.asarray(t_s, dtype=float)
        p = self.params
        if self.mode == "step":
            theta, omega, _ = self.crank(t)
            reaction = step_reaction_n(t, p)
            s = np.sin(theta)
            safe = np.abs(s) >= _SIN_ZERO
            torque = np.where(
                safe, equivalent_torque_n_m(np.where(safe, theta, 0.5 * math.pi), reaction, p.crank_radius_m), 0.0
            )
            return BenchSample(theta, omega, torque, None)
        if self.cylinders is not None:
            theta, omega, alpha = self.motion.at(t)
            cyl = self.cylinders
            pressures = cyl.model_pressures_pa(theta)
            torque = np.sum(cyl.torques_n_m(theta, omega, pressures, alpha), axis=0)
            return BenchSample(theta, omega, torque, None, pressures)
        e = self.engine.at(t)
        return BenchSample(e.theta_rad, e.omega_rad_s, e.torque_n_m, e.pressure_pa)
