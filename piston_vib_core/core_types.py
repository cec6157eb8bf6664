"""Shared types of the core: the stream interface every model implements, and parameter choices.

A stream takes, per sample, time t [s], crank angle theta [rad] (wrapped to [0, 2 pi) or
unwrapped), crank speed omega [rad/s] (optional: derived from theta when absent), crank torque
T [N m] and optional cylinder pressure p [Pa]; it returns Fx, Fy [N], x, y [m] and the
velocities. State carries across calls, so a stream can be fed one sample at a time or in
arrays of any size with the same result. Inputs are checked: non-finite values, values beyond
what an engine gives (INPUT_LIMITS), unequal
lengths and times going backwards raise ValueError before any state changes.

This module imports nothing of the package, so every other module can import it (it is what
breaks the import cycles between the models, the stream factory and the parameters).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

# Choices of the string parameters (validated in params.PARAM_SPECS).
SIDE_FORCE_MODELS = ("lumped", "rigid_rod")
FILM_MODELS = ("full", "half")
ECCENTRICITY_MODELS = ("finite", "short")
VISCOSITY_SHEAR_MODELS = ("newtonian", "cross")
# The `secondary` model's (docs/secondary.md, section 2).
SKIRT_PROFILES = ("barrel", "table", "none")
CAVITATION_MODELS = ("reynolds", "gumbel", "jfo", "none")
F52_MODELS = ("power_fit", "exact")
FILM_FLOWS = ("both", "axial_only", "circumferential_only")
CAVITATED_SHEAR = ("model", "full", "film_fraction")
JFO_SCHEMES = ("mass_conserving", "explicit")
THERMAL_PROFILES = ("off", "linear")
SKIRT_COMPLIANCES = ("none", "winkler", "file")
FILM_TEMPERATURE_SOURCES = ("oil", "liner", "mean")  # what sets the film's viscosity (PistonParams)
FILM_SOLVERS = ("direct", "table")
SLAP_METRICS = ("impact", "traverse_peak")

StepResult = tuple[float, float, float, float, float, float]  # fx, fy, x, y, vx, vy of one sample

# The largest |value| of each stream input a physical engine can give, about ten times beyond any
# real one: a value past it is a glitch (a corrupted sample or file), not a state to solve, and a
# model fed one overflows or, for the angle, loses its resolution. Every stream input is checked
# against these (StreamInput.from_arrays); the dynamics pipeline drops such a sample and counts it,
# as it does a NaN (`input_out_of_range`).
INPUT_LIMITS: dict[str, tuple[float, str]] = {
    # 317 years; float64 still resolves 2 us there
    "t_s": (1e10, "s"),
    # 30000 rpm for 50 years of running is 5e11 rad; float64 resolves 1e-4 rad there (0.006 deg)
    "theta_rad": (1e12, "rad"),
    # the largest engines' crankshafts (two-stroke marine diesels) carry ~8e6 N m
    "torque_n_m": (1e8, "N m"),
    # 1e4 rad/s is 95000 rpm, three times the fastest piston engines
    "omega_rad_s": (1e4, "rad/s"),
    # 1e9 Pa = 10 kbar, thirty times a diesel's peak cylinder pressure (~300 bar)
    "pressure_pa": (1e9, "Pa"),
}


def in_limits(name: str, values: ArrayLike) -> NDArray[np.bool_]:
    """Per value: finite and within INPUT_LIMITS[name] (what a physical engine can give)."""
    arr = np.asarray(values, dtype=float)
    with np.errstate(invalid="ignore"):
        return np.abs(arr) <= INPUT_LIMITS[name][0]  # NaN compares False


def limit_problem(name: str, value: float) -> str | None:
    """Why one input value cannot be solved (non-finite or beyond INPUT_LIMITS), or None."""
    limit, unit = INPUT_LIMITS[name]
    if not np.isfinite(value):
        return f"{name} {value!r} is NaN or Inf"
    if abs(value) > limit:
        return f"{name} {value:g} is beyond what an engine gives (|{name}| <= {limit:g} {unit})"
    return None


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

    @classmethod
    def empty(cls, extra_keys: tuple[str, ...] = ()) -> StreamOutput:
        """The outputs of no samples (with the model's extra outputs, empty too)."""
        e = np.empty(0)
        return cls(e, e, e, e, e, e, e, {k: e for k in extra_keys})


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
            ok = in_limits(name, arr)
            if not ok.all():
                i = int(np.flatnonzero(~ok)[0])
                raise ValueError(f"{limit_problem(name, float(arr[i]))} at index {i}")
            out[name] = arr
        return cls(**out)

    def check_time_order(self, last_s: float | None) -> None:
        """ValueError if the samples start before `last_s` (the stream's previous sample, None when
        fresh) or go backwards within the batch; equal times are allowed."""
        t = self.t_s
        if last_s is not None and t.size and t[0] < last_s:
            raise ValueError(f"sample time {t[0]!r} is before the previous sample {last_s!r}")
        if t.size > 1 and np.any(np.diff(t) < 0):
            raise ValueError("sample times go backwards within the batch")


# The `secondary` model's per-sample outputs its `step()` leaves in `last_outputs`, in order: the live
# node's piston/secondary row after t_s (piston_vib_ros.topics.SECONDARY_FIELDS) and the FMU's outputs.
SECONDARY_STEP_OUTPUTS = (
    "crank_angle_deg",
    "e_top_m",
    "e_bottom_m",
    "tilt_rad",
    "e_top_rate_m_per_s",
    "e_bottom_rate_m_per_s",
    "tilt_rate_rad_per_s",
    "F_side_N",
    "F_pin_N",
    "F_film_N",
    "M_film_N_m",
    "F_contact_N",
    "M_contact_N_m",
    "p_contact_max_Pa",
    "F_friction_N",
    "M_friction_N_m",
    "P_friction_W",
    "h_min_m",
    "K_s_J",
)
