"""The `squeeze` model, streamed: exact piston forces, nonlinear squeeze film, wall contact.

Per sample (docs/models.md):
- forces from cylinder pressure when given (the torque input is then not used), else from
  crank torque (`piston_forces`);
- lateral dynamics M x'' + C(e, sign(x x')) x' + Fc(x, x') = FN(t), e = x / c, with the
  squeeze-film damping of `squeeze_film` (full or half film, held beyond e_cap = 1 - h_min / c)
  and a penalty wall contact Fc = sign(x) max(0, k d + c_c d'), d = |x| - c > 0;
- y is rigid: the exact pin kinematics, y = y_pin - (L + rc) (0 at TDC, -2 rc at BDC),
  vy = dy_pin/dt. The film and the contact do not feed back on the crank train.

Outputs: fx = FN (side force on the piston, + towards the thrust side), fy = Py (axial force
of the rod on the piston at the pin, + = rod in compression), x, y, vx, vy, and in `extra`:
side_force_n (= fx), film_damping_n_s_per_m C(e), eccentricity e = x / c, film_force_n C(e) x'
and contact_force_n Fc (what the skirt puts on the liner, + on the thrust side; their sum is
FN - M x''), gas_force_n (estimated from torque when no pressure is given), omega_rad_s.
Piston-slap events (contact onsets) collect in `events`.

Clearance c is the running one (`params.clearance_m`, derived from a cold clearance and the
piston and liner temperatures when `clearance_cold_m` is set). Oil: the low-shear viscosity,
or with `viscosity_shear_model: cross` the Cross law of `viscosity.ShearThinning` at the
film's shear rate |U| / c, U the piston's sliding speed at the sample (0 at the dead centres,
where the film keeps its low-shear value); C0 scales with that viscosity per sample interval
(mean of its two ends), f(e) does not depend on it.

Crank speed: used as given; when absent, omega_i = wrap(theta_i - theta_{i-1}) / (t_i - t_{i-1})
(so theta may be wrapped or unwrapped), 0 at the stream's first sample, held over repeated
times. The crank acceleration alpha is the backward difference of a *given* omega and 0 when
omega is derived: differencing an encoder angle twice amplifies its quantisation by 1/dt^2
(0.1 deg at 10 kHz would give 1.7e5 rad/s^2 of noise).

Integrator (why this one). The film makes the lateral equation very stiff and strongly
nonlinear: M/C0 is 0.25 us for the moto_127cc preset and C grows 300x towards the wall, while
samples come every 20-1000 us. An explicit scheme would need ~1e4 steps per sample; an exact
exponential one (as `linear_sdof`) does not exist for a state-dependent C. We use the
two-stage Rosenbrock method ROS2 (Verwer et al. 1999, gamma = 1 + 1/sqrt(2)): linearly
implicit, so each stage is one 2x2 linear solve in closed form (no Newton iteration, no
convergence test); L-stable, so the stiff film mode relaxes in one step instead of ringing
(the trapezoidal rule would ring with factor -1); second order, and a W-method, i.e. second
order with any Jacobian approximation. We use that freedom: the destabilising part of
dC/dx x' (when the skirt moves towards the centre) is dropped, which keeps det(I - gamma h J)
>= 1 so no division can blow up; the contact stiffness is put in J as soon as contact can
occur within the step (and the stage is redone with it if the second stage point lands in
contact unforeseen); and the half film's direction (approach or recede, whose damping differs
up to 3000x near the wall) is frozen over a step, so the second stage never meets a stiffness
J does not hold. The force is linear between samples (first-order hold, the d/dt term of the
non-autonomous form included). A sample interval is cut into n equal sub-steps, n set at the
interval's start from the state: travel <= 20 % of the remaining gap (so C(e) changes little
within a step) and, when contact is possible and not overdamped by the film,
h omega_contact <= 0.3 (at most 2000 per interval). The stiff film time constant M/C needs no
sub-steps: L-stability handles it, and accuracy only asks the force and the travel to be
resolved. Measured against scipy's Radau at rtol 1e-10 on one engine cycle of the moto_127cc
preset: 1.7e-6 of max |x| (`bench/squeeze_throughput.py`). A last-resort guard replaces an
overflowed sub-step by a state at rest in the wall (`recoveries` counts them; none occurred in
the tests' wild inputs), so the output is never NaN or Inf.

Speed: the recursion is sequential and nonlinear, so it cannot be vectorised; the sub-step loop is
one compiled kernel (`squeeze_kernel.lateral_steps`, numba; interpreted where numba is absent),
everything else is vectorised in numpy before and after it. Measured in one run of
`bench/squeeze_throughput.py` on this 2-core machine at load average 5 (other work running), the
same cycle: 1.39 M samples/s whole-array against 88 k/s for the same loop in plain Python floats
(15.8x), identical error against Radau (1.65e-6 of max |x|); in chunks of 100 samples 81 k/s and
one sample per call ~1 k/s, both bound by numpy's per-call overhead on small arrays.

Chunk independence is exact (bit for bit): each sample's result depends only on the state and
on this and the previous sample, never on where a chunk starts; the vectorised parts are
element-wise, and angles are never unwrapped by a cumulative sum.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from piston_vib_core.engine.piston_forces import CrankTrainModel, PistonForces, forces_from_pressure, forces_from_torque
from piston_vib_core.models import squeeze_kernel as sk
from piston_vib_core.models.squeeze_film import FilmDamping

from ..core_types import StepResult, StreamInput, StreamOutput
from ..docstrings import stream_process_doc
from ..params import PistonParams

FloatArray = NDArray[np.float64]
TWO_PI = 2.0 * math.pi
EXTRA_KEYS = (
    "side_force_n",
    "film_damping_n_s_per_m",
    "eccentricity",
    "film_force_n",
    "contact_force_n",
    "gas_force_n",
    "omega_rad_s",
)


@dataclass(frozen=True)
class SlapEvent:
    """Onset of skirt-liner contact: when, where in the cycle, how fast, on which side."""

    t_s: float
    crank_angle_rad: float  # wrapped to [0, 2 pi)
    impact_speed_m_per_s: float  # lateral speed towards the liner at contact
    side: str  # "thrust" (x > 0) or "anti-thrust"

    def to_dict(self) -> dict[str, float | str]:
        return asdict(self)


class LateralFilmSolver:
    """M x'' + C(e) x' + Fc(x, x') = F(t), streamed sample by sample (see the module docstring).

    `process(t, f, theta)` returns (x, v) at the sample times; the very first sample only sets
    the start (output: the initial state, x = v = 0). F is linear between samples. theta [rad]
    is only used to give slap events their crank angle.
    """

    def __init__(
        self,
        mass_kg: float,
        film: FilmDamping,
        contact_stiffness_n_per_m: float,
        contact_damping_n_s_per_m: float,
    ):
        if not (mass_kg > 0 and contact_stiffness_n_per_m > 0 and contact_damping_n_s_per_m >= 0):
            raise ValueError("mass and contact stiffness must be > 0, contact damping >= 0")
        self.mass_kg = float(mass_kg)
        self.film = film
        self.contact_stiffness_n_per_m = float(contact_stiffness_n_per_m)
        self.contact_damping_n_s_per_m = float(contact_damping_n_s_per_m)
        c_min_cap = film.c0_n_s_per_m * min(film.table_approach[-1], film.table_recede[-1])
        critical = 2.0 * math.sqrt(self.contact_stiffness_n_per_m * self.mass_kg)
        # Sub-step on the contact period only where the contact can ring.
        underdamped = c_min_cap + self.contact_damping_n_s_per_m < 2.0 * critical
        self._contact_omega = math.sqrt(self.contact_stiffness_n_per_m / self.mass_kg) if underdamped else 0.0
        self._tab_approach = np.ascontiguousarray(film.table_approach, dtype=float)
        self._tab_recede = np.ascontiguousarray(film.table_recede, dtype=float)
        params = np.zeros(sk.N_PARAMS)
        params[sk.P_C0], params[sk.P_INV_DS] = film.c0_n_s_per_m, 1.0 / film.ds
        params[sk.P_CLEARANCE], params[sk.P_E_CAP] = film.clearance_m, film.e_cap
        params[sk.P_K_CONTACT] = self.contact_stiffness_n_per_m
        params[sk.P_C_CONTACT] = self.contact_damping_n_s_per_m
        params[sk.P_W_CONTACT], params[sk.P_INV_MASS] = self._contact_omega, 1.0 / self.mass_kg
        self._params = params
        self._events = np.empty((4 * sk.EVENTS_PER_INTERVAL_MAX, 4))  # rows the kernel fills per block
        self.events: list[SlapEvent] = []
        self.reset()

    def reset(self) -> None:
        self.t_last: float | None = None
        self.f_last = 0.0
        self.scale_last = 1.0
        self.theta_last = 0.0
        self.x = 0.0
        self.v = 0.0
        self.armed = True
        self.events = []
        self.recoveries = 0  # sub-steps whose result overflowed and was replaced by a safe state

    def process(
        self,
        t_s: ArrayLike,
        f_n: ArrayLike,
        theta_rad: ArrayLike,
        scale: ArrayLike | None = None,
    ) -> tuple[FloatArray, FloatArray]:
        """(x [m], v [m/s]) at the sample times t_s [s] under the side force f_n [N] (linear between samples).

        `theta_rad` [rad] only dates slap events. `scale` (optional): the film's viscosity per sample
        over the reference one (shear thinning); the film damping over an interval uses the mean of
        its two ends. The sub-steps run in the compiled `squeeze_kernel.lateral_steps`.
        """
        t = np.ascontiguousarray(t_s, dtype=float)
        f = np.ascontiguousarray(f_n, dtype=float)
        th = np.ascontiguousarray(theta_rad, dtype=float)
        n = t.size
        xs = np.empty(n)
        vs = np.empty(n)
        if n == 0:
            return xs, vs
        start = 0
        if self.t_last is None:
            xs[0], vs[0] = self.x, self.v
            self.t_last, self.f_last, self.theta_last = float(t[0]), float(f[0]), float(th[0])
            if scale is not None:
                self.scale_last = float(np.asarray(scale, dtype=float)[0])
            start = 1
        sc = t if scale is None else np.ascontiguousarray(scale, dtype=float)
        state = np.array(
            [self.x, self.v, self.t_last, self.f_last, self.theta_last, self.scale_last, float(self.armed),
             float(self.recoveries)]
        )  # fmt: skip
        i = start
        while i < n:
            i, n_ev = sk.lateral_steps(
                t, f, th, sc, scale is not None, i, state, self._tab_approach, self._tab_recede, self._params,
                xs, vs, self._events,
            )  # fmt: skip
            for t_ev, th_ev, v_ev, side in self._events[:n_ev].tolist():
                self.events.append(SlapEvent(t_ev, th_ev, v_ev, "thrust" if side > 0.0 else "anti-thrust"))
        self.x, self.v = float(state[sk.S_X]), float(state[sk.S_V])
        self.t_last, self.f_last = float(state[sk.S_T]), float(state[sk.S_F])
        self.theta_last, self.scale_last = float(state[sk.S_THETA]), float(state[sk.S_SCALE])
        self.armed = bool(state[sk.S_ARMED] > 0.5)
        self.recoveries = int(state[sk.S_RECOVERIES])
        return xs, vs


class CrankSpeed:
    """Crank speed and acceleration per sample, element-wise from this and the previous sample."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.t_last: float | None = None
        self.theta_last = 0.0
        self.omega_last = 0.0

    def step(self, t: float, theta: float, omega: float | None) -> tuple[float, float]:
        """`process` of one sample in plain floats: (omega [rad/s], alpha [rad/s^2]); commits it."""
        first = self.t_last is None
        h = 0.0 if first else t - self.t_last  # type: ignore[operator]
        if omega is None:
            d = 0.0 if first else theta - self.theta_last
            d -= TWO_PI * round(d / TWO_PI)
            w = d / h if h > 0.0 else (0.0 if first else self.omega_last)
            alpha = 0.0
        else:
            w = omega
            alpha = (w - self.omega_last) / h if (h > 0.0 and not first) else 0.0
        self.t_last, self.theta_last, self.omega_last = t, theta, w
        return w, alpha

    def process(self, t: FloatArray, theta: FloatArray, omega: FloatArray | None) -> tuple[FloatArray, FloatArray]:
        """(omega [rad/s], alpha [rad/s^2]) at each sample; commits the last sample."""
        n = t.size
        first = self.t_last is None
        t_prev = np.empty(n)
        t_prev[1:] = t[:-1]
        t_prev[0] = t[0] if first else self.t_last
        h = t - t_prev
        moving = h > 0.0
        if omega is None:
            d = np.empty(n)
            d[1:] = theta[1:] - theta[:-1]
            d[0] = 0.0 if first else theta[0] - self.theta_last
            d -= TWO_PI * np.round(d / TWO_PI)
            w_raw = np.divide(d, h, out=np.zeros(n), where=moving)
            # Repeated times hold the previous speed (forward fill over non-moving samples).
            idx = np.where(moving, np.arange(n), -1)
            np.maximum.accumulate(idx, out=idx)
            w = np.where(idx >= 0, w_raw[np.maximum(idx, 0)], 0.0 if first else self.omega_last)
            alpha = np.zeros(n)
        else:
            w = omega
            w_prev = np.empty(n)
            w_prev[1:] = w[:-1]
            w_prev[0] = w[0] if first else self.omega_last
            alpha = np.divide(w - w_prev, h, out=np.zeros(n), where=moving)
        self.t_last, self.theta_last, self.omega_last = float(t[-1]), float(theta[-1]), float(w[-1])
        return np.asarray(w, dtype=float), alpha


