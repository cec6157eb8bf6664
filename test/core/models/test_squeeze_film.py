"""Squeeze-film damping: C0 and its limits, the eccentricity factor and its limits, half film, cap."""

from __future__ import annotations

import math

import numpy as np
import pytest

from piston_vib_core.models.squeeze_film import (
    FilmDamping,
    c0_long_bearing_n_s_per_m,
    c0_n_s_per_m,
    c0_short_bearing_n_s_per_m,
    finite_factor_curve,
    long_bearing_factor,
    reynolds_factors,
    short_bearing_factor,
    short_bearing_half_factor,
)

R, L, C, MU = 0.02845, 0.030, 22e-6, 9.3e-3


def test_c0_by_hand_for_the_moto_skirt() -> None:
    bracket = L - 2 * R * math.tanh(L / (2 * R))
    assert c0_n_s_per_m(R, L, C, MU) == pytest.approx(12 * math.pi * MU * R**3 / C**3 * bracket, rel=1e-14)
    assert c0_n_s_per_m(R, L, C, MU) == pytest.approx(1.897e6, rel=1e-3)
    # l/R = 1.05: 0.90 of the short-bearing value, 0.084 of the long-bearing one.
    assert c0_n_s_per_m(R, L, C, MU) / c0_short_bearing_n_s_per_m(R, L, C, MU) == pytest.approx(0.900, abs=2e-3)
    assert c0_n_s_per_m(R, L, C, MU) / c0_long_bearing_n_s_per_m(R, L, C, MU) == pytest.approx(0.0834, abs=5e-4)


@pytest.mark.parametrize("l_over_r", [1e-4, 1e-3, 1e-2, 0.1])
def test_c0_tends_to_the_short_bearing_limit(l_over_r: float) -> None:
    ratio = c0_n_s_per_m(R, l_over_r * R, C, MU) / c0_short_bearing_n_s_per_m(R, l_over_r * R, C, MU)
    # Series: 1 - (l/2R)^2 * 2/5 + ..., so the gap closes like (l/R)^2 / 10.
    assert ratio == pytest.approx(1.0 - l_over_r**2 / 10.0, rel=1e-5)
    assert ratio < 1.0


@pytest.mark.parametrize("l_over_r", [10.0, 100.0, 1e4])
def test_c0_tends_to_the_long_bearing_limit(l_over_r: float) -> None:
    ratio = c0_n_s_per_m(R, l_over_r * R, C, MU) / c0_long_bearing_n_s_per_m(R, l_over_r * R, C, MU)
    assert ratio == pytest.approx(1.0 - 2.0 / l_over_r, rel=1e-4)  # tanh -> 1: 1 - 2R/l


def test_c0_against_a_numerical_reynolds_solution() -> None:
    """Independent check of the closed form: the finite-volume Reynolds solver, centred."""
    for l_over_r in (0.3, 1.05, 4.0):
        coarse = np.array(reynolds_factors(l_over_r, 0.0, 96, 24))
        fine = np.array(reynolds_factors(l_over_r, 0.0, 192, 48))
        assert abs(fine[0] - 1) < abs(coarse[0] - 1) / 3.5  # second order
        full, approach, recede = (4 * fine - coarse) / 3  # Richardson
        assert full == pytest.approx(1.0, abs=2e-5)
        assert approach == pytest.approx(0.5, abs=1e-5) and recede == pytest.approx(0.5, abs=1e-5)


def test_closed_form_factors_at_their_limits() -> None:
    e = np.array([0.0, 1e-4, 0.3, 0.9])
    np.testing.assert_allclose(short_bearing_factor(e)[:2], [1.0, 1.0], atol=1e-7)
    np.testing.assert_allclose(long_bearing_factor(e)[:2], [1.0, 1.0], atol=1e-7)
    # Small e: 1 + 4.5 e^2 (short) and 1 + 1.5 e^2 (long).
    assert short_bearing_factor(1e-3) == pytest.approx(1 + 4.5e-6, rel=1e-9)
    assert long_bearing_factor(1e-3) == pytest.approx(1 + 1.5e-6, rel=1e-9)
    # Towards the wall: (1 - e^2)^(-5/2) and (1 - e^2)^(-3/2) growth.
    assert short_bearing_factor(0.999) * (1 - 0.999**2) ** 2.5 == pytest.approx(3.0, rel=2e-3)
    assert long_bearing_factor(0.999) * (1 - 0.999**2) ** 1.5 == pytest.approx(1.0)


