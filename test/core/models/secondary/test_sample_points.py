"""`sample_points` (a live sample's virtual points and the cycle angle, compiled): `towards` against the
numpy form of `SecondaryStream._points` (the same bits), `cycle_angles` against np.unwrap and in chunks
against one call (the same bits), each compiled and interpreted (`.py_func`)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from piston_vib_core.models.secondary import sample_points as sp

TWO_PI = 2.0 * math.pi


@pytest.mark.parametrize("compiled", [True, False])
def test_towards_is_the_numpy_interpolation_bit_for_bit(compiled: bool) -> None:
    fn = sp.towards if compiled else sp.towards.py_func
    rng = np.random.default_rng(3)
    for n in (1, 2, 7, 37):
        a, d, b = rng.standard_normal(3) * 1e3
        out = np.full(n, np.nan)
        fn(a, d, b, n, out)
        frac = np.arange(1, n) / n  # `_points`' fractions
        assert np.array_equal(out[:-1], a + frac * d)
        assert out[-1] == b


@pytest.mark.parametrize("compiled", [True, False])
def test_the_cycle_angle_is_the_unwrapped_crank_angle_and_chunks_give_the_same_bits(compiled: bool) -> None:
    fn = sp.cycle_angles if compiled else sp.cycle_angles.py_func
    rng = np.random.default_rng(5)
    # three cycles of crank angle wrapped into (-pi, pi], uneven steps, starting past 2 pi
    unwrapped = 7.0 + np.cumsum(rng.uniform(0.01, 0.3, 300))
    theta = np.angle(np.exp(1j * unwrapped))
    whole = np.empty(theta.size)
    fn(theta, False, 0.0, 0.0, whole)
    first = (theta[0] + TWO_PI) % (2.0 * TWO_PI) - TWO_PI
    assert -TWO_PI <= whole[0] < TWO_PI and whole[0] == first
    np.testing.assert_allclose(whole, first + (np.unwrap(theta) - theta[0]), rtol=0, atol=1e-11)
    parts, at = [], 0
    for size in (1, 36, 37, 100, 126):
        chunk = np.empty(size)
        started = at > 0
        fn(theta[at : at + size], started, parts[-1][-1] if started else 0.0, theta[at - 1] if started else 0.0,
           chunk)  # fmt: skip
        parts.append(chunk)
        at += size
    assert at == theta.size
    assert np.array_equal(np.concatenate(parts), whole)
