"""The streaming `secondary` model: crank samples in, secondary motion, forces, film and slap out.

Follows the project's `PistonStream` protocol (`piston_vib_core.stream`): `process(t, theta, torque,
omega=None, pressure=None)` -> `StreamOutput`, `reset()`, `last_time_s`, `step()` for one sample.
docs/secondary.md describes the model; here only how a chunk is handled:

1. Inputs are checked (NaN/Inf, unequal lengths, time going backwards) before any state changes.
2. Crank speed as the `squeeze` model derives it (given omega used as is and differenced for alpha;
   absent omega from the wrapped angle increments, alpha = 0). Gas force (p - p_cc) A from the
   pressure, or, without pressure, from the torque exactly as `piston_forces.forces_from_torque` does
   (rigid rod, the piston mass m_p; the pin offset is left out of that inversion).
3. Intervals longer than 0.5 deg of crank angle get virtual points (theta, omega, alpha and gas force
   linear in time between the samples), so no step exceeds 0.5 deg; the primary kinematics and the drive
   terms are computed at all points, vectorised.
4. `SecondaryIntegrator` advances the state through the points (its compiled kernel) and records the state
   and the forces at the input samples.
5. Outputs are assembled vectorised; slap events and cycle blocks accumulate in a `CycleTracker`
   (`pop_events()`, `pop_cycle_summaries()`).

Chunk invariance: every step depends only on the carried state and on the current and previous point,
never on where a chunk starts, so any chunking gives bit-identical outputs.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from piston_vib_core.engine.piston_forces import forces_from_torque

from ...core_types import SECONDARY_STEP_OUTPUTS, StepResult, StreamInput, StreamOutput
from ...docstrings import LU_2018, stream_process_doc
from ..squeeze import CrankSpeed
from .contact import ContactModel
from .cycle import CycleInputs, CycleTracker
from .dynamics import MassProperties, crank_train, drive_terms, primary_kinematics, rod_lateral_mass_kg
from .film import DirectFilm
from .geometry import FilmGrid, SkirtGeometry, end_band_film, min_film_on_pad
from .integrator import RECORD_FIELDS, SecondaryIntegrator
from .params import SecondaryParams
from .point_drive import PointDrive

FloatArray = NDArray[np.float64]
TWO_PI = 2.0 * math.pi
SAVE_EVERY_NODES = 500  # table nodes computed before the stream writes them to the cache
END_BAND_RATIO = 0.1  # an end's film for the impact metric: the band within 10 % of l_s from that end


def unsaved_table_nodes(film: Any) -> int:
    """New table nodes not yet in the cache file (0 for the direct film)."""
    table = getattr(film, "table", None)
    return int(table.store.new) if table is not None else 0


_R = {name: i for i, name in enumerate(RECORD_FIELDS)}

EXTRA_KEYS = (
    "crank_angle_deg",
    "e_top_m",
    "e_bottom_m",
    "eps_top",
    "eps_bottom",
    "e_pin_m",
    "tilt_rad",
    "e_top_rate_m_per_s",
    "e_bottom_rate_m_per_s",
    "e_pin_rate_m_per_s",
    "tilt_rate_rad_per_s",
    "e_pin_accel_m_per_s2",
    "tilt_accel_rad_per_s2",
    "F_side_N",
    "F_pin_N",
    "F_gas_N",
    "F_drive_N",
    "M_drive_N_m",
    "tan_phi",
    "F_film_N",
    "M_film_N_m",
    "W_thrust_N",
    "W_anti_N",
    "F_contact_N",
    "M_contact_N_m",
    "W_contact_thrust_N",
    "W_contact_anti_N",
    "p_contact_max_Pa",
    "F_friction_N",
    "F_friction_viscous_N",
    "F_friction_boundary_N",
    "M_friction_N_m",
    "P_friction_W",
    "P_friction_viscous_W",
    "P_friction_boundary_W",
    "M_pin_N_m",
    "rod_angle_rate_rad_per_s",
    "P_friction_pin_W",
    "h_min_m",
    "h_min_side",
    "h_min_vt_rad",
    "h_min_z_m",
    "K_s_J",
    "U_m_per_s",
    "omega_rad_s",
    "film_floor_share",
    "film_solves",
    "integrator_steps",
)
# What `step()` leaves in `last_outputs` (the live node's piston/secondary row): core_types' list.
STEP_OUTPUTS = SECONDARY_STEP_OUTPUTS


def min_centred_gap_m(params: SecondaryParams, geom: SkirtGeometry) -> float:
    """The skirt's smallest centred gap c + f_p(z) along its height [m] (the hot shape's, thermal_profile
    linear): on 401 heights and the profile's own points (the barrel's crown, the table's z)."""
    z = [np.linspace(0.0, params.skirt_length_m, 401)]
    if params.skirt_profile == "barrel":
        z.append(np.array([params.skirt_barrel_crown_from_top_m]))
    elif params.skirt_profile == "table" and params.skirt_profile_table is not None:
        z.append(np.array([p[0] for p in params.skirt_profile_table]))
    return float(np.min(params.clearance_m + geom.profile.drop_m(np.concatenate(z))))


