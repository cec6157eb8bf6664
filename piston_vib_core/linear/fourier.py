"""Fourier-series steady state of a linear DOF under a periodic force (source eq 33-35).

F(t) ~ a0/2 + sum_j a_j cos(j w t) + b_j sin(j w t), w = 2 pi / tau, and
x(t) = a0 / (2k) + sum_{j=1..n} [a_j cos(j w t - psi_j) + b_j sin(j w t - psi_j)]
                     / (k sqrt((1 - r_j^2)^2 + (2 zeta r_j)^2)),
r_j = j w / wn, psi_j = atan2(2 zeta r_j, 1 - r_j^2). (The source's eq 35 puts a_j in the sine
sum: a typo, it is b_j.) Written with m, c, k directly (the receptance 1 / (k - m W^2 + i c W)),
which is the same formula and also holds for k = 0 at j >= 1.

The coefficients of a sampled force are the exact coefficients of its interpolant over one
period: held constant between samples (`hold="zoh"`) or linear (`hold="foh"`, wrapping the
last sample back to the first). So a square wave sampled at its switching times has exact
coefficients and the only error left is the truncation at n harmonics.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from piston_vib_core.docstrings import SOURCE_PAPER, cites
from piston_vib_core.linear.linear_sdof import SecondOrderSystem

FloatArray = NDArray[np.float64]

_CHUNK = 1 << 22  # harmonics x segments evaluated at once, bounds memory


@cites(SOURCE_PAPER)
def fourier_coefficients(
    t_s: ArrayLike,
    force_n: ArrayLike,
    period_s: float,
    harmonics: int,
    hold: str = "foh",
    force_end_n: float | None = None,
) -> tuple[FloatArray, FloatArray]:
    """The exact Fourier coefficients of the periodic interpolant of one period of samples (eq 33-34).

    Parameters
    ----------
    t_s : array_like, shape (n,)
        Sample times [s], non-decreasing, within [t_s[0], t_s[0] + period_s); a repeated time is a
        jump in the force (a zero-length segment).
    force_n : array_like, shape (n,)
        The force at those times [N].
    period_s : float
        The period tau [s].
    harmonics : int
        The number n of harmonics.
    hold : {"foh", "zoh"}, default "foh"
        The force between samples: linear ("foh", the last sample joined to `force_end_n`) or held.
    force_end_n : float, optional
        The force's left limit at t_s[0] + period_s for a linear hold [N] (None: force_n[0], no jump
        at the period's boundary).

    Returns
    -------
    a : ndarray, shape (harmonics + 1,)
        Cosine coefficients [N], a[0] twice the mean.
    b : ndarray, shape (harmonics + 1,)
        Sine coefficients [N], b[0] = 0.

    Raises
    ------
    ValueError
        Empty or unequal inputs, an unknown `hold`, or times that decrease or span a period or more.
    """
    t = np.asarray(t_s, dtype=float).reshape(-1)
    f = np.asarray(force_n, dtype=float).reshape(-1)
    if t.shape != f.shape or t.size == 0:
        raise ValueError("t_s and force_n must be non-empty and of equal length")
    if hold not in ("zoh", "foh"):
        raise ValueError(f"hold={hold!r}: must be 'zoh' or 'foh'")
    if np.any(np.diff(t) < 0) or t[-1] - t[0] >= period_s:
        raise ValueError("t_s must not decrease and must span less than one period")
    t_end = np.append(t[1:], t[0] + period_s)
    f_end = np.append(f[1:], f[0] if force_end_n is None else float(force_end_n)) if hold == "foh" else f
    h = t_end - t
    keep = h > 0  # zero-length segments carry no area
    t, t_end, f, f_end, h = t[keep], t_end[keep], f[keep], f_end[keep], h[keep]
    w = 2.0 * math.pi / period_s
    a = np.zeros(harmonics + 1)
    b = np.zeros(harmonics + 1)
    a[0] = (2.0 / period_s) * np.sum(h * (f + f_end) / 2.0)
    step = max(1, _CHUNK // max(t.size, 1))
    for j0 in range(1, harmonics + 1, step):
        j = np.arange(j0, min(harmonics + 1, j0 + step))[:, None]
        wj = j * w
        # c_j = int F e^{-i wj t} dt over each segment, F linear from f to f_end.
        e0 = np.exp(-1j * wj * t)
        e1 = np.exp(-1j * wj * t_end)
        slope = (f_end - f) / h
        seg = (1j / wj) * (f_end * e1 - f * e0) + (slope / wj**2) * (e1 - e0)
        c = (2.0 / period_s) * seg.sum(axis=1)
        a[j0 : j0 + j.shape[0]] = c.real
        b[j0 : j0 + j.shape[0]] = -c.imag
    return a, b


@cites(SOURCE_PAPER)
def fourier_response(
    system: SecondOrderSystem, a: ArrayLike, b: ArrayLike, period_s: float, t_s: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """The steady-state response to a force given by its Fourier coefficients (the source's eq 35, fixed).

    Parameters
    ----------
    system : SecondOrderSystem
        The degree of freedom (m, c, k).
    a : array_like, shape (n + 1,)
        Cosine coefficients of the force [N] (`fourier_coefficients`).
    b : array_like, shape (n + 1,)
        Sine coefficients of the force [N].
    period_s : float
        The force's period [s].
    t_s : array_like
        Times [s], any shape.

    Returns
    -------
    x : ndarray
        Displacement [m] at `t_s`, its shape.
    v : ndarray
        Velocity [m/s] at `t_s`, its shape.

    Raises
    ------
    ValueError
        A force with a mean (a[0] != 0) on a system without stiffness (no periodic response).
    """
    a_arr = np.asarray(a, dtype=float)
    b_arr = np.asarray(b, dtype=float)
    t = np.asarray(t_s, dtype=float)
    m, c, k = system.mass_kg, system.damping_n_s_per_m, system.stiffness_n_per_m
    w = 2.0 * math.pi / period_s
    if k > 0:
        x = np.full(t.shape, a_arr[0] / (2.0 * k))
    elif a_arr[0] == 0.0:
        x = np.zeros(t.shape)
    else:
        raise ValueError("a force with a mean has no periodic response without stiffness (k = 0)")
    v = np.zeros(t.shape)
    for j in range(1, a_arr.size):
        wj = j * w
        re, im = k - m * wj * wj, c * wj
        mag = math.hypot(re, im)
        psi = math.atan2(im, re)
        arg = wj * t - psi
        cos_, sin_ = np.cos(arg), np.sin(arg)
        x += (a_arr[j] * cos_ + b_arr[j] * sin_) / mag
        v += wj * (b_arr[j] * cos_ - a_arr[j] * sin_) / mag
    return x, v
