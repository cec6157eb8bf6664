"""Exact periodic steady state of a linear DOF under a sampled periodic force (README.md, Solvers).

The force is the periodic interpolant of its samples over one period (held or linear, as in
`linear_sdof`). From rest, one period gives z_f(tau); the periodic initial state solves
z0 = Phi(tau) z0 + z_f(tau), i.e. z0 = (I - Phi(tau))^-1 z_f(tau). No truncation, no
transient: the result repeats exactly from one period to the next.

A jump at the period's boundary (the source's step: off at the end of a period, on at the
start of the next) is given by `force_end_n`, the force's left limit at t_s[0] + tau; without
it a linear hold closes the period towards force_n[0] and so ramps the jump over the last
interval (which put the mean of the seed's y 0.3 % of its swing off). Jumps inside the period
are repeated times (left value, then right value). For the step itself `solve()` uses the
exact piecewise-harmonic forces of `harmonic_response` instead of samples.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from piston_vib_core.linear.linear_sdof import SecondOrderSystem, StreamingSolver, transition_matrix

FloatArray = NDArray[np.float64]


def periodic_steady_state(
    system: SecondOrderSystem,
    t_s: ArrayLike,
    force_n: ArrayLike,
    period_s: float,
    hold: str = "zoh",
    force_end_n: float | None = None,
) -> tuple[FloatArray, FloatArray]:
    """The exact periodic steady state of one DOF under the periodic interpolant of sampled forces.

    Parameters
    ----------
    system : SecondOrderSystem
        The degree of freedom (m, c, k).
    t_s : array_like, shape (n,)
        Sample times [s] of one period, non-decreasing, spanning less than `period_s` from t_s[0]; a
        repeated time is a zero-length step, which is how a jump is given (left value, then right value).
    force_n : array_like, shape (n,)
        The force at those times [N].
    period_s : float
        The period tau [s].
    hold : {"zoh", "foh"}, default "zoh"
        The force between samples: held ("zoh") or linear ("foh").
    force_end_n : float, optional
        The force just before t_s[0] + period_s for a linear hold [N] (None: force_n[0], no jump).

    Returns
    -------
    x : ndarray, shape (n,)
        Displacement [m] at `t_s`, repeating exactly from one period to the next.
    v : ndarray, shape (n,)
        Velocity [m/s] at `t_s`.

    Raises
    ------
    ValueError
        Empty or unequal inputs, times that decrease or span a period or more, or a system without a
        periodic steady state at this period (undamped).
    """
    t = np.asarray(t_s, dtype=float).reshape(-1)
    f = np.asarray(force_n, dtype=float).reshape(-1)
    if t.shape != f.shape or t.size == 0:
        raise ValueError("t_s and force_n must be non-empty and of equal length")
    if np.any(np.diff(t) < 0) or t[-1] - t[0] >= period_s:
        raise ValueError("t_s must not decrease and must span less than one period")
    # Close the period: the last interval runs to t0 + tau, towards f[0] for a linear hold.
    t_closed = np.append(t, t[0] + period_s)
    end = f[0] if force_end_n is None else float(force_end_n)
    f_closed = np.append(f, end if hold == "foh" else f[-1])
    x_rest, v_rest = StreamingSolver(system, hold).process(t_closed, f_closed)
    phi, _, _ = transition_matrix(system, period_s)
    try:
        z0 = np.linalg.solve(np.eye(2) - phi, np.array([x_rest[-1], v_rest[-1]]))
    except np.linalg.LinAlgError:
        raise ValueError("no periodic steady state: the system is undamped at this period") from None
    # Free response from z0 added to the forced response from rest (linearity).
    x_free, v_free = StreamingSolver(system, hold, z0[0], z0[1]).process(t, np.zeros_like(t))
    return x_rest[:-1] + x_free, v_rest[:-1] + v_free
