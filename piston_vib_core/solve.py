"""One call from parameters to a solved case: `solve(load_preset("seed_127cc"))`.

Models: "seed" (the default, everything below) and "squeeze" (`solve(p, model="squeeze")`:
a time-domain simulation of the streaming `squeeze` model from rest over `periods` periods of
the excitation, see `solve_time_domain`).

Methods of the seed model (for its step excitation, or a user's one-period force):
- "fourier": the source's eq 33-35 with n harmonics (default: params.harmonics);
- "exact": the exact periodic steady state, no truncation;
- "time": exact time-domain integration from rest over `periods` periods (shows the transient).

The step force is continuous in x (sin phi is 0 at both switches) but jumps in y; it is
sampled at `samples_per_period` points and interpolated linearly, with the jumps at t = 0 and
tau/2 represented exactly (a zero-length step), so the only approximation is the linear
interpolation of sin phi and cos phi between samples (relative error ~ (pi/N)^2 / 8).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .fourier import fourier_coefficients, fourier_response
from .linear_sdof import simulate
from .params import PistonParams
from .periodic import periodic_steady_state
from .seed_model import seed_coefficients, step_excitation

FloatArray = NDArray[np.float64]
METHODS = ("fourier", "exact", "time")
MODELS = ("seed", "squeeze")
EXCITATIONS = ("step", "engine")
DEFAULT_RPM = 3000.0
CSV_HEADER = ("t_s", "theta_rad", "Fx_N", "Fy_N", "x_m", "y_m")


@dataclass
class Solution:
    """A solved case: per-sample arrays plus what produced them."""

    t_s: FloatArray
    theta_rad: FloatArray
    fx_n: FloatArray
    fy_n: FloatArray
    x_m: FloatArray
    y_m: FloatArray
    vx_m_per_s: FloatArray
    vy_m_per_s: FloatArray
    method: str
    params: PistonParams
    coefficients: dict[str, float]
    model: str = "seed"
    info: dict[str, Any] = field(default_factory=dict)
    extra: dict[str, FloatArray] = field(default_factory=dict)  # model-specific per-sample outputs

    def peaks(self) -> dict[str, float]:
        def at_max(values: FloatArray) -> float:
            return float(self.t_s[int(np.argmax(values))])

        return {
            "x_max_m": float(self.x_m.max()),
            "x_min_m": float(self.x_m.min()),
            "x_swing_m": float(np.ptp(self.x_m)),
            "t_x_max_s": at_max(self.x_m),
            "y_max_m": float(self.y_m.max()),
            "y_min_m": float(self.y_m.min()),
            "y_swing_m": float(np.ptp(self.y_m)),
            "t_y_max_s": at_max(self.y_m),
            "fx_max_abs_n": float(np.abs(self.fx_n).max()),
            "fy_max_abs_n": float(np.abs(self.fy_n).max()),
        }

    def summary(self) -> dict[str, Any]:
        return {
            "model": self.model,
            "method": self.method,
            "params": self.params.to_dict(),
            "coefficients": self.coefficients,
            "peaks": self.peaks(),
            **self.info,
        }

    def write_csv(self, path: str | Path) -> None:
        """CSV with header exactly t_s,theta_rad,Fx_N,Fy_N,x_m,y_m."""
        cols = np.column_stack([self.t_s, self.theta_rad, self.fx_n, self.fy_n, self.x_m, self.y_m])
        with open(path, "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(CSV_HEADER)
            writer.writerows([[repr(float(v)) for v in row] for row in cols])


def step_samples(params: PistonParams, samples_per_period: int, periods: int = 1) -> dict[str, FloatArray]:
    """The step excitation on a uniform grid, plus zero-length steps at its jumps.

    Returns t_s, theta_rad, fx_n, fy_n (with the extra points) and `grid`, the indices of the
    uniform grid points in those arrays.
    """
    if samples_per_period < 4 or samples_per_period % 2:
        raise ValueError("samples_per_period must be an even number >= 4")
    tau = params.step_period_s
    n = samples_per_period * periods
    t_grid = np.arange(n) * (tau / samples_per_period)
    # Before each switch at k tau/2 (k >= 1) insert the left limit at the same time.
    switch = np.arange(samples_per_period // 2, n, samples_per_period // 2)
    t = np.insert(t_grid, switch, t_grid[switch])
    is_left = np.zeros(t.size, dtype=bool)
    is_left[switch + np.arange(switch.size)] = True
    theta, fx, fy = step_excitation(t, params)
    # Left limits: the force of the half period that is ending.
    phase_half = np.floor(np.round(t[is_left] / (tau / 2))).astype(int)  # index of the switch
    on_before = (phase_half - 1) % 2 == 0
    phi = np.arcsin((params.crank_radius_m / params.rod_length_m) * np.sin(theta[is_left]))
    r = np.where(on_before, params.step_force_n, 0.0)
    fx[is_left] = r * np.sin(phi)
    fy[is_left] = r * np.cos(phi)
    return {"t_s": t, "theta_rad": theta, "fx_n": fx, "fy_n": fy, "grid": np.flatnonzero(~is_left)}


def solve(
    params: PistonParams | None = None,
    *,
    method: str | None = None,
    harmonics: int | None = None,
    periods: int = 3,
    samples_per_period: int = 2000,
    model: str = "seed",
    excitation: str | None = None,
    rpm: float = DEFAULT_RPM,
) -> Solution:
    """Solve the seed model under the source's step excitation (or the `squeeze` model in time).

    params: PistonParams (default: the built-in seed_127cc values).
    method: "fourier" (default) | "exact" | "time"; the squeeze model has "time" only.
    harmonics: n for "fourier" (default params.harmonics).
    periods: span of "time" in periods of the excitation. samples_per_period: samples per period.
    model: "seed" | "squeeze". excitation: "step" (the source's, default for seed) or "engine"
    (cylinder pressure and torque at `rpm`, default for squeeze; periods are 720 deg cycles).
    Returns a Solution with one period (fourier, exact) or `periods` periods (time).
    """
    params = params or PistonParams()
    if model not in MODELS:
        raise ValueError(f"model={model!r}: must be one of {', '.join(MODELS)}")
    if method is None:
        method = "fourier" if model == "seed" else "time"
    if method not in METHODS:
        raise ValueError(f"method={method!r}: must be one of {', '.join(METHODS)}")
    if periods < 1:
        raise ValueError("periods must be >= 1")
    if excitation is None:
        excitation = "step" if model == "seed" else "engine"
    if excitation not in EXCITATIONS:
        raise ValueError(f"excitation={excitation!r}: must be one of {', '.join(EXCITATIONS)}")
    if model == "squeeze" or excitation == "engine":
        if method != "time":
            raise ValueError(f"method={method!r}: the {model} model under the {excitation} excitation has 'time' only")
        from .time_domain import solve_time_domain  # the squeeze model and its excitations

        return solve_time_domain(params, model, excitation, periods, samples_per_period, rpm)
    coeffs = seed_coefficients(params)
    tau = params.step_period_s
    n = harmonics if harmonics is not None else params.harmonics
    s = step_samples(params, samples_per_period, 1 if method != "time" else periods)
    t, grid = s["t_s"], s["grid"]
    info: dict[str, Any] = {"samples_per_period": samples_per_period}
    if method == "fourier":
        info["harmonics"] = n
        ax, bx = fourier_coefficients(t, s["fx_n"], tau, n, hold="foh")
        ay, by = fourier_coefficients(t, s["fy_n"], tau, n, hold="foh")
        x, vx = fourier_response(coeffs.system_x, ax, bx, tau, t[grid])
        y, vy = fourier_response(coeffs.system_y, ay, by, tau, t[grid])
    elif method == "exact":
        x_all, vx_all = periodic_steady_state(coeffs.system_x, t, s["fx_n"], tau, hold="foh")
        y_all, vy_all = periodic_steady_state(coeffs.system_y, t, s["fy_n"], tau, hold="foh")
        x, vx, y, vy = x_all[grid], vx_all[grid], y_all[grid], vy_all[grid]
    else:
        info["periods"] = periods
        x_all, vx_all = simulate(coeffs.system_x, t, s["fx_n"], hold="foh")
        y_all, vy_all = simulate(coeffs.system_y, t, s["fy_n"], hold="foh")
        x, vx, y, vy = x_all[grid], vx_all[grid], y_all[grid], vy_all[grid]
    return Solution(
        t_s=t[grid],
        theta_rad=s["theta_rad"][grid],
        fx_n=s["fx_n"][grid],
        fy_n=s["fy_n"][grid],
        x_m=x,
        y_m=y,
        vx_m_per_s=vx,
        vy_m_per_s=vy,
        method=method,
        params=params,
        coefficients=coeffs.summary(),
        info=info,
    )


__all__ = ["CSV_HEADER", "EXCITATIONS", "METHODS", "MODELS", "Solution", "solve", "step_samples"]
