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
   and the forces at every point.
5. The film views at every point (`film_views`, a compiled kernel) and the records go to a `CycleTracker`:
   slap events, crossings and cycle blocks are found on the points, not only at the samples
   (`pop_events()`, `pop_cycle_summaries()`); the outputs are the samples' rows, assembled vectorised.
   `step()` (one sample, the live node's path) gives its points to the tracker a few samples at a time
   (TRACK_EVERY_SAMPLES, TRACK_EVERY_S) and takes its own outputs' film views at the sample alone; the pops
   and `process` first give the tracker what `step` still holds.

Chunk invariance: every step depends only on the carried state and on the current and previous point,
never on where a chunk starts, so any chunking gives bit-identical outputs.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from piston_vib_core.engine.piston_forces import forces_from_torque

from ...core_types import SECONDARY_STEP_OUTPUTS, StepResult, StreamInput, StreamOutput
from ...docstrings import LU_2018, stream_process_doc
from ..squeeze import CrankSpeed
from . import film_views as fv
from .contact import ContactModel
from .cycle import CycleInputs, CycleTracker
from .dynamics import MassProperties, crank_train, drive_terms, primary_kinematics, rod_lateral_mass_kg
from .film import DirectFilm
from .geometry import FilmGrid, SkirtGeometry
from .integrator import RECORD_FIELDS, SecondaryIntegrator
from .params import SecondaryParams
from .point_drive import PointDrive
from .sample_points import cycle_angles, towards

FloatArray = NDArray[np.float64]
TWO_PI = 2.0 * math.pi
SAVE_EVERY_NODES = 500  # table nodes computed before the stream writes them to the cache
# step() (the live path) saves them at most this often [s of wall time]: a save stops the sample path for
# tens of milliseconds (bench/secondary_throughput.py's table_save_ms), and a live node saves at its close
SAVE_EVERY_S = 60.0
# step()'s samples reach the cycle tracker together, up to 8 of them or 10 ms of stream time (the most its
# events and cycle blocks wait): its numpy bookkeeping costs about the same for one sample's points as for
# eight (bench/secondary_throughput.py's step_1khz_us against step_1khz_track_each_us: 396 against 491 us a
# sample at 18 deg)
TRACK_EVERY_SAMPLES = 8
TRACK_EVERY_S = 0.01
END_BAND_RATIO = 0.1  # an end's film for the impact metric: the band within 10 % of l_s from that end


class _Untracked(NamedTuple):
    """One `step()` sample's points, kept for the cycle tracker (`_track`'s arguments)."""

    t: FloatArray
    theta: FloatArray
    records: FloatArray
    u: FloatArray
    phi_rate: FloatArray
    details: list[Any]
    real: NDArray[np.bool_]
    sample_t: FloatArray
    angles: FloatArray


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
    "skirt_deflection_max_m",
    "h_min_deformed_m",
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
        self._saved_s = time.monotonic()  # when step() last saved the film table (SAVE_EVERY_S)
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
            mass_balance=params.cavitation_model == "jfo",  # jfo runs on the direct film only
        )
        self._m_rl = rod_lateral_mass_kg(params)
        self._point_drive = PointDrive(params, self.mass, self.kin_crank, self.crank)
        self.last_outputs: tuple[float, ...] = ()  # STEP_OUTPUTS of the last step()
        self._y_offset = params.rod_length_m + params.crank_radius_m
        # z samples for the min-film outputs: 4 per film cell, plus the pin's z
        nz = 4 * (self.grid.nz - 1) + 1
        zs = np.union1d(np.linspace(0.0, params.skirt_length_m, nz), [zt])
        self._z_all = zs
        # the film's rest shape and the bottom end's weight along z at those samples (`film_views`)
        self._a_all = params.clearance_m + self.geom.profile.drop_m(zs)
        self._w_b_all = zs / params.skirt_length_m
        self._cos_arc = math.cos(self.geom.arc_rad)
        self._n_top = int(np.count_nonzero(zs <= zt + 1e-15))  # z_all[:n_top]: top edge .. pin
        self._i_pin = int(zs.size - np.count_nonzero(zs >= zt - 1e-15))  # z_all[i_pin:]: pin .. bottom edge
        # the end bands of the impact metric: z_all[:n_band_top] and z_all[i_band_bottom:]
        band = END_BAND_RATIO * params.skirt_length_m
        self._n_band_top = int(np.count_nonzero(zs <= band * (1.0 + 1e-12)))
        self._i_band_bottom = zs.size - int(np.count_nonzero(zs >= params.skirt_length_m - band * (1.0 + 1e-12)))
        self.reset()

    # --- protocol ---------------------------------------------------------------------------------
    @property
    def last_time_s(self) -> float | None:
        return self._last[0] if self._last is not None else None

    def reset(self) -> None:
        self.integrator.reset()
        self.speed.reset()
        self.cycles.reset()
        self._untracked: list[_Untracked] = []  # step()'s samples not yet given to the cycle tracker
        self._last: tuple[float, float, float, float, float] | None = None  # t, theta, omega, alpha, F_gas
        self._angle: float | None = None  # accumulated cycle angle at the last sample [rad]
        self._theta_last = 0.0

    def pop_events(self, flush: bool = True) -> list[dict[str, Any]]:
        """Slap events since the last call (dicts, docs/secondary.md section 7). flush=False: only those of
        the samples already tracked (`step` gives its samples to the tracker a few at a time: TRACK_EVERY_SAMPLES,
        TRACK_EVERY_S; the live node asks after every sample and takes the rest a few samples later)."""
        if flush:
            self.track_pending()
        return self.cycles.pop_events()

    def pop_cycle_summaries(self, flush: bool = True) -> list[dict[str, Any]]:
        """Cycle blocks completed since the last call (flush: as for `pop_events`)."""
        if flush:
            self.track_pending()
        return self.cycles.pop_cycle_summaries()

    def track_pending(self) -> None:
        """Give the cycle tracker the points of the samples `step` has not given it yet."""
        pending, self._untracked = self._untracked, []
        if not pending:
            return

        def joined(field: str) -> Any:
            return np.concatenate([getattr(x, field) for x in pending])

        details = [d for x in pending for d in x.details]
        self._track(joined("t"), joined("theta"), joined("records"), joined("u"), joined("phi_rate"), details,
                    joined("real"), joined("sample_t"), joined("angles"))  # fmt: skip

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
        cache once compiled): the table film's node fill solve, two samples from rest through `step` and the
        cycle tracker (which `step` feeds only every TRACK_EVERY_SAMPLES), then `reset`. A node calls it
        before it subscribes, so that no sample, and no stop signal, waits for the compiler."""
        warm_film = getattr(self.film, "warm_up", None)  # the table's node fills
        if warm_film is not None:
            warm_film()
        omega = 2.0 * math.pi * 3000.0 / 60.0
        dt = 1e-4
        self.step(0.0, 0.0, 0.0, omega)
        self.step(dt, omega * dt, 0.0, omega)
        self.track_pending()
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
        (the same bits), without building its output arrays: the primary kinematics and drive terms of the
        sample's (virtual) points by `point_drive.PointDrive` (the vectorised functions' arithmetic per point),
        the integrator and the cycle tracker's inputs at every point as in `process` (`_track`), then the
        sample's outputs in floats."""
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
        ts, th, ws, als = self._points_one(t_s, theta_rad, omega, alpha)
        # sin and cos through numpy, as `process` has them; the rest point by point (`point_drive`)
        sn, cs = np.sin(th), np.cos(th)
        pd = self._point_drive
        if pressure_pa is not None:
            gas = (pressure_pa - p.crankcase_pressure_pa) * p.piston_area_m2
        else:
            gas = pd.gas_from_torque(float(sn[-1]), float(cs[-1]), omega, alpha, torque_n_m)
        gases = np.empty(ts.size)
        gas0 = gas if self._last is None else self._last[4]
        towards(gas0, gas - gas0, gas, ts.size, gases)
        fd, md, tp, u, m12, a_pin, qr, y_pin, phd = pd.drive_all(sn, cs, ws, als, gases)
        fpin = self._pin_force(gases, a_pin, tp)
        start = self.integrator.last_point if self._last is not None else None
        n = ts.size
        details = getattr(self.film, "details", None)
        recs, dets = self.integrator.run(ts, fd, md, tp, u, m12, ws, np.ones(n, dtype=bool), start, details, phd, fpin)
        self._last = (t_s, theta_rad, omega, alpha, gas)
        if unsaved_table_nodes(self.film) >= SAVE_EVERY_NODES and time.monotonic() - self._saved_s >= SAVE_EVERY_S:
            self.film.save()
            self._saved_s = time.monotonic()
        real = np.zeros(n, dtype=bool)
        real[-1] = True
        angles = self._cycle_angles(th)
        self._untracked.append(_Untracked(ts, th, recs, u, phd, dets, real, np.full(n, t_s), angles))
        if len(self._untracked) >= TRACK_EVERY_SAMPLES or t_s - self._untracked[0].t[0] >= TRACK_EVERY_S:
            self.track_pending()
        k = n - 1
        drive = (float(tp[k]), float(u[k]), gas, float(a_pin[k]), float(qr[k]), float(y_pin[k]))
        return self._outputs_one(recs[k].tolist(), drive, float(angles[k]))

    def _points_one(
        self, t: float, theta: float, omega: float, alpha: float
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """`_points` of one sample: (t, theta, omega, alpha) at its virtual points, the sample last, as arrays,
        with `_points`' arithmetic (`sample_points.towards`: the same bits)."""
        if self._last is None:
            return np.array([t]), np.array([theta]), np.array([omega]), np.array([alpha])
        t0, th0, w0, a0, _ = self._last
        d_theta = theta - th0
        d_theta -= TWO_PI * round(d_theta / TWO_PI)
        n = max(1, math.ceil(abs(d_theta) / self._max_step_rad - 1e-9))
        out = np.empty((4, n))
        towards(t0, t - t0, t, n, out[0])
        towards(th0, d_theta, theta, n, out[1])
        towards(w0, omega - w0, omega, n, out[2])
        towards(a0, alpha - a0, alpha, n, out[3])
        return out[0], out[1], out[2], out[3]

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

    def _outputs_one(self, r: list[float], drive: tuple[float, ...], angle: float) -> StepResult:
        """step()'s outputs: the last point's record r, drive terms and cycle angle [rad] in floats, its film
        views by the helpers `_track` uses (the same arithmetic on one point); sets `last_outputs`
        (STEP_OUTPUTS)."""
        p = self.params
        e, b, ve, vb, ae, ab = r[0], r[1], r[2], r[3], r[4], r[5]
        tp, u, fg, a_pin, qr, y_pin = drive
        ff = r[_R["f_fric_visc"]] + r[_R["f_fric_bound"]]
        mf = r[_R["m_fric_visc"]] + r[_R["m_fric_bound"]]
        mp, xg = self.mass.m_p, self.mass.xi_g
        ff_dyn = ff if p.skirt_friction_in_dynamics else 0.0
        f_side = tp * (fg + mp * a_pin - mp * xg * ab - ff_dyn) - qr - self._m_rl * ae
        f_pin = mp * (a_pin - xg * ab) + fg - ff_dyn
        et, eb, vt, vbt = self._ends(e, b, ve, vb)
        v = self._film_views(np.array([et]), np.array([eb]), np.array([vt]), np.array([vbt]))
        pc_max = self._contact_loads(et, eb)[2] if r[_R["load_contact"]] > 0.0 else 0.0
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
            -r[_R["f_fric_visc"]] * u + -r[_R["f_fric_bound"]] * u,
            float(v[0, fv.V_H_MIN]),
            self._kinetic_energy(ve, vb),
        )
        return (f_side, f_pin, e, y_pin - self._y_offset, ve, u)

    def _ends(self, e: Any, b: Any, ve: Any, vb: Any) -> tuple[Any, Any, Any, Any]:
        """The skirt ends' eccentricities and speeds (e_t, e_b, e_t', e_b') from the pin's (floats or arrays)."""
        zt, zb = self.params.skirt_top_from_pin_m, self.params.skirt_bottom_from_pin_m
        return e + zt * b, e + zb * b, ve + zt * vb, ve + zb * vb

    def _kinetic_energy(self, ve: Any, vb: Any) -> Any:
        """The secondary motion's kinetic energy [J] (floats or arrays)."""
        ms = self.mass
        return 0.5 * (ms.m11 * ve * ve + 2.0 * ms.m21 * ve * vb + ms.m22 * vb * vb)

    def _film_views(self, et: FloatArray, eb: FloatArray, vt: FloatArray, vbt: FloatArray) -> FloatArray:
        """`film_views.film_views` at these points: (n, N_VIEWS)."""
        v = np.empty((et.size, fv.N_VIEWS))
        fv.film_views(et, eb, vt, vbt, self._a_all, self._w_b_all, self.geom.ovality_m, self._cos_arc, self._n_top,
                   self._i_pin, self._n_band_top, self._i_band_bottom, v)  # fmt: skip
        return v

    def _contact_loads(self, et: float, eb: float) -> tuple[float, float, float]:
        """(thrust load [N], anti-thrust load [N], max pressure [Pa]) of the asperity contact at one point."""
        res = self.contact.evaluate(et, eb)
        return (res.load_thrust_n, res.load_anti_n, res.max_pressure_pa) if res is not None else (0.0, 0.0, 0.0)

    def _track(
        self,
        t: FloatArray,
        theta: FloatArray,
        r: FloatArray,
        u: FloatArray,
        phi_rate: FloatArray,
        dets: list[Any],
        real: NDArray[np.bool_],
        sample_t: FloatArray,
        angles: FloatArray | None = None,
    ) -> tuple[CycleInputs, tuple[FloatArray, FloatArray]]:
        """The film views, contact, powers and cycle angle at every integrator point (rows of r, the
        integrator's records; u and phi' there), given to the cycle tracker. Returns them with the contact's
        (thrust, anti-thrust) loads at each point. `angles`: the points' cycle angles if already taken
        (`_cycle_angles` moves on with each call)."""
        p = self.params
        zt, zb = p.skirt_top_from_pin_m, p.skirt_bottom_from_pin_m
        c = p.clearance_m
        e, b, ve, vb, ae, ab = (r[:, _R[k]] for k in ("e_p", "beta", "v_e", "v_b", "a_e", "a_b"))
        et, eb, vt, vbt = self._ends(e, b, ve, vb)
        v = self._film_views(et, eb, vt, vbt)
        n = t.size
        w_ct = np.zeros(n)
        w_ca = np.zeros(n)
        pc_max = np.zeros(n)
        for i in np.flatnonzero(r[:, _R["load_contact"]] > 0.0).tolist():
            w_ct[i], w_ca[i], pc_max[i] = self._contact_loads(float(et[i]), float(eb[i]))
        ks = self._kinetic_energy(ve, vb)
        pads = None
        oil: tuple[FloatArray | None, FloatArray | None] = (None, None)
        if dets and self.cycles.mass_balance:
            oil = (np.array([d.oil_residual_m3 for d in dets]), np.array([d.oil_throughput_m3 for d in dets]))
        if dets:
            pads = (
                (np.array([d.pad_force_n[0] for d in dets]), np.array([d.pad_force_n[1] for d in dets])),
                (np.array([d.pad_moment_n_m[0] for d in dets]), np.array([d.pad_moment_n_m[1] for d in dets])),
            )
        views = CycleInputs(
            t,
            self._cycle_angles(theta) if angles is None else angles,
            (et, eb),
            (vt, vbt),
            fv.by_end_and_side(v, fv.V_PART_TOP_THRUST),
            -r[:, _R["f_fric_visc"]] * u,
            -r[:, _R["f_fric_bound"]] * u,
            ks,
            v[:, fv.V_H_MIN],
            v[:, fv.V_SIDE],
            v[:, fv.V_VT],
            self._z_all[v[:, fv.V_Z_INDEX].astype(np.int64)],
            pc_max,
            et / c,
            eb / c,
            b,
            (ae + zt * ab, ae + zb * ab),
            fv.by_end_and_side(v, fv.V_BAND_TOP_THRUST),
            fv.by_end_and_side(v, fv.V_RATE_TOP_THRUST),
            self._pad_powers(pads, r[:, _R["f_film"]], r[:, _R["m_film"]], ve, vb),
            -r[:, _R["m_pin"]] * (vb - phi_rate),
            real,
            sample_t,
            *oil,
        )
        self.cycles.update(views)
        return views, (w_ct, w_ca)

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
        self.track_pending()  # step()'s points first: the tracker takes points in time order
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
            pts["t"],
            drv.force_n,
            drv.moment_n_m,
            drv.tan_phi,
            drv.u_m_per_s,
            drv.m12_kg_m,
            pts["omega"],
            np.ones(pts["t"].size, dtype=bool),
            start,
            details,
            kin.phi_dot_rad_s,
            self._pin_force(drv.gas_force_n, kin.a_pin_m_per_s2, drv.tan_phi),
        )
        self._last = (float(t[-1]), float(theta[-1]), float(omega[-1]), float(alpha[-1]), float(gas[-1]))
        if unsaved_table_nodes(self.film) >= SAVE_EVERY_NODES:
            self.film.save()
        return self._outputs(t, omega, recs, dets, drv, pts)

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
        """The samples with virtual points inserted where an interval exceeds integrator_max_step_deg:
        columns t, theta, omega, alpha, gas at every point, `real` (the point is a sample) and `sample` (the
        index of the sample a point belongs to: a virtual point's is the next sample's)."""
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
                "sample": np.arange(n),
            }
        rep = np.repeat(np.arange(n), nsub)
        starts = np.repeat(np.cumsum(nsub) - nsub, nsub)
        frac = (np.arange(rep.size) - starts + 1) / nsub[rep]
        real = frac == 1.0
        out: dict[str, Any] = {"real": real, "sample": rep}
        for name, col in (("t", 0), ("omega", 2), ("alpha", 3), ("gas", 4)):
            a, b = prevs[rep, col], cols[rep, col]
            out[name] = np.where(real, b, a + frac * (b - a))
        th_a = prevs[rep, 1]
        out["theta"] = np.where(real, cols[rep, 1], th_a + frac * d_theta[rep])
        return out

    def _cycle_angles(self, theta: FloatArray) -> FloatArray:
        """Accumulated cycle angle [rad]: the first sample's theta in [-2 pi, 2 pi), then wrapped increments
        (summed in order, as a running sum)."""
        out = np.empty(theta.size)
        theta = np.ascontiguousarray(theta, dtype=np.float64)
        angle = self._angle
        cycle_angles(theta, angle is not None, 0.0 if angle is None else angle, self._theta_last, out)
        self._angle = float(out[-1])
        self._theta_last = float(theta[-1])
        return out

    def _outputs(
        self,
        t: FloatArray,
        omega: FloatArray,
        r_all: FloatArray,
        dets_all: list[Any],
        drv: Any,
        pts: dict[str, Any],
    ) -> StreamOutput:
        """The chunk's outputs at its samples, from the integrator's records at every point (r_all, dets_all)
        and the drive terms there; every point goes to the cycle tracker (`_track`)."""
        p = self.params
        real, sample = pts["real"], pts["sample"]
        views, (w_ct_all, w_ca_all) = self._track(
            pts["t"], pts["theta"], r_all, drv.u_m_per_s, drv.kin.phi_dot_rad_s, dets_all, real, t[sample]
        )
        r = r_all[real]
        dets = [d for d, keep in zip(dets_all, real.tolist(), strict=True) if keep] if dets_all else []
        e, b, ve, vb, ae, ab = (r[:, _R[k]] for k in ("e_p", "beta", "v_e", "v_b", "a_e", "a_b"))
        et, eb = (x[real] for x in views.e_end_m)  # the ends' motion as `_track` has it at every point
        vt, vbt = (x[real] for x in views.v_end_m_per_s)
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
        n = t.size
        if dets:
            w_th = np.array([d.load_thrust_n for d in dets])
            w_an = np.array([d.load_anti_n for d in dets])
            floor = np.array([d.floor_share for d in dets])
            solves = np.array([float(d.solves) for d in dets])
            deflection = np.array([d.deflection_max_m for d in dets])
            h_min_deformed = np.array([d.film_min_deformed_m for d in dets])
            h_min_deformed = np.where(np.isnan(h_min_deformed), views.h_min_m[real], h_min_deformed)
        else:
            deflection, h_min_deformed = np.zeros(n), views.h_min_m[real]
            w_th, w_an, floor = self.film.pad_loads_and_floor(et, eb, vt, vbt, u)
            solves = np.zeros(n)
        angles = views.cycle_angle_rad[real]
        pf_v, pf_b = views.friction_power_viscous_w[real], views.friction_power_boundary_w[real]
        m_pin = r[:, _R["m_pin"]]
        extra = {
            "crank_angle_deg": (np.degrees(angles) + 360.0) % 720.0 - 360.0,
            "e_top_m": et,
            "e_bottom_m": eb,
            "eps_top": views.eps_top[real],
            "eps_bottom": views.eps_bottom[real],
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
            "W_contact_thrust_N": w_ct_all[real],
            "W_contact_anti_N": w_ca_all[real],
            "p_contact_max_Pa": views.contact_pressure_max_pa[real],
            "F_friction_N": ff,
            "F_friction_viscous_N": ffv,
            "F_friction_boundary_N": ffb,
            "M_friction_N_m": mf,
            "P_friction_W": pf_v + pf_b,
            "P_friction_viscous_W": pf_v,
            "P_friction_boundary_W": pf_b,
            "M_pin_N_m": m_pin,
            "rod_angle_rate_rad_per_s": drv.kin.phi_dot_rad_s[real],
            "P_friction_pin_W": views.friction_power_pin_w[real],
            "h_min_m": views.h_min_m[real],
            "h_min_side": views.h_min_side[real],
            "h_min_vt_rad": views.h_min_vt_rad[real],
            "h_min_z_m": views.h_min_z_m[real],
            "K_s_J": views.kinetic_energy_j[real],
            "U_m_per_s": u,
            "omega_rad_s": omega,
            "film_floor_share": floor,
            "skirt_deflection_max_m": deflection,
            "h_min_deformed_m": h_min_deformed,
            "film_solves": solves,
            "integrator_steps": np.bincount(sample, weights=r_all[:, _R["steps"]], minlength=n),
        }
        y = drv.kin.y_pin_m[real] - self._y_offset
        return StreamOutput(t, f_side, f_pin, e, np.asarray(y), ve, u, extra)
