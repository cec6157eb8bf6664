"""An engine of several cylinders, solved offline: `solve(params)` with params.cylinders > 1 comes here.

Each cylinder runs as the single cylinder it is (`PistonParams.cylinder(k)`: the engine's piston, rod
and film with its overrides) through `solve` with the same model, method and operating point, so its
Solution is exactly the one a single-cylinder solve of it gives, in its own time and cycle angle (its
pressure from its firing TDC). Cylinders with equal parameters share one solve: their results in their
own cycle angle are the same.

The engine block then takes one 720 deg cycle of each cylinder's steady state (its KPI window: the
whole cycle of exact and periodic, the last period of a time run) and places it on the engine's crank
angle by its firing phase (psi_c = theta - phi_c, `engine.cylinder_layout`), a whole number of
samples, so nothing is interpolated; over that cycle `engine.shaking` gives the shaking forces and
moments (exact kinematics at every sample), the reaction torque and the side-force sum.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from piston_vib_core.engine.cylinder_layout import CylinderLayout
from piston_vib_core.engine.engine_stream import crank_train
from piston_vib_core.engine.shaking import engine_outputs
from piston_vib_core.params import PistonParams
from piston_vib_core.results.engine_solution import EngineResult
from piston_vib_core.results.kpis import kpi_window
from piston_vib_core.results.solution import Solution


def solve_engine(
    params: PistonParams, single: Callable[..., Solution], *, model: str, excitation: str, rpm: float, **options: Any
) -> Solution:
    """Every cylinder of `params` through `single` (the core's `solve`) and the engine block (module docstring).

    Parameters
    ----------
    params : PistonParams
        The engine: its description (cylinders, layout, ...) and the per-cylinder overrides.
    single : callable
        The single-cylinder solve, `piston_vib_core.solve.solve`.
    model, excitation, rpm, **options
        As `solve` takes them (`options`: method, harmonics, periods, samples_per_period,
        heat_release_j), the same for every cylinder.

    Returns
    -------
    Solution
        The first cylinder's, with ``engine`` set (an `EngineResult`: every cylinder's Solution and the
        engine-level outputs over one 720 deg cycle).

    Raises
    ------
    ValueError
        The step excitation (an engine runs on its pressures), a `samples_per_period` that puts a
        firing phase between samples, or what `single` raises for a cylinder.
    """
    if excitation != "engine":
        raise ValueError(
            f"excitation={excitation!r}: an engine of {params.cylinders} cylinders runs under the engine "
            "excitation only"
        )
    layout = CylinderLayout.from_params(params)
    n = int(options["samples_per_period"])
    for c in range(1, layout.cylinders + 1):
        layout.shift_samples(c, n, 0.0)  # refuse a grid the firing phases miss, before any solve
    solved: dict[PistonParams, Solution] = {}
    cylinders: list[Solution] = []
    for k in range(1, params.cylinders + 1):
        own = params.cylinder(k)
        if own not in solved:
            solved[own] = single(own, model=model, excitation=excitation, rpm=rpm, **options)
        cylinders.append(solved[own])
    omega = 2.0 * math.pi * rpm / 60.0
    theta = np.arange(n) * (4.0 * math.pi / n)
    torques, sides, cranks = [], [], []
    for c, sol in enumerate(cylinders, start=1):
        window = kpi_window(sol)
        start_deg = math.degrees(float(sol.theta_rad[window][0]))
        lead = layout.shift_samples(c, n, start_deg)
        torques.append(np.roll(sol.extra["torque_n_m"][window], -lead))
        sides.append(np.roll(sol.fx_n[window], -lead))
        cranks.append(crank_train(sol.params, model))
    outputs = engine_outputs(layout, cranks, theta / omega, theta, omega, torques, sides)
    result = EngineResult(params=params, layout=layout, cylinders=cylinders, outputs=outputs)
    return dataclasses.replace(cylinders[0], engine=result)
