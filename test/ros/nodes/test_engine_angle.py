"""nodes/engine_angle.py: an engine's angle over its 720 deg cycle from a wrapped encoder angle."""

from __future__ import annotations

import math

import numpy as np

from piston_vib_ros.nodes.engine_angle import EngineAngle

MS = 1_000_000


def wrapped_run(n: int, step_deg: float = 7.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    stamps = np.arange(n, dtype=np.int64) * MS
    true = np.radians(step_deg) * np.arange(n)
    return stamps, np.mod(true, 2 * math.pi), true


def test_a_wrapped_angle_counts_both_revolutions_and_the_offset_places_the_firing() -> None:
    stamps, wrapped, true = wrapped_run(400)
    for offset in (0.0, 360.0):
        got = EngineAngle(offset, 0.5).many(stamps, wrapped)
        np.testing.assert_allclose(got, true + math.radians(offset), atol=1e-9)


def test_one_sample_at_a_time_equals_the_batch_and_chunks_continue() -> None:
    stamps, wrapped, _ = wrapped_run(300)
    one = EngineAngle(0.0, 0.5)
    singles = np.array([one.one(int(s), float(t)) for s, t in zip(stamps, wrapped, strict=True)])
    chunked = EngineAngle(0.0, 0.5)
    parts = [chunked.many(stamps[i : i + 37], wrapped[i : i + 37]) for i in range(0, 300, 37)]
    np.testing.assert_allclose(np.concatenate(parts), singles, atol=1e-12)


def test_nan_passes_through_without_losing_the_count_and_a_gap_starts_afresh() -> None:
    stamps, wrapped, true = wrapped_run(120)
    theta = wrapped.copy()
    theta[60] = math.nan
    got = EngineAngle(0.0, 0.5).many(stamps, theta)
    assert math.isnan(got[60])
    keep = np.arange(120) != 60
    np.testing.assert_allclose(got[keep], true[keep], atol=1e-9)
    angle = EngineAngle(0.0, 0.5)
    angle.many(stamps, wrapped)
    after_gap = angle.one(int(stamps[-1]) + 10**9, 1.0)  # 1 s later: the raw angle, the count lost
    assert after_gap == 1.0
    # a repeated sample moves nothing; the next continues the count
    angle2 = EngineAngle(0.0, 0.5)
    first = angle2.many(stamps[:100], wrapped[:100])
    assert angle2.one(int(stamps[99]), float(wrapped[99])) == first[-1]
    assert math.isclose(angle2.one(int(stamps[100]), float(wrapped[100])), true[100], abs_tol=1e-9)
