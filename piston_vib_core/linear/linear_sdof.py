"""Exact time-domain solution of one linear degree of freedom, m x'' + c x' + k x = f(t).

State z = [x, v]. Between two samples the force is held constant (`hold="zoh"`) or linear
(`hold="foh"`), so each step is solved exactly by the state transition
    z(t + h) = Phi(h) z(t) + Gamma0(h) f_k + Gamma1(h) (f_{k+1} - f_k) / h,
    Phi = expm(A h), Gamma0 = int_0^h expm(A s) ds b, Gamma1 = int_0^h expm(A s) (h - s) ds b.
There is no truncation error: for a force that is really piecewise constant (a square wave
sampled at its switching times) or piecewise linear, the result is the exact solution.

How the coefficients are computed, per step and vectorised over steps of any length:
- |lambda| h <= 0.5: Taylor series of the augmented exponential (20 terms; exact to rounding,
  no cancellation for tiny steps, any damping including critical);
- eigenvalues well apart: modal form with phi-functions (expm1-based), which stays accurate for
  stiff systems (the seed's lateral DOF has zeta ~ 1.4e4, eigenvalues 5 orders apart);
- eigenvalues close together and a long step: the Taylor series on h / 2^p, squared p times.

The recursion over many samples is a unit lower-triangular banded linear system (bandwidth 3),
solved in one LAPACK call (dtbtrs): that is the same arithmetic as the sample-by-sample loop,
in compiled code, so a million samples take tens of milliseconds. With uniform steps and
well-separated eigenvalues it is cheaper still in modal coordinates, q_i <- mu_i q_i + g_i with
mu_i = exp(lambda_i h): one first-order IIR filter per mode (scipy.signal.lfilter; a single
complex one for an underdamped pair, whose second mode is the conjugate).
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import lapack
from scipy.signal import lfilter

from piston_vib_core.docstrings import SOURCE_PAPER, cites

FloatArray = NDArray[np.float64]

HOLDS = ("zoh", "foh")
_TAYLOR_TERMS = 20
_TAYLOR_RADIUS = 0.5
_MODAL_SEPARATION = 0.1
# Steps equal to within this relative tolerance share one set of coefficients: float
# timestamps (t = k * dt) carry that much rounding, far below any physical time scale.
_UNIFORM_RTOL = 1e-9
# Below this many uniform steps the banded solve is as fast and avoids the modal transform.
_MODAL_MIN_BATCH = 64


@cites(SOURCE_PAPER)
@dataclass(frozen=True)
class SecondOrderSystem:
    """One linear degree of freedom, m x'' + c x' + k x = f (each DOF of the source's eq 32).

    Parameters
    ----------
    mass_kg : float
        m [kg], finite and > 0.
    damping_n_s_per_m : float
        c [N s/m], finite and >= 0.
    stiffness_n_per_m : float
        k [N/m], finite and >= 0 (0: no restoring force).

    Raises
    ------
    ValueError
        A value that is not finite or out of its range, naming the field.
    """

    mass_kg: float
    damping_n_s_per_m: float
    stiffness_n_per_m: float

    def __post_init__(self) -> None:
        for name, low_ok in (("mass_kg", False), ("damping_n_s_per_m", True), ("stiffness_n_per_m", True)):
            value = float(getattr(self, name))
            if not math.isfinite(value) or value < 0 or (value == 0 and not low_ok):
                raise ValueError(f"{name}={value!r}: must be finite and {'>= 0' if low_ok else '> 0'}")
            object.__setattr__(self, name, value)

    @property
    def natural_frequency_rad_s(self) -> float:
        return math.sqrt(self.stiffness_n_per_m / self.mass_kg)

    @property
    def damping_ratio(self) -> float:
        """c / (2 sqrt(k m)); inf when k = 0."""
        k, m, c = self.stiffness_n_per_m, self.mass_kg, self.damping_n_s_per_m
        return c / (2.0 * math.sqrt(k * m)) if k > 0 else math.inf

    @property
    def state_matrix(self) -> FloatArray:
        m = self.mass_kg
        return np.array([[0.0, 1.0], [-self.stiffness_n_per_m / m, -self.damping_n_s_per_m / m]])

    @property
    def input_vector(self) -> FloatArray:
        return np.array([0.0, 1.0 / self.mass_kg])

    def eigenvalues(self) -> tuple[complex, complex]:
        """(lambda_1, lambda_2), computed without cancellation (lambda_1 lambda_2 = k/m)."""
        m = self.mass_kg
        s = -self.damping_n_s_per_m / (2 * m)
        disc = s * s - self.stiffness_n_per_m / m
        if disc >= 0:
            big = s - math.sqrt(disc)  # the more negative root, no cancellation
            if big == 0.0:
                return 0j, 0j
            return complex(self.stiffness_n_per_m / m / big), complex(big)
        wd = math.sqrt(-disc)
        return complex(s, wd), complex(s, -wd)


@dataclass
class Transition:
    """Per-step coefficients, each an array over the steps: Phi (2x2), Gamma0, Gamma1 (2)."""

    p11: FloatArray
    p12: FloatArray
    p21: FloatArray
    p22: FloatArray
    g0x: FloatArray
    g0v: FloatArray
    g1x: FloatArray
    g1v: FloatArray

    def take(self, index: NDArray[np.intp] | slice) -> Transition:
        return Transition(*(getattr(self, f)[index] for f in _TRANSITION_FIELDS))

    def put(self, index: NDArray[np.intp], other: Transition) -> None:
        for f in _TRANSITION_FIELDS:
            getattr(self, f)[index] = getattr(other, f)


_TRANSITION_FIELDS = ("p11", "p12", "p21", "p22", "g0x", "g0v", "g1x", "g1v")


def _taylor_coefficients(system: SecondOrderSystem) -> FloatArray:
    """(terms, 8): coefficient of h^n in Phi (4), Gamma0 / h (2), Gamma1 / h^2 (2)."""
    a = system.state_matrix
    b = system.input_vector
    out = np.zeros((_TAYLOR_TERMS, 8))
    power = np.eye(2)
    for n in range(_TAYLOR_TERMS):
        out[n, :4] = power.ravel() / math.factorial(n)
        ab = power @ b
        out[n, 4:6] = ab / math.factorial(n + 1)
        out[n, 6:8] = ab / math.factorial(n + 2)
        power = power @ a
    return out


def _terms_needed(rho_max: float) -> int:
    """Taylor terms K with rho^K / K! below 1e-17 (rho <= 0.5 needs at most 16)."""
    k, term = 1, rho_max
    while term > 1e-17 and k < _TAYLOR_TERMS:
        k += 1
        term *= rho_max / k
    return k + 1


def _taylor(coeffs: FloatArray, h: FloatArray, rho_max: float) -> Transition:
    terms = _terms_needed(rho_max)
    acc = np.empty((8, h.size))
    acc[:] = coeffs[terms - 1][:, None]
    for n in range(terms - 2, -1, -1):  # Horner in h, rows contiguous
        np.multiply(acc, h, out=acc)
        acc += coeffs[n][:, None]
    acc[4:6] *= h
    acc[6:8] *= h * h
    return Transition(*acc)


def _square(tr: Transition, h: FloatArray) -> Transition:
    """Coefficients for a step of 2h from those of a step h."""
    p11 = tr.p11 * tr.p11 + tr.p12 * tr.p21
    p12 = tr.p11 * tr.p12 + tr.p12 * tr.p22
    p21 = tr.p21 * tr.p11 + tr.p22 * tr.p21
    p22 = tr.p21 * tr.p12 + tr.p22 * tr.p22
    g0x = tr.p11 * tr.g0x + tr.p12 * tr.g0v + tr.g0x
    g0v = tr.p21 * tr.g0x + tr.p22 * tr.g0v + tr.g0v
    g1x = tr.p11 * tr.g1x + tr.p12 * tr.g1v + h * tr.g0x + tr.g1x
    g1v = tr.p21 * tr.g1x + tr.p22 * tr.g1v + h * tr.g0v + tr.g1v
    return Transition(p11, p12, p21, p22, g0x, g0v, g1x, g1v)


def _phi12(z: NDArray[Any]) -> tuple[NDArray[Any], NDArray[Any]]:
    """phi1(z) = (e^z - 1)/z and phi2(z) = (e^z - 1 - z)/z^2, accurate for all z (real or complex)."""
    small = np.abs(z) < 0.5
    if small.all():
        return _phi12_series(z)
    if not small.any():
        e = np.expm1(z)
        return e / z, (e - z) / (z * z)
    phi1 = np.empty_like(z)
    phi2 = np.empty_like(z)
    phi1[small], phi2[small] = _phi12_series(z[small])
    zb = z[~small]
    e = np.expm1(zb)
    phi1[~small] = e / zb
    phi2[~small] = (e - zb) / (zb * zb)
    return phi1, phi2


def _phi12_series(zs: NDArray[Any]) -> tuple[NDArray[Any], NDArray[Any]]:
    s1 = np.zeros_like(zs)
    s2 = np.zeros_like(zs)
    terms = _terms_needed(float(np.abs(zs).max(initial=0.0)))
    for n in range(terms, -1, -1):  # sum z^n/(n+1)! and z^n/(n+2)! by Horner
        s1 = s1 * zs + 1.0 / math.factorial(n + 1)
        s2 = s2 * zs + 1.0 / math.factorial(n + 2)
    return s1, s2


def _modal(system: SecondOrderSystem, h: FloatArray) -> Transition:
    l1, l2 = system.eigenvalues()
    inv_m = 1.0 / system.mass_kg
    if l1.imag == 0.0:  # overdamped: real arithmetic is enough and twice as fast
        l1, l2 = l1.real, l2.real
        hc = h
    else:
        hc = h.astype(np.complex128)
    e1, e2 = np.exp(l1 * hc), np.exp(l2 * hc)
    f1a, f2a = _phi12(l1 * hc)
    f1b, f2b = _phi12(l2 * hc)
    p1, p2 = hc * f1a, hc * f1b  # int_0^h e^{lambda s} ds
    q1, q2 = hc * hc * f2a, hc * hc * f2b  # int_0^h e^{lambda s} (h - s) ds
    d = l2 - l1
    return Transition(
        p11=np.real((l2 * e1 - l1 * e2) / d),
        p12=np.real((e2 - e1) / d),
        p21=np.real(l1 * l2 * (e1 - e2) / d),
        p22=np.real((l2 * e2 - l1 * e1) / d),
        g0x=np.real((p2 - p1) / d) * inv_m,
        g0v=np.real((l2 * p2 - l1 * p1) / d) * inv_m,
        g1x=np.real((q2 - q1) / d) * inv_m,
        g1v=np.real((l2 * q2 - l1 * q1) / d) * inv_m,
    )


def _cexpm1(z: complex) -> complex:
    """e^z - 1 without cancellation: Re = expm1(x) cos y - 2 sin^2(y/2), Im = e^x sin y."""
    x, y = z.real, z.imag
    return complex(math.expm1(x) * math.cos(y) - 2.0 * math.sin(0.5 * y) ** 2, math.exp(x) * math.sin(y))


def _phi12_scalar(z: complex) -> tuple[complex, complex]:
    if abs(z) < 0.5:
        s1 = s2 = 0j
        for n in range(_terms_needed(abs(z)), -1, -1):
            s1 = s1 * z + _INV_FACT[n + 1]
            s2 = s2 * z + _INV_FACT[n + 2]
        return s1, s2
    e = _cexpm1(z)
    return e / z, (e - z) / (z * z)


_INV_FACT = [1.0 / math.factorial(n) for n in range(_TAYLOR_TERMS + 3)]

Coefficients = tuple[float, float, float, float, float, float, float, float]


class Discretizer:
    """Computes `Transition`s of one system for arrays of step lengths [s].

    `scalar(h)` does the same for one step in plain Python floats: the single-sample hot path
    of a live node, where numpy's per-call overhead would dominate.
    """

    def __init__(self, system: SecondOrderSystem):
        self.system = system
        self._taylor = _taylor_coefficients(system)
        self._taylor_rows = [tuple(float(c) for c in row) for row in self._taylor]
        l1, l2 = system.eigenvalues()
        self._l1, self._l2 = l1, l2
        self._lam = max(abs(l1), abs(l2))
        self.separated = self._lam > 0 and abs(l1 - l2) >= _MODAL_SEPARATION * self._lam

    def scalar(self, h: float) -> Coefficients:
        """(p11, p12, p21, p22, g0x, g0v, g1x, g1v) for one step of h seconds."""
        rho = h * self._lam
        if rho <= _TAYLOR_RADIUS:
            rows = self._taylor_rows
            terms = _terms_needed(rho)
            a0, a1, a2, a3, a4, a5, a6, a7 = rows[terms - 1]
            for n in range(terms - 2, -1, -1):  # Horner, unrolled: this is per-sample Python
                c0, c1, c2, c3, c4, c5, c6, c7 = rows[n]
                a0, a1, a2, a3 = a0 * h + c0, a1 * h + c1, a2 * h + c2, a3 * h + c3
                a4, a5, a6, a7 = a4 * h + c4, a5 * h + c5, a6 * h + c6, a7 * h + c7
            hh = h * h
            return (a0, a1, a2, a3, a4 * h, a5 * h, a6 * hh, a7 * hh)
        if not self.separated:
            tr = self(np.array([h]))
            return tuple(float(getattr(tr, f)[0]) for f in _TRANSITION_FIELDS)  # type: ignore[return-value]
        l1, l2 = self._l1, self._l2
        inv_m = 1.0 / self.system.mass_kg
        e1, e2 = cmath.exp(l1 * h), cmath.exp(l2 * h)
        f1a, f2a = _phi12_scalar(l1 * h)
        f1b, f2b = _phi12_scalar(l2 * h)
        p1, p2 = h * f1a, h * f1b
        q1, q2 = h * h * f2a, h * h * f2b
        d = l2 - l1
        return (
            ((l2 * e1 - l1 * e2) / d).real,
            ((e2 - e1) / d).real,
            (l1 * l2 * (e1 - e2) / d).real,
            ((l2 * e2 - l1 * e1) / d).real,
            ((p2 - p1) / d).real * inv_m,
            ((l2 * p2 - l1 * p1) / d).real * inv_m,
            ((q2 - q1) / d).real * inv_m,
            ((l2 * q2 - l1 * q1) / d).real * inv_m,
        )

    def __call__(self, h: ArrayLike) -> Transition:
        h = np.ascontiguousarray(h, dtype=float).reshape(-1)
        rho = h * self._lam
        small = rho <= _TAYLOR_RADIUS
        if small.all():
            return _taylor(self._taylor, h, float(rho.max(initial=0.0)))
        out = Transition(*(np.empty(h.size) for _ in _TRANSITION_FIELDS))
        idx_small = np.flatnonzero(small)
        if idx_small.size:
            out.put(idx_small, _taylor(self._taylor, h[idx_small], _TAYLOR_RADIUS))
        idx_big = np.flatnonzero(~small)
        if self.separated:
            out.put(idx_big, _modal(self.system, h[idx_big]))
            return out
        # Close eigenvalues, long steps: Taylor on h / 2^p, then p squarings.
        powers = np.ceil(np.log2(rho[idx_big] / _TAYLOR_RADIUS)).astype(int)
        for p in np.unique(powers):
            sel = idx_big[powers == p]
            hs = h[sel] / 2.0**p
            tr = _taylor(self._taylor, hs, _TAYLOR_RADIUS)
            for _ in range(p):
                tr = _square(tr, hs)
                hs = hs * 2.0
            out.put(sel, tr)
        return out


def _propagate(tr: Transition, rx: FloatArray, rv: FloatArray, x0: float, v0: float) -> tuple[FloatArray, FloatArray]:
    """z_i = Phi_i z_{i-1} + r_i for i = 1..n, z_0 = (x0, v0); returns x_1..n, v_1..n."""
    n = rx.size
    if n == 1:
        return (
            np.array([tr.p11[0] * x0 + tr.p12[0] * v0 + rx[0]]),
            np.array([tr.p21[0] * x0 + tr.p22[0] * v0 + rv[0]]),
        )
    rhs = np.empty(2 * n)
    rhs[0::2] = rx
    rhs[1::2] = rv
    rhs[0] += tr.p11[0] * x0 + tr.p12[0] * v0
    rhs[1] += tr.p21[0] * x0 + tr.p22[0] * v0
    # Unit lower-triangular band: ab[d, j] = M[j + d, j]; unknowns ordered x1, v1, x2, v2, ...
    ab = np.zeros((4, 2 * n), order="F")
    ab[0] = 1.0
    ab[2, 0 : 2 * n - 2 : 2] = -tr.p11[1:]
    ab[3, 0 : 2 * n - 2 : 2] = -tr.p21[1:]
    ab[1, 1 : 2 * n - 2 : 2] = -tr.p12[1:]
    ab[2, 1 : 2 * n - 2 : 2] = -tr.p22[1:]
    sol, info = lapack.dtbtrs(ab, rhs, uplo="L", diag="U", overwrite_b=1)
    if info != 0:  # pragma: no cover - unit diagonal cannot be singular
        raise RuntimeError(f"dtbtrs failed with info={info}")
    sol = sol.reshape(-1)
    return sol[0::2].copy(), sol[1::2].copy()


class _ModalFilter:
    """Uniform-step recursion in modal coordinates (needs distinct, well-separated eigenvalues)."""

    def __init__(self, system: SecondOrderSystem, tr: Transition, h: float):
        l1, l2 = system.eigenvalues()
        self.conjugate = l1.imag != 0.0
        lam = np.array([l1, l2]) if self.conjugate else np.array([l1.real, l2.real])
        self.lam = lam
        self.h = h
        self.mu = np.exp(lam * h)
        d = lam[1] - lam[0]
        # W = V^-1 for V = [[1, 1], [l1, l2]]: modal weights of the state and input vectors.
        self.w = np.array([[lam[1], -1.0], [-lam[0], 1.0]]) / d
        self.g0 = self.w @ np.array([tr.g0x[0], tr.g0v[0]])
        self.g1 = self.w @ np.array([tr.g1x[0], tr.g1v[0]])

    def run(self, f: FloatArray, f_last: float, linear: bool, x0: float, v0: float) -> tuple[FloatArray, FloatArray]:
        """Modal forcing g_k = alpha f_{k-1} + beta f_k is a 2-tap FIR: one lfilter does FIR and IIR.

        Hold: g = G0 f_{k-1} (zoh) or G0 f_{k-1} + G1 (f_k - f_{k-1}) / h (foh), in modal weights.
        """
        q0 = self.w @ np.array([x0, v0])
        modes = 1 if self.conjugate else 2
        q = []
        for i in range(modes):
            beta = self.g1[i] / self.h if linear else 0.0 * self.g0[i]
            alpha = self.g0[i] - beta
            zi = [alpha * f_last + self.mu[i] * q0[i]]  # transposed direct form II state
            y, _ = lfilter([beta, alpha], [1.0, -self.mu[i]], f, zi=zi)
            q.append(y)
        if self.conjugate:
            qr, qi = q[0].real, q[0].imag
            lr, li = self.lam[0].real, self.lam[0].imag
            return 2.0 * qr, 2.0 * (lr * qr - li * qi)
        return q[0] + q[1], self.lam[0] * q[0] + self.lam[1] * q[1]


class StreamingSolver:
    """The exact solver fed sample by sample or in arrays; the state carries across calls.

    `process(t, f)` takes sample times [s] (non-decreasing, also against the previous call) and
    forces [N], and returns (x [m], v [m/s]) at those times. The very first sample only sets the
    start: its output is the initial state. Splitting a stream into calls of any sizes gives the
    same result as one call (to rounding).

    Parameters
    ----------
    system : SecondOrderSystem
        The degree of freedom (m, c, k).
    hold : {"zoh", "foh"}, default "zoh"
        The force between samples: held at the earlier sample's value ("zoh") or linear ("foh").
    x0_m : float, default 0.0
        Displacement at the first sample [m].
    v0_m_per_s : float, default 0.0
        Velocity at the first sample [m/s].

    Raises
    ------
    ValueError
        An unknown `hold`.
    """

    def __init__(self, system: SecondOrderSystem, hold: str = "zoh", x0_m: float = 0.0, v0_m_per_s: float = 0.0):
        if hold not in HOLDS:
            raise ValueError(f"hold={hold!r}: must be one of {HOLDS}")
        self.system = system
        self.hold = hold
        self.discretizer = Discretizer(system)
        self._x0, self._v0 = float(x0_m), float(v0_m_per_s)
        self.reset()

    def reset(self, x0_m: float | None = None, v0_m_per_s: float | None = None) -> None:
        """Forget the stream; the next sample starts again from (x0, v0)."""
        if x0_m is not None:
            self._x0 = float(x0_m)
        if v0_m_per_s is not None:
            self._v0 = float(v0_m_per_s)
        self.t_last: float | None = None
        self.f_last = 0.0
        self.x = self._x0
        self.v = self._v0
        self._cache_h: float | None = None
        self._cache_tr: Transition | None = None
        self._modal_h: float | None = None
        self._modal: _ModalFilter | None = None
        self._scalar_h: float | None = None
        self._scalar_c: Coefficients | None = None

    def step(self, t_s: float, force_n: float) -> tuple[float, float]:
        """One sample in plain floats: same contract as `process` with arrays of length 1."""
        t, f = float(t_s), float(force_n)
        if not (math.isfinite(t) and math.isfinite(f)):
            raise ValueError("t_s and force_n must be finite")
        if self.t_last is None:
            self.t_last, self.f_last = t, f
            return self.x, self.v
        h = t - self.t_last
        if h < 0:
            raise ValueError(f"sample times go backwards: {self.t_last!r} -> {t!r}")
        if h != self._scalar_h or self._scalar_c is None:
            self._scalar_h, self._scalar_c = h, self.discretizer.scalar(h)
        p11, p12, p21, p22, g0x, g0v, g1x, g1v = self._scalar_c
        fp = self.f_last
        rx, rv = g0x * fp, g0v * fp
        if self.hold == "foh" and h > 0:
            slope = (f - fp) / h
            rx += g1x * slope
            rv += g1v * slope
        x, v = self.x, self.v
        self.x = p11 * x + p12 * v + rx
        self.v = p21 * x + p22 * v + rv
        self.t_last, self.f_last = t, f
        return self.x, self.v

    def _uniform_step(self, h: FloatArray) -> float | None:
        """The common step if all are equal to timestamp rounding (1e-9 relative), else None."""
        h0 = float(h[0])
        if h0 > 0 and abs(float(h.max()) - h0) <= _UNIFORM_RTOL * h0 and abs(float(h.min()) - h0) <= _UNIFORM_RTOL * h0:
            return h0
        return None

    def _modal_filter(self, h0: float) -> _ModalFilter | None:
        if not self.discretizer.separated:
            return None
        if self._modal is None or self._modal_h != h0:
            self._modal_h, self._modal = h0, _ModalFilter(self.system, self.discretizer(np.array([h0])), h0)
        return self._modal

    def _transition(self, h: FloatArray) -> Transition:
        if h.size == 1:  # single-sample streams: reuse the last step's coefficients
            hv = float(h[0])
            if hv != self._cache_h or self._cache_tr is None:
                self._cache_h, self._cache_tr = hv, self.discretizer(h)
            return self._cache_tr
        h0 = self._uniform_step(h)
        if h0 is not None:  # one evaluation for all steps
            one = self.discretizer(np.array([h0]))
            return Transition(*(np.full(h.size, getattr(one, f)[0]) for f in _TRANSITION_FIELDS))
        return self.discretizer(h)

    def process(self, t_s: ArrayLike, force_n: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """The exact response at the next samples, continuing from the previous call's state.

        Parameters
        ----------
        t_s : array_like, shape (n,)
            Sample times [s], non-decreasing, not before the previous call's last sample.
        force_n : array_like, shape (n,)
            The force at those times [N] (held or linear between them, `hold`).

        Returns
        -------
        x : ndarray, shape (n,)
            Displacement [m] at `t_s` (the very first sample of a stream: the initial state).
        v : ndarray, shape (n,)
            Velocity [m/s] at `t_s`.

        Raises
        ------
        ValueError
            Unequal lengths, a NaN or Inf, or times going backwards (the state is left unchanged).
        """
        t = np.asarray(t_s, dtype=float).reshape(-1)
        f = np.asarray(force_n, dtype=float).reshape(-1)
        if t.shape != f.shape:
            raise ValueError(f"t_s and force_n differ in length: {t.size} vs {f.size}")
        if t.size == 0:
            return np.empty(0), np.empty(0)
        if not (_all_finite(t) and _all_finite(f)):
            raise ValueError("t_s and force_n must be finite")
        first = self.t_last is None
        t_last = float(t[0]) if first else self.t_last
        f_last = float(f[0]) if first else self.f_last
        tt, ff = (t[1:], f[1:]) if first else (t, f)
        n = tt.size
        if n == 0:  # only the very first sample: it sets the start
            self.t_last, self.f_last = t_last, f_last
            return np.array([self.x]), np.array([self.v])
        h = np.empty(n)
        h[0] = tt[0] - t_last
        np.subtract(tt[1:], tt[:-1], out=h[1:])
        if float(h.min()) < 0:
            i = int(np.flatnonzero(h < 0)[0])
            prev = t_last if i == 0 else tt[i - 1]
            raise ValueError(f"sample times go backwards at index {i + int(first)}: {prev!r} -> {tt[i]!r}")
        h0 = self._uniform_step(h) if n >= _MODAL_MIN_BATCH else None
        modal = self._modal_filter(h0) if h0 is not None else None
        if modal is not None:
            x, v = modal.run(ff, f_last, self.hold == "foh", self.x, self.v)
        else:
            f_prev = np.empty(n)
            f_prev[0] = f_last
            f_prev[1:] = ff[:-1]
            tr = self._transition(h)
            rx = tr.g0x * f_prev
            rv = tr.g0v * f_prev
            if self.hold == "foh":
                with np.errstate(divide="ignore", invalid="ignore"):
                    slope = np.where(h > 0, (ff - f_prev) / h, 0.0)
                rx += tr.g1x * slope
                rv += tr.g1v * slope
            x, v = _propagate(tr, rx, rv, self.x, self.v)
        x0, v0 = self.x, self.v
        self.x, self.v = float(x[-1]), float(v[-1])
        self.t_last, self.f_last = float(t[-1]), float(f[-1])
        if first:  # the first sample's output is the initial state
            return np.concatenate(([x0], x)), np.concatenate(([v0], v))
        return x, v


def _all_finite(a: FloatArray) -> bool:
    # A finite sum proves every element finite (NaN and Inf propagate); only if it is not,
    # or overflowed, look element by element.
    return math.isfinite(float(np.add.reduce(a))) or bool(np.isfinite(a).all())


def simulate(
    system: SecondOrderSystem,
    t_s: ArrayLike,
    force_n: ArrayLike,
    x0_m: float = 0.0,
    v0_m_per_s: float = 0.0,
    hold: str = "zoh",
) -> tuple[FloatArray, FloatArray]:
    """Whole-array exact response of one DOF, starting from (x0, v0) at t_s[0].

    Parameters
    ----------
    system : SecondOrderSystem
        The degree of freedom (m, c, k).
    t_s : array_like, shape (n,)
        Sample times [s], non-decreasing.
    force_n : array_like, shape (n,)
        The force at those times [N].
    x0_m : float, default 0.0
        Displacement at t_s[0] [m].
    v0_m_per_s : float, default 0.0
        Velocity at t_s[0] [m/s].
    hold : {"zoh", "foh"}, default "zoh"
        The force between samples: held ("zoh") or linear ("foh").

    Returns
    -------
    x : ndarray, shape (n,)
        Displacement [m] at `t_s`.
    v : ndarray, shape (n,)
        Velocity [m/s] at `t_s`.

    Raises
    ------
    ValueError
        Unequal lengths, a NaN or Inf, times going backwards, or an unknown `hold`.

    Examples
    --------
    >>> sys1 = SecondOrderSystem(1.0, 0.0, 1.0)  # wn = 1 rad/s, undamped
    >>> x, v = simulate(sys1, [0.0, math.pi], [1.0, 1.0])  # a unit step from rest: x = 1 - cos t
    >>> round(float(x[-1]), 12)
    2.0
    """
    return StreamingSolver(system, hold, x0_m, v0_m_per_s).process(t_s, force_n)


def transition_matrix(system: SecondOrderSystem, h_s: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The exact state transition of one step, z(t + h) = Phi z(t) + Gamma0 f_k + Gamma1 (f_k+1 - f_k) / h.

    Parameters
    ----------
    system : SecondOrderSystem
        The degree of freedom (m, c, k); the state is z = [x [m], v [m/s]].
    h_s : float
        The step [s], >= 0.

    Returns
    -------
    phi : ndarray, shape (2, 2)
        expm(A h).
    gamma0 : ndarray, shape (2,)
        Response to a force held constant over the step, per N ([m/N], [m/(N s)]).
    gamma1 : ndarray, shape (2,)
        Response to a force rising linearly over the step, per N/s of slope ([m s/N], [m/N]).
    """
    tr = Discretizer(system)(np.array([h_s]))
    return (
        np.array([[tr.p11[0], tr.p12[0]], [tr.p21[0], tr.p22[0]]]),
        np.array([tr.g0x[0], tr.g0v[0]]),
        np.array([tr.g1x[0], tr.g1v[0]]),
    )
