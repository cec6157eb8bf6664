"""Single-zone cylinder pressure of a four-stroke engine (docs/models.md).

Cycle angle psi [rad] is measured from the firing TDC; one cycle is 720 deg (4 pi) and any psi is
reduced to [-360, 360) deg:

- [-360, intake_close_deg), intake stroke and the start of the compression stroke until the
  intake valve closes (IVC, default 35 deg after BDC): p = intake_pressure_pa (the manifold
  pressure at full load; the charge pushed back before IVC does not compress);
- [intake_close_deg, exhaust_open_deg), closed cylinder from IVC: polytropic compression and
  expansion plus a Wiebe heat release. The single-zone energy balance with a polytropic
  exponent n, dp/dpsi = -n (p / V) dV/dpsi + (n - 1) / V Q dx_b/dpsi, with n blended by the
  burned fraction from the compression exponent to the expansion one, n = n_c + (n_e - n_c) x_b
  (the burned gas has the lower ratio of specific heats; a motored cycle, Q = 0, keeps n_c),
  integrates exactly with the factor exp(G), G = int n dln V:
      p = exp(-G) [p_ivc + int exp(G) (n - 1) Q dx_b / V],
      G = n_c ln(V / V_ivc) + (n_e - n_c) int x_b dln V,
  so only the two integrals that involve x_b are tabulated (0.05 deg grid, trapezoid rule on
  ln V and psi) and V(psi) is exact; with no heat release p V^n_c = p_ivc V_ivc^n_c holds to
  rounding;
- [exhaust_open_deg, exhaust_open_deg + blowdown_deg): blowdown, a cosine blend from the closed
  cylinder pressure to exhaust_pressure_pa;
- the rest of the exhaust stroke: p = exhaust_pressure_pa.

Wiebe burn fraction, Heywood's convention: x_b = 1 - exp(-a u^(m + 1)), u = (psi - psi_s) / dpsi,
with form factor m = 2, so the exponent is m + 1 = 3, and a = 5 (x_b = 99.3 % at u = 1). The 50 %
point is psi_s + dpsi (ln 2 / a)^(1/(m+1)) = psi_s + 0.518 dpsi.

Volume from the exact slider-crank: V = V_c + A (rc + L - y_pin), V_c = V_d / (CR - 1).
`heat_release_j` is the net (apparent) heat release, i.e. fuel energy times combustion
efficiency minus wall heat loss; 0 gives the motored cycle. Defaults: a 124 cc air-cooled
single, 56.5 x 49.5 mm, CR 9, at full load with the burn phased for best torque (50 % burned
at 8.9 deg after firing TDC, the usual 8-10 deg of MBT timing: burn from 17 deg BTDC over
50 deg), IVC 35 deg after BDC, n_c = 1.32 and n_e = 1.26 (typical polytropic exponents of
compression with heat loss and of burned-gas expansion). `peak()` and `imep_pa()` give the
figures: 46.4 bar at 16.6 deg ATDC and 10.5 bar IMEP for these defaults; 46.2 bar at 16.9 deg
and 10.3 bar for the default bench case (the source's 56.9 x 50 mm engine, rod 150 mm; before
the burn was phased: 49.2 bar at 10.6 deg, 8.3 bar, see docs/fidelity_steps.py).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from piston_vib_core.engine.kinematics import pin_position_m

FloatArray = NDArray[np.float64]
_TABLE_STEP_DEG = 0.05


@dataclass(frozen=True)
class CylinderPressureParams:
    """Geometry, gas exchange and combustion of the single-zone model (SI units; angles in deg
    after the firing TDC, negative before it)."""

    bore_m: float = 0.0565
    stroke_m: float = 0.0495
    rod_length_m: float = 0.1  # assumption: L / rc about 4, typical of small singles
    compression_ratio: float = 9.0
    compression_exponent: float = 1.32
    expansion_exponent: float = 1.26
    intake_pressure_pa: float = 1.0e5  # at IVC; throttled part load is lower
    exhaust_pressure_pa: float = 1.05e5
    heat_release_j: float = 280.0  # net; about 75 % of the ~370 J fuel energy of a full-load charge
    intake_close_deg: float = -145.0  # IVC, 35 deg after BDC
    burn_start_deg: float = -17.0  # 50 % burned at 8.9 deg ATDC (MBT phasing)
    burn_duration_deg: float = 50.0
    wiebe_a: float = 5.0
    wiebe_m: float = 2.0  # form factor; the exponent is wiebe_m + 1
    exhaust_open_deg: float = 130.0
    blowdown_deg: float = 70.0
    crankcase_pressure_pa: float = 1.0e5  # under the piston, for the net gas force

    def __post_init__(self) -> None:
        positive = ("bore_m", "stroke_m", "rod_length_m", "burn_duration_deg", "wiebe_a", "blowdown_deg")
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}={value!r}: must be a finite number > 0")
        for name in ("intake_pressure_pa", "exhaust_pressure_pa", "heat_release_j", "crankcase_pressure_pa"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name}={value!r}: must be a finite number >= 0")
        if not (math.isfinite(self.compression_ratio) and self.compression_ratio > 1):
            raise ValueError(f"compression_ratio={self.compression_ratio!r}: must be > 1")
        for name in ("compression_exponent", "expansion_exponent"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 1):
                raise ValueError(f"{name}={value!r}: must be > 1")
        if not (math.isfinite(self.wiebe_m) and self.wiebe_m >= 0):
            raise ValueError(f"wiebe_m={self.wiebe_m!r}: must be >= 0")
        if 2 * self.rod_length_m <= self.stroke_m:
            raise ValueError(f"rod_length_m={self.rod_length_m!r}: must exceed the crank radius {self.stroke_m / 2!r}")
        if not -180.0 <= self.intake_close_deg < 0.0:
            raise ValueError(
                f"intake_close_deg={self.intake_close_deg!r}: must lie in [-180, 0) (after BDC, before TDC)"
            )
        if not self.intake_close_deg <= self.burn_start_deg < self.exhaust_open_deg:
            raise ValueError(
                f"burn_start_deg={self.burn_start_deg!r}: must lie in [intake_close_deg, exhaust_open_deg)"
            )
        if not (self.exhaust_open_deg > 0.0 and self.exhaust_open_deg + self.blowdown_deg <= 360.0):
            raise ValueError(
                f"exhaust_open_deg={self.exhaust_open_deg!r}, blowdown_deg={self.blowdown_deg!r}: "
                "the exhaust must open after TDC and blow down before the gas-exchange TDC (360 deg)"
            )

    @property
    def crank_radius_m(self) -> float:
        return 0.5 * self.stroke_m

    @property
    def piston_area_m2(self) -> float:
        return 0.25 * math.pi * self.bore_m**2

    @property
    def displacement_m3(self) -> float:
        return self.piston_area_m2 * self.stroke_m

    @property
    def clearance_volume_m3(self) -> float:
        return self.displacement_m3 / (self.compression_ratio - 1.0)

    def replace(self, **changes: float) -> CylinderPressureParams:
        return dataclasses.replace(self, **changes)


def cycle_angle_deg(cycle_angle_rad: ArrayLike) -> FloatArray:
    """Cycle angle reduced to [-360, 360) deg after the firing TDC."""
    deg = np.degrees(np.asarray(cycle_angle_rad, dtype=float))
    return np.asarray(np.mod(deg + 360.0, 720.0) - 360.0)


class CylinderPressureModel:
    """p(psi) of `CylinderPressureParams`; vectorised, any cycle angle (wrapped every 720 deg)."""

    def __init__(self, params: CylinderPressureParams | None = None):
        self.params = params or CylinderPressureParams()
        p = self.params
        nc, ne = p.compression_exponent, p.expansion_exponent
        blend = ne - nc if p.heat_release_j > 0 else 0.0  # a motored cycle keeps n_c
        self._blend = blend
        # Tabulate K = int x_b dln V and H = int exp(G) (n - 1) Q dx_b / V from IVC over the closed part.
        steps = max(2, math.ceil((p.exhaust_open_deg + p.blowdown_deg - p.intake_close_deg) / _TABLE_STEP_DEG))
        grid = np.linspace(p.intake_close_deg, p.exhaust_open_deg + p.blowdown_deg, steps + 1)
        self._grid_deg = grid
        self._v_ivc = float(self.volume_m3(math.radians(p.intake_close_deg)))
        ln_v = np.log(self.volume_m3(np.radians(grid)) / self._v_ivc)
        xb = self.burn_fraction(grid)
        k = np.concatenate(([0.0], np.cumsum(0.5 * (xb[1:] + xb[:-1]) * np.diff(ln_v))))
        g = nc * ln_v + blend * k
        n = nc + blend * xb
        integrand = (
            np.exp(g) * (n - 1.0) * p.heat_release_j * self.burn_rate_per_deg(grid) / (self._v_ivc * np.exp(ln_v))
        )
        self._k = k
        self._h = np.concatenate(([0.0], np.cumsum(0.5 * (integrand[1:] + integrand[:-1]) * np.diff(grid))))

    def volume_m3(self, crank_angle_rad: ArrayLike) -> FloatArray:
        """Cylinder volume [m^3] at crank angle theta (0 = TDC)."""
        p = self.params
        rc, rod = p.crank_radius_m, p.rod_length_m
        y = pin_position_m(crank_angle_rad, rc, rod)
        return np.asarray(p.clearance_volume_m3 + p.piston_area_m2 * (rc + rod - y))

    def burn_fraction(self, cycle_deg: ArrayLike) -> FloatArray:
        """Wiebe x_b = 1 - exp(-a u^(m+1)), u = (psi - psi_s) / dpsi (0 before the burn starts)."""
        p = self.params
        u = np.clip((np.asarray(cycle_deg, dtype=float) - p.burn_start_deg) / p.burn_duration_deg, 0.0, None)
        return np.asarray(-np.expm1(-p.wiebe_a * u ** (p.wiebe_m + 1.0)))

    def burn_rate_per_deg(self, cycle_deg: ArrayLike) -> FloatArray:
        """dx_b/dpsi [1/deg]."""
        p = self.params
        u = np.clip((np.asarray(cycle_deg, dtype=float) - p.burn_start_deg) / p.burn_duration_deg, 0.0, None)
        m1 = p.wiebe_m + 1.0
        return np.asarray(p.wiebe_a * m1 / p.burn_duration_deg * u**p.wiebe_m * np.exp(-p.wiebe_a * u**m1))

    def closed_pressure_pa(self, cycle_deg: ArrayLike) -> FloatArray:
        """Pressure of the closed cylinder (compression, burn, expansion), valid on the table's span."""
        p = self.params
        deg = np.asarray(cycle_deg, dtype=float)
        ln_v = np.log(self.volume_m3(np.radians(deg)) / self._v_ivc)
        k = np.interp(deg, self._grid_deg, self._k)
        h = np.interp(deg, self._grid_deg, self._h)
        g = p.compression_exponent * ln_v + self._blend * k
        return np.asarray(np.exp(-g) * (p.intake_pressure_pa + h))

    def pressure_pa(self, cycle_angle_rad: ArrayLike) -> FloatArray:
        """Absolute cylinder pressure [Pa] at cycle angle psi [rad] after the firing TDC."""
        p = self.params
        deg = cycle_angle_deg(cycle_angle_rad)
        out = np.where(deg < 0.0, p.intake_pressure_pa, p.exhaust_pressure_pa).astype(float)
        closed = (deg >= p.intake_close_deg) & (deg < p.exhaust_open_deg + p.blowdown_deg)
        if np.any(closed):
            d = deg[closed]
            pc = self.closed_pressure_pa(d)
            s = np.clip((d - p.exhaust_open_deg) / p.blowdown_deg, 0.0, 1.0)
            w = 0.5 * (1.0 - np.cos(math.pi * s))  # 0 until the exhaust opens, 1 at the end of blowdown
            out[closed] = (1.0 - w) * pc + w * p.exhaust_pressure_pa
        return out

    def gas_force_n(self, cycle_angle_rad: ArrayLike) -> FloatArray:
        """Net gas force on the crown [N], (p - p_crankcase) A, positive pushing towards the crank."""
        p = self.params
        return np.asarray((self.pressure_pa(cycle_angle_rad) - p.crankcase_pressure_pa) * p.piston_area_m2)

    def peak(self, step_deg: float = 0.01) -> tuple[float, float]:
        """(peak pressure [Pa], its cycle angle [deg after firing TDC]) on a `step_deg` grid."""
        deg = np.arange(-360.0, 360.0, step_deg)
        pressure = self.pressure_pa(np.radians(deg))
        i = int(np.argmax(pressure))
        return float(pressure[i]), float(deg[i])

    def imep_pa(self, step_deg: float = 0.01) -> float:
        """Net indicated mean effective pressure, the cycle integral of p dV over V_d [Pa]
        (720 deg, pumping loop included; midpoint rule on dV exact between grid points)."""
        deg = np.arange(-360.0, 360.0 + 0.5 * step_deg, step_deg)
        volume = self.volume_m3(np.radians(deg))
        mid = self.pressure_pa(np.radians(0.5 * (deg[1:] + deg[:-1])))
        return float(np.sum(mid * np.diff(volume)) / self.params.displacement_m3)
