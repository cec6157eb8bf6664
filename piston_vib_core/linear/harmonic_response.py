"""Exact response of a linear DOF to a piecewise-harmonic force: no sampling, jumps exact.

A `PiecewiseHarmonicForce` is, on each of a few contiguous intervals of one period tau, a finite
trigonometric sum F(t) = sum_k a_k cos(k w t) + b_k sin(k w t) (k = 0..K, w its base angular
frequency), and repeats with period tau. It may jump between intervals. The source's step
excitation is one (`models.seed.step_forces`): on the first half period F0 lambda sin(w t)
laterally (sin phi = lambda sin theta exactly) and F0 cos(phi(t)) axially (an even cosine
series, summed to rounding), 0 on the second half.

For such a force m x'' + c x' + k x = F has a closed-form solution. In modal coordinates
q_i' = l_i q_i + beta_i F (l_i the eigenvalues, x = q_1 + q_2, v = l_1 q_1 + l_2 q_2) each
harmonic e^{i nu u} contributes over an interval of length h exactly
    int_s^t e^{l (t - u)} e^{i nu u} du = e^{i nu t} h phi1((l - i nu) h),  phi1(z) = (e^z - 1) / z,
which never overflows for a stable system (Re(l) <= 0). The periodic steady state per mode is
q_i(t0) = r_i / (1 - e^{l_i tau}) = -r_i / expm1(l_i tau), r_i the response over one period from
rest: written with expm1, it keeps full precision for the seed's lateral DOF, whose slow
eigenvalue (-1.8e-4 1/s) makes 1 - e^{l tau} = 1.8e-5 and a matrix form I - Phi(tau) lose five
digits. Systems with (nearly) equal eigenvalues (critical damping +-10 %, or no damping and no
stiffness) have no usable modal form; they use the state form instead: the exact `linear_sdof`
transition for the free part and, per harmonic, int_0^h e^{(A - i nu) q} dq b from an augmented
matrix exponential (scipy.linalg.expm, batched over the times).

Exact Fourier coefficients of the force (the source's eq 33-34) come from the same integrals
with l = 0 (`fourier_coefficients`).

Why by hand: no library solves a linear ODE under a discontinuous periodic force exactly
(solve_ivp / lsim sample or step it; the seed's stiff lateral DOF, zeta 1.4e4, defeats them).
Cost for the source's case, both DOFs at 2000 times: 5 ms (the sampled periodic_steady_state:
2 ms, but 8 % of the x swing off in its mean).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import expm

from piston_vib_core.docstrings import SOURCE_PAPER, cites
from piston_vib_core.linear.linear_sdof import Discretizer, SecondOrderSystem

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]


@dataclass(frozen=True)
class HarmonicPiece:
    """F(t) = sum_k cos_n[k] cos(k w t) + sin_n[k] sin(k w t) for start_s <= t < end_s.

    Parameters
    ----------
    start_s : float
        Start of the piece [s] (included).
    end_s : float
        End of the piece [s] (excluded), > start_s.
    cos_n : tuple of float
        Cosine amplitudes a_k [N], k = 0, 1, ... (w: the force's `omega_rad_s`).
    sin_n : tuple of float, default ()
        Sine amplitudes b_k [N] (missing ones are 0).
    """

    start_s: float
    end_s: float
    cos_n: tuple[float, ...]
    sin_n: tuple[float, ...] = ()

    def coefficients(self) -> tuple[FloatArray, FloatArray]:
        """(a_k, b_k) of equal length (missing sine terms are 0)."""
        a = np.asarray(self.cos_n, dtype=float)
        b = np.zeros(a.size) if not self.sin_n else np.asarray(self.sin_n, dtype=float)
        size = max(a.size, b.size)
        return np.pad(a, (0, size - a.size)), np.pad(b, (0, size - b.size))


@cites(SOURCE_PAPER)
@dataclass(frozen=True)
class PiecewiseHarmonicForce:
    """A tau-periodic force made of `HarmonicPiece`s that tile [t0, t0 + period_s); it may jump between pieces.

    Parameters
    ----------
    period_s : float
        The period tau [s], finite and > 0.
    omega_rad_s : float
        The pieces' base angular frequency w [rad/s] (the harmonics are k w).
    pieces : tuple of HarmonicPiece
        Contiguous pieces spanning exactly one period, in time order.

    Raises
    ------
    ValueError
        A period that is not finite and > 0, no pieces, gaps, empty pieces, or a span other than one period.
    """

    period_s: float
    omega_rad_s: float
    pieces: tuple[HarmonicPiece, ...]

    def __post_init__(self) -> None:
        if not (math.isfinite(self.period_s) and self.period_s > 0 and math.isfinite(self.omega_rad_s)):
            raise ValueError("period_s must be finite and > 0, omega_rad_s finite")
        if not self.pieces:
            raise ValueError("a piecewise force needs at least one piece")
        for a, b in zip(self.pieces, self.pieces[1:], strict=False):
            if a.end_s != b.start_s:
                raise ValueError(
                    f"pieces must be contiguous: one ends at {a.end_s!r}, the next starts at {b.start_s!r}"
                )
        for piece in self.pieces:
            if not piece.end_s > piece.start_s:
                raise ValueError(f"empty piece [{piece.start_s!r}, {piece.end_s!r})")
        span = self.pieces[-1].end_s - self.pieces[0].start_s
        if not math.isclose(span, self.period_s, rel_tol=1e-12):
            raise ValueError(f"the pieces span {span!r} s, not one period {self.period_s!r} s")

    @property
    def start_s(self) -> float:
        return self.pieces[0].start_s

    def _locate(self, t: FloatArray) -> tuple[NDArray[np.intp], FloatArray]:
        """(piece index, time reduced to the first period) of each t (right limit at the edges)."""
        t0 = self.start_s
        periods = np.floor((t - t0) / self.period_s)
        u = t - periods * self.period_s
        edges = np.array([p.end_s for p in self.pieces[:-1]])
        return np.searchsorted(edges, u, side="right").astype(np.intp), u

    def __call__(self, t_s: ArrayLike) -> FloatArray:
        """F at times t [N] (the periodic extension; at a jump the value after it)."""
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        index, u = self._locate(t)
        out = np.zeros(t.size)
        for i, piece in enumerate(self.pieces):
            sel = index == i
            if sel.any():
                a, b = piece.coefficients()
                arg = np.outer(u[sel], np.arange(a.size) * self.omega_rad_s)
                out[sel] = np.cos(arg) @ a + np.sin(arg) @ b
        return out

    def fourier_coefficients(self, harmonics: int) -> tuple[FloatArray, FloatArray]:
        """Exact (a_j, b_j), j = 0..harmonics, of the source's eq 33-34 (b_0 = 0)."""
        if harmonics < 0:
            raise ValueError("harmonics must be >= 0")
        big_w = 2.0 * math.pi / self.period_s
        j = np.arange(harmonics + 1)
        c = np.zeros(harmonics + 1, dtype=complex)  # (2/tau) int F e^{-i j W t} dt
        for piece in self.pieces:
            for nu_force, amp in _exponentials(piece, self.omega_rad_s):
                nu = nu_force - j * big_w
                c += amp * _exp_integral(0.0, nu, piece.start_s, piece.end_s)
        c *= 2.0 / self.period_s
        return c.real.copy(), -c.imag


def _exponentials(piece: HarmonicPiece, omega: float) -> list[tuple[float, complex]]:
    """The piece's force as sum of amp e^{i nu t}: a cos + b sin = Re((a - i b) e^{i k w t})."""
    a, b = piece.coefficients()
    out: list[tuple[float, complex]] = []
    for k in range(a.size):
        if a[k] == 0.0 and b[k] == 0.0:
            continue
        if k == 0:
            out.append((0.0, complex(a[0])))
            continue
        amp = 0.5 * complex(a[k], -b[k])
        out.append((k * omega, amp))
        out.append((-k * omega, amp.conjugate()))
    return out


def _phi1(z: NDArray[np.complex128]) -> NDArray[np.complex128]:
    """(e^z - 1) / z for complex z, 1 at z = 0 (numpy's complex expm1 has no cancellation)."""
    z = np.asarray(z, dtype=complex)
    out = np.ones(z.shape, dtype=complex)
    nz = z != 0
    out[nz] = np.expm1(z[nz]) / z[nz]
    return out


def _exp_integral(lam: complex, nu: ArrayLike, s: ArrayLike, t: ArrayLike) -> NDArray[np.complex128]:
    """int_s^t e^{lam (t - u)} e^{i nu u} du = e^{i nu t} h phi1((lam - i nu) h), h = t - s."""
    nu_a = np.asarray(nu, dtype=float)
    h = np.asarray(t, dtype=float) - np.asarray(s, dtype=float)
    return np.exp(1j * nu_a * np.asarray(t, dtype=float)) * h * _phi1((lam - 1j * nu_a) * h)


class _Modal:
    """Modal coordinates of m x'' + c x' + k x = F with distinct eigenvalues."""

    def __init__(self, system: SecondOrderSystem):
        l1, l2 = system.eigenvalues()
        self.lam = np.array([l1, l2], dtype=complex)
        d = l2 - l1
        self.w = np.array([[l2, -1.0], [-l1, 1.0]], dtype=complex) / d  # V^-1, V = [[1, 1], [l1, l2]]
        self.beta = self.w @ np.array([0.0, 1.0 / system.mass_kg])

    def to_modal(self, x: float, v: float) -> ComplexArray:
        return np.asarray(self.w @ np.array([x, v], dtype=complex))

    def forced(self, piece: HarmonicPiece, omega: float, s: float, t: FloatArray) -> ComplexArray:
        """(2, len(t)): each mode's response over [s, t] to the piece's force, from q = 0."""
        out = np.zeros((2, t.size), dtype=complex)
        for nu, amp in _exponentials(piece, omega):
            for i in range(2):
                out[i] += amp * _exp_integral(complex(self.lam[i]), nu, s, t)
        return out * self.beta[:, None]

    def free(self, q: ComplexArray, h: FloatArray) -> ComplexArray:
        return np.exp(np.outer(self.lam, h)) * q[:, None]


def _forced_state(system: SecondOrderSystem, piece: HarmonicPiece, omega: float, s: float, t: FloatArray) -> FloatArray:
    """(2, len(t)): [x, v] at t from rest at s under the piece's force, in the state form.

    Each harmonic amp e^{i nu u} gives amp e^{i nu t} int_0^h e^{(A - i nu) q} dq b, h = t - s,
    the top-right block of expm([[(A - i nu) h, b h], [0, 0]]) (exact for any A: critical
    damping, no stiffness, resonance), evaluated for all t in one batched expm.
    """
    a_mat = system.state_matrix.astype(complex)
    b_vec = system.input_vector.astype(complex)
    h = t - s
    out = np.zeros((2, t.size))
    for nu, amp in _exponentials(piece, omega):
        aug = np.zeros((t.size, 3, 3), dtype=complex)
        aug[:, :2, :2] = (a_mat - 1j * nu * np.eye(2))[None] * h[:, None, None]
        aug[:, :2, 2] = b_vec[None] * h[:, None]
        block = expm(aug)[:, :2, 2]
        out += (amp * np.exp(1j * nu * t)[:, None] * block).real.T
    return out


class HarmonicResponse:
    """Exact response of `system` to a `PiecewiseHarmonicForce` (see the module docstring)."""

    def __init__(self, system: SecondOrderSystem, force: PiecewiseHarmonicForce):
        self.system = system
        self.force = force
        disc = Discretizer(system)
        self._modal = _Modal(system) if disc.separated else None
        self._disc = disc

    # --- one piece: state at its start -> states at times t within it -----------------------
    def _advance(self, piece: HarmonicPiece, z: tuple[float, float], s: float, t: FloatArray) -> FloatArray:
        """(2, len(t)) states [x, v] at t (s <= t <= piece end, times in the first period)."""
        omega = self.force.omega_rad_s
        if self._modal is not None:
            md = self._modal
            q = md.free(md.to_modal(*z), t - s) + md.forced(piece, omega, s, t)
            x = (q[0] + q[1]).real
            v = (md.lam[0] * q[0] + md.lam[1] * q[1]).real
            return np.vstack([x, v])
        forced = _forced_state(self.system, piece, omega, s, t)
        tr = self._disc(t - s)
        x0, v0 = z
        return np.vstack([tr.p11 * x0 + tr.p12 * v0 + forced[0], tr.p21 * x0 + tr.p22 * v0 + forced[1]])

    def _period_end(self, z: tuple[float, float]) -> tuple[float, float]:
        for piece in self.force.pieces:
            end = self._advance(piece, z, piece.start_s, np.array([piece.end_s]))
            z = (float(end[0, 0]), float(end[1, 0]))
        return z

    def periodic_start(self) -> tuple[float, float]:
        """(x [m], v [m/s]) at the period's start in the periodic steady state."""
        r = self._period_end((0.0, 0.0))
        tau = self.force.period_s
        if self._modal is not None:
            md = self._modal
            denom = -np.expm1(md.lam * tau)  # 1 - e^{l tau}
            if np.any(np.abs(denom) < 1e-14):
                raise ValueError("no periodic steady state: a mode does not decay over the period (k = 0 or undamped)")
            q0 = md.to_modal(*r) / denom
            return float((q0[0] + q0[1]).real), float((md.lam[0] * q0[0] + md.lam[1] * q0[1]).real)
        tr = self._disc(np.array([tau]))
        phi = np.array([[tr.p11[0], tr.p12[0]], [tr.p21[0], tr.p22[0]]])
        try:
            z0 = np.linalg.solve(np.eye(2) - phi, np.array(r))
        except np.linalg.LinAlgError:
            raise ValueError("no periodic steady state: the system does not decay over the period") from None
        return float(z0[0]), float(z0[1])

    def response(
        self, t_s: ArrayLike, x0_m: float = 0.0, v0_m_per_s: float = 0.0, start_s: float | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """(x, v) at the non-decreasing times t_s >= start, from (x0, v0) at `start` (default t_s[0]).

        The start must lie on a period boundary of the force (t0 + n tau) or the force's start.
        """
        t = np.asarray(t_s, dtype=float).reshape(-1)
        if t.size == 0:
            return np.empty(0), np.empty(0)
        if not np.isfinite(t).all() or np.any(np.diff(t) < 0):
            raise ValueError("t_s must be finite and non-decreasing")
        tau, t0 = self.force.period_s, self.force.start_s
        begin = float(t[0]) if start_s is None else float(start_s)
        n0 = (begin - t0) / tau
        if not math.isclose(n0, round(n0), rel_tol=0.0, abs_tol=1e-9):
            raise ValueError(f"the response must start on a period boundary of the force, not at {begin!r} s")
        if t[0] < begin:
            raise ValueError("t_s must not precede the start")
        x = np.empty(t.size)
        v = np.empty(t.size)
        z = (float(x0_m), float(v0_m_per_s))
        period_index = round(n0)
        last = math.floor((t[-1] - t0) / tau)
        done = 0
        while period_index <= last and done < t.size:
            base = t0 + period_index * tau
            for piece in self.force.pieces:
                hi = base + (piece.end_s - t0)
                stop = int(np.searchsorted(t, hi, side="left"))
                if stop > done:
                    states = self._advance(piece, z, piece.start_s, t[done:stop] - base + t0)
                    x[done:stop], v[done:stop] = states
                    done = stop
                end = self._advance(piece, z, piece.start_s, np.array([piece.end_s]))
                z = (float(end[0, 0]), float(end[1, 0]))
            period_index += 1
        return x, v

    def periodic(self, t_s: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """(x, v) of the periodic steady state at times t_s (any times, non-decreasing)."""
        t = np.asarray(t_s, dtype=float).reshape(-1)
        x0, v0 = self.periodic_start()
        if t.size == 0:
            return np.empty(0), np.empty(0)
        tau, t0 = self.force.period_s, self.force.start_s
        start = t0 + math.floor((float(t[0]) - t0) / tau) * tau
        return self.response(t, x0, v0, start_s=start)


@cites(SOURCE_PAPER)
def periodic_response(
    system: SecondOrderSystem, force: PiecewiseHarmonicForce, t_s: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """The exact periodic steady state of one DOF under a piecewise-harmonic force (no sampling, jumps exact).

    Parameters
    ----------
    system : SecondOrderSystem
        The degree of freedom (m, c, k).
    force : PiecewiseHarmonicForce
        The periodic force (e.g. the source's step, `models.seed.step_forces`).
    t_s : array_like, shape (n,)
        Times [s], non-decreasing, anywhere on the periodic extension.

    Returns
    -------
    x : ndarray, shape (n,)
        Displacement [m] at `t_s`.
    v : ndarray, shape (n,)
        Velocity [m/s] at `t_s`.

    Raises
    ------
    ValueError
        Non-finite or decreasing times, or a system with no periodic steady state (a mode that does not
        decay over the period: k = 0 or undamped).
    """
    return HarmonicResponse(system, force).periodic(t_s)


def response_from_rest(
    system: SecondOrderSystem, force: PiecewiseHarmonicForce, t_s: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """(x [m], v [m/s]) at t_s from rest at the force's start (t_s[0] >= force.start_s)."""
    return HarmonicResponse(system, force).response(t_s, start_s=force.start_s)
