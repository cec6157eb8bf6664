"""Greenwood-Tripp asperity contact: F52 against the table of docs/secondary.md section 5; case (c2) of section 8."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq
from test_secondary_common import geometry_g

from piston_vib_core.models.secondary.contact import (
    ContactModel,
    f52_exact,
    f52_exact_derivative,
    f52_power_fit,
    greenwood_tripp_constant,
)
from piston_vib_core.models.secondary.geometry import FilmGrid, SkirtGeometry

LAMBDA = [-1, 0, 0.5, 1, 1.5, 2, 2.5, 3, 3.5]
EXACT = [2.7555, 0.61663, 0.24040, 0.080562, 0.022863, 5.4237e-3, 1.0637e-3, 1.7087e-4, 2.231e-5]
FIT = [2.5124, 0.55045, 0.22189, 0.077738, 0.022485, 4.9262e-3, 6.957e-4, 4.409e-5, 3.9e-7]


def test_f52_exact_and_power_fit_against_the_table() -> None:
    for lam, ex, fit in zip(LAMBDA, EXACT, FIT, strict=True):
        digits = len(f"{ex:.4e}".split("e")[0].replace(".", "").rstrip("0"))
        assert float(f52_exact(lam)) == pytest.approx(ex, rel=0.6 * 10 ** (1 - digits))
        assert float(f52_power_fit(lam)) == pytest.approx(fit, rel=2e-3 if fit > 1e-6 else 2e-2)
    assert float(f52_exact(0.0)) == pytest.approx(2**1.25 * math.gamma(1.75) / (2 * math.sqrt(math.pi)), rel=1e-12)
    assert float(f52_exact(4.0)) == 0.0 and float(f52_power_fit(4.5)) == 0.0


@pytest.mark.parametrize("lam", [-3.0, -1.3, 0.2, 1.7, 3.1, 3.9])
def test_f52_exact_is_the_integral_to_1e_4(lam: float) -> None:
    ref = quad(lambda s: (s - lam) ** 2.5 * math.exp(-0.5 * s * s), lam, math.inf, epsabs=0, epsrel=1e-12)[0]
    assert float(f52_exact(lam)) == pytest.approx(ref / math.sqrt(2 * math.pi), rel=1e-8)
    d = 1e-6
    fd = (float(f52_exact(lam + d)) - float(f52_exact(lam - d))) / (2 * d)
    assert float(f52_exact_derivative(lam)) == pytest.approx(fd, rel=1e-6)


def test_lu_asperity_pressures() -> None:
    k_e = greenwood_tripp_constant(0.04, 1e-3) * 7.9e10
    assert k_e == pytest.approx(1.8943e7, rel=1e-4)
    p = geometry_g(surface_roughness_m=0.54e-6)
    ct = ContactModel(p, FilmGrid(SkirtGeometry.from_params(p), 17, 25))
    pc = ct.pressure_pa(np.array([0.0, 1.0, 2.0]) * 0.54e-6)
    np.testing.assert_allclose(pc, [10.4e6, 1.47e6, 93e3], rtol=0.005)


def _contact(**kw: object) -> tuple[ContactModel, float, float]:
    p = geometry_g(skirt_top_from_pin_m=0.0828 / 2, surface_roughness_m=0.54e-6, asperity_f52="power_fit", **kw)
    ct = ContactModel(p, FilmGrid(SkirtGeometry.from_params(p), p.grid_circumferential, p.grid_axial))
    return ct, p.skirt_top_from_pin_m, p.skirt_bottom_from_pin_m


def test_c2_static_tilt_against_a_pure_moment() -> None:
    ct, zt, zb = _contact()
    c, sigma = 50e-6, 0.54e-6
    onset = (c - 4 * sigma) / zt
    assert onset == pytest.approx(1.15556e-3, rel=1e-5)
    assert ct.evaluate(zt * onset * 0.999, zb * onset * 0.999) is None

    def moment(beta: float) -> float:
        res = ct.evaluate(zt * beta, zb * beta)
        return (0.0 if res is None else res.moment_n_m) + 1.0  # M_c + M_ext

    beta = brentq(moment, onset, 1.3e-3, xtol=1e-12)
    assert beta == pytest.approx(1.20373e-3, rel=1e-3)
    res = ct.evaluate(zt * beta, zb * beta)
    assert res is not None and abs(res.force_n) < 1e-9 * res.load_n
    assert res.load_thrust_n == pytest.approx(res.load_anti_n, rel=1e-9)
    h_top = c - zt * beta  # the top edge on the thrust axis (and the bottom edge on the anti-thrust axis)
    assert h_top == pytest.approx(0.1657e-6, rel=0.01)
    # the stiffness the integrator uses: dM/dbeta by finite differences
    d = 1e-9
    up, dn = ct.evaluate(zt * (beta + d), zb * (beta + d)), ct.evaluate(zt * (beta - d), zb * (beta - d))
    assert up is not None and dn is not None
    k_fd = (up.moment_n_m - dn.moment_n_m) / (2 * d)
    k = res.stiffness
    assert zt * k[2] + zb * k[3] == pytest.approx(k_fd, rel=1e-4)
