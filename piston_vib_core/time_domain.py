"""Streamed runs of a model under the step or the engine excitation: from rest, or to the periodic state.

- "engine": a four-stroke single at constant `rpm`, full load (`engine_excitation`: cylinder
  pressure from the single-zone model with the engine's geometry, crank torque from that
  pressure through the crank train of the parameters, the same one the bench simulator uses).
  theta = omega t from the firing TDC; one period is a 720 deg cycle. Every model gets the same
  samples through its stream (seed: eq 25-31 from torque and pressure; squeeze: its forces from
  the pressure).
- "step": the source's step excitation (section 10) at the crank speed 2 pi / tau. The squeeze
  stream gets the torque whose side force is exactly the step's Fx = R sin(phi)
  (`piston_forces.torque_for_side_force`, finite everywhere), so both models see the same
  lateral force; Fx and Fy reported are the step's (R sin phi, R cos phi); y is the stream's
  exact pin kinematics.

`solve_time_domain` starts from rest, centred (x = 0): over the first periods it shows the
skirt settling. `solve_periodic` repeats one period on one stream until the lateral motion
repeats (`cyclic.run_to_steady_state`, tolerance `periodic_tol_ratio` of the clearance, at most
`max_cycles`) and returns the last period, times and angles of the first one; its report goes
to `info["periodic"]` and a `SteadyStateWarning` is issued when it did not converge.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np

from piston_vib_core.core_types import FloatArray, StreamInput, StreamOutput
from piston_vib_core.cyclic import CycleExcitation, Measure, lateral_change_ratio, run_to_steady_state
from piston_vib_core.engine.excitation import CrankMotion, EngineExcitation
from piston_vib_core.engine.piston_forces import CrankTrainModel, torque_for_side_force
from piston_vib_core.errors import PistonVibWarning
from piston_vib_core.models.seed import seed_coefficients, step_forces
from piston_vib_core.models.squeeze import SqueezeStream
from piston_vib_core.models.squeeze_film import c0_long_bearing_n_s_per_m, c0_short_bearing_n_s_per_m
from piston_vib_core.params import PistonParams
from piston_vib_core.results.solution import Solution
from piston_vib_core.stream import PistonStream, make_stream


class SteadyStateWarning(PistonVibWarning, UserWarning):
    """A periodic steady state did not converge within max_cycles (the result is the last cycle)."""


def engine_excitation(
    params: PistonParams,
    rpm: float,
    periods: int,
    samples_per_period: int,
    heat_release_j: float | None = None,
    start_deg: float = 0.0,
) -> dict[str, Any]:
    """t [s], theta [rad], omega [rad/s], pressure [Pa], torque [N m] of `periods` 720-deg cycles.

    heat_release_j: the load, the cylinder model's net heat release [J] (None: the parameter
    heat_release_j; `engine_load` solves it for a target peak pressure or IMEP); the other
    combustion settings are the parameters' (`PistonParams.cylinder_params`). start_deg: the
    first sample's crank angle after firing TDC (t = 0 there)."""
    if not (math.isfinite(rpm) and 1.0 <= rpm <= 30000.0):
        raise ValueError(f"rpm={rpm!r}: must lie in [1, 30000]")
    cylinder = None if heat_release_j is None else params.cylinder_params().replace(heat_release_j=heat_release_j)
    engine = EngineExcitation(params, CrankMotion(rpm), cylinder)
    e = engine.cycle(samples_per_period, periods)
    if start_deg != 0.0:  # the same cycle from another angle: constant speed, so a time shift
        lead_s = math.radians(start_deg % 720.0) / engine.motion.mean_speed_rad_s
        e = engine.at(e.t_s + lead_s)
        e.theta_rad = e.theta_rad - math.radians(start_deg % 720.0 - start_deg)
        e.t_s = e.t_s - lead_s
    return {
        "t_s": e.t_s,
        "theta_rad": e.theta_rad,
        "omega_rad_s": e.omega_rad_s,
        "pressure_pa": e.pressure_pa,
        "torque_n_m": e.torque_n_m,
        "cycle_s": engine.cycle_s,
    }


def step_excitation_inputs(params: PistonParams, periods: int, samples_per_period: int) -> dict[str, Any]:
    """The step at `samples_per_period` uniform samples per period: t, theta, omega, the step's
    Fx and Fy (exact), and the crank torque whose side force (any crank train) is that Fx."""
    tau = params.step_period_s
    w = 2.0 * math.pi / tau
    t = np.arange(periods * samples_per_period) * (tau / samples_per_period)
    theta = w * t
    fx_force, fy_force = step_forces(params)
    fx, fy = fx_force(t), fy_force(t)
    omega = np.full(t.size, w)
    torque = torque_for_side_force(CrankTrainModel.from_params(params), theta, omega, fx)
    return {"t_s": t, "theta_rad": theta, "omega_rad_s": omega, "torque_n_m": torque, "fx_n": fx, "fy_n": fy}


