"""The exact time-domain solver against closed forms, scipy's expm, and itself in chunks."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm

from piston_vib_core.linear.linear_sdof import SecondOrderSystem, StreamingSolver, simulate, transition_matrix


def free_response(m: float, c: float, k: float, x0: float, v0: float, t: np.ndarray) -> np.ndarray:
    """Textbook free response for each damping regime (independent of the solver's formulas)."""
    wn = math.sqrt(k / m)
    zeta = c / (2 * math.sqrt(k * m))
    if zeta < 1:
        wd = wn * math.sqrt(1 - zeta**2)
        return np.exp(-zeta * wn * t) * (x0 * np.cos(wd * t) + (v0 + zeta * wn * x0) / wd * np.sin(wd * t))
    if zeta == 1:
        return np.exp(-wn * t) * (x0 + (v0 + wn * x0) * t)
    r1 = -wn * (zeta - math.sqrt(zeta**2 - 1))
    r2 = -wn * (zeta + math.sqrt(zeta**2 - 1))
    a = (v0 - r2 * x0) / (r1 - r2)
    b = x0 - a
    return a * np.exp(r1 * t) + b * np.exp(r2 * t)


def step_response(m: float, c: float, k: float, f0: float, t: np.ndarray) -> np.ndarray:
    """From rest under a constant force: x = f0/k + free response from (-f0/k, 0)."""
    return f0 / k + free_response(m, c, k, -f0 / k, 0.0, t)


CASES = {
    "under": (0.2, 40.0, 5e4),  # zeta = 0.2
    "critical": (1.0, 2.0, 1.0),  # zeta = 1 exactly
    "over": (0.5, 300.0, 2e3),  # zeta = 4.7
}


def uneven_times(n: int, span: float, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    h = rng.uniform(0.1, 1.9, n - 1)
    return np.concatenate(([0.0], np.cumsum(h) / h.sum() * span))


@pytest.mark.parametrize("case", CASES)
def test_free_response_matches_closed_form_with_uneven_steps(case: str) -> None:
    m, c, k = CASES[case]
    t = uneven_times(700, 5.0 * 2 * math.pi / math.sqrt(k / m), seed=1)
    x, _ = simulate(SecondOrderSystem(m, c, k), t, np.zeros_like(t), x0_m=1e-3, v0_m_per_s=-0.02)
    ref = free_response(m, c, k, 1e-3, -0.02, t)
    assert np.abs(x - ref).max() <= 1e-12 * np.abs(ref).max() + 1e-18


@pytest.mark.parametrize("case", CASES)
def test_step_response_matches_closed_form_with_uneven_steps(case: str) -> None:
    m, c, k = CASES[case]
    t = uneven_times(500, 8.0 * 2 * math.pi / math.sqrt(k / m), seed=2)
    x, _ = simulate(SecondOrderSystem(m, c, k), t, np.full_like(t, 3.0))
    ref = step_response(m, c, k, 3.0, t)
    assert np.abs(x - ref).max() <= 1e-11 * (3.0 / k)


def test_linear_hold_is_exact_for_a_ramp_force() -> None:
    m, c, k = 0.3, 5.0, 800.0
    beta = 7.0  # N/s; particular solution of m x'' + c x' + k x = beta t is beta (t/k - c/k^2)
    t = uneven_times(60, 2.0, seed=3)  # coarse on purpose: no discretisation error is allowed
    x, _ = simulate(SecondOrderSystem(m, c, k), t, beta * t, hold="foh")
    x0, v0 = beta * c / k**2, -beta / k  # from rest: homogeneous part cancels x_p(0), x_p'(0)
    ref = beta * (t / k - c / k**2) + free_response(m, c, k, x0, v0, t)
    assert np.abs(x - ref).max() <= 1e-12 * np.abs(ref).max()


@pytest.mark.parametrize(
    "mck",
    [(0.2, 130.0, 5e4), (0.33, 4.6e4, 8.33), (0.2, 0.48, 49.3), (1.0, 2.0, 1.0), (1.0, 0.0, 1.0), (1.0, 1.0, 0.0)],
)
@pytest.mark.parametrize("h", [1e-7, 1e-4, 3e-3, 0.05, 0.7])
def test_transition_matches_augmented_matrix_exponential(mck: tuple[float, float, float], h: float) -> None:
    sys = SecondOrderSystem(*mck)
    aug = np.zeros((4, 4))
    aug[:2, :2] = sys.state_matrix * h
    aug[:2, 2] = sys.input_vector * h
    aug[2, 3] = 1.0
    e = expm(aug)
    phi, g0, g1 = transition_matrix(sys, h)
    np.testing.assert_allclose(phi, e[:2, :2], rtol=1e-11, atol=1e-13 * np.abs(e[:2, :2]).max())
    np.testing.assert_allclose(g0, e[:2, 2], rtol=1e-10, atol=1e-13 * np.abs(e[:2, 2]).max())
    np.testing.assert_allclose(g1, e[:2, 3] * h, rtol=1e-10, atol=1e-13 * np.abs(e[:2, 3] * h).max())


@pytest.mark.parametrize("hold", ["zoh", "foh"])
def test_streaming_in_chunks_equals_one_call(hold: str) -> None:
    sys = SecondOrderSystem(0.2, 130.0, 5e4)
    t = uneven_times(3001, 0.3, seed=4)
    f = np.sin(40 * t) + np.random.default_rng(5).normal(0, 0.1, t.size)
    x_all, v_all = simulate(sys, t, f, hold=hold)
    solver = StreamingSolver(sys, hold)
    sizes = [1, 1, 7, 100, 1, 2000, 13]
    pieces, start = [], 0
    while start < t.size:
        n = sizes[len(pieces) % len(sizes)]
        pieces.append(solver.process(t[start : start + n], f[start : start + n]))
        start += n
    x = np.concatenate([p[0] for p in pieces])
    v = np.concatenate([p[1] for p in pieces])
    np.testing.assert_allclose(x, x_all, rtol=0, atol=1e-12 * np.abs(x_all).max())
    np.testing.assert_allclose(v, v_all, rtol=0, atol=1e-12 * np.abs(v_all).max())


@pytest.mark.parametrize("mck", [(0.33, 4.6e4, 8.33), (0.2, 0.48, 49.3), (1.0, 2.0, 1.0), (0.5, 300.0, 2e3)])
@pytest.mark.parametrize("hold", ["zoh", "foh"])
def test_uniform_batches_equal_sample_by_sample(mck: tuple[float, float, float], hold: str) -> None:
    """Uniform batches take the modal IIR path; single samples take the state-space step."""
    sys = SecondOrderSystem(*mck)
    t = 3.0 + np.arange(5000) * 1e-4  # float times: steps equal only to rounding
    f = np.cos(60 * t) + 0.3
    s = StreamingSolver(sys, hold)
    x_fast, v_fast = s.process(t[:2500], f[:2500])
    x2, v2 = s.process(t[2500:], f[2500:])
    one = StreamingSolver(sys, hold)
    ref = [one.process(t[i : i + 1], f[i : i + 1]) for i in range(t.size)]
    x_one = np.concatenate([r[0] for r in ref])
    v_one = np.concatenate([r[1] for r in ref])
    np.testing.assert_allclose(np.concatenate([x_fast, x2]), x_one, rtol=0, atol=1e-11 * np.abs(x_one).max())
    np.testing.assert_allclose(np.concatenate([v_fast, v2]), v_one, rtol=0, atol=1e-11 * np.abs(v_one).max())


def test_bad_input_raises_and_leaves_the_state_alone() -> None:
    s = StreamingSolver(SecondOrderSystem(1.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="backwards"):
        s.process([0.0, 0.1, 0.05], [1.0, 1.0, 1.0])
    assert s.t_last is None
    s.process([0.0, 0.1], [1.0, 1.0])
    state = (s.x, s.v, s.t_last)
    with pytest.raises(ValueError, match="backwards"):
        s.process([0.05], [1.0])
    with pytest.raises(ValueError, match="finite"):
        s.process([0.2, 0.3], [1.0, math.nan])
    with pytest.raises(ValueError, match="length"):
        s.process([0.2, 0.3], [1.0])
    assert (s.x, s.v, s.t_last) == state


@pytest.mark.parametrize(
    "kw", [{"mass_kg": 0.0}, {"mass_kg": -1.0}, {"damping_n_s_per_m": -1.0}, {"stiffness_n_per_m": math.inf}]
)
def test_invalid_system_rejected(kw: dict[str, float]) -> None:
    base = {"mass_kg": 1.0, "damping_n_s_per_m": 1.0, "stiffness_n_per_m": 1.0} | kw
    with pytest.raises(ValueError, match=next(iter(kw))):
        SecondOrderSystem(**base)


def test_a_million_samples_is_well_under_a_second() -> None:
    """Not a timing test (bench/ does that): proves the vectorised path handles 1e6 samples."""
    sys = SecondOrderSystem(0.2, 0.48, 49.3)
    t = uneven_times(1_000_000, 100.0, seed=6)
    x, _ = simulate(sys, t, np.ones_like(t), hold="foh")
    assert np.isfinite(x).all() and x.size == 1_000_000
    np.testing.assert_allclose(x[-1], step_response(0.2, 0.48, 49.3, 1.0, t[-1:])[0], rtol=1e-9)


@pytest.mark.parametrize(
    "mck",
    [(0.2, 130.0, 5e4), (0.33, 4.6e4, 8.33), (0.2, 0.48, 49.3), (1.0, 2.0, 1.0), (1.0, 0.0, 1.0), (1.0, 1.0, 0.0)],
)
def test_scalar_step_equals_array_path(mck: tuple[float, float, float]) -> None:
    sys = SecondOrderSystem(*mck)
    t = uneven_times(400, 6.0 * 2 * math.pi / max(sys.natural_frequency_rad_s, 1.0), seed=8)
    f = np.sin(3 * t) + 0.5
    s = StreamingSolver(sys, "foh")
    got = np.array([s.step(a, b) for a, b in zip(t, f, strict=True)])
    x, v = simulate(sys, t, f, hold="foh")
    np.testing.assert_allclose(got[:, 0], x, rtol=0, atol=1e-12 * np.abs(x).max())
    np.testing.assert_allclose(got[:, 1], v, rtol=0, atol=1e-12 * np.abs(v).max())
    with pytest.raises(ValueError, match="backwards"):
        s.step(t[-1] - 1.0, 0.0)
