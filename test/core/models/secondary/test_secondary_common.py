"""Shared, cached runs of the `secondary` model for its tests (docs/secondary.md).

The expensive runs (periodic steady states of both presets) are computed once per test session and
shared through `functools.lru_cache`; film tables go to one temporary directory per session.
"""

from __future__ import annotations

import atexit
import functools
import math
import shutil
import tempfile
from typing import Any

import numpy as np

from piston_vib_core.models.secondary.params import SecondaryParams
from piston_vib_core.models.secondary.periodic import PeriodicResult, periodic_steady_state_secondary
from piston_vib_core.models.secondary.presets import (
    LU2018_RPM,
    lu2018_params,
    lu2018_pressure_pa,
    moto_127cc_params,
    moto_127cc_pressure_model,
)

TABLE_DIR = tempfile.mkdtemp(prefix="piston_vib_secondary_tables_")
atexit.register(shutil.rmtree, TABLE_DIR, True)
MOTO_RPM = 3000.0

# Geometry G of the verification cases: Lu's skirt, straight, no ovality.
G_VALUES: dict[str, Any] = {"skirt_profile": "none", "skirt_ovality_m": 0.0, "skirt_arc_rad": math.pi / 2}


def geometry_g(**overrides: Any) -> SecondaryParams:
    return lu2018_params(**{**G_VALUES, **overrides})


@functools.lru_cache(maxsize=8)
def lu_periodic(
    film_solver: str = "direct", cavitation: str = "reynolds", slap_metric: str = "impact"
) -> PeriodicResult:
    p = lu2018_params(film_solver=film_solver, cavitation_model=cavitation, slap_metric=slap_metric)
    return periodic_steady_state_secondary(p, LU2018_RPM, lu2018_pressure_pa, 1440, cache_dir=TABLE_DIR)


@functools.lru_cache(maxsize=8)
def moto_periodic(
    film_solver: str = "direct", cavitation: str = "reynolds", slap_metric: str = "impact"
) -> PeriodicResult:
    p = moto_127cc_params(film_solver=film_solver, cavitation_model=cavitation, slap_metric=slap_metric)
    pm = moto_127cc_pressure_model()
    return periodic_steady_state_secondary(p, MOTO_RPM, pm.pressure_pa, 1440, cache_dir=TABLE_DIR)


def engine_samples(
    rpm: float, degrees: float, step_deg: float, pressure: Any, start_deg: float = -180.0
) -> dict[str, np.ndarray]:
    """Constant-speed samples from `start_deg`: t, theta, omega, pressure."""
    omega = rpm * 2.0 * math.pi / 60.0
    n = round(degrees / step_deg)
    th = np.radians(start_deg + step_deg * np.arange(n))
    t = (th - th[0]) / omega
    return {"t": t, "theta": th, "omega": np.full(n, omega), "pressure": np.asarray(pressure(th), dtype=float)}


def test_shared_geometry_is_the_verification_skirt() -> None:
    p = geometry_g()
    assert p.skirt_profile == "none" and p.full_circumference and p.piston_radius_m == 0.055
    assert p.clearance_m == 50e-6 and p.viscosity == 0.0056 and p.skirt_length_m == 0.0828


# A state of geometry G's barrel skirt where both pads carry load, and the finite-difference steps of each of
# its five components (e_t, e_b [m], e_t', e_b' [m/s], U [m/s]) with the stage-1 outputs they check.
FD_STATE = (-0.3e-5, -2.2e-5, 0.012, -0.004, 4.0)
FD_COLUMNS = {0: (10, 12, 1e-9), 1: (11, 13, 1e-9), 2: (2, 4, 1e-7), 3: (3, 5, 1e-7), 4: (8, 9, 1e-4)}


def assert_jacobians_match_finite_differences(film: Any) -> tuple[float, ...]:
    """A direct film's stage-1 Jacobians of (F_h, M_h) against central differences (rel 1e-4); its output."""
    import pytest

    r = film.stage1(*FD_STATE)
    for i, (jf, jm, d) in FD_COLUMNS.items():
        up, dn = list(FD_STATE), list(FD_STATE)
        up[i] += d
        dn[i] -= d
        fp, fm = film.stage1(*up), film.stage1(*dn)
        assert (fp[0] - fm[0]) / (2 * d) == pytest.approx(r[jf], rel=1e-4)
        assert (fp[1] - fm[1]) / (2 * d) == pytest.approx(r[jm], rel=1e-4, abs=1e-6 * abs(r[jm]) + 1e-9)
    return tuple(r)