class SecondaryStream:
    """Streaming `secondary` model (the `PistonStream` protocol of `piston_vib_core.stream`).

    `cache_dir`: where the film table of `film_solver: table` is cached (default: the user's cache
    directory, see `table.default_cache_dir`). `tolerance_scale` scales the integrator's absolute
    tolerances (None: the parameter integrator_tolerance_scale; 1: docs/secondary.md section 6's values).
    """

    model = "secondary"

    def __init__(
        self,
        params: SecondaryParams,
        *,
        cache_dir: str | Path | None = None,
        tolerance_scale: float | None = None,
    ):
        if tolerance_scale is None:
            tolerance_scale = params.integrator_tolerance_scale
        if not (math.isfinite(tolerance_scale) and tolerance_scale > 0):
            raise ValueError(f"tolerance_scale={tolerance_scale!r}: must be a finite number > 0")
        self._max_step_rad = math.radians(params.integrator_max_step_deg)
        self.params = params
        self.geom = SkirtGeometry.from_params(params)
        self.mass = MassProperties.from_params(params)
        if params.film_solver == "table":
            from .table import TableFilm

            self.film: Any = TableFilm(params, cache_dir=cache_dir)
        else:
            self.film = DirectFilm(params)
        self.grid: FilmGrid = self.film.grid
        self.contact = ContactModel(params, self.grid)
        cfl = self.grid.dz_m if params.cavitation_model == "jfo" else None
        self.integrator = SecondaryIntegrator(
            self.film,
            self.contact,
            self.mass,
            clearance_m=params.clearance_m,
            skirt_length_m=params.skirt_length_m,
            top_from_pin_m=params.skirt_top_from_pin_m,
            radius_m=params.piston_radius_m,
            pin_offset_m=params.pin_offset_m,
            boundary_friction_coeff=params.boundary_friction_coeff,
            friction_reg_speed_m_s=params.friction_reg_speed_m_s,
            friction_in_dynamics=params.skirt_friction_in_dynamics,
            external_force_n=params.external_force_n,
            external_moment_n_m=params.external_moment_n_m,
            tolerance_scale=tolerance_scale,
            cfl_length_m=cfl,
            pin_friction_coefficient=params.pin_friction_coefficient,
            pin_radius_m=params.pin_radius_m,
        )
        self.speed = CrankSpeed()
        self.crank = crank_train(params, pin_offset=False)  # torque -> gas force (a centred pin's inversion)
        self.kin_crank = crank_train(params)  # the primary kinematics, with the pin offset
        zt, zb = params.skirt_top_from_pin_m, params.skirt_bottom_from_pin_m
        self.cycles = CycleTracker(
            params.clearance_m,
            params.slap_arrival_gap_ratio,
            (self.mass.impact_mass_kg(zt), self.mass.impact_mass_kg(zb)),
            params.displacement_m3,
            metric=params.slap_metric,
            min_centred_gap_m=min_centred_gap_m(params, self.geom),
        )
        self._m_rl = rod_lateral_mass_kg(params)
        self._point_drive = PointDrive(params, self.mass, self.kin_crank, self.crank)
        self.last_outputs: tuple[float, ...] = ()  # STEP_OUTPUTS of the last step()
        self._y_offset = params.rod_length_m + params.crank_radius_m
        # z samples for the min-film outputs: 4 per film cell, plus the pin's z
        nz = 4 * (self.grid.nz - 1) + 1
        zs = np.union1d(np.linspace(0.0, params.skirt_length_m, nz), [zt])
        self._z_all = zs
        self._z_top = zs[zs <= zt + 1e-15]
        self._z_bottom = zs[zs >= zt - 1e-15]
        # the same samples for step(): the film's rest shape and the weights of e_t and e_b along z
        self._a_all = params.clearance_m + self.geom.profile.drop_m(zs)
        self._w_b_all = zs / params.skirt_length_m
        self._w_t_all = 1.0 - self._w_b_all
        self._sides = np.array([[1.0], [-1.0]])
        self._n_top = int(self._z_top.size)  # z_all[:n_top]: top edge .. pin
        self._i_pin = int(zs.size - self._z_bottom.size)  # z_all[i_pin:]: pin .. bottom edge
        # the end bands of the impact metric: rest shape and bottom weight at their z samples
        band = END_BAND_RATIO * params.skirt_length_m
        n_top_band = int(np.count_nonzero(zs <= band * (1.0 + 1e-12)))
        n_bottom_band = int(np.count_nonzero(zs >= params.skirt_length_m - band * (1.0 + 1e-12)))
        self._band_slices = (slice(0, n_top_band), slice(zs.size - n_bottom_band, zs.size))
        self._bands = tuple((self._a_all[sl], self._w_b_all[sl]) for sl in self._band_slices)
        self.reset()

    # --- protocol ---------------------------------------------------------------------------------
    @property
    def last_time_s(self) -> float | None:
        return self._last[0] if self._last is not None else None

    def reset(self) -> None:
        self.integrator.reset()
        self.speed.reset()
        self.cycles.reset()
        self._last: tuple[float, float, float, float, float] | None = None  # t, theta, omega, alpha, F_gas
        self._angle: float | None = None  # accumulated cycle angle at the last sample [rad]
        self._theta_last = 0.0

    def pop_events(self) -> list[dict[str, Any]]:
        """Slap events since the last call (dicts, docs/secondary.md section 7)."""
        return self.cycles.pop_events()

    def pop_cycle_summaries(self) -> list[dict[str, Any]]:
        """Cycle blocks completed since the last call."""
        return self.cycles.pop_cycle_summaries()

    def save_film_table(self) -> None:
        """Write the film table's new nodes to its cache file (`film_solver: table`; else nothing)."""
        if hasattr(self.film, "save"):
            self.film.save()

    @property
    def film_failures(self) -> dict[str, int]:
        """Film solves that failed or did not settle, per reason (the stream kept the last good film)."""
        return dict(self.film.failures)

    def warm_up(self) -> None:
        """Compile the live path's kernels now (numba compiles at a kernel's first call; a load from the
        cache once compiled): two samples from rest through `step`, then `reset`. A node calls it before it
        subscribes, so that its first sample, and a stop signal, never wait for the compiler."""
        omega = 2.0 * math.pi * 3000.0 / 60.0
        dt = 1e-4
        self.step(0.0, 0.0, 0.0, omega)
        self.step(dt, omega * dt, 0.0, omega)
        self.reset()

    def step(
        self,
        t_s: float,
        theta_rad: float,
        torque_n_m: float,
        omega_rad_s: float | None = None,
        pressure_pa: float | None = None,
    ) -> StepResult:
        """One sample in plain floats (the live node's path): (fx, fy, x, y, vx, vy); the sample's
        STEP_OUTPUTS are left in `last_outputs`. The same rules and results as `process` of one sample
        (the same bits), without building its arrays: the primary kinematics and drive terms of the
        sample's (virtual) points by `point_drive.PointDrive` (the vectorised functions' arithmetic per point),
        the integrator as in `process`, then only the outputs above and the cycle tracker's inputs, in floats."""
        values = (t_s, theta_rad, torque_n_m)
        if (
            not all(math.isfinite(v) for v in values)
            or (omega_rad_s is not None and not math.isfinite(omega_rad_s))
            or (pressure_pa is not None and not math.isfinite(pressure_pa))
        ):
            raise ValueError("a sample holds NaN or Inf")
        last = self.last_time_s
        if last is not None and t_s < last:
            raise ValueError(f"sample time {t_s!r} is before the previous sample {last!r}")
        omega, alpha = self.speed.step(t_s, theta_rad, omega_rad_s)
        p = self.params
        ts, ths, ws, als, fs = self._points_one(t_s, theta_rad, omega, alpha)
        # sin and cos through numpy, as `process` has them; the rest point by point (`point_drive`)
        th = np.array(ths)
        sn, cs = np.sin(th), np.cos(th)
        pd = self._point_drive
        if pressure_pa is not None:
            gas = (pressure_pa - p.crankcase_pressure_pa) * p.piston_area_m2
        else:
            gas = pd.gas_from_torque(float(sn[-1]), float(cs[-1]), omega, alpha, torque_n_m)
        gases = [gas] if self._last is None else [self._last[4] + f * (gas - self._last[4]) for f in fs] + [gas]
        wsa = np.array(ws)
        fd, md, tp, u, m12, a_pin, qr, y_pin, phd = pd.drive_all(sn, cs, wsa, np.array(als), np.array(gases))
        fpin = self._pin_force(np.array(gases), a_pin, tp)
        start = self.integrator.last_point if self._last is not None else None
        n = len(ts)
        rec = np.zeros(n, dtype=bool)
        rec[-1] = True
        details = getattr(self.film, "details", None)
        recs, dets = self.integrator.run(ts, fd, md, tp, u, m12, wsa, rec, start, details, phd, fpin)
        self._last = (t_s, theta_rad, omega, alpha, gas)
        if unsaved_table_nodes(self.film) >= SAVE_EVERY_NODES:
            self.film.save()
        k = n - 1
        drive = (float(tp[k]), float(u[k]), gas, float(a_pin[k]), float(qr[k]), float(y_pin[k]), float(phd[k]))
        last_det: Any = dets[-1] if dets else None
        pads = (last_det.pad_force_n, last_det.pad_moment_n_m) if last_det is not None else None
        return self._outputs_one(t_s, theta_rad, recs[0].tolist(), drive, pads)

    def _points_one(
        self, t: float, theta: float, omega: float, alpha: float
    ) -> tuple[list[float], list[float], list[float], list[float], list[float]]:
        """`_points` of one sample: (t, theta, omega, alpha) of its virtual points, the sample last, and the
        virtual points' fractions of the interval (the gas force is interpolated with them)."""
        if self._last is None:
            return [t], [theta], [omega], [alpha], []
        t0, th0, w0, a0, _ = self._last
        d_theta = theta - th0
        d_theta -= TWO_PI * round(d_theta / TWO_PI)
        n = max(1, math.ceil(abs(d_theta) / self._max_step_rad - 1e-9))
        if n == 1:
            return [t], [theta], [omega], [alpha], []
        fs = [j / n for j in range(1, n)]
        return (
            [t0 + f * (t - t0) for f in fs] + [t],
            [th0 + f * d_theta for f in fs] + [theta],
            [w0 + f * (omega - w0) for f in fs] + [omega],
            [a0 + f * (alpha - a0) for f in fs] + [alpha],
            fs,
        )

    def _cycle_angle_one(self, theta: float) -> float:
        """`_cycle_angles` of one sample."""
        if self._angle is None:
            acc = (theta + TWO_PI) % (2.0 * TWO_PI) - TWO_PI
        else:
            d = theta - self._theta_last
            d -= TWO_PI * round(d / TWO_PI)
            acc = self._angle + d
        self._angle = acc
        self._theta_last = theta
        return acc

    def _min_films_one(
        self, et: float, eb: float, v_top: float = 0.0, v_bottom: float = 0.0
    ) -> tuple[
        tuple[float, float, float, float],
        tuple[tuple[float, float], tuple[float, float]],
        tuple[tuple[tuple[float, float], tuple[float, float]], tuple[tuple[float, float], tuple[float, float]]],
    ]:
        """((h_min, side, vt, z), min film per (end, side) between the pin and that end, (the end bands'
        films, their rates) per [end][side]) of one state: `min_film_on_pad`'s and `end_band_film`'s
        arithmetic, both sides in one (2, n_z) array."""
        geom = self.geom
        se = self._sides * (et * self._w_t_all + eb * self._w_b_all)  # rows: thrust (+e), anti-thrust (-e)
        dov = geom.ovality_m
        cphi = None
        if dov < 0.0:
            cphi = np.clip(se / (-dov), math.cos(geom.arc_rad), 1.0)
            h = self._a_all - se * cphi + 0.5 * dov * (1.0 - cphi * cphi)
        else:
            h = self._a_all - se
        k_t, k_a = h.argmin(axis=1).tolist()
        h_t, h_a = float(h[0, k_t]), float(h[1, k_a])
        side, k, hk = (0, k_t, h_t) if h_t <= h_a else (1, k_a, h_a)
        phi = math.acos(min(1.0, max(-1.0, float(cphi[side, k])))) if cphi is not None else 0.0
        best = (hk, 1.0 - 2.0 * side, phi if side == 0 else math.pi + phi, float(self._z_all[k]))
        top_t, top_a = h[:, : self._n_top].min(axis=1).tolist()
        bottom_t, bottom_a = h[:, self._i_pin :].min(axis=1).tolist()
        films = []
        rates = []
        for sl in self._band_slices:
            ks = (h[:, sl].argmin(axis=1) + sl.start).tolist()
            f_end, r_end = [], []
            for row, side in ((0, 1), (1, -1)):
                j = ks[row]
                w = float(self._w_b_all[j])
                v = v_top * (1.0 - w) + v_bottom * w
                c_k = float(cphi[row, j]) if cphi is not None else 1.0
                f_end.append(float(h[row, j]))
                r_end.append(-side * v * c_k)
            films.append((f_end[0], f_end[1]))
            rates.append((r_end[0], r_end[1]))
        bands = ((films[0], films[1]), (rates[0], rates[1]))
        return best, ((top_t, top_a), (bottom_t, bottom_a)), bands

    def _impact_inputs(
        self, et: Any, eb: Any, vt: Any, vbt: Any
    ) -> tuple[tuple[tuple[Any, Any], tuple[Any, Any]], tuple[tuple[Any, Any], tuple[Any, Any]]]:
        """The end bands' films and rates, [end][side] (side 0 thrust, 1 anti-thrust): arrays or floats."""
        films = []
        rates = []
        for rest, w_b in self._bands:
            both = [end_band_film(self.geom, rest, w_b, et, eb, vt, vbt, side) for side in (+1, -1)]
            films.append((both[0][0], both[1][0]))
            rates.append((both[0][1], both[1][1]))
        return (films[0], films[1]), (rates[0], rates[1])

    def _pin_force(self, gas: FloatArray, a_pin: FloatArray, tan_phi: FloatArray) -> FloatArray:
        """|F_pin| [N] for the pin friction: the rod force of the drive, |p_g A + m_p a_P| / cos phi (the
        secondary accelerations' and the skirt friction's small parts left out)."""
        return np.asarray(np.abs(gas + self.mass.m_p * a_pin) * np.sqrt(1.0 + tan_phi * tan_phi))

    @staticmethod
    def _pad_powers(pads: Any, f_film: Any, m_film: Any, ve: Any, vb: Any) -> tuple[Any, Any]:
        """-(F_s e_p' + M_s beta') per pad (thrust, anti); without the pads' parts (the table film holds the
        whole film only) the whole film's power for both."""
        if pads is None:
            whole = -(f_film * ve + m_film * vb)
            return whole, whole
        (f_t, f_a), (m_t, m_a) = pads
        return -(f_t * ve + m_t * vb), -(f_a * ve + m_a * vb)

    def _outputs_one(
        self, t: float, theta: float, r: tuple[float, ...], drive: tuple[float, ...], pads: Any = None
    ) -> StepResult:
        p = self.params
        zt, zb = p.skirt_top_from_pin_m, p.skirt_bottom_from_pin_m
        c = p.clearance_m
        e, b, ve, vb, ae, ab = r[0], r[1], r[2], r[3], r[4], r[5]
        et, eb = e + zt * b, e + zb * b
        vt, vbt = ve + zt * vb, ve + zb * vb
        tp, u, fg, a_pin, qr, y_pin, phd = drive
        ffv, ffb = r[_R["f_fric_visc"]], r[_R["f_fric_bound"]]
        ff = ffv + ffb
        mf = r[_R["m_fric_visc"]] + r[_R["m_fric_bound"]]
        mp, xg = self.mass.m_p, self.mass.xi_g
        ff_dyn = ff if p.skirt_friction_in_dynamics else 0.0
        f_side = tp * (fg + mp * a_pin - mp * xg * ab - ff_dyn) - qr - self._m_rl * ae
        f_pin = mp * (a_pin - xg * ab) + fg - ff_dyn
        m11, m21, m22 = self.mass.m11, self.mass.m21, self.mass.m22
        ks = 0.5 * (m11 * ve * ve + 2.0 * m21 * ve * vb + m22 * vb * vb)
        h_min, parts, (f_bands, f_rates) = self._min_films_one(et, eb, vt, vbt)
        pc_max = 0.0
        if r[_R["load_contact"]] > 0.0:
            res = self.contact.evaluate(et, eb)
            if res is not None:
                pc_max = res.max_pressure_pa
        angle = self._cycle_angle_one(theta)
        pf_v, pf_b = -ffv * u, -ffb * u
        powers = self._pad_powers(pads, r[_R["f_film"]], r[_R["m_film"]], ve, vb)
        pf_pin = -r[_R["m_pin"]] * (vb - phd)
        self.cycles.update_one(
            t, angle, (et, eb), (vt, vbt), parts, pf_v, pf_b, ks, h_min, pc_max, (et / c, eb / c, b),
            (ae + zt * ab, ae + zb * ab), f_bands, f_rates, powers, pf_pin,
        )  # fmt: skip
        self.last_outputs = (
            (math.degrees(angle) + 360.0) % 720.0 - 360.0,
            et,
            eb,
            b,
            vt,
            vbt,
            vb,
            f_side,
            f_pin,
            r[_R["f_film"]],
            r[_R["m_film"]],
            r[_R["f_contact"]],
            r[_R["m_contact"]],
            pc_max,
            ff,
            mf,
            pf_v + pf_b,
            h_min[0],
            ks,
        )
        return (f_side, f_pin, e, y_pin - self._y_offset, ve, u)

    def process(
        self,
        t_s: ArrayLike,
        theta_rad: ArrayLike,
        torque_n_m: ArrayLike,
        omega_rad_s: ArrayLike | None = None,
        pressure_pa: ArrayLike | None = None,
    ) -> StreamOutput:
        inp = StreamInput.from_arrays(t_s, theta_rad, torque_n_m, omega_rad_s, pressure_pa)
        t = inp.t_s
        if t.size == 0:
            return StreamOutput.empty(EXTRA_KEYS)
        inp.check_time_order(self.last_time_s)
        theta = inp.theta_rad
        omega, alpha = self.speed.process(t, theta, inp.omega_rad_s)
        p = self.params
        if inp.pressure_pa is not None:
            gas = (inp.pressure_pa - p.crankcase_pressure_pa) * p.piston_area_m2
        else:
            gas = forces_from_torque(self.crank, theta, omega, inp.torque_n_m, alpha).gas_force_n
        pts = self._points(t, theta, omega, alpha, np.asarray(gas, dtype=float))
        kin = primary_kinematics(p, pts["theta"], pts["omega"], pts["alpha"], self.kin_crank)
        drv = drive_terms(p, self.mass, kin, pts["gas"])
        start = self.integrator.last_point if self._last is not None else None
        details = getattr(self.film, "details", None)
        recs, dets = self.integrator.run(
            pts["t"].tolist(),
            drv.force_n.tolist(),
            drv.moment_n_m.tolist(),
            drv.tan_phi.tolist(),
            drv.u_m_per_s.tolist(),
            drv.m12_kg_m.tolist(),
            pts["omega"].tolist(),
            pts["real"].tolist(),
            start,
            details,
            kin.phi_dot_rad_s.tolist(),
            self._pin_force(drv.gas_force_n, kin.a_pin_m_per_s2, drv.tan_phi).tolist(),
        )
        self._last = (float(t[-1]), float(theta[-1]), float(omega[-1]), float(alpha[-1]), float(gas[-1]))
        if unsaved_table_nodes(self.film) >= SAVE_EVERY_NODES:
            self.film.save()
        real = pts["real"]
        return self._outputs(t, theta, omega, np.asarray(recs), dets, drv, real)

    process.__doc__ = stream_process_doc(
        "The secondary model's response: the skirt's lateral motion and tilt on its Reynolds film and asperity "
        "contact, driven by the slider-crank kinematics and the gas and inertia forces.",
        "`EXTRA_KEYS` of this module, each name with its unit (`e_top_m`, `e_bottom_m`, `tilt_rad`, `h_min_m`, "
        "`F_film_N`, `M_film_N_m`, `F_contact_N`, `F_friction_N`, `P_friction_W`, ...), plus the film solves "
        "and integrator steps per sample. Here `fx_n` is the side force, `fy_n` the pin force, `x_m` the pin's "
        "lateral offset, `y_m` the pin's position from TDC; `pop_events()` and `pop_cycle_summaries()` give the "
        "slap events and the 720 deg cycle blocks.",
        papers=(LU_2018 + " (the validation case, docs/secondary.md section 9)",),
    )

    # --- pieces -----------------------------------------------------------------------------------
    def _points(
        self, t: FloatArray, theta: FloatArray, omega: FloatArray, alpha: FloatArray, gas: FloatArray
    ) -> dict[str, Any]:
        """The samples with virtual points inserted where an interval exceeds integrator_max_step_deg."""
        n = t.size
        if self._last is None:
            prev = np.array([t[0], theta[0], omega[0], alpha[0], gas[0]])
            first_alone = True
        else:
            prev = np.array(self._last)
            first_alone = False
        cols = np.column_stack([t, theta, omega, alpha, gas])
        prevs = np.vstack([prev[None, :], cols[:-1]])
        d_theta = theta - prevs[:, 1]
        d_theta -= TWO_PI * np.round(d_theta / TWO_PI)
        nsub = np.maximum(1, np.ceil(np.abs(d_theta) / self._max_step_rad - 1e-9)).astype(np.int64)
        if first_alone:
            nsub[0] = 1
        if np.all(nsub == 1):
            return {
                "t": t,
                "theta": theta,
                "omega": omega,
                "alpha": alpha,
                "gas": gas,
                "real": np.ones(n, dtype=bool),
            }
        rep = np.repeat(np.arange(n), nsub)
        starts = np.repeat(np.cumsum(nsub) - nsub, nsub)
        frac = (np.arange(rep.size) - starts + 1) / nsub[rep]
        real = frac == 1.0
        out: dict[str, Any] = {"real": real}
        for name, col in (("t", 0), ("omega", 2), ("alpha", 3), ("gas", 4)):
            a, b = prevs[rep, col], cols[rep, col]
            out[name] = np.where(real, b, a + frac * (b - a))
        th_a = prevs[rep, 1]
        out["theta"] = np.where(real, cols[rep, 1], th_a + frac * d_theta[rep])
        return out

    def _cycle_angles(self, theta: FloatArray) -> FloatArray:
        """Accumulated cycle angle [rad]: the first sample's theta in [-2 pi, 2 pi), then wrapped increments."""
        d = np.empty(theta.size)
        d[1:] = theta[1:] - theta[:-1]
        d[0] = 0.0 if self._angle is None else float(theta[0]) - self._theta_last
        d -= TWO_PI * np.round(d / TWO_PI)
        acc = (float(theta[0]) + TWO_PI) % (2.0 * TWO_PI) - TWO_PI if self._angle is None else self._angle
        out = np.empty(theta.size)
        for i, di in enumerate(d.tolist()):
            if i or self._angle is not None:
                acc += di
            out[i] = acc
        self._angle = float(out[-1])
        self._theta_last = float(theta[-1])
        return out

    def _outputs(
        self,
        t: FloatArray,
        theta: FloatArray,
        omega: FloatArray,
        r: FloatArray,
        dets: list[Any],
        drv: Any,
        real: FloatArray,
    ) -> StreamOutput:
        p = self.params
        zt, zb = p.skirt_top_from_pin_m, p.skirt_bottom_from_pin_m
        c = p.clearance_m
        e, b, ve, vb, ae, ab = (r[:, _R[k]] for k in ("e_p", "beta", "v_e", "v_b", "a_e", "a_b"))
        et, eb = e + zt * b, e + zb * b
        vt, vbt = ve + zt * vb, ve + zb * vb
        tp = drv.tan_phi[real]
        u = drv.u_m_per_s[real]
        fg = drv.gas_force_n[real]
        a_pin = drv.kin.a_pin_m_per_s2[real]
        qr = drv.rod_side_force_n[real]
        ffv, ffb = r[:, _R["f_fric_visc"]], r[:, _R["f_fric_bound"]]
        ff = ffv + ffb
        mf = r[:, _R["m_fric_visc"]] + r[:, _R["m_fric_bound"]]
        mp, xg = self.mass.m_p, self.mass.xi_g
        ff_dyn = ff if p.skirt_friction_in_dynamics else 0.0 * ff  # the forces of the equations integrated
        f_side = tp * (fg + mp * a_pin - mp * xg * ab - ff_dyn) - qr - self._m_rl * ae
        f_pin = mp * (a_pin - xg * ab) + fg - ff_dyn
        ms = self.mass.symmetric()
        ks = 0.5 * (ms[0, 0] * ve * ve + 2.0 * ms[0, 1] * ve * vb + ms[1, 1] * vb * vb)
        geom = self.geom
        h_t, vt_t, z_t = min_film_on_pad(geom, self._z_all, et, eb, +1)
        h_a, vt_a, z_a = min_film_on_pad(geom, self._z_all, et, eb, -1)
        thrust_min = h_t <= h_a
        h_min = np.where(thrust_min, h_t, h_a)
        parts = tuple(
            tuple(min_film_on_pad(geom, zs, et, eb, side)[0] for side in (+1, -1))
            for zs in (self._z_top, self._z_bottom)
        )
        n = t.size
        w_ct = np.zeros(n)
        w_ca = np.zeros(n)
        pc_max = np.zeros(n)
        for i in np.flatnonzero(r[:, _R["load_contact"]] > 0.0).tolist():
            res = self.contact.evaluate(float(et[i]), float(eb[i]))
            if res is not None:
                w_ct[i], w_ca[i], pc_max[i] = res.load_thrust_n, res.load_anti_n, res.max_pressure_pa
        if dets:
            w_th = np.array([d.load_thrust_n for d in dets])
            w_an = np.array([d.load_anti_n for d in dets])
            floor = np.array([d.floor_share for d in dets])
            solves = np.array([float(d.solves) for d in dets])
        else:
            w_th, w_an, floor = self.film.pad_loads_and_floor(et, eb, vt, vbt, u)
            solves = np.zeros(n)
        angles = self._cycle_angles(theta)
        pf_v, pf_b = -ffv * u, -ffb * u
        bands, rates = self._impact_inputs(et, eb, vt, vbt)
        pads = None
        if dets:
            pads = (
                (np.array([d.pad_force_n[0] for d in dets]), np.array([d.pad_force_n[1] for d in dets])),
                (np.array([d.pad_moment_n_m[0] for d in dets]), np.array([d.pad_moment_n_m[1] for d in dets])),
            )
        powers = self._pad_powers(pads, r[:, _R["f_film"]], r[:, _R["m_film"]], ve, vb)
        m_pin = r[:, _R["m_pin"]]
        pf_pin = -m_pin * (vb - drv.kin.phi_dot_rad_s[real])
        self.cycles.update(
            CycleInputs(
                t,
                angles,
                (et, eb),
                (vt, vbt),
                parts,  # type: ignore[arg-type]
                pf_v,
                pf_b,
                ks,
                h_min,
                np.where(thrust_min, 1.0, -1.0),
                np.where(thrust_min, vt_t, vt_a),
                np.where(thrust_min, z_t, z_a),
                pc_max,
                et / c,
                eb / c,
                b,
                (ae + zt * ab, ae + zb * ab),
                bands,
                rates,
                powers,
                pf_pin,
            )
        )
        extra = {
            "crank_angle_deg": (np.degrees(angles) + 360.0) % 720.0 - 360.0,
            "e_top_m": et,
            "e_bottom_m": eb,
            "eps_top": et / c,
            "eps_bottom": eb / c,
            "e_pin_m": e,
            "tilt_rad": b,
            "e_top_rate_m_per_s": vt,
            "e_bottom_rate_m_per_s": vbt,
            "e_pin_rate_m_per_s": ve,
            "tilt_rate_rad_per_s": vb,
            "e_pin_accel_m_per_s2": ae,
            "tilt_accel_rad_per_s2": ab,
            "F_side_N": f_side,
            "F_pin_N": f_pin,
            "F_gas_N": fg,
            "F_drive_N": drv.force_n[real],
            "M_drive_N_m": drv.moment_n_m[real],
            "tan_phi": tp,
            "F_film_N": r[:, _R["f_film"]],
            "M_film_N_m": r[:, _R["m_film"]],
            "W_thrust_N": w_th,
            "W_anti_N": w_an,
            "F_contact_N": r[:, _R["f_contact"]],
            "M_contact_N_m": r[:, _R["m_contact"]],
            "W_contact_thrust_N": w_ct,
            "W_contact_anti_N": w_ca,
            "p_contact_max_Pa": pc_max,
            "F_friction_N": ff,
            "F_friction_viscous_N": ffv,
            "F_friction_boundary_N": ffb,
            "M_friction_N_m": mf,
            "P_friction_W": pf_v + pf_b,
            "P_friction_viscous_W": pf_v,
            "P_friction_boundary_W": pf_b,
            "M_pin_N_m": m_pin,
            "rod_angle_rate_rad_per_s": drv.kin.phi_dot_rad_s[real],
            "P_friction_pin_W": pf_pin,
            "h_min_m": h_min,
            "h_min_side": np.where(thrust_min, 1.0, -1.0),
            "h_min_vt_rad": np.where(thrust_min, vt_t, vt_a),
            "h_min_z_m": np.where(thrust_min, z_t, z_a),
            "K_s_J": ks,
            "U_m_per_s": u,
            "omega_rad_s": omega,
            "film_floor_share": floor,
            "film_solves": solves,
            "integrator_steps": r[:, _R["steps"]],
        }
        y = drv.kin.y_pin_m[real] - self._y_offset
        return StreamOutput(t, f_side, f_pin, e, np.asarray(y), ve, u, extra)
