"""What the outputs and the cycle tracker read of the film at each integrator point, as a compiled kernel.

`film_views` takes the skirt ends' eccentricities and speeds at n points and gives, per point, on the
z samples of the stream (4 per film cell, plus the pin's z) and both pads (side s = +1 thrust, -1
anti-thrust): the minimum film with its side, circumferential angle and z; the minimum over the part
between the pin and each end; and the end bands' film and its rate (the impact metric,
docs/secondary.md section 7). Along a z line h(vt) = a - s e cos(phi) + (D_ov/2) sin^2(phi): its minimum
over |phi| <= arc is at phi = 0 unless the ovality is negative and |e| < |D_ov| (then at
cos phi = s e / |D_ov|, clipped to the arc). The rate at an end band's minimum is the rate at its place,
dh/dt = -s (e_t' (1 - w) + e_b' w) cos(phi) (h is stationary there along the band and the arc).

`geometry.min_film_on_pad` and `geometry.end_band_film` are the vectorised numpy reference of the same
arithmetic; test/core/models/secondary/test_film_views.py holds the kernel to them.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..._jit import kernel

FloatArray = NDArray[np.float64]

# the columns of film_views' output
(V_H_MIN, V_SIDE, V_VT, V_Z_INDEX, V_PART_TOP_THRUST, V_PART_TOP_ANTI, V_PART_BOTTOM_THRUST, V_PART_BOTTOM_ANTI,
 V_BAND_TOP_THRUST, V_BAND_TOP_ANTI, V_BAND_BOTTOM_THRUST, V_BAND_BOTTOM_ANTI, V_RATE_TOP_THRUST, V_RATE_TOP_ANTI,
 V_RATE_BOTTOM_THRUST, V_RATE_BOTTOM_ANTI) = range(16)  # fmt: skip
N_VIEWS = 16
EndSide = tuple[tuple[FloatArray, FloatArray], tuple[FloatArray, FloatArray]]


def by_end_and_side(out: FloatArray, first: int) -> EndSide:
    """The four columns from `first` (top thrust, top anti, bottom thrust, bottom anti) as [end][side]."""
    return (out[:, first], out[:, first + 1]), (out[:, first + 2], out[:, first + 3])


@kernel
def _film(a: float, se: float, dov: float, cos_arc: float) -> tuple[float, float]:
    """(h, cos phi) of one z line's minimum over the pad: a = c + f_p(z), se = s e(z)."""
    if dov < 0.0:
        c = se / (-dov)
        c = min(max(c, cos_arc), 1.0)
        return a - se * c + 0.5 * dov * (1.0 - c * c), c
    return a - se, 1.0


@kernel
def film_views(
    e_top_m: FloatArray,
    e_bottom_m: FloatArray,
    v_top_m_per_s: FloatArray,
    v_bottom_m_per_s: FloatArray,
    rest_m: FloatArray,
    w_bottom: FloatArray,
    ovality_m: float,
    cos_arc: float,
    n_top: int,
    i_pin: int,
    n_band_top: int,
    i_band_bottom: int,
    out: FloatArray,
) -> None:
    """Fill out[i, :N_VIEWS] (the V_* columns) for each point i.

    rest_m = c + f_p(z) and w_bottom = z / l_s at the nz z samples (ascending from the top edge);
    z[:n_top] runs from the top edge to the pin, z[i_pin:] from the pin to the bottom edge, z[:n_band_top]
    and z[i_band_bottom:] are the end bands. Minima are the first index of the smallest value; the
    thrust pad wins a tie for the minimum film. V_Z_INDEX is the index into z of the minimum.
    """
    nz = rest_m.size
    # z in segments that each lie wholly inside or outside every range (the parts, the bands): a segment's
    # minimum (its first smallest) updates the ranges it lies in, in z order, so each range gets its own first
    # smallest, with one comparison per z sample in the inner loop
    cuts = (n_band_top, n_top, i_pin, i_band_bottom)
    for i in range(e_top_m.size):
        et, eb = e_top_m[i], e_bottom_m[i]
        best_h, best_c, best_k, best_side = math.inf, 1.0, 0, 1.0
        for row in range(2):
            s = 1.0 if row == 0 else -1.0
            h_row, c_row, k_row = math.inf, 1.0, 0
            part_t, part_b = math.inf, math.inf
            band_t, band_tc, band_tk = math.inf, 1.0, 0
            band_b, band_bc, band_bk = math.inf, 1.0, 0
            lo = 0
            while lo < nz:
                hi = nz
                for cut in cuts:
                    if lo < cut < hi:
                        hi = cut
                seg_h, seg_c, seg_k = math.inf, 1.0, lo
                for k in range(lo, hi):
                    w = w_bottom[k]
                    se = s * (et * (1.0 - w) + eb * w)
                    h, c = _film(rest_m[k], se, ovality_m, cos_arc)
                    if h < seg_h:
                        seg_h, seg_c, seg_k = h, c, k
                if seg_h < h_row:
                    h_row, c_row, k_row = seg_h, seg_c, seg_k
                if lo < n_top and seg_h < part_t:
                    part_t = seg_h
                if lo >= i_pin and seg_h < part_b:
                    part_b = seg_h
                if lo < n_band_top and seg_h < band_t:
                    band_t, band_tc, band_tk = seg_h, seg_c, seg_k
                if lo >= i_band_bottom and seg_h < band_b:
                    band_b, band_bc, band_bk = seg_h, seg_c, seg_k
                lo = hi
            if row == 0 or h_row < best_h:
                best_h, best_c, best_k, best_side = h_row, c_row, k_row, s
            out[i, V_PART_TOP_THRUST + row] = part_t
            out[i, V_PART_BOTTOM_THRUST + row] = part_b
            out[i, V_BAND_TOP_THRUST + row] = band_t
            out[i, V_BAND_BOTTOM_THRUST + row] = band_b
            w = w_bottom[band_tk]
            out[i, V_RATE_TOP_THRUST + row] = -s * (v_top_m_per_s[i] * (1.0 - w) + v_bottom_m_per_s[i] * w) * band_tc
            w = w_bottom[band_bk]
            out[i, V_RATE_BOTTOM_THRUST + row] = -s * (v_top_m_per_s[i] * (1.0 - w) + v_bottom_m_per_s[i] * w) * band_bc
        phi = math.acos(min(1.0, max(-1.0, best_c)))
        out[i, V_H_MIN] = best_h
        out[i, V_SIDE] = best_side
        out[i, V_VT] = phi if best_side > 0.0 else math.pi + phi
        out[i, V_Z_INDEX] = best_k