def squeeze_coefficients(stream: SqueezeStream) -> dict[str, float]:
    p = stream.params
    mu = p.viscosity
    film = stream.film
    args = (p.piston_radius_m, p.skirt_length_m, p.clearance_m, mu)
    return {
        "viscosity_pa_s": mu,
        "c0_n_s_per_m": film.c0_n_s_per_m,
        "c0_long_bearing_n_s_per_m": c0_long_bearing_n_s_per_m(*args),
        "c0_short_bearing_n_s_per_m": c0_short_bearing_n_s_per_m(*args),
        "eccentricity_cap": film.e_cap,
        "film_damping_at_cap_n_s_per_m": film.c0_n_s_per_m * film.table_approach[-1],
        "film_time_constant_s": p.mass_lateral_kg / film.c0_n_s_per_m,
        "running_clearance_m": p.clearance_m,
        "reciprocating_mass_kg": stream.crank.reciprocating_mass_kg,
        "piston_assembly_mass_kg": stream.crank.piston_mass_kg,
        "rod_inertia_cg_kg_m2": stream.crank.rod_inertia_cg_kg_m2,
    } | p.film_temperature_entry()


def _inputs(
    params: PistonParams,
    excitation: str,
    periods: int,
    samples_per_period: int,
    rpm: float,
    heat_release_j: float | None = None,
    start_deg: float = 0.0,
) -> tuple[dict[str, Any], float, float]:
    """(input arrays, period [s], crank angle per period [rad]) of `periods` periods."""
    if excitation == "engine":
        exc = engine_excitation(params, rpm, periods, samples_per_period, heat_release_j, start_deg)
        return exc, exc["cycle_s"], 4.0 * math.pi
    return step_excitation_inputs(params, periods, samples_per_period), params.step_period_s, 2.0 * math.pi


def _solution(
    params: PistonParams,
    model: str,
    method: str,
    stream: PistonStream,
    exc: dict[str, Any],
    out: StreamOutput,
    info: dict[str, Any],
) -> Solution:
    t, theta = exc["t_s"], exc["theta_rad"]
    fx, fy = out.fx_n, out.fy_n
    extra: dict[str, FloatArray] = dict(out.extra)
    if "fx_n" in exc:  # the step: report its own forces
        fx, fy = exc["fx_n"], exc["fy_n"]
    else:
        extra.update({"pressure_pa": exc["pressure_pa"], "torque_n_m": exc["torque_n_m"]})
    csv_extra: tuple[str, ...] = ()
    if isinstance(stream, SqueezeStream):
        coefficients = squeeze_coefficients(stream)
        info["c0_n_s_per_m"] = coefficients["c0_n_s_per_m"]
        info["viscosity_pa_s"] = coefficients["viscosity_pa_s"]
        info["slap_events"] = [ev.to_dict() for ev in stream.events]
        info["eccentricity_max_abs"] = float(np.abs(extra["eccentricity"]).max())
    elif model == "secondary":
        from piston_vib_core.models.secondary.offline import SOLUTION_COLUMNS, secondary_coefficients

        coefficients = secondary_coefficients(stream)  # type: ignore[arg-type]
        info["film_solver"] = params.film_solver
        info["film_failures"] = stream.film_failures  # type: ignore[attr-defined]
        csv_extra = SOLUTION_COLUMNS
    else:
        coefficients = seed_coefficients(params).summary()
    return Solution(
        t_s=t,
        theta_rad=theta,
        fx_n=fx,
        fy_n=fy,
        x_m=out.x_m,
        y_m=out.y_m,
        vx_m_per_s=out.vx_m_per_s,
        vy_m_per_s=out.vy_m_per_s,
        method=method,
        params=params,
        coefficients=coefficients,
        model=model,
        info=info,
        extra=extra,
        csv_extra=csv_extra,
    )


def _start_deg(model: str) -> float:
    """The secondary model's offline runs start at -360 deg, so each 720 deg period is one of its cycle
    blocks (models/secondary/periodic.py); the others at the firing TDC."""
    return -360.0 if model == "secondary" else 0.0


