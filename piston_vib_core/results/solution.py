"""A solved case: per-sample arrays, what produced them, and how to write them out."""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from piston_vib_core.core_types import FloatArray
from piston_vib_core.params import PistonParams
from piston_vib_core.results.kpis import kpi_window_s, kpis

if TYPE_CHECKING:
    from piston_vib_core.results.engine_solution import EngineResult

CSV_HEADER = ("t_s", "theta_rad", "Fx_N", "Fy_N", "x_m", "y_m")
# What an engine's summary keeps of the run's info (the same for every cylinder).
RUN_INFO = ("excitation", "rpm", "periods", "samples_per_period", "heat_release_j")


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
    csv_extra: tuple[str, ...] = ()  # keys of `extra` written to the CSV after the six columns
    # An engine of several cylinders (`engine_solve`): this is its first cylinder's solution, `engine`
    # holds every cylinder's and the engine-level outputs; None for a single cylinder.
    engine: EngineResult | None = None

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

    def kpis(self) -> dict[str, float]:
        """The model's KPIs over one steady-state period (`piston_vib_core.results.kpis`)."""
        return kpis(self)

    def summary(self) -> dict[str, Any]:
        """What `piston-vib solve` writes to summary.json; `kpis` are the columns of a sweep's results.

        An engine's: its parameters, the `engine` block (`EngineResult.summary`: peaks and RMS of the
        engine outputs, each cylinder's KPIs) and the run's info; each cylinder's own summary is its
        Solution's in `engine.cylinders`."""
        if self.engine is not None:
            return {
                "model": self.model,
                "method": self.method,
                "params": self.engine.params.to_dict(),
                "engine": self.engine.summary(),
                **{k: v for k, v in self.info.items() if k in RUN_INFO},  # the rest is per cylinder
            }
        return {
            "model": self.model,
            "method": self.method,
            "params": self.params.to_dict(),
            "coefficients": self.coefficients,
            "peaks": self.peaks(),
            "kpis": self.kpis(),
            "kpi_window_s": list(kpi_window_s(self)),
            **self.info,
        }

    def write_csv(self, path: str | Path) -> None:
        """CSV whose header starts t_s,theta_rad,Fx_N,Fy_N,x_m,y_m (exactly that for seed and squeeze),
        then the model's `csv_extra` outputs (units in their names)."""
        cols = np.column_stack(
            [self.t_s, self.theta_rad, self.fx_n, self.fy_n, self.x_m, self.y_m]
            + [self.extra[name] for name in self.csv_extra]
        )
        with open(path, "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow((*CSV_HEADER, *self.csv_extra))
            writer.writerows([[repr(float(v)) for v in row] for row in cols])
