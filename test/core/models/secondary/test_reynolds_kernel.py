"""The direct film's compiled solve (reynolds_kernel.py) against its numpy reference (reynolds.py, film.py)
and its banded L D L^T factor against numpy's dense solve and against itself interpreted."""

from __future__ import annotations

import math

import numpy as np
import pytest

from piston_vib_core import _jit
from piston_vib_core.models.secondary import reynolds_kernel as rk
from piston_vib_core.models.secondary.film import DirectFilm
from piston_vib_core.models.secondary.presets import lu2018_params, moto_127cc_params, moto_127cc_pressure_model
from piston_vib_core.models.secondary.stream import SecondaryStream

C = 50e-6
STATES = [
    [0.5 * C, -0.3 * C, 0.01, -0.02, 6.0],  # tilted, both pads loaded
    [-0.3e-5, -2.2e-5, 0.012, -0.004, 4.0],
    [0.9 * C, 0.95 * C, 0.05, 0.05, -8.0],  # near the wall, against the sliding
    [0.98 * C, -0.98 * C, -0.2, 0.3, 0.5],  # at the film floor
    [0.0, 0.0, 0.0, 0.0, 0.0],  # nothing moves: p = 0
]
CASES = [
    {"cavitation_model": "reynolds"},
    {"cavitation_model": "gumbel"},
    {"cavitation_model": "none"},
    {"cavitation_model": "reynolds", "film_flow": "axial_only"},
    {"cavitation_model": "reynolds", "film_wedge": False},
    {"cavitation_model": "reynolds", "skirt_arc_rad": math.pi / 2, "skirt_ovality_m": 20e-6},
    {"cavitation_model": "none", "skirt_arc_rad": math.pi / 2, "film_flow": "circumferential_only"},
]


def _close(a: tuple[float, ...], b: tuple[float, ...]) -> None:
    x, y = np.asarray(a), np.asarray(b)
    assert np.all(np.abs(x - y) <= 1e-10 * np.abs(y) + 1e-12 * (np.abs(y).max() or 1.0)), np.abs(x - y) / np.abs(y)


@pytest.mark.skipif(not _jit.COMPILED, reason="numba is not installed: the direct film takes its numpy path")
@pytest.mark.parametrize("case", CASES, ids=lambda c: "-".join(f"{v}" for v in c.values()))
def test_the_compiled_solve_is_the_numpy_solvers_film(case: dict[str, object]) -> None:
    p = lu2018_params(**case)  # type: ignore[arg-type]
    ref, fast = DirectFilm(p, compiled=False), DirectFilm(p, compiled=True)
    assert ref._compiled is None and fast._compiled is not None
    for st in STATES + STATES[::-1]:  # and back: the warm-started sets
        _close(fast.stage1(*st), ref.stage1(*st))
        a, b = fast.details(), ref.details()
        assert (a.solves, a.floor_share) == (b.solves, b.floor_share)
        _close((a.load_thrust_n, a.load_anti_n, a.friction_viscous_n, a.friction_viscous_cos_n, a.max_pressure_pa,
                *a.pad_force_n, *a.pad_moment_n_m),
               (b.load_thrust_n, b.load_anti_n, b.friction_viscous_n, b.friction_viscous_cos_n, b.max_pressure_pa,
                *b.pad_force_n, *b.pad_moment_n_m))  # fmt: skip
        _close(fast.stage2(*st), ref.stage2(*st))
    assert fast.failures == ref.failures == {"active_set_not_converged": 0, "linalg_error": 0, "non_finite": 0}
    assert fast.solver.stats == ref.solver.stats


def test_it_is_not_used_where_it_does_not_apply() -> None:
    for case in ({"cavitation_model": "jfo"}, {"skirt_compliance": "winkler"},
                 {"cavitated_shear": "film_fraction"}):  # fmt: skip
        assert DirectFilm(lu2018_params(**case), compiled=True)._compiled is None  # type: ignore[arg-type]


