"""replay/engine_pressures.py: an engine's per-cylinder pressure topics joined to its crank samples, without
a graph: however the topics' messages interleave (each topic in its own stamp order), each sample leaves
once, in order, with each cylinder's own pressure (or None where that cylinder's topic is silent)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from piston_vib_ros.replay.engine_pressures import EnginePressures
from piston_vib_ros.replay.inputs import Rejected, Sample, Samples
from piston_vib_ros.replay.pressure_pairing import PairingSettings

MS = 1_000_000
SETTINGS = PairingSettings(tolerance_s=1e-6, max_gap_s=1e-6, wait_s=10.0)


def pressure_msg(stamp_ns: int, p: float) -> SimpleNamespace:
    sec, nsec = divmod(stamp_ns, 1_000_000_000)
    return SimpleNamespace(fluid_pressure=p, header=SimpleNamespace(stamp=SimpleNamespace(sec=sec, nanosec=nsec)))


def sample(i: int) -> Sample:
    return Sample("joint_state", (i + 1) * MS, 0.01 * i, 0.0, 100.0)


@pytest.mark.parametrize("seed", range(6))
def test_samples_leave_in_order_with_each_cylinders_pressure_whatever_the_arrival_order(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n, cylinders, streaming = 60, 4, (1, 3, 4)  # cylinder 2 never streams: its model
    join = EnginePressures(cylinders, SETTINGS, 0.5)
    handlers = join.handlers()
    # every cylinder's first pressure comes first (its stream is then seen); then the streams (the samples and
    # each cylinder's pressures, each in its own stamp order, as every topic is) merged in a random order
    events = [("p", k, 0) for k in streaming]
    streams = [[("s", 0, i) for i in range(n)]] + [[("p", k, i) for i in range(1, n)] for k in streaming]
    while any(streams):
        live = [q for q in streams if q]
        events.append(live[rng.integers(len(live))].pop(0))
    out: list[Sample] = []
    for t, (kind, k, i) in enumerate(events):
        arrival = 10 * MS + t * 1000
        if kind == "s":
            out += join.add([sample(i)], arrival)
        else:
            out += handlers[f"cylinder_{k}/pressure"](pressure_msg((i + 1) * MS, 1e5 * k + i), arrival)
    assert [s.stamp_ns for s in out] == [(i + 1) * MS for i in range(n)]
    for i, s in enumerate(out):
        assert s.cylinder_pressures_pa == [1e5 * 1 + i, None, 1e5 * 3 + i, 1e5 * 4 + i]
    assert join.waiting == 0 and not join.counters


def test_a_missing_pressure_drops_the_sample_under_its_cylinder_and_expiry_frees_the_rest() -> None:
    join = EnginePressures(2, SETTINGS, 0.5)
    h = join.handlers()
    out = h["cylinder_2/pressure"](pressure_msg(1 * MS, 2e5), 0)
    out += join.add([sample(0), sample(1), sample(2)], 1)  # sample 1 (stamp 2 ms) never gets cylinder 2's
    out += h["cylinder_2/pressure"](pressure_msg(3 * MS, 2e5), 2)
    assert [s.stamp_ns for s in out] == [1 * MS, 3 * MS]
    assert join.counters == {"cylinder_2/pressure_unpaired": 1}
    assert join.unpaired() == 1
    # a sample still waiting when its wait is over leaves with what is held: none near it, so dropped
    out = join.add([sample(5)], 3)
    assert out == [] and join.waiting == 1
    assert join.expire(3 + 11_000_000_000) == [] and join.waiting == 0
    assert join.counters["cylinder_2/pressure_unpaired"] == 2


def test_bad_pressures_are_refused_under_their_cylinder_and_the_latest_serves_unstamped_samples() -> None:
    join = EnginePressures(3, SETTINGS, 0.5)
    h = join.handlers()
    with pytest.raises(Rejected, match=r"cylinder_2/pressure nan dropped") as exc:
        h["cylinder_2/pressure"](pressure_msg(MS, math.nan), 0)
    assert exc.value.reason == "cylinder_2/pressure_non_finite"
    with pytest.raises(Rejected, match=r"cylinder_3/pressure dropped") as exc:
        h["cylinder_3/pressure"](pressure_msg(MS, 1e12), 0)
    assert exc.value.reason == "cylinder_3/pressure_out_of_range"
    assert join.counters == {"cylinder_2/pressure_non_finite": 1, "cylinder_3/pressure_out_of_range": 1}
    h["cylinder_3/pressure"](pressure_msg(MS, 3e5), 0)
    pair = join.latest(Sample("pair", 5, 0.0, 0.0), 100)
    assert pair.cylinder_pressures_pa == [None, None, 3e5]
    assert join.latest(Sample("pair", 6, 0.0, 0.0), 600_000_000).cylinder_pressures_pa == [None, None, None]  # stale
    batch = Samples("batch", np.arange(4, dtype=np.int64), np.zeros(4), np.zeros(4))
    got = join.latest_for(batch, 200).cylinder_pressures_pa
    assert got is not None and got[0] is None and got[1] is None
    np.testing.assert_array_equal(got[2], np.full(4, 3e5))
