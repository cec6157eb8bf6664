"""A live sample's virtual points and the accumulated cycle angle, compiled (`_jit.kernel`).

`SecondaryStream.step` inserts virtual points where a sample's interval exceeds integrator_max_step_deg
(37 points at 18 deg per sample and the default 0.5 deg), as `process` does on whole arrays
(`SecondaryStream._points`). Built with numpy, those few values cost 11.0 us a sample in call overhead,
against 3.9 us here, and the cycle angle 7.4 against 1.4 us (timeit, 37 points, machine B). `towards` has
`_points`' arithmetic operation by operation (the point at fraction f = k / n of an interval is a + f d), so
`step` and `process` give the same bits; `cycle_angles` is the only implementation of the cycle angle, used
by both.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..._jit import kernel

TWO_PI = 2.0 * math.pi


@kernel
def towards(a: float, d: float, b: float, n: int, out: NDArray[np.float64]) -> None:
    """out[k - 1] = a + (k / n) d for k = 1 .. n - 1, then out[n - 1] = b: a quantity at an interval's n - 1
    virtual points, then at its sample (a + d, or the crank angle a + d wrapped). out: n values."""
    for k in range(1, n):
        out[k - 1] = a + (k / n) * d
    out[n - 1] = b


@kernel
def cycle_angles(
    theta: NDArray[np.float64], started: bool, angle: float, theta_last: float, out: NDArray[np.float64]
) -> None:
    """The accumulated cycle angle [rad] at the crank angles theta [rad] into out (the same size): wrapped
    increments summed in order from `angle`, the angle at `theta_last`, the previous crank angle; not
    `started` (a stream's first point): from theta[0] in [-2 pi, 2 pi)."""
    for i in range(theta.size):
        d = theta[i] - (theta[i - 1] if i > 0 else theta_last)
        d -= TWO_PI * np.round(d / TWO_PI)
        if i == 0:
            d = d + angle if started else (theta[0] + TWO_PI) % (2.0 * TWO_PI) - TWO_PI
        out[i] = d if i == 0 else out[i - 1] + d