class SqueezeStream:
    """Streaming `squeeze` model (the `PistonStream` protocol of `stream`)."""

    model = "squeeze"

    def __init__(self, params: PistonParams):
        self.params = params
        self.crank = CrankTrainModel.from_params(params)
        self.film = FilmDamping(
            params.piston_radius_m,
            params.skirt_length_m,
            params.clearance_m,
            params.viscosity,
            params.film_model,
            params.film_eccentricity_model,
            params.film_min_thickness_m,
        )
        self.lateral = LateralFilmSolver(
            params.mass_lateral_kg, self.film, params.contact_stiffness_n_per_m, params.contact_damping_n_s_per_m
        )
        self.speed = CrankSpeed()
        self.shear_thinning = params.shear_thinning
        self._y_offset = params.rod_length_m + params.crank_radius_m

    @property
    def c0_n_s_per_m(self) -> float:
        return self.film.c0_n_s_per_m

    @property
    def events(self) -> list[SlapEvent]:
        """Slap events since the last reset (oldest first)."""
        return self.lateral.events

    def pop_events(self) -> list[SlapEvent]:
        """The slap events since the last call, removed from the list."""
        out = self.lateral.events
        self.lateral.events = []
        return out

    @property
    def last_time_s(self) -> float | None:
        return self.lateral.t_last

    def reset(self) -> None:
        self.lateral.reset()
        self.speed.reset()

    def warm_up(self) -> None:
        """Compile the step loop now (numba compiles at a kernel's first call, then loads it from the
        cache): two samples from rest, then `reset`. A node calls it before it subscribes, so that its
        first sample, and a stop signal, never wait for the compiler."""
        self.process(np.array([0.0, 1e-4]), np.array([0.0, 0.03]), np.zeros(2))
        self.reset()

    def forces(
        self, theta: ArrayLike, omega: ArrayLike, alpha: ArrayLike, torque: ArrayLike, pressure: ArrayLike | None
    ) -> PistonForces:
        """The crank train's forces from the pressure when there is one, else from the torque (arrays, or
        plain floats for one sample: piston_forces.kinematics)."""
        if pressure is not None:
            return forces_from_pressure(self.crank, theta, omega, pressure, alpha)
        return forces_from_torque(self.crank, theta, omega, torque, alpha)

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
        inp.check_time_order(self.lateral.t_last)
        omega, alpha = self.speed.process(t, inp.theta_rad, inp.omega_rad_s)
        frc = self.forces(inp.theta_rad, omega, alpha, inp.torque_n_m, inp.pressure_pa)
        fn = frc.side_force_n
        scale = None
        if self.shear_thinning is not None:  # film shear rate: sliding speed over the running clearance
            scale = self.shear_thinning.factor(frc.kin.v_pin_m_per_s / self.film.clearance_m)
        x, vx = self.lateral.process(t, fn, inp.theta_rad, scale)
        c = self.film.damping_n_s_per_m(x / self.film.clearance_m, vx)
        if scale is not None:
            c = c * scale
        extra = {
            "side_force_n": fn,
            "film_damping_n_s_per_m": c,
            "eccentricity": x / self.film.clearance_m,
            "film_force_n": c * vx,
            "contact_force_n": contact_force_n(x, vx, self.params),
            "gas_force_n": frc.gas_force_n,
            "omega_rad_s": omega,
        }
        y = frc.kin.y_pin_m - self._y_offset
        return StreamOutput(t, fn, frc.pin_force_n, x, np.asarray(y), vx, frc.kin.v_pin_m_per_s, extra)

    def step(
        self,
        t_s: float,
        theta_rad: float,
        torque_n_m: float,
        omega_rad_s: float | None = None,
        pressure_pa: float | None = None,
    ) -> StepResult:
        """One sample in plain floats: `process`'s (fx, fy, x, y, vx, vy) without its extra outputs.

        The live node's single-sample path: the same functions as `process` (the crank speed's `step`,
        the crank-train forces on plain floats and the compiled lateral steps on one sample), without checking
        the inputs again (its caller, DynamicsPipeline, has: finite, in range, time not going back) and
        without the film, contact and gas outputs nobody reads there (test_squeeze_stream holds it to
        `process`).
        """
        omega, alpha = self.speed.step(t_s, theta_rad, omega_rad_s)
        # the crank train on plain floats (scalars: piston_forces.kinematics), the lateral steps on one sample
        pressure = None if pressure_pa is None else float(pressure_pa)
        frc = self.forces(float(theta_rad), float(omega), float(alpha), float(torque_n_m), pressure)
        scale = None
        if self.shear_thinning is not None:
            scale = self.shear_thinning.factor(np.array([frc.kin.v_pin_m_per_s / self.film.clearance_m]))
        x, vx = self.lateral.process(np.array([t_s]), np.array([frc.side_force_n]), np.array([theta_rad]), scale)
        return (float(frc.side_force_n), float(frc.pin_force_n), float(x[0]),
                float(frc.kin.y_pin_m - self._y_offset), float(vx[0]), float(frc.kin.v_pin_m_per_s))  # fmt: skip

    process.__doc__ = stream_process_doc(
        "The squeeze model's response: exact crank-train forces, the skirt's lateral motion on the squeeze film.",
        "`side_force_n` [N], `film_damping_n_s_per_m` [N s/m], `eccentricity` (x over the clearance), "
        "`film_force_n` and `contact_force_n` [N], `gas_force_n` [N], `omega_rad_s` [rad/s]. Here `fx_n` is the "
        "side force, `fy_n` the pin force along the bore, `x_m` the skirt's offset towards the thrust side and "
        "`y_m` the pin's position from TDC (0 at TDC, -2 rc at BDC).",
    )


def contact_force_n(x_m: ArrayLike, v_m_per_s: ArrayLike, params: PistonParams) -> FloatArray:
    """Fc: the force the skirt puts on the liner in contact [N], + on the thrust side (0 off contact)."""
    x = np.asarray(x_m, dtype=float)
    v = np.asarray(v_m_per_s, dtype=float)
    c, k, cc = params.clearance_m, params.contact_stiffness_n_per_m, params.contact_damping_n_s_per_m
    pos = np.where(x > c, np.maximum(k * (x - c) + cc * v, 0.0), 0.0)
    neg = np.where(x < -c, np.minimum(k * (x + c) + cc * v, 0.0), 0.0)
    return np.asarray(pos + neg)
