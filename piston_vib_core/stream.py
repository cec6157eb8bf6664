"""Model-agnostic streaming interface: crank samples in, piston forces and motion out.

A stream takes, per sample, time t [s], crank angle theta [rad] (wrapped to [0, 2 pi) or
unwrapped), crank speed omega [rad/s] (optional: derived from theta when absent), crank torque
T [N m] and optional cylinder pressure p [Pa]; it returns Fx, Fy [N], x, y [m] and the
velocities. State carries across calls, so a stream can be fed one sample at a time or in
arrays of any size with the same result. Inputs are checked: non-finite values, unequal
lengths and times going backwards raise ValueError before any state changes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .linear_sdof import StreamingSolver
from .params import PistonParams
from .seed_model import SeedCoefficients, seed_coefficients, seed_forces

FloatArray = NDArray[np.float64]
MODELS = ("seed", "squeeze")
TWO_PI = 2.0 * math.pi


@dataclass
class StreamOutput:
    """Per-sample outputs, all arrays of the input's length."""

    t_s: FloatArray
    fx_n: FloatArray
    fy_n: FloatArray
    x_m: FloatArray
    y_m: FloatArray
    vx_m_per_s: FloatArray
    vy_m_per_s: FloatArray
    extra: dict[str, FloatArray] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.t_s.size)


@dataclass
class StreamInput:
    """Validated input arrays of equal length."""

    t_s: FloatArray
    theta_rad: FloatArray
    torque_n_m: FloatArray
    omega_rad_s: FloatArray | None = None
    pressure_pa: FloatArray | None = None

    @classmethod
    def from_arrays(
        cls,
        t_s: ArrayLike,
        theta_rad: ArrayLike,
        torque_n_m: ArrayLike,
        omega_rad_s: ArrayLike | None = None,
        pressure_pa: ArrayLike | None = None,
    ) -> StreamInput:
        arrays = {"t_s": t_s, "theta_rad": theta_rad, "torque_n_m": torque_n_m}
        if omega_rad_s is not None:
            arrays["omega_rad_s"] = omega_rad_s
        if pressure_pa is not None:
            arrays["pressure_pa"] = pressure_pa
        out: dict[str, FloatArray] = {}
        n = None
        for name, value in arrays.items():
            arr = np.atleast_1d(np.asarray(value, dtype=float))
            if arr.ndim != 1:
                raise ValueError(f"{name} must be one-dimensional, got shape {arr.shape}")
            if n is None:
                n = arr.size
            elif arr.size != n:
                raise ValueError(f"{name} has {arr.size} samples, t_s has {n}")
            if not np.isfinite(arr).all():
                raise ValueError(f"{name} holds NaN or Inf at index {int(np.flatnonzero(~np.isfinite(arr))[0])}")
            out[name] = arr
        return cls(**out)


class PistonStream(Protocol):
    """What every model's stream offers (the ROS node and replay use only this)."""

    params: PistonParams
    model: str

    def process(
        self,
        t_s: ArrayLike,
        theta_rad: ArrayLike,
        torque_n_m: ArrayLike,
        omega_rad_s: ArrayLike | None = None,
        pressure_pa: ArrayLike | None = None,
    ) -> StreamOutput: ...

    def reset(self) -> None: ...

    @property
    def last_time_s(self) -> float | None: ...


StepResult = tuple[float, float, float, float, float, float]  # fx, fy, x, y, vx, vy


class SteppablePistonStream(PistonStream, Protocol):
    """A stream with a plain-float single-sample path (same results as `process` of one)."""

    def step(
        self,
        t_s: float,
        theta_rad: float,
        torque_n_m: float,
        omega_rad_s: float | None = None,
        pressure_pa: float | None = None,
    ) -> StepResult: ...


class SeedStream:
    """Streaming `seed` model: eq 25-31 forces from torque (and pressure), exact eq 32 response.

    `hold` says how the force is taken between samples: "foh" (linear, the default for
    sampled measurements) or "zoh" (held).
    """

    model = "seed"

    def __init__(self, params: PistonParams, hold: str = "foh"):
        self.params = params
        self.hold = hold
        self.coefficients: SeedCoefficients = seed_coefficients(params)
        self._sx = StreamingSolver(self.coefficients.system_x, hold)
        self._sy = StreamingSolver(self.coefficients.system_y, hold)

    @property
    def last_time_s(self) -> float | None:
        return self._sx.t_last

    def reset(self) -> None:
        self._sx.reset()
        self._sy.reset()

    def process(
        self,
        t_s: ArrayLike,
        theta_rad: ArrayLike,
        torque_n_m: ArrayLike,
        omega_rad_s: ArrayLike | None = None,
        pressure_pa: ArrayLike | None = None,
    ) -> StreamOutput:
        inp = StreamInput.from_arrays(t_s, theta_rad, torque_n_m, omega_rad_s, pressure_pa)
        t = inp.t_s
        # Times going backwards: the x solver raises before any state changes, so y is untouched.
        fx, fy = seed_forces(inp.theta_rad, inp.torque_n_m, self.params, inp.pressure_pa)
        x, vx = self._sx.process(t, fx)
        y, vy = self._sy.process(t, fy)
        return StreamOutput(t, fx, fy, x, y, vx, vy)

    def step(
        self,
        t_s: float,
        theta_rad: float,
        torque_n_m: float,
        omega_rad_s: float | None = None,
        pressure_pa: float | None = None,
    ) -> StepResult:
        """One sample in plain floats (eq 25-31 with math, then each DOF's scalar step)."""
        values = (t_s, theta_rad, torque_n_m) if pressure_pa is None else (t_s, theta_rad, torque_n_m, pressure_pa)
        if not all(math.isfinite(v) for v in values):
            raise ValueError("sample holds NaN or Inf")
        p = self.params
        sin_theta = math.sin(theta_rad)
        phi = math.asin(p.crank_radius_m / p.rod_length_m * sin_theta)
        reaction = torque_n_m / p.crank_radius_m * sin_theta
        fx = reaction * math.sin(phi)
        fy = reaction * math.cos(phi)
        if pressure_pa is not None:
            fy -= pressure_pa * p.piston_area_m2
        x, vx = self._sx.step(t_s, fx)
        y, vy = self._sy.step(t_s, fy)
        return fx, fy, x, y, vx, vy


def make_stream(params: PistonParams, model: str = "seed", **options: object) -> PistonStream:
    """A streaming solver of `model` ("seed" or "squeeze") for `params`."""
    if model == "seed":
        return SeedStream(params, **options)  # type: ignore[arg-type]
    if model == "squeeze":
        from .squeeze_model import SqueezeStream  # imports this module: import here, not at the top

        if options:
            raise ValueError(f"the squeeze model takes no options, got {', '.join(sorted(options))}")
        return SqueezeStream(params)
    raise ValueError(f"unknown model {model!r}; known: {', '.join(MODELS)}")
