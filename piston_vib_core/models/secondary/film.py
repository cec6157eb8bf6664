"""Film forces from a Reynolds solution, and the direct film evaluator the integrator calls.

Integrals over both pads (weights of `FilmGrid`, i.e. the vertex-centred control volumes, second order):
    F_h = -integral(p cos vt dA),  M_h = -integral(p zeta cos vt dA) = zeta_t F_h + integral(p z cos vt dA),
    W_thrust, W_anti = integral(p dA) over each pad,
and the exact Jacobian d(F_h, M_h)/d(e_t', e_b') from the solve's basis responses (at fixed cavitation set).
Friction from `friction`. docs/secondary.md, section 4.3.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ... import _jit
from .friction import friction_moment_n_m, rupture_film_fraction, viscous_friction
from .geometry import FilmGrid
from .params import SecondaryParams
from .reynolds import FilmSolution, ReynoldsSolver
from .reynolds_kernel import (
    B_CALLS,
    B_CF1,
    B_CONVERGED1,
    B_FF1,
    B_HAS1,
    B_LINALG,
    B_LOAD_THRUST,
    B_NON_FINITE,
    B_NOT_CONVERGED,
    B_PAD_M_ANTI,
    B_SOLVES,
    B_SOLVES1,
    CompiledFilmStage,
)

FloatArray = NDArray[np.float64]
# The tuple the integrator reads from a stage-1 film evaluation: (F_h [N], M_h [N m],
# dF/de_t', dF/de_b' [N s/m], dM/de_t', dM/de_b' [N s], F_f [N], M_f [N m], dF/dU [N s/m], dM/dU [N s],
# dF/de_t, dF/de_b [N/m], dM/de_t, dM/de_b [N]).
FilmStage = tuple[float, float, float, float, float, float, float, float, float, float, float, float, float, float]


@dataclass
class FilmDetails:
    """Per-sample film outputs beyond what the dynamics needs."""

    load_thrust_n: float
    load_anti_n: float
    friction_viscous_n: float
    friction_viscous_cos_n: float
    max_pressure_pa: float
    floor_share: float  # share of the skirt area where h < h_floor (h_f clipped)
    solves: int
    # each pad's part of F_h and M_h (thrust, anti-thrust): the film's power on the lateral motion per pad
    pad_force_n: tuple[float, float] = (0.0, 0.0)
    pad_moment_n_m: tuple[float, float] = (0.0, 0.0)
    # elastic skirt: the largest deflection C p [m], and the smallest film of the deformed skirt over the grid
    # nodes (raw, h_rigid + C p) [m]; NaN for a rigid skirt (the stream reports h_min_m there)
    deflection_max_m: float = 0.0
    film_min_deformed_m: float = math.nan
    # jfo: the oil balance since the stream's start (DirectFilm.oil_residual_m3, oil_throughput_m3) [m^3]
    oil_residual_m3: float = 0.0
    oil_throughput_m3: float = 0.0


class FilmIntegrals:
    """Weight vectors of one grid: force, moment, pad loads (numpy dot products)."""

    def __init__(self, grid: FilmGrid):
        g = grid
        zt = g.geom.top_from_pin_m
        self.w_force = -g.weight * g.cos  # F_h = w_force . p
        self.w_moment = -g.weight * g.cos * (zt - g.z)  # M_h = w_moment . p
        self.w_thrust = g.weight * g.thrust_share
        self.w_anti = g.weight * (1.0 - g.thrust_share)
        self.w_fm = np.column_stack([self.w_force, self.w_moment])
        share = g.thrust_share
        self.w_pads = np.column_stack(
            [self.w_force * share, self.w_force * (1.0 - share), self.w_moment * share, self.w_moment * (1.0 - share)]
        )
        # (6, n): the pad loads' and the pads' F_h and M_h weights, the rows the compiled film's details sum
        self.w_details = np.vstack([self.w_thrust, self.w_anti, self.w_pads.T])

    def force_moment(self, p: FloatArray) -> tuple[float, float]:
        fm = p @ self.w_fm
        return float(fm[0]), float(fm[1])


def adjoint_jacobian(
    solver: ReynoldsSolver, sol: FilmSolution, u: float
) -> tuple[float, float, float, float, float, float, float, float, float, float]:
    """From lambda = K^-1 (w_F, w_M): d(F_h, M_h)/d(e_t', e_b'), d/dU and d/d(e_t, e_b) at fixed free set."""
    lam = sol.adjoint_pa
    assert lam is not None and sol.f_u is not None
    rhs = np.column_stack([solver._bt, solver._bb, sol.f_u, solver.position_rhs(sol, u)])
    j = lam.T @ rhs  # (2, 5)
    return (
        float(j[0, 0]), float(j[0, 1]), float(j[1, 0]), float(j[1, 1]), float(j[0, 2]), float(j[1, 2]),
        float(j[0, 3]), float(j[0, 4]), float(j[1, 3]), float(j[1, 4]),
    )  # fmt: skip


class DirectFilm:
    """The film solved on the skirt grid at every call (the reference `film_solver: direct`): by the compiled
    `reynolds_kernel.film_stage` where it applies and numba is installed, else by `ReynoldsSolver` (numpy).

    `stage1` returns the forces with their velocity Jacobian and keeps the solution (for `details`, and
    for jfo the film-fraction update `accept`); `stage2` returns forces only. A solve that fails
    (non-finite result, LAPACK error) returns the last good result and is counted in `failures`;
    an active set that has not settled after its iteration limit is counted too (its last iterate is used).
    """

    def __init__(self, params: SecondaryParams, compiled: bool | None = None):
        self.params = params
        self.solver = ReynoldsSolver(params)
        self.grid = self.solver.grid
        self.integrals = FilmIntegrals(self.grid)
        self.mu = params.viscosity
        self.radius = params.piston_radius_m
        self.pin_offset = params.pin_offset_m
        self.jfo = params.cavitation_model == "jfo"
        # the oil share scaling the Couette shear: full film, jfo's state, or the rupture estimate
        shear, cav = params.cavitated_shear, params.cavitation_model
        if shear == "full" or cav == "none" or (shear == "model" and not self.jfo):
            self._q_c = "full"
        else:
            self._q_c = "jfo" if self.jfo else "rupture"
        self.failures: dict[str, int] = {"active_set_not_converged": 0, "linalg_error": 0, "non_finite": 0}
        if self.jfo and params.jfo_scheme == "mass_conserving":
            self.failures.update(fill_not_converged=0, fill_negative=0)
        # The compiled solve (reynolds_kernel) where it applies and numba compiles it (`compiled` None); the
        # numpy solver is its reference (and the path of jfo, the elastic skirt and the rupture's film fraction).
        applies = not self.jfo and self.solver.compliance is None and self._q_c == "full"
        use = (_jit.COMPILED if compiled is None else compiled) and applies
        self._compiled = (
            CompiledFilmStage(self.solver, self.integrals.w_force, self.integrals.w_moment, self.integrals.w_details,
                              self.radius, self.pin_offset) if use else None
        )  # fmt: skip
        # the compiled film's counts already in failures and solver.stats
        self._synced: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)
        self.reset()

    def kernel_film(self) -> tuple[object, ...] | None:
        """The compiled film's arrays, for the integrator's kernel to call `reynolds_kernel.film_eval` on
        (None: the numpy path, asked of Python)."""
        return self._compiled.arrays if self._compiled is not None else None

    def sync(self) -> None:
        """Bring the compiled film's counts (kept in its book) into `failures` and the solver's stats."""
        ck = self._compiled
        if ck is None:
            return
        b = ck.book
        now = (b[B_CALLS], b[B_SOLVES], b[B_NOT_CONVERGED], b[B_LINALG], b[B_NON_FINITE])
        d = [int(x - y) for x, y in zip(now, self._synced, strict=True)]
        self._synced = now
        st, fl = self.solver.stats, self.failures
        st["calls"] += d[0]
        st["solves"] += d[1]
        st["not_converged"] += d[2]
        fl["active_set_not_converged"] += d[2]
        fl["linalg_error"] += d[3]
        fl["non_finite"] += d[4]

    def reset(self) -> None:
        self.solver.reset()
        if self._compiled is not None:
            self._compiled.reset()
        self.theta: FloatArray | None = self.solver.initial_theta() if self.jfo else None
        # jfo's oil balance since the reset, summed over accepted steps [m^3]: inflow - outflow - storage change,
        # and the oil that crossed the film's boundary either way (the cycle's film_mass_balance_ratio)
        self.oil_residual_m3 = 0.0
        self.oil_throughput_m3 = 0.0
        self._last_good: FilmStage = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        self._sol1_numpy: FilmSolution | None = None
        self._rates1 = (0.0, 0.0, 0.0)
        self._ends1 = (0.0, 0.0)

    @property
    def _sol1(self) -> FilmSolution | None:
        """The last good stage-1 solution (the compiled film's from its arrays)."""
        ck = self._compiled
        if ck is None:
            return self._sol1_numpy
        if ck.book[B_HAS1] == 0.0:
            return None
        return FilmSolution(
            ck.p1.copy(), np.zeros((ck.p1.size, 0)), ck.free1.copy(), ck.hn1.copy(), ck.hz1.copy(),
            solves=int(ck.book[B_SOLVES1]), converged=ck.book[B_CONVERGED1] != 0.0,
        )  # fmt: skip

    # --- state handling (jfo) ---------------------------------------------------------------------
    def state(self) -> object:
        return None if self.theta is None else self.theta.copy()

    def _theta_for(self, e_t: float, e_b: float, u: float) -> FloatArray | None:
        if self.theta is None:
            return None
        h_f = np.maximum(self.grid.film_at_nodes(e_t, e_b), self.params.film_min_thickness_m)
        return self.solver.boundary_theta(self.theta, h_f, u)

    def _solve(self, e_t: float, e_b: float, v_t: float, v_b: float, u: float, jac: bool) -> FilmSolution | None:
        try:
            sol = self.solver.solve(
                e_t, e_b, v_t, v_b, u, theta=self._theta_for(e_t, e_b, u),
                adjoint=self.integrals.w_fm if jac else None, basis=False,
            )  # fmt: skip
        except (np.linalg.LinAlgError, ValueError):
            self.failures["linalg_error"] += 1
            return None
        if not sol.converged:
            self.failures["active_set_not_converged"] += 1
        if not (
            np.all(np.isfinite(sol.pressure_pa)) and (sol.adjoint_pa is None or np.all(np.isfinite(sol.adjoint_pa)))
        ):
            self.failures["non_finite"] += 1
            return None
        return sol

    def _forces(self, sol: FilmSolution, u: float) -> tuple[float, float, float, float]:
        f, m = self.integrals.force_moment(sol.pressure_pa)
        ff, cf = self._friction(sol, u)
        return f, m, ff, friction_moment_n_m(self.radius, self.pin_offset, ff, cf)

    def _friction(self, sol: FilmSolution, u: float) -> tuple[float, float]:
        if self._q_c == "jfo" and sol.theta is not None:
            return viscous_friction(self.grid, sol, self.mu, u, sol.theta)
        if self._q_c == "rupture":
            return viscous_friction(self.grid, sol, self.mu, u, rupture_film_fraction(self.grid, sol, u))
        return viscous_friction(self.grid, sol, self.mu, u)

    def stage1(self, e_t: float, e_b: float, v_t: float, v_b: float, u: float) -> FilmStage:
        if self._compiled is not None:
            vals = self._compiled.evaluate(e_t, e_b, v_t, v_b, u, True)
            self.sync()
            return tuple(vals)  # type: ignore[return-value]
        sol = self._solve(e_t, e_b, v_t, v_b, u, True)
        if sol is None:
            return self._last_good
        f, m, ff, mf = self._forces(sol, u)
        jac = adjoint_jacobian(self.solver, sol, u)
        out = (f, m, jac[0], jac[1], jac[2], jac[3], ff, mf, jac[4], jac[5], jac[6], jac[7], jac[8], jac[9])
        if not all(math.isfinite(x) for x in out):
            self.failures["non_finite"] += 1
            return self._last_good
        self._sol1_numpy = sol
        self._rates1 = (v_t, v_b, u)
        self._ends1 = (e_t, e_b)
        self._last_good = out
        return out

    def stage2(self, e_t: float, e_b: float, v_t: float, v_b: float, u: float) -> tuple[float, float, float, float]:
        if self._compiled is not None:
            f, m, ff, mf = self._compiled.evaluate(e_t, e_b, v_t, v_b, u, False)
            self.sync()
            return f, m, ff, mf
        sol = self._solve(e_t, e_b, v_t, v_b, u, False)
        if sol is None:
            lg = self._last_good
            return lg[0], lg[1], lg[6], lg[7]
        out = self._forces(sol, u)
        if not all(math.isfinite(x) for x in out):
            self.failures["non_finite"] += 1
            lg = self._last_good
            return lg[0], lg[1], lg[6], lg[7]
        return out

    def accept(self, h_s: float, e_t: float, e_b: float, u: float) -> None:
        """A step of h_s [s] from the last stage-1 state to the ends' eccentricities (e_t, e_b) [m] and sliding
        speed u [m/s] was accepted: advance jfo's film fraction (`jfo_scheme`), and its oil balance."""
        if self.theta is None or self._sol1 is None:
            return
        solver = self.solver
        floor = self.params.film_min_thickness_m
        h_start = np.maximum(self.grid.film_at_nodes(*self._ends1), floor)
        theta_start = self._sol1.theta if self._sol1.theta is not None else self.theta
        if self.params.jfo_scheme == "mass_conserving":
            try:
                step = solver.fill_step(theta_start, h_start, e_t, e_b, u, h_s)
            except np.linalg.LinAlgError:
                self.failures["linalg_error"] += 1
                return  # the fraction stays: a lost step of the balance, counted
            if not step.converged:
                self.failures["fill_not_converged"] += 1
            self.failures["fill_negative"] += int(step.negative > 0)
            self.theta = step.theta
            storage, inflow, throughput = step.storage_m3, step.inflow_m3, step.throughput_m3
        else:
            sol = self._sol1
            v_t, v_b, u1 = self._rates1
            self.theta = np.clip(theta_start + h_s * solver.theta_rate(sol, v_t, v_b, u1), 0.0, 1.0)
            assert sol.g_vt is not None and sol.g_z is not None
            rate_in, rate_through = solver.boundary_flow(
                sol.pressure_pa, theta_start, sol.h_zf_m, sol.g_vt, sol.g_z, u1
            )
            h_end = np.maximum(self.grid.film_at_nodes(e_t, e_b), floor)
            storage = solver.oil_held_m3(self.theta, h_end) - solver.oil_held_m3(theta_start, h_start)
            inflow, throughput = h_s * rate_in, h_s * rate_through
        self.oil_residual_m3 += inflow - storage
        self.oil_throughput_m3 += throughput

    def details(self) -> FilmDetails:
        """Outputs of the last stage-1 solution (the compiled film's summed in its kernel)."""
        ck = self._compiled
        if ck is not None:
            if ck.book[B_HAS1] == 0.0:
                return FilmDetails(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0)
            d = ck.book[B_LOAD_THRUST : B_PAD_M_ANTI + 1].tolist()
            return FilmDetails(
                d[0], d[1], float(ck.book[B_FF1]), float(ck.book[B_CF1]), d[2], d[3], int(ck.book[B_SOLVES1]),
                (d[4], d[5]), (d[6], d[7]), 0.0, math.nan, self.oil_residual_m3, self.oil_throughput_m3,
            )  # fmt: skip
        sol = self._sol1
        if sol is None:
            return FilmDetails(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0)
        p = sol.pressure_pa
        ff, cf = self._friction(sol, self._rates1[2])
        floor = float(np.dot(self.grid.weight, sol.h_f_m <= self.params.film_min_thickness_m) / self.grid.weight.sum())
        pads = (p @ self.integrals.w_pads).tolist()
        defl, film_min = 0.0, math.nan
        if sol.deflection_m is not None:
            defl = float(sol.deflection_m.max())
            film_min = float((self.grid.film_at_nodes(*self._ends1) + sol.deflection_m).min())
        return FilmDetails(
            float(p @ self.integrals.w_thrust),
            float(p @ self.integrals.w_anti),
            ff,
            cf,
            float(p.max()),
            floor,
            sol.solves,
            (pads[0], pads[1]),
            (pads[2], pads[3]),
            defl,
            film_min,
            self.oil_residual_m3,
            self.oil_throughput_m3,
        )
