"""`film_views` (the compiled kernel the stream reads the film through) against its numpy reference,
`geometry.min_film_on_pad` and `geometry.end_band_film`, on random states of moto_127cc's skirt with its
own shape and with a negative ovality (the branch where the minimum leaves phi = 0); and the kernel
compiled against the same function interpreted (`.py_func`): the same bits."""

from __future__ import annotations

import numpy as np
import pytest

from piston_vib_core.models.secondary import film_views as fv
from piston_vib_core.models.secondary.geometry import end_band_film, min_film_on_pad
from piston_vib_core.models.secondary.presets import moto_127cc_params
from piston_vib_core.models.secondary.stream import SecondaryStream


def _views(s: SecondaryStream, et, eb, vt, vb, fn=fv.film_views) -> np.ndarray:  # type: ignore[no-untyped-def]
    out = np.empty((et.size, fv.N_VIEWS))
    fn(et, eb, vt, vb, s._a_all, s._w_b_all, s.geom.ovality_m, s._cos_arc, s._n_top, s._i_pin, s._n_band_top,
       s._i_band_bottom, out)  # fmt: skip
    return out


@pytest.mark.parametrize("ovality_m", [None, -30e-6])
def test_the_kernel_is_the_numpy_reference(ovality_m: float | None, tmp_path) -> None:  # type: ignore[no-untyped-def]
    changes = {} if ovality_m is None else {"skirt_ovality_m": ovality_m}
    s = SecondaryStream(moto_127cc_params(film_solver="direct", **changes), cache_dir=tmp_path)
    c = s.params.clearance_m
    rng = np.random.default_rng(7)
    n = 400
    et, eb = rng.uniform(-1.6 * c, 1.6 * c, n), rng.uniform(-1.6 * c, 1.6 * c, n)
    et[:20] = 0.0  # the centred skirt: ties between the pads
    eb[:20] = 0.0
    vt, vb = rng.normal(0, 0.02, n), rng.normal(0, 0.02, n)
    got = _views(s, et, eb, vt, vb)
    z = s._z_all
    h_t, vt_t, z_t = min_film_on_pad(s.geom, z, et, eb, +1)
    h_a, vt_a, z_a = min_film_on_pad(s.geom, z, et, eb, -1)
    thrust = h_t <= h_a
    np.testing.assert_array_equal(got[:, fv.V_H_MIN], np.where(thrust, h_t, h_a))
    np.testing.assert_array_equal(got[:, fv.V_SIDE], np.where(thrust, 1.0, -1.0))
    np.testing.assert_allclose(got[:, fv.V_VT], np.where(thrust, vt_t, vt_a), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(z[got[:, fv.V_Z_INDEX].astype(int)], np.where(thrust, z_t, z_a))
    parts = (z[: s._n_top], z[s._i_pin :])
    bands = (slice(0, s._n_band_top), slice(s._i_band_bottom, z.size))
    for end in range(2):
        for side_i, side in enumerate((+1, -1)):
            want = min_film_on_pad(s.geom, parts[end], et, eb, side)[0]
            np.testing.assert_array_equal(got[:, fv.V_PART_TOP_THRUST + 2 * end + side_i], want)
            h, rate = end_band_film(s.geom, s._a_all[bands[end]], s._w_b_all[bands[end]], et, eb, vt, vb, side)
            np.testing.assert_array_equal(got[:, fv.V_BAND_TOP_THRUST + 2 * end + side_i], h)
            np.testing.assert_allclose(got[:, fv.V_RATE_TOP_THRUST + 2 * end + side_i], rate, rtol=1e-14, atol=1e-20)
    # the pads and the ends differ, so the columns are not all the same number
    assert np.ptp(got[:, fv.V_PART_TOP_THRUST : fv.V_BAND_TOP_THRUST], axis=1).max() > 0.1 * c
    if ovality_m is not None:  # the ovality branch was taken: minima off phi = 0
        assert np.count_nonzero(np.abs(got[:, fv.V_VT] % np.pi) > 1e-6) > 10


def test_compiled_and_interpreted_give_the_same_bits(tmp_path) -> None:  # type: ignore[no-untyped-def]
    s = SecondaryStream(moto_127cc_params(film_solver="direct", skirt_ovality_m=-20e-6), cache_dir=tmp_path)
    c = s.params.clearance_m
    rng = np.random.default_rng(3)
    et, eb = rng.uniform(-1.5 * c, 1.5 * c, 50), rng.uniform(-1.5 * c, 1.5 * c, 50)
    vt, vb = rng.normal(0, 0.02, 50), rng.normal(0, 0.02, 50)
    np.testing.assert_array_equal(_views(s, et, eb, vt, vb), _views(s, et, eb, vt, vb, fv.film_views.py_func))
