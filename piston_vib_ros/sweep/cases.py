"""One case of a sweep: resolved values in, the core's KPIs out (`run_case`, the only solver call).

This module is what the worker processes (local or Dask) import: numpy, scipy and the core
only, no ROS, no Dask. Everything a case needs travels with it (`CaseSettings` + `Case`), so
a worker holds no state between cases.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from piston_vib_core.engine.load import engine_cylinder_params, heat_release_for_imep, heat_release_for_peak_pressure
from piston_vib_core.params import CYLINDER_KEY, PARAM_NAMES, ParameterError, from_mapping
from piston_vib_core.results.kpis import kpis
from piston_vib_core.results.solution import Solution
from piston_vib_core.solve import MODEL_METHODS, solve
from piston_vib_core.solve import MODELS as CORE_MODELS


def _spec_methods(offered: tuple[str, ...]) -> dict[str, str]:
    methods = {m: m for m in offered}
    if "periodic" not in methods and "exact" in methods:
        methods["periodic"] = "exact"  # the seed model's periodic steady state is its exact solution
    return methods


# What `method:` in a spec runs, per model and excitation: the core's solve() method, for every
# method solve() offers (`MODEL_METHODS`). "periodic" (a spec's default) is the periodic steady
# state: a model's own "periodic" method, or its "exact" one. A model or method missing here
# is refused before any case runs (`solve_method_for`).
SOLVE_METHODS: dict[tuple[str, str], dict[str, str]] = {key: _spec_methods(m) for key, m in MODEL_METHODS.items()}
DEFAULT_EXCITATION: dict[str, str] = {m: "step" if m == "seed" else "engine" for m in CORE_MODELS}  # as solve()
MODELS: tuple[str, ...] = tuple(DEFAULT_EXCITATION)


def solve_method_for(model: str, excitation: str, method: str) -> str:
    """The solve() method that `method` means for this model and excitation, or ValueError saying why not."""
    methods = SOLVE_METHODS.get((model, excitation))
    if methods is None:
        known = ", ".join(sorted({m for m, _ in SOLVE_METHODS}))
        if model in known.split(", "):
            raise ValueError(f"excitation {excitation!r}: the {model} model runs under the engine excitation only")
        raise ValueError(
            f"model {model!r} with the {excitation} excitation: not available in this build (models: {known})"
        )
    if method not in methods:
        offered = ", ".join(methods)
        hint = (
            " (its steady state: method time, KPIs from the last of `periods` periods)"
            if "periodic" not in methods
            else ""
        )
        raise ValueError(
            f"method {method!r}: the {model} model under the {excitation} excitation has {offered} only{hint}"
        )
    return methods[method]


@dataclass(frozen=True)
class CaseSettings:
    """What every case of one sweep shares: the model, how it is solved, the base parameters."""

    model: str
    solve_method: str
    excitation: str
    samples_per_period: int
    periods: int
    harmonics: int | None
    base_params: Mapping[str, Any]  # full canonical mapping, before the case's values
    fixed: Mapping[str, Any] = field(default_factory=dict)  # operating point quantities not varied


@dataclass(frozen=True)
class Case:
    """A case: its place in the sweep's plan, its stable key, the values of the varied quantities."""

    index: int
    key: str
    values: Mapping[str, Any]


@dataclass
class CaseResult:
    index: int
    key: str
    status: str  # "ok" or "failed"
    reason: str
    seconds: float
    kpis: dict[str, float] = field(default_factory=dict)
    heat_release_j: float | None = None  # the load solved for, when the case has one


def case_key(values: Mapping[str, Any]) -> str:
    """A stable key of a case's resolved values (16 hex digits of SHA-256 of their canonical JSON)."""
    text = json.dumps(dict(values), sort_keys=True, allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _heat_release(params: Any, point: Mapping[str, Any]) -> float | None:
    if "peak_pressure_pa" in point:
        return heat_release_for_peak_pressure(engine_cylinder_params(params), float(point["peak_pressure_pa"]))
    if "imep_pa" in point:
        return heat_release_for_imep(engine_cylinder_params(params), float(point["imep_pa"]))
    return None


def _failure_of(sol: Solution) -> str | None:
    """Why a finished solve is not a steady state, or None: a periodic method that stopped without
    meeting its tolerance reports `converged: false` in `info["periodic"]` (its report: cycles,
    last change, tolerance)."""
    report = sol.info.get("periodic")
    if isinstance(report, Mapping) and report.get("converged") is False:
        details = ", ".join(f"{k} {report[k]:.4g}" for k in ("cycles", "change", "tolerance") if k in report)
        return "no periodic steady state" + (f" ({details})" if details else "")
    return None


def solve_case(settings: CaseSettings, values: Mapping[str, Any]) -> tuple[Solution, float | None]:
    """The solve() of one case (raises what the core raises) and the heat release of its load."""
    point = {**settings.fixed, **values}
    given = {k: v for k, v in point.items() if k in PARAM_NAMES or CYLINDER_KEY.match(k)}
    params = from_mapping({**settings.base_params, **given})
    heat_release = _heat_release(params, point)
    options: dict[str, Any] = {"model": settings.model, "method": settings.solve_method}
    options["excitation"] = settings.excitation
    options["samples_per_period"] = settings.samples_per_period
    options["periods"] = settings.periods
    if settings.harmonics is not None:
        options["harmonics"] = settings.harmonics
    if settings.excitation == "engine":
        if "rpm" in point:
            options["rpm"] = float(point["rpm"])
        options["heat_release_j"] = heat_release
    return solve(params, **options), heat_release


def run_case(settings: CaseSettings, case: Case) -> CaseResult:
    """Solve one case and take its KPIs; any failure is the case's result (status failed, reason), never raised."""
    start = time.perf_counter()
    heat_release: float | None = None
    try:
        with warnings.catch_warnings(record=True) as caught:  # into the row, not the workers' stderr
            warnings.simplefilter("always")
            sol, heat_release = solve_case(settings, case.values)
        failure = _failure_of(sol)
        if failure is not None:
            raise ValueError(failure)
        values = kpis(sol) if sol.engine is None else sol.engine.kpis()  # an engine: its own and its cylinders'
    except ParameterError as exc:
        return _failed(case, str(exc), start, heat_release)
    except (ValueError, ArithmeticError) as exc:
        return _failed(case, str(exc) or type(exc).__name__, start, heat_release)
    except Exception as exc:  # a solver bug on one case must not end the sweep: it is that case's result
        return _failed(case, f"{type(exc).__name__}: {exc}", start, heat_release)
    note = "; ".join(
        dict.fromkeys(f"warning: {w.message}" for w in caught)
    )  # an ok case's reason: what the solver warned
    return CaseResult(
        case.index, case.key, "ok", " ".join(note.split()), time.perf_counter() - start, values, heat_release
    )


def _failed(case: Case, reason: str, start: float, heat_release: float | None) -> CaseResult:
    reason = " ".join(reason.split())  # one line in the CSV
    hr = heat_release if heat_release is not None and math.isfinite(heat_release) else None
    return CaseResult(case.index, case.key, "failed", reason, time.perf_counter() - start, {}, hr)


def run_batch(settings: CaseSettings, cases: Sequence[Case]) -> list[CaseResult]:
    """Cases one after another in this process: the unit of work an engine ships to a worker."""
    return [run_case(settings, case) for case in cases]