def solve_time_domain(
    params: PistonParams,
    model: str,
    excitation: str,
    periods: int,
    samples_per_period: int,
    rpm: float,
    heat_release_j: float | None = None,
) -> Solution:
    """Simulate `model` from rest over `periods` periods of `excitation` (see the module docstring)."""
    info: dict[str, Any] = {"excitation": excitation, "periods": periods, "samples_per_period": samples_per_period}
    if excitation == "step" and model == "seed":
        raise ValueError("the seed model's step excitation is solved by solve(..., method='time')")
    if model == "secondary" and excitation != "engine":
        raise ValueError("the secondary model runs under the engine excitation (its pressure drives the tilt)")
    extra_period = 1 if model == "secondary" else 0  # fed only as far as the last cycle's block needs
    exc, _, _ = _inputs(
        params, excitation, periods + extra_period, samples_per_period, rpm, heat_release_j, _start_deg(model)
    )
    if extra_period:
        following = {k: v[periods * samples_per_period :] for k, v in exc.items() if isinstance(v, np.ndarray)}
        exc = {k: (v[: periods * samples_per_period] if isinstance(v, np.ndarray) else v) for k, v in exc.items()}
    if excitation == "engine":
        info["rpm"] = rpm
        if heat_release_j is not None:
            info["heat_release_j"] = heat_release_j
    else:
        info["step_period_s"] = params.step_period_s
    stream = make_stream(params, model)
    out = stream.process(exc["t_s"], exc["theta_rad"], exc["torque_n_m"], exc["omega_rad_s"], exc.get("pressure_pa"))
    if extra_period:
        from piston_vib_core.models.secondary.periodic import close_cycle_block

        nxt = StreamInput.from_arrays(
            following["t_s"], following["theta_rad"], following["torque_n_m"], following["omega_rad_s"],
            following["pressure_pa"],
        )  # fmt: skip
        block = dict(close_cycle_block(stream, nxt, periods - 1))  # type: ignore[arg-type]
        block.update({"cycles_used": periods, "final_change_ratio": None, "converged": None})
        info["cycle"] = block
    return _solution(params, model, "time", stream, exc, out, info)


def solve_periodic(
    params: PistonParams,
    model: str,
    excitation: str,
    samples_per_period: int,
    rpm: float,
    measure: Measure | None = None,
    heat_release_j: float | None = None,
) -> Solution:
    """The periodic steady state of a streaming `model` (see the module docstring).

    `measure` (default: max |x_n - x_(n-1)| / clearance) is compared with
    params.periodic_tol_ratio; at most params.max_cycles cycles run.
    """
    if model == "secondary" and excitation != "engine":
        raise ValueError("the secondary model runs under the engine excitation (its pressure drives the tilt)")
    exc, period, angle = _inputs(params, excitation, 1, samples_per_period, rpm, heat_release_j, _start_deg(model))
    cycle = CycleExcitation.from_arrays(
        exc["t_s"], exc["theta_rad"], exc["torque_n_m"], period, angle, exc["omega_rad_s"], exc.get("pressure_pa")
    )
    block: dict[str, Any] | None = None
    if model == "secondary" and measure is None:
        from piston_vib_core.models.secondary.periodic import run_secondary_to_steady_state

        res = run_secondary_to_steady_state(
            lambda: make_stream(params, model),  # type: ignore[arg-type,return-value]
            cycle,
            params.clearance_m,
            params.periodic_tol_ratio,
            params.max_cycles,
        )
        run, block = res.run, res.cycle
    else:
        run = run_to_steady_state(
            lambda: make_stream(params, model),
            cycle,
            measure or lateral_change_ratio(params.clearance_m),
            params.periodic_tol_ratio,
            params.max_cycles,
        )
    report = run.report
    info: dict[str, Any] = {
        "excitation": excitation,
        "samples_per_period": samples_per_period,
        "periodic": report.to_dict(),
    }
    info.update({"rpm": rpm} if excitation == "engine" else {"step_period_s": params.step_period_s})
    if heat_release_j is not None:
        info["heat_release_j"] = heat_release_j
    if block is not None:
        info["cycle"] = block
    if not report.converged:
        warnings.warn(
            SteadyStateWarning(
                f"{model}: no periodic steady state after {report.cycles} cycles: the last change "
                f"{report.change:.3g} exceeds the tolerance {report.tolerance:.3g} (result: the last cycle)"
            ),
            stacklevel=2,
        )
    out = run.output
    shifted = StreamOutput(
        exc["t_s"], out.fx_n, out.fy_n, out.x_m, out.y_m, out.vx_m_per_s, out.vy_m_per_s, dict(out.extra)
    )
    sol = _solution(params, model, "periodic", run.stream, exc, shifted, info)
    if isinstance(run.stream, SqueezeStream):  # slap events of the last cycle, at their own times
        t0 = float(out.t_s[0])
        sol.info["slap_events"] = [ev.to_dict() for ev in run.stream.events if ev.t_s >= t0]
    return sol