def test_short_bearing_half_films_add_up_to_the_full_film() -> None:
    for e in (0.0, 0.2, 0.6, 0.95, 0.999):
        approach = short_bearing_half_factor(e, True)
        recede = short_bearing_half_factor(e, False)
        assert approach + recede == pytest.approx(float(short_bearing_factor(e)), rel=1e-10)
        assert approach >= 0.5 >= recede
    assert short_bearing_half_factor(0.0, True) == pytest.approx(0.5, rel=1e-12)


def test_finite_factor_tends_to_the_short_bearing_factor_for_short_skirts() -> None:
    curve = finite_factor_curve(0.02)
    e = np.array([0.2, 0.5, 0.8, 0.9])
    np.testing.assert_allclose(curve.factor(e), short_bearing_factor(e), rtol=1.5e-2)
    np.testing.assert_allclose(
        curve.factor(e, "half", True), [short_bearing_half_factor(v, True) for v in e], rtol=1.5e-2
    )


def test_finite_factor_tends_to_the_long_bearing_factor_for_long_skirts() -> None:
    # End leakage makes a finite skirt softer than the long bearing by O(R / l) at moderate e.
    e = np.array([0.2, 0.5, 0.8])
    err = {lr: np.abs(finite_factor_curve(lr).factor(e) / long_bearing_factor(e) - 1).max() for lr in (20.0, 200.0)}
    assert err[200.0] < 0.012 and err[200.0] < err[20.0] / 5


def test_finite_factor_of_the_moto_skirt_sits_between_and_short_bearing_overestimates() -> None:
    """Why `finite` is the default: at l/R ~ 1 the short-bearing law is good near the centre
    but stiffens far too fast near the wall (the squeezed zone narrows and acts long)."""
    curve = finite_factor_curve(L / R)
    ratio = {e: float(short_bearing_factor(e)) / float(curve.factor(e)) for e in (0.3, 0.9, 0.95)}
    assert ratio[0.3] == pytest.approx(1.04, abs=0.01)
    assert ratio[0.9] == pytest.approx(2.38, abs=0.03)
    assert ratio[0.95] == pytest.approx(3.87, abs=0.05)
    for e in (0.3, 0.9, 0.95):
        assert float(long_bearing_factor(e)) < float(curve.factor(e)) < float(short_bearing_factor(e))


def test_tabulated_factor_matches_a_direct_reynolds_solution() -> None:
    curve = finite_factor_curve(L / R)
    for e in (0.13, 0.47, 0.83, 0.97):
        full, approach, recede = reynolds_factors(L / R, e, 192, 48)
        assert float(curve.factor(e)) == pytest.approx(full, rel=1e-3)
        assert float(curve.factor(e, "half", True)) == pytest.approx(approach, rel=1e-3)
        assert float(curve.factor(e, "half", False)) == pytest.approx(recede, rel=2e-2)


def test_half_film_is_half_centred_and_direction_dependent() -> None:
    full = FilmDamping(R, L, C, MU, "full")
    half = FilmDamping(R, L, C, MU, "half")
    assert float(half.damping_n_s_per_m(0.0)) == pytest.approx(0.5 * full.c0_n_s_per_m, rel=1e-12)
    e = np.array([0.5, 0.5, -0.5, -0.5])
    v = np.array([1.0, -1.0, -1.0, 1.0])  # approach, recede, approach, recede
    f = half.factor(e, v)
    assert f[0] == f[2] > 0.5 * float(full.factor(0.5)) > f[1] == f[3]
    assert f[0] + f[1] == pytest.approx(float(full.factor(0.5)), rel=1e-3)


def test_factor_is_monotone_held_beyond_the_cap_and_finite_in_contact() -> None:
    film = FilmDamping(R, L, C, MU, "full", min_thickness_m=1e-6)
    assert film.e_cap == pytest.approx(1 - 1e-6 / C)
    e = np.linspace(0.0, film.e_cap, 2001)
    f = film.factor(e)
    assert f[0] == 1.0 and (np.diff(f) > 0).all()
    beyond = film.factor(np.array([film.e_cap, 0.99, 1.0, 3.0, -50.0]))
    np.testing.assert_allclose(beyond, f[-1], rtol=1e-12)
    assert np.isfinite(beyond).all()


@pytest.mark.slow
def test_short_model_uses_the_closed_form() -> None:
    film = FilmDamping(R, L, C, MU, "full", "short")
    for e in (0.1, 0.5, 0.9):
        assert float(film.factor(e)) == pytest.approx(float(short_bearing_factor(e)), rel=1e-4)


def test_bad_film_arguments() -> None:
    with pytest.raises(ValueError, match="film_model"):
        FilmDamping(R, L, C, MU, "quarter")
    with pytest.raises(ValueError, match="min_thickness"):
        FilmDamping(R, L, C, MU, min_thickness_m=C)
    with pytest.raises(ValueError, match="eccentricity"):
        reynolds_factors(1.0, 1.0)
