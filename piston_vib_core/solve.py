"""One call from parameters to a solved case: `solve(load_preset("seed_127cc"))`.

Models: "seed" (the default), "squeeze" (`solve(p, model="squeeze")`) and "secondary".

Methods of the seed model under the source's step excitation, all exact for it (the step's
forces are piecewise-harmonic, `models.seed.step_forces`: the jumps at t = 0 and tau/2 and the
shapes sin(phi), cos(phi) are taken exactly, with no sampling; `harmonic_response`):
- "fourier": the source's eq 33-35 with n harmonics (default: params.harmonics), exact
  coefficients, so its only error is the truncation at n;
- "exact": the exact periodic steady state, no truncation;
- "time": the exact response from rest over `periods` periods (shows the transient).
Under the engine excitation the seed model has "exact" (the periodic steady state of its
sampled forces, linear between samples: `periodic.periodic_steady_state`) and "time" (its
stream from rest).

Methods of the squeeze model (streamed, either excitation, `time_domain`):
- "time" (the default): from rest over `periods` periods;
- "periodic": one period repeated on one stream until the lateral motion repeats within
  params.periodic_tol_ratio of the clearance (at most params.max_cycles); the last period is
  returned and `info["periodic"]` says how many cycles it took and the final change.

The secondary model (docs/secondary.md) has the same two methods under the engine excitation
only; its periods run from -360 deg (720 deg cycles from the intake stroke's start), its periodic
measure is the change of both skirt ends' lateral motion over the clearance, and `info["cycle"]`
holds the block of the last period (slap events, transverse kinetic energy, friction loss, FMEP,
min film, max contact pressure, max tilt, cycles used).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from piston_vib_core.docstrings import LU_2018, SOURCE_PAPER, cites
from piston_vib_core.linear.fourier import fourier_response
from piston_vib_core.linear.harmonic_response import HarmonicResponse
from piston_vib_core.linear.periodic import periodic_steady_state
from piston_vib_core.models.seed import seed_coefficients, seed_forces, step_forces
from piston_vib_core.params import DEFAULT_RPM, PistonParams
from piston_vib_core.results.solution import CSV_HEADER, Solution
from piston_vib_core.time_domain import engine_excitation, solve_periodic, solve_time_domain

FloatArray = NDArray[np.float64]
METHODS = ("fourier", "exact", "time", "periodic")
MODELS = ("seed", "squeeze", "secondary")
EXCITATIONS = ("step", "engine")
# Which methods each model has, per excitation.
MODEL_METHODS: dict[tuple[str, str], tuple[str, ...]] = {
    ("seed", "step"): ("fourier", "exact", "time"),
    ("seed", "engine"): ("exact", "time"),
    ("squeeze", "step"): ("time", "periodic"),
    ("squeeze", "engine"): ("time", "periodic"),
    ("secondary", "engine"): ("time", "periodic"),  # its tilt is driven by the gas force: no step
}


@cites(SOURCE_PAPER, LU_2018)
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
    heat_release_j: float | None = None,
) -> Solution:
    """Solve a model under the step or the engine excitation (the module docstring has the methods).

    Parameters
    ----------
    params : PistonParams, optional
        The engine, piston and oil (SI units, `PARAM_SPECS`); None: the built-in seed_127cc values.
    method : {"fourier", "exact", "time", "periodic"}, optional
        seed: "fourier" (default under the step), "exact" (default under the engine) or "time";
        squeeze and secondary: "time" (default) or "periodic". `MODEL_METHODS` lists each pair.
    harmonics : int, optional
        n for "fourier" (None: ``params.harmonics``).
    periods : int, default 3
        Span of "time" in periods of the excitation (>= 1).
    samples_per_period : int, default 2000
        Samples per period (even, >= 4).
    model : {"seed", "squeeze", "secondary"}, default "seed"
        Which model (`make_stream` says what each is).
    excitation : {"step", "engine"}, optional
        "step": the source's step reaction; "engine": cylinder pressure and torque at `rpm`, periods
        of 720 deg. None: "step" for seed, "engine" for the others (secondary runs under "engine" only).
    rpm : float, default DEFAULT_RPM (3000)
        Crank speed of the engine excitation [rev/min].
    heat_release_j : float, optional
        The engine excitation's load: the cylinder model's net heat release [J] (None: the parameter
        ``heat_release_j``; `engine_load` gives it for a target peak pressure or IMEP).

    Returns
    -------
    Solution
        Arrays of shape (n,) with n = `samples_per_period` (fourier, exact, periodic) or `periods` x
        `samples_per_period` (time): ``t_s`` [s], ``theta_rad`` [rad], ``fx_n``, ``fy_n`` [N], ``x_m``,
        ``y_m`` [m], ``vx_m_per_s``, ``vy_m_per_s`` [m/s], the model's ``extra`` outputs; ``info`` holds
        the excitation, and for "periodic" the cycles it took and the final change (and, for secondary,
        the last cycle's block). An engine (``params.cylinders`` > 1, docs/engine.md): its first
        cylinder's Solution with ``engine`` set (`EngineResult`: every cylinder's Solution, the shaking
        forces and moments, the reaction torque and the side-force sum over one 720 deg cycle;
        `engine_solve` says how); it runs under the engine excitation only.

    Raises
    ------
    ValueError
        An unknown model, method or excitation, a method the model does not have under that excitation,
        `periods` < 1, `samples_per_period` odd or < 4, or `heat_release_j` under the step excitation.
    ParameterError
        A parameter set the model cannot run (a ValueError too), naming the key.

    Warns
    -----
    SteadyStateWarning
        "periodic" did not converge within ``params.max_cycles`` (the last cycle is returned).

    Examples
    --------
    >>> import piston_vib_core as pv
    >>> sol = pv.solve(pv.load_preset("seed_127cc"), method="exact")
    >>> sol.x_m.shape
    (2000,)
    """
    params = params or PistonParams()
    if params.cylinders > 1:  # an engine: each cylinder through this function, then the block
        from piston_vib_core.engine_solve import solve_engine

        if excitation is None:
            excitation = "engine"
        return solve_engine(
            params,
            solve,
            model=model,
            excitation=excitation,
            rpm=rpm,
            method=method,
            harmonics=harmonics,
            periods=periods,
            samples_per_period=samples_per_period,
            heat_release_j=heat_release_j,
        )
    if model not in MODELS:
        raise ValueError(f"model={model!r}: must be one of {', '.join(MODELS)}")
    if excitation is None:
        excitation = "step" if model == "seed" else "engine"
    if excitation not in EXCITATIONS:
        raise ValueError(f"excitation={excitation!r}: must be one of {', '.join(EXCITATIONS)}")
    allowed = MODEL_METHODS.get((model, excitation))
    if allowed is None:
        raise ValueError(f"excitation={excitation!r}: the {model} model runs under the engine excitation only")
    if method is None:
        method = allowed[0]
    if method not in METHODS:
        raise ValueError(f"method={method!r}: must be one of {', '.join(METHODS)}")
    if method not in allowed:
        hint = " (its periodic steady state is 'exact')" if model == "seed" and method == "periodic" else ""
        raise ValueError(
            f"method={method!r}: the {model} model under the {excitation} excitation has {', '.join(allowed)}{hint}"
        )
    if periods < 1:
        raise ValueError("periods must be >= 1")
    if samples_per_period < 4 or samples_per_period % 2:
        raise ValueError("samples_per_period must be an even number >= 4")
    if heat_release_j is not None and excitation != "engine":
        raise ValueError("heat_release_j: applies to the engine excitation only")
    if model == "seed" and excitation == "engine" and method == "exact":
        return _seed_engine_periodic(params, samples_per_period, rpm, heat_release_j)
    if method == "periodic":
        return solve_periodic(params, model, excitation, samples_per_period, rpm, heat_release_j=heat_release_j)
    if model == "squeeze" or excitation == "engine":
        return solve_time_domain(params, model, excitation, periods, samples_per_period, rpm, heat_release_j)
    return _seed_step(params, method, harmonics, periods, samples_per_period)


def _seed_step(
    params: PistonParams, method: str, harmonics: int | None, periods: int, samples_per_period: int
) -> Solution:
    coeffs = seed_coefficients(params)
    tau = params.step_period_s
    n = harmonics if harmonics is not None else params.harmonics
    span = periods if method == "time" else 1
    t: FloatArray = np.arange(span * samples_per_period, dtype=np.float64) * (tau / samples_per_period)
    fx_force, fy_force = step_forces(params)
    rx, ry = HarmonicResponse(coeffs.system_x, fx_force), HarmonicResponse(coeffs.system_y, fy_force)
    info: dict[str, Any] = {"samples_per_period": samples_per_period, "excitation": "step"}
    if method == "fourier":
        info["harmonics"] = n
        ax, bx = fx_force.fourier_coefficients(n)
        ay, by = fy_force.fourier_coefficients(n)
        x, vx = fourier_response(coeffs.system_x, ax, bx, tau, t)
        y, vy = fourier_response(coeffs.system_y, ay, by, tau, t)
    elif method == "exact":
        x, vx = rx.periodic(t)
        y, vy = ry.periodic(t)
    else:
        info["periods"] = periods
        x, vx = rx.response(t)
        y, vy = ry.response(t)
    return Solution(
        t_s=t,
        theta_rad=np.asarray(2.0 * np.pi * t / tau, dtype=np.float64),
        fx_n=fx_force(t),
        fy_n=fy_force(t),
        x_m=x,
        y_m=y,
        vx_m_per_s=vx,
        vy_m_per_s=vy,
        method=method,
        params=params,
        coefficients=coeffs.summary(),
        info=info,
    )


def _seed_engine_periodic(
    params: PistonParams, samples_per_period: int, rpm: float, heat_release_j: float | None = None
) -> Solution:
    """The seed model's exact periodic steady state under the engine excitation (forces linear
    between the samples of one cycle, which is continuous and periodic)."""
    exc = engine_excitation(params, rpm, 1, samples_per_period, heat_release_j)
    coeffs = seed_coefficients(params)
    fx, fy = seed_forces(exc["theta_rad"], exc["torque_n_m"], params, exc["pressure_pa"])
    x, vx = periodic_steady_state(coeffs.system_x, exc["t_s"], fx, exc["cycle_s"], hold="foh")
    y, vy = periodic_steady_state(coeffs.system_y, exc["t_s"], fy, exc["cycle_s"], hold="foh")
    return Solution(
        t_s=exc["t_s"],
        theta_rad=exc["theta_rad"],
        fx_n=fx,
        fy_n=fy,
        x_m=x,
        y_m=y,
        vx_m_per_s=vx,
        vy_m_per_s=vy,
        method="exact",
        params=params,
        coefficients=coeffs.summary(),
        info={
            "excitation": "engine",
            "rpm": rpm,
            "samples_per_period": samples_per_period,
            **({} if heat_release_j is None else {"heat_release_j": heat_release_j}),
        },
        extra={"pressure_pa": exc["pressure_pa"], "torque_n_m": exc["torque_n_m"]},
    )


__all__ = ["CSV_HEADER", "DEFAULT_RPM", "EXCITATIONS", "METHODS", "MODELS", "MODEL_METHODS", "Solution", "solve"]