def _band(n: int, w: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A symmetric positive definite M-matrix with the film matrix's pattern, and its dense form."""
    rng = np.random.default_rng(seed)
    sub1, subw = -rng.random(n), -rng.random(n)
    sub1[w - 1 :: w] = 0.0  # block rows end: no vt face across them
    subw[n - w :], sub1[n - 1] = 0.0, 0.0
    diag = 2.0 * np.abs(np.r_[0.0, sub1[:-1]]) + np.abs(np.r_[np.zeros(w), subw[:-w]]) + np.abs(sub1) + np.abs(subw)
    diag += 0.1 * rng.random(n)
    a = np.diag(diag) + np.diag(sub1[:-1], -1) + np.diag(sub1[:-1], 1)
    a += np.diag(subw[: n - w], -w) + np.diag(subw[: n - w], w)
    return diag, sub1, subw, a


def test_the_banded_factor_solves_like_a_dense_solve_and_the_same_interpreted() -> None:
    n, w = 9 * 25 * 2, 9
    diag, sub1, subw, a = _band(n, w, 1)
    b = np.random.default_rng(2).random((n, 3))
    lb = np.empty((n + w, w + 1))
    assert rk.band_factor(diag, sub1, subw, w, lb)
    x = b.copy()
    rk.band_solve(lb, w, x, np.empty((n + w, 3)))
    assert np.allclose(a @ x, b, rtol=0, atol=1e-12 * np.abs(b).max())
    assert np.allclose(x, np.linalg.solve(a, b), rtol=1e-11)
    lb_i, x_i = np.empty((n + w, w + 1)), b.copy()
    assert rk.band_factor.py_func(diag, sub1, subw, w, lb_i)
    rk.band_solve.py_func(lb_i, w, x_i, np.empty((n + w, 3)))
    np.testing.assert_allclose(x_i, x, rtol=1e-14, atol=0)
    with pytest.raises(ValueError, match="n \\+ w rows"):  # too small a store is refused, not overrun
        rk.band_factor(diag, sub1, subw, w, np.empty((n, w + 1)))
    diag[5] = -1.0  # not positive definite: refused, not a NaN
    assert not rk.band_factor(diag, sub1, subw, w, lb)


@pytest.mark.parametrize("compiled", [True, False])
def test_three_columns_solved_together_are_each_column_solved_alone_bit_for_bit(compiled: bool) -> None:
    """`band_solve` runs three nonzero columns side by side (`_sweep3`) and the rest one by one (`_sweep1`,
    which skips a zero column): any split of the columns gives the same bits."""
    n, w = 8 * 23 * 2, 8
    diag, sub1, subw, _ = _band(n, w, 3)
    lb = np.empty((n + w, w + 1))
    assert rk.band_factor(diag, sub1, subw, w, lb)
    solve = rk.band_solve if compiled else rk.band_solve.py_func
    b = np.random.default_rng(4).standard_normal((n, 7))
    b[:, 4] = 0.0  # a zero column: the group it falls in goes one column at a time
    together = b.copy()
    solve(lb, w, together, np.empty((n + w, 3)))
    for c in range(b.shape[1]):
        alone = np.ascontiguousarray(b[:, c : c + 1])
        solve(lb, w, alone, np.full((n + w, 3), np.nan))  # the work space's old contents do not matter
        assert np.array_equal(alone[:, 0], together[:, c]), c
    assert np.all(together[:, 4] == 0.0)


@pytest.mark.skipif(not _jit.COMPILED, reason="numba is not installed: the direct film takes its numpy path")
def test_the_film_solve_refuses_a_work_space_too_small_rather_than_overrun_it() -> None:
    """film_stage and the band solve take their work space from the caller (they allocate nothing); one
    smaller than `work_sizes` gives is refused with a message, whether compiled or interpreted."""
    film = DirectFilm(lu2018_params(cavitation_model="reynolds"), compiled=True)
    assert film._compiled is not None
    arrays = list(film._compiled.arrays)
    n_work, n_bwork = arrays[-2].size, arrays[-1].size
    assert film._compiled.evaluate(*STATES[0], True)[0] != 0.0  # the work space as sized: a film
    for fn in (rk.film_eval, rk.film_eval.py_func):
        for short in ((np.zeros(n_work - 1), arrays[-1]), (arrays[-2], np.zeros(n_bwork - 1, dtype=np.bool_))):
            with pytest.raises(ValueError, match="work space"):
                fn(tuple(arrays[:-2]) + short, *STATES[0], True, np.zeros(14))
    lb = np.zeros((12, 3))
    with pytest.raises(ValueError, match="\\(n \\+ w, 3\\) values"):
        rk.band_solve(lb, 2, np.ones((10, 1)), np.zeros((11, 3)))


def test_a_stream_on_the_compiled_film_follows_the_numpy_film(monkeypatch: pytest.MonkeyPatch) -> None:
    """moto_127cc from rest over the firing TDC on 1 deg samples: the same trajectory to the integrator's
    arithmetic (the two films differ in their last bits only, which can move an adaptive step's size)."""
    omega = 3000 * 2 * math.pi / 60
    th = math.radians(-60.0) + np.radians(1.0) * np.arange(120)
    t = (th - th[0]) / omega
    pr = moto_127cc_pressure_model().pressure_pa(th)
    outs = []
    for compiled in (True, False):
        monkeypatch.setattr(_jit, "COMPILED", compiled)  # what DirectFilm looks at: numba there or not
        st = SecondaryStream(moto_127cc_params(film_solver="direct"))
        assert (st.film._compiled is not None) == compiled
        outs.append(st.process(t, th, np.zeros(th.size), np.full(th.size, omega), pr))
    a, b = outs
    for key in ("e_top_m", "e_bottom_m", "F_film_N", "F_friction_N", "W_thrust_N"):
        x, y = np.asarray(a.extra[key]), np.asarray(b.extra[key])
        assert np.abs(x - y).max() <= 1e-7 * np.abs(y).max(), key
    assert np.abs(a.extra["e_top_m"]).max() > 1e-6  # it moved
