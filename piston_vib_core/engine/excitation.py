"""What an engine on a test bench delivers: crank angle, speed, acceleration, cylinder pressure, torque.

One implementation for the offline solves (`solve(..., excitation="engine")`) and the ROS bench
simulator (`piston_vib_ros/nodes/bench_signals.py`), so both feed the models the same input.

Crank motion (`CrankMotion`): theta = w0 t + A sin(W t), w0 = 2 pi rpm / 60, with an optional
cyclic speed variation of `speed_variation` (peak to peak, as a fraction of w0) at
`speed_variation_order` times per revolution (0.5: once per four-stroke cycle, a single's
firing order): omega = w0 + A W cos(W t), alpha = -A W^2 sin(W t), A = speed_variation w0 / (2 W).
theta = 0 is the firing TDC, so the cycle angle of the pressure model is theta itself.

Cylinder pressure: the single-zone model (`cylinder_pressure`) with the engine's own geometry
(bore 2 r, stroke 2 rc, rod L) and crankcase pressure from the physical parameters, and the
combustion settings of the physical parameters too (`PistonParams.cylinder_params()`:
compression_ratio, heat_release_j, burn_start_deg, ...), unless a `cylinder` is given (its
combustion settings then, on the engine's geometry); fired=False: heat release 0, motored.

Torque: the crank torque that pressure produces through the crank train of the parameters
(`piston_forces.CrankTrainModel.from_params`: lumped two-mass or rigid rod as
`side_force_model` says, piston assembly mass, rod inertia, and the variable-speed terms, i.e.
the pin's tangential acceleration and the big end's rotating mass (1 - j) mr rc^2 alpha). It is
the same model the `squeeze` stream uses to turn a torque back into a side force, so feeding
the torque alone reproduces the pressure-driven side force.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from piston_vib_core.engine.cylinder_pressure import CylinderPressureModel, CylinderPressureParams
from piston_vib_core.engine.piston_forces import CrankTrainModel, torque_from_pressure
from piston_vib_core.params import PistonParams

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class CrankMotion:
    """Speed settings of the simulated crank."""

    rpm: float = 3000.0
    speed_variation: float = 0.0
    speed_variation_order: float = 0.5

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rpm) and 0 < self.rpm <= 100_000):
            raise ValueError(f"rpm={self.rpm!r}: must be in (0, 100000]")
        if not (math.isfinite(self.speed_variation) and 0 <= self.speed_variation < 1):
            raise ValueError(f"speed_variation={self.speed_variation!r}: must be in [0, 1)")
        if not (math.isfinite(self.speed_variation_order) and self.speed_variation_order > 0):
            raise ValueError(f"speed_variation_order={self.speed_variation_order!r}: must be > 0")

    @property
    def mean_speed_rad_s(self) -> float:
        return 2.0 * math.pi * self.rpm / 60.0

    def at(self, t_s: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(theta [rad] unwrapped, omega [rad/s], alpha [rad/s^2]) at t [s]."""
        t = np.asarray(t_s, dtype=float)
        w0 = self.mean_speed_rad_s
        big_w = self.speed_variation_order * w0
        amp = self.speed_variation * w0 / (2.0 * big_w)
        s, c = np.sin(big_w * t), np.cos(big_w * t)
        return w0 * t + amp * s, w0 + amp * big_w * c, -amp * big_w**2 * s


@dataclass
class EngineSample:
    """Arrays over the requested times."""

    t_s: FloatArray
    theta_rad: FloatArray  # unwrapped, 0 = firing TDC
    omega_rad_s: FloatArray
    alpha_rad_s2: FloatArray
    pressure_pa: FloatArray
    torque_n_m: FloatArray


class EngineExcitation:
    """Crank motion, cylinder pressure and crank torque of the engine of `params`."""

    def __init__(
        self,
        params: PistonParams,
        motion: CrankMotion | None = None,
        cylinder: CylinderPressureParams | None = None,
        fired: bool = True,
    ):
        self.params = params
        self.motion = motion or CrankMotion()
        base = params.cylinder_params()
        if cylinder is not None:
            base = cylinder.replace(
                bore_m=base.bore_m,
                stroke_m=base.stroke_m,
                rod_length_m=base.rod_length_m,
                crankcase_pressure_pa=base.crankcase_pressure_pa,
            )
        if not fired:
            base = base.replace(heat_release_j=0.0)
        self.cylinder = CylinderPressureModel(base)
        self.crank = CrankTrainModel.from_params(params)

    def at(self, t_s: ArrayLike) -> EngineSample:
        t = np.asarray(t_s, dtype=float)
        theta, omega, alpha = self.motion.at(t)
        pressure = self.cylinder.pressure_pa(theta)
        torque = torque_from_pressure(self.crank, theta, omega, pressure, alpha)
        return EngineSample(t, theta, omega, alpha, pressure, torque)

    @property
    def cycle_s(self) -> float:
        """Duration of one 720 deg cycle [s] (the motion repeats with it when 2 x order is whole)."""
        return 4.0 * math.pi / self.motion.mean_speed_rad_s

    def cycle(self, samples: int, cycles: int = 1) -> EngineSample:
        """`cycles` 720-deg cycles, `samples` per cycle, from t = 0 (needs a speed variation that
        repeats every cycle: 2 x speed_variation_order a whole number)."""
        m = self.motion
        twice = 2.0 * m.speed_variation_order
        if m.speed_variation != 0.0 and not math.isclose(twice, round(twice), abs_tol=1e-12):
            raise ValueError("the speed variation does not repeat every 720 deg cycle; use at(t)")
        cycle_s = self.cycle_s
        return self.at(np.arange(cycles * samples) * (cycle_s / samples))
