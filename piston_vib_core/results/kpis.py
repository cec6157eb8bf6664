"""Key performance indicators of a solved case: one number each, SI units in the names.

`kpis(sol)` is the one summary of a `Solution` that `piston-vib solve` writes into summary.json
(under `kpis`) and `piston-vib sweep` writes as the columns of results.csv. Every KPI is taken
over one period of the steady state (`kpi_window_s`): the whole solution for the periodic
methods (fourier, exact), the last period for a time run from rest (its first periods are the
start transient).

| KPI | unit | meaning |
|---|---|---|
| side_force_max_abs_n | N | peak abs(Fx), the lateral force on the piston |
| lateral_displacement_max_abs_m | m | peak abs(x) |
| lateral_displacement_mean_m | m | mean x (+ towards the thrust side) |
| eccentricity_max_abs | 1 | peak abs(x) / clearance_m |
| eccentricity_mean | 1 | mean x / clearance_m |
| slap_count | 1 | slap events (contact onsets) in the period |
| impact_velocity_max_m_per_s | m/s | fastest impact of the period (0 without slap) |
| impact_energy_max_j | J | largest impact kinetic energy 1/2 m_eq v^2 of the period (0 without slap) |
| transverse_kinetic_energy_j | J | sum of the period's impact energies (the slap-noise metric) |
| friction_loss_j | J | skirt friction work of the period |
| fmep_pa | Pa | friction loss / displacement (friction mean effective pressure) |
| min_film_m | m | thinnest film of the period (raw: < 0 while in contact) |
| max_contact_pressure_pa | Pa | highest asperity contact pressure of the period |
| max_tilt_rad | rad | largest abs(tilt) of the period |

Each model reports the KPIs it models (`MODEL_KPIS`; a model not listed there, the five motion
KPIs): the seed model (linear, no wall, no film thickness) those five; squeeze all but friction
(it has none): its film is c - abs(x) on the near side (a rigid, untilted skirt), its impact
mass the lateral mass M; secondary all of them, from its own cycle block (the skirt ends' slap
events with the impact masses of its tilting piston, skirt friction, the Reynolds film's thinnest
point, asperity pressure, tilt; docs/secondary.md).

The slap and film KPIs come from a per-period *cycle block* (`cycle_block`), a mapping with
`slap_events` (each with `impact_velocity_m_per_s` and `kinetic_energy_j`) and any of
`transverse_kinetic_energy_j`, `friction_loss_j`, `fmep_pa`, `min_film_m`, `eccentricity_max_abs`.
squeeze's block is built here from its solution (`_squeeze_cycle_block`); a model that computes
its own per-cycle block registers a function returning it in `CYCLE_BLOCKS` and its KPI list in
`MODEL_KPIS`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from piston_vib_core.params import CYLINDER_KEY

if TYPE_CHECKING:
    from piston_vib_core.results.solution import Solution

KPI_UNITS: dict[str, str] = {
    "side_force_max_abs_n": "N",
    "lateral_displacement_max_abs_m": "m",
    "lateral_displacement_mean_m": "m",
    "eccentricity_max_abs": "1",
    "eccentricity_mean": "1",
    "slap_count": "1",
    "impact_velocity_max_m_per_s": "m/s",
    "impact_energy_max_j": "J",
    "transverse_kinetic_energy_j": "J",
    "friction_loss_j": "J",
    "fmep_pa": "Pa",
    "min_film_m": "m",
    "max_contact_pressure_pa": "Pa",
    "max_tilt_rad": "rad",
}
KPI_NAMES: tuple[str, ...] = tuple(KPI_UNITS)
_MOTION = KPI_NAMES[:5]
_SLAP = ("slap_count", "impact_velocity_max_m_per_s", "impact_energy_max_j", "transverse_kinetic_energy_j")
_FRICTION = ("friction_loss_j", "fmep_pa")

# The KPIs each model reports, in column order.
MODEL_KPIS: dict[str, tuple[str, ...]] = {
    "seed": _MOTION,
    "squeeze": (*_MOTION, *_SLAP, "min_film_m"),
    "secondary": (*_MOTION, *_SLAP, *_FRICTION, "min_film_m", "max_contact_pressure_pa", "max_tilt_rad"),
}


def kpi_names(model: str) -> tuple[str, ...]:
    """The KPIs `model` reports, in column order (a model not in MODEL_KPIS: the five motion KPIs,
    which every Solution has)."""
    return MODEL_KPIS.get(model, _MOTION)


# When better is lower (True) or higher (False): "worst" in a plot over other quantities.
KPI_HIGHER_IS_WORSE: dict[str, bool] = {name: name != "min_film_m" for name in KPI_NAMES}

# An engine of several cylinders (engine_solution.EngineResult.kpis): the block's loads over its 720 deg
# cycle, peak (max abs) and RMS of each (`peak_F_shake_z_N`, ...), then every cylinder's own KPIs
# (`cylinder_2.side_force_max_abs_n`, ...).
ENGINE_STATS = ("peak", "rms")


def engine_kpi_names(model: str, cylinders: int) -> tuple[str, ...]:
    """The KPIs of an engine of `cylinders` solved with `model`, in column order (see ENGINE_STATS)."""
    from piston_vib_core.engine.shaking import OUTPUT_COLUMNS

    block = tuple(f"{stat}_{load}" for load in OUTPUT_COLUMNS for stat in ENGINE_STATS)
    return (*block, *(f"cylinder_{k}.{kpi}" for k in range(1, cylinders + 1) for kpi in kpi_names(model)))


def solve_kpi_names(model: str, cylinders: int) -> tuple[str, ...]:
    """The KPIs a solve reports: the model's for one cylinder, the engine's (`engine_kpi_names`) for several."""
    return engine_kpi_names(model, cylinders) if cylinders > 1 else kpi_names(model)


def _own_kpi(name: str) -> str:
    """A cylinder's KPI name without its `cylinder_K.` prefix."""
    match = CYLINDER_KEY.match(name)
    return match.group(2) if match else name


