"""piston_vib_ros/nodes/stamp_gaps.py: the period learnt from the stamps, the samples a gap skipped."""

from __future__ import annotations

import numpy as np
import pytest

from piston_vib_ros.nodes.stamp_gaps import WINDOW, StampGaps

T0 = 1_797_000_000 * 1_000_000_000
MS = 1_000_000


def test_stamp_gaps_learn_the_period_and_count_the_samples_skipped() -> None:
    gaps = StampGaps(max_gap_s=0.5)
    rng = np.random.default_rng(3)
    stamps = T0 + np.arange(200) * MS + rng.integers(-100_000, 100_000, 200)  # 1 kHz, +-0.1 ms jitter
    kept = np.delete(stamps, [50, 120, 121, 122])  # one sample lost, then three in a row
    skipped = [gaps.add(int(s)) for s in kept]
    assert sum(skipped) == 4 and gaps.gaps == 2 and gaps.missing == 4
    assert skipped[50] == 1 and skipped[119] == 3  # on the sample after each gap
    # before the period is learnt nothing counts; a pause beyond max_gap_s is a restart, not a loss
    fresh = StampGaps(max_gap_s=0.5)
    assert fresh.add_many(np.array([T0, T0 + MS, T0 + 5 * MS])) == 0
    series = T0 + np.arange(WINDOW + 2) * MS
    assert fresh.add_many(np.concatenate([series + 10**9, [series[-1] + 10**9 + 2 * 10**9]])) == 0
    assert fresh.gaps == 0


def state(g: StampGaps) -> tuple[object, ...]:
    return (g.gaps, g.missing, g._last_ns, list(g._steps), g._period_ns, g._since_update)


@pytest.mark.parametrize("seed", range(8))
def test_a_batch_taken_at_once_leaves_what_stamp_by_stamp_leaves(seed: int) -> None:
    """add_many's batch path against add per stamp: the same counts and the same learnt state."""
    rng = np.random.default_rng(seed)
    n = 5000
    period = int(rng.choice([MS, MS // 2, 55_555]))
    steps = period + rng.integers(-period // (2 + seed % 3 * 20), period // 4, n)  # jitter: wide to narrow
    drift = np.cumsum(rng.integers(-2, 3, n)) * 50  # a clock whose period wanders
    lost = rng.random(n) < 0.004  # now and then one sample (or a run of them) lost
    steps[lost] *= rng.integers(2, 5, int(lost.sum()))
    steps[rng.integers(0, n, 2)] = 10**9  # pauses: restarts
    steps[rng.integers(0, n, 2)] = -period  # stamps backwards
    stamps = T0 + np.cumsum(steps + drift)
    one_by_one, batched = StampGaps(max_gap_s=0.5), StampGaps(max_gap_s=0.5)
    skipped_each = sum(one_by_one.add(int(s)) for s in stamps)
    cuts = np.sort(rng.choice(np.arange(1, n), 60, replace=False))
    skipped_batched, at_once = 0, 0
    for part in np.split(stamps, cuts):
        at_once += batched._ordinary_run(part)
        skipped_batched += batched.add_many(part)
    assert skipped_batched == skipped_each and skipped_each > 0
    assert state(batched) == state(one_by_one)
    if seed % 3:  # narrow jitter: most stamps were taken in runs, not one by one
        assert at_once > n // 2
