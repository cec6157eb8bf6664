"""A solved engine of several cylinders: each cylinder's Solution and what the block feels over one cycle."""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from piston_vib_core.core_types import FloatArray
from piston_vib_core.engine.cylinder_layout import CylinderLayout
from piston_vib_core.engine.shaking import ENGINE_COLUMNS, OUTPUT_COLUMNS
from piston_vib_core.params import PistonParams

if TYPE_CHECKING:
    from piston_vib_core.results.solution import Solution

# The KPI that ranks the cylinders' slap (the models that have it: squeeze, secondary).
SLAP_KPI = "transverse_kinetic_energy_j"
# A cylinder's own info in the engine block: the secondary's cycle block, squeeze's slap events, a periodic report.
CYLINDER_INFO = ("cycle", "slap_events", "periodic", "film_failures")


@dataclass
class EngineResult:
    """Every cylinder's solution (each in its own time and cycle angle, as a single-cylinder solve gives it)
    and the engine-level outputs (`shaking.ENGINE_COLUMNS`) over one 720 deg cycle of the engine's crank
    angle, from the firing TDC of the first cylinder of the firing order."""

    params: PistonParams  # the engine's (cylinders, layout, ..., the per-cylinder overrides)
    layout: CylinderLayout
    cylinders: list[Solution]
    outputs: dict[str, FloatArray]

    def summary(self) -> dict[str, Any]:
        """summary.json's `engine` block: the layout, peak (max abs) and RMS of each output over the cycle,
        each cylinder's KPIs, and the cylinder that slaps hardest (None for a model without slap)."""
        peak = {name: float(np.abs(self.outputs[name]).max()) for name in OUTPUT_COLUMNS}
        rms = {name: float(np.sqrt(np.mean(self.outputs[name] ** 2))) for name in OUTPUT_COLUMNS}
        kpis = [sol.kpis() for sol in self.cylinders]
        per_cylinder = [
            {
                "cylinder": k,
                "params_overridden": _overridden(self.params, k),
                "kpis": values,
                # its model's own cycle metrics and convergence, where it has them
                **{key: sol.info[key] for key in CYLINDER_INFO if key in sol.info},
            }
            for k, (sol, values) in enumerate(zip(self.cylinders, kpis, strict=True), start=1)
        ]
        slap = [values.get(SLAP_KPI, math.nan) for values in kpis]
        hardest, tied = None, []
        if all(math.isfinite(v) for v in slap) and max(slap) > 0.0:  # the cylinder whose slaps carry the most energy
            top = [k for k, v in enumerate(slap, start=1) if v == max(slap)]
            hardest, tied = top[0], top[1:]
        lay = self.layout
        return {
            "cylinders": lay.cylinders,
            "layout": lay.layout,
            "firing_order": list(lay.firing_order),
            "bank_deg": list(lay.bank_deg),
            "crank_throw_deg": list(lay.throw_deg),
            "firing_phase_deg": list(lay.firing_phase_deg),
            "x_m": list(lay.x_m),
            "frame": "x along the crank axis, z along the cylinder axis (v, boxer: the banks' bisector), y = z x x; "
            "moments about x = 0 on the crank axis",
            "peak": peak,
            "rms": rms,
            "per_cylinder": per_cylinder,
            "hardest_slap_cylinder": hardest,
            "hardest_slap_by": SLAP_KPI if hardest is not None else None,
            "hardest_slap_tied_with": tied,  # cylinders with the same energy (equal cylinders slap alike)
        }

    def kpis(self) -> dict[str, float]:
        """The engine's KPIs (`kpis.engine_kpi_names`, in that order): peak and RMS of each block load over
        the cycle, then each cylinder's KPIs (what a sweep of an engine writes per case)."""
        from piston_vib_core.results.kpis import engine_kpi_names

        block = self.summary()
        values: dict[str, float] = {}
        for load in OUTPUT_COLUMNS:
            values[f"peak_{load}"], values[f"rms_{load}"] = block["peak"][load], block["rms"][load]
        for entry in block["per_cylinder"]:
            values.update({f"cylinder_{entry['cylinder']}.{k}": v for k, v in entry["kpis"].items()})
        names = engine_kpi_names(self.cylinders[0].model, self.layout.cylinders)
        bad = [name for name in names if not math.isfinite(values[name])]
        if bad:
            raise ValueError(f"non-finite KPI {', '.join(f'{n}={values[n]!r}' for n in bad)}")
        return {name: values[name] for name in names}

    def write_csv(self, path: str | Path) -> None:
        """engine.csv: exactly the columns `ENGINE_COLUMNS`, one row per sample of the cycle."""
        cols = np.column_stack([self.outputs[name] for name in ENGINE_COLUMNS])
        with open(path, "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(ENGINE_COLUMNS)
            writer.writerows([[repr(float(v)) for v in row] for row in cols])


def _overridden(params: PistonParams, k: int) -> dict[str, Any]:
    return {name: value for c, name, value in params.cylinder_overrides if c == k}