def kpi_unit(name: str) -> str:
    """The SI unit of a KPI, a cylinder's or an engine's block load (`peak_M_shake_x_N_m`: N m)."""
    own = _own_kpi(name)
    if own in KPI_UNITS:
        return KPI_UNITS[own]
    if own.startswith(tuple(f"{stat}_" for stat in ENGINE_STATS)):
        return "N m" if own.endswith("_N_m") else "N"
    raise KeyError(name)


def kpi_higher_is_worse(name: str) -> bool:
    """Whether a higher value of the KPI is worse (the block's loads: yes)."""
    return KPI_HIGHER_IS_WORSE.get(_own_kpi(name), True)


def kpi_window(sol: Solution) -> slice:
    """The samples of the steady-state period the KPIs are taken over."""
    if sol.method == "time":
        per = int(sol.info.get("samples_per_period", 0))
        if 0 < per < sol.t_s.size:
            return slice(sol.t_s.size - per, sol.t_s.size)
    return slice(0, sol.t_s.size)


def kpi_window_s(sol: Solution) -> tuple[float, float]:
    """[start, end) of the KPI window [s]: end is one sample step after the last sample."""
    w = kpi_window(sol)
    t = sol.t_s[w]
    step = float(t[1] - t[0]) if t.size > 1 else 0.0
    return float(t[0]), float(t[-1]) + step


def _squeeze_cycle_block(sol: Solution) -> dict[str, Any]:
    """squeeze's per-period block: slap events of the window with their impact energy, film thickness."""
    t0, t1 = kpi_window_s(sol)
    # A periodic solve's events are its last cycle's already, at that cycle's own times.
    everything = sol.method == "periodic"
    mass = sol.params.mass_lateral_kg
    events = []
    for ev in sol.info.get("slap_events", []):
        if everything or t0 <= ev["t_s"] < t1:
            v = float(ev["impact_speed_m_per_s"])
            events.append({**ev, "impact_velocity_m_per_s": v, "kinetic_energy_j": 0.5 * mass * v * v})
    x = sol.x_m[kpi_window(sol)]
    return {
        "slap_events": events,
        "transverse_kinetic_energy_j": float(sum(ev["kinetic_energy_j"] for ev in events)),
        "min_film_m": float(sol.params.clearance_m - np.abs(x).max()),
    }


def _secondary_cycle_block(sol: Solution) -> Mapping[str, Any]:
    """The secondary stream's own block of the KPI window's cycle (its last: solve puts it in info)."""
    block: Mapping[str, Any] = sol.info["cycle"]
    return block


CYCLE_BLOCKS: dict[str, Callable[[Solution], Mapping[str, Any]]] = {
    "squeeze": _squeeze_cycle_block,
    "secondary": _secondary_cycle_block,
}


def cycle_block(sol: Solution) -> Mapping[str, Any] | None:
    """The model's per-period block (slap events, energies, friction, film), or None if it has none."""
    builder = CYCLE_BLOCKS.get(sol.model)
    return None if builder is None else builder(sol)


def _from_block(block: Mapping[str, Any]) -> dict[str, float]:
    events: Sequence[Mapping[str, Any]] = block.get("slap_events", [])
    velocities = [float(ev["impact_velocity_m_per_s"]) for ev in events]
    energies = [float(ev["kinetic_energy_j"]) for ev in events]
    out = {
        "slap_count": len(events),
        "impact_velocity_max_m_per_s": max(velocities, default=0.0),
        "impact_energy_max_j": max(energies, default=0.0),
    }
    keys = ("transverse_kinetic_energy_j", "friction_loss_j", "fmep_pa", "min_film_m", "eccentricity_max_abs")
    for key in (*keys, "max_contact_pressure_pa", "max_tilt_rad"):
        if key in block:
            out[key] = float(block[key])
    return out


def kpis(sol: Solution) -> dict[str, float]:
    """The model's KPIs (`kpi_names(sol.model)`, in that order) over the steady-state period.

    Raises ValueError if a KPI it should report is missing or not finite (a solve that produced
    NaN is not a result).
    """
    names = kpi_names(sol.model)
    w = kpi_window(sol)
    x, fx = sol.x_m[w], sol.fx_n[w]
    clearance = sol.params.clearance_m
    values: dict[str, float] = {
        "side_force_max_abs_n": float(np.abs(fx).max()),
        "lateral_displacement_max_abs_m": float(np.abs(x).max()),
        "lateral_displacement_mean_m": float(x.mean()),
        "eccentricity_max_abs": float(np.abs(x).max() / clearance),
        "eccentricity_mean": float(x.mean() / clearance),
    }
    block = cycle_block(sol)
    if block is not None:
        values.update(_from_block(block))
    missing = [name for name in names if name not in values]
    if missing:
        raise ValueError(f"the {sol.model} solution gives no {', '.join(missing)}")
    bad = [name for name in names if not math.isfinite(values[name])]
    if bad:
        raise ValueError(f"non-finite KPI {', '.join(f'{n}={values[n]!r}' for n in bad)}")
    return {name: values[name] for name in names}


__all__ = [
    "CYCLE_BLOCKS",
    "ENGINE_STATS",
    "KPI_HIGHER_IS_WORSE",
    "KPI_NAMES",
    "KPI_UNITS",
    "MODEL_KPIS",
    "cycle_block",
    "engine_kpi_names",
    "kpi_higher_is_worse",
    "kpi_names",
    "kpi_unit",
    "kpis",
    "solve_kpi_names",
]
