"""The cases of a spec: a full grid, n points of a Latin hypercube or a Sobol sequence, or a Saltelli sample.

grid: every combination of the axes' levels, the first axis varying slowest (nested loops in
the spec's order). lhs / sobol: `scipy.stats.qmc` points in the unit cube (seeded: the same
spec always gives the same cases, which resuming relies on), mapped per axis onto its range
(linear or log) or, for a list of levels, onto the level whose equal-width bin holds the point.
Integer quantities are rounded. Repeated combinations (possible with levels or integers) are
kept once. Sobol points keep their balance only for n a power of 2 (`sobol_note` says so).
saltelli: SALib's Saltelli scheme over a scrambled Sobol sequence (`SALib.sample.sobol`, first-order
and total indices only: n (d + 2) points), seeded like the others; `saltelli_points` gives every row of
that matrix in SALib's order (repeats included), which the Sobol analysis needs (sweep/sobol.py).
"""

from __future__ import annotations

import itertools
import math
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy.stats import qmc

from piston_vib_ros.sweep.cases import Case, case_key
from piston_vib_ros.sweep.spec import Axis, SweepSpec


def grid_points(axes: Sequence[Axis]) -> list[dict[str, Any]]:
    levels = [axis.levels or () for axis in axes]
    return [dict(zip((a.name for a in axes), combo, strict=True)) for combo in itertools.product(*levels)]


def _map(axis: Axis, u: float) -> Any:
    if axis.levels is not None:
        return axis.levels[min(int(u * len(axis.levels)), len(axis.levels) - 1)]
    low, high = float(axis.low or 0.0), float(axis.high or 0.0)
    value = low * (high / low) ** u if axis.scale == "log" else low + (high - low) * u
    value = min(max(value, low), high)
    return round(value) if axis.integer else float(value)


def unit_points(kind: str, n: int, d: int, seed: int) -> np.ndarray:
    """n points in [0, 1)^d of a seeded Latin hypercube or scrambled Sobol sequence."""
    engine = qmc.LatinHypercube(d=d, rng=seed) if kind == "lhs" else qmc.Sobol(d=d, scramble=True, rng=seed)
    if kind == "sobol" and n & (n - 1) == 0:
        return np.asarray(engine.random_base2(int(math.log2(n))))
    with warnings.catch_warnings():  # Sobol with n not a power of 2: sobol_note() tells the user instead
        warnings.simplefilter("ignore", UserWarning)
        return np.asarray(engine.random(n))


def sobol_note(spec: SweepSpec) -> str | None:
    n = spec.sample_n or 0
    if spec.sample_kind == "sobol" and n & (n - 1):
        lower = 1 << (n.bit_length() - 1)
        return f"note: Sobol points are balanced only for n a power of 2 (n={n}; {lower} or {lower * 2} would be)"
    return None


def saltelli_unit(n: int, d: int, seed: int) -> np.ndarray:
    """SALib's Saltelli matrix for d quantities in the unit cube: n (d + 2) rows (A, the AB_i, B per block)."""
    from SALib.sample import sobol as saltelli_sample  # imported only by a saltelli sweep

    problem = {"num_vars": d, "names": [f"u{j}" for j in range(d)], "bounds": [[0.0, 1.0]] * d}
    u = saltelli_sample.sample(problem, n, calc_second_order=False, scramble=True, seed=seed)
    return np.clip(np.asarray(u, np.float64), 0.0, np.nextafter(1.0, 0.0))


def saltelli_points(spec: SweepSpec) -> list[dict[str, Any]]:
    """Every row of a saltelli spec's sample as quantity values, in SALib's order (repeats kept)."""
    u = saltelli_unit(int(spec.sample_n or 0), len(spec.axes), int(spec.sample_seed or 0))
    return [{axis.name: _map(axis, float(row[j])) for j, axis in enumerate(spec.axes)} for row in u]


def plan(spec: SweepSpec) -> list[Case]:
    """The sweep's cases in plan order, each with its index and stable key."""
    if spec.sample_kind == "grid":
        points = grid_points(spec.axes)
    elif spec.sample_kind == "saltelli":
        points = saltelli_points(spec)
    else:
        u = unit_points(spec.sample_kind, int(spec.sample_n or 0), len(spec.axes), int(spec.sample_seed or 0))
        points = [{axis.name: _map(axis, float(row[j])) for j, axis in enumerate(spec.axes)} for row in u]
    cases: list[Case] = []
    seen: set[str] = set()
    for values in points:
        key = case_key(values)
        if key not in seen:
            seen.add(key)
            cases.append(Case(len(cases), key, values))
    return cases
