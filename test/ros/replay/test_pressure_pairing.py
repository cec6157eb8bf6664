"""Cylinder pressure paired with JointState samples by stamp (replay/pressure_pairing.py), through
InputAssembler's handlers as the dynamics node calls them, with real message types."""

from __future__ import annotations

import numpy as np
import pytest
from sensor_msgs.msg import FluidPressure, JointState

from piston_vib_ros import topics
from piston_vib_ros.replay.inputs import InputAssembler
from piston_vib_ros.replay.pressure_pairing import UNPAIRED, PairingSettings

MS = 1_000_000
T0 = 1_797_000_000 * 1_000_000_000
TIGHT = PairingSettings(tolerance_s=0.0005, max_gap_s=0.0025, wait_s=0.05, max_waiting=1000)  # a 1 kHz stream's


def js(stamp_ns: int, theta: float = 0.0) -> JointState:
    msg = JointState(name=["crank"], position=[theta], velocity=[], effort=[1.0])
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    return msg


def pressure(stamp_ns: int, p_pa: float) -> FluidPressure:
    msg = FluidPressure(fluid_pressure=p_pa)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    return msg


def p_of(stamp_ns: int) -> float:
    """A pressure trace linear in the stamp between any two samples: interpolation is exact."""
    return 1e5 + 1e3 * (stamp_ns - T0) / MS


class Feed:
    """Messages in arrival order, each `step_ns` after the previous one; `ready` collects
    (stamp, pressure) of every sample let go."""

    def __init__(self, settings: PairingSettings = TIGHT, step_ns: int = MS // 10):
        self.asm = InputAssembler("crank", 0.5, settings)
        self.handlers = self.asm.handlers()
        self.ready: list[tuple[int, float | None]] = []
        self.t = T0
        self.step_ns = step_ns

    def put(self, msg) -> list[tuple[int, float | None]]:
        self.t += self.step_ns
        suffix = topics.JOINT_STATE_TOPIC if isinstance(msg, JointState) else topics.PRESSURE_TOPIC
        return self._keep(self.handlers[suffix](msg, self.t))

    def wait(self, dt_ns: int) -> list[tuple[int, float | None]]:
        """Time passes without a message (the node's timer)."""
        self.t += dt_ns
        return self._keep(self.asm.expire(self.t))

    def _keep(self, samples) -> list[tuple[int, float | None]]:
        out = [(s.stamp_ns, s.pressure_pa) for s in samples]
        self.ready += out
        return out

    @property
    def unpaired(self) -> int:
        return self.asm.counters[UNPAIRED]


def test_without_a_pressure_stream_samples_go_on_at_once_without_pressure() -> None:
    f = Feed()
    assert f.put(js(T0)) == [(T0, None)]
    assert f.put(js(T0 + MS)) == [(T0 + MS, None)]
    assert f.unpaired == 0 and f.asm.pairing.waiting == 0


def test_in_order_and_reordered_arrivals_pair_by_stamp() -> None:
    in_order, reordered = Feed(), Feed()
    for k in range(8):
        in_order.put(pressure(T0 + k * MS, p_of(T0 + k * MS)))
        in_order.put(js(T0 + k * MS))
    # the same messages, the two topics interleaved differently: crank samples overtake their
    # pressure by up to three messages, and pressures run ahead of their samples
    reordered.put(pressure(T0, p_of(T0)))
    reordered.put(js(T0))
    for k in (1, 2, 3):
        reordered.put(js(T0 + k * MS))
    for k in (1, 2, 3, 4, 5):
        reordered.put(pressure(T0 + k * MS, p_of(T0 + k * MS)))
    for k in (4, 5, 6):
        reordered.put(js(T0 + k * MS))
    reordered.put(pressure(T0 + 6 * MS, p_of(T0 + 6 * MS)))
    reordered.put(pressure(T0 + 7 * MS, p_of(T0 + 7 * MS)))
    reordered.put(js(T0 + 7 * MS))
    expected = [(T0 + k * MS, p_of(T0 + k * MS)) for k in range(8)]
    assert in_order.ready == expected
    assert reordered.ready == expected
    assert in_order.unpaired == reordered.unpaired == 0


def test_skewed_stamps_interpolate_between_the_bracketing_pressures() -> None:
    """Pressure sampled 0.3 ms after each crank sample (another clock, another phase)."""
    f = Feed()
    skew = 300_000
    f.put(pressure(T0 - MS + skew, p_of(T0 - MS + skew)))  # the stream runs
    for k in range(6):
        f.put(js(T0 + k * MS))  # each arrives before the pressure after it
        f.put(pressure(T0 + k * MS + skew, p_of(T0 + k * MS + skew)))
    assert [s for s, _ in f.ready] == [T0 + k * MS for k in range(6)] and f.unpaired == 0
    for stamp, p in f.ready:
        assert p == pytest.approx(p_of(stamp), rel=1e-12)
    # after the last pressure: the nearest, 0.2 ms before, is within the tolerance; 0.9 ms is not
    f.put(js(T0 + 5 * MS + 500_000))
    f.put(js(T0 + 6 * MS + 200_000))
    assert [(s.stamp_ns, s.pressure_pa) for s in f.asm.finish()] == [(T0 + 5 * MS + 500_000, p_of(T0 + 5 * MS + skew))]
    assert f.unpaired == 1


def test_pressure_at_one_fortieth_of_the_crank_rate_is_interpolated_for_every_sample() -> None:
    f = Feed(PairingSettings(tolerance_s=0.05, max_gap_s=0.1, wait_s=0.5, max_waiting=1000))
    for k in range(121):
        if k % 40 == 0:
            f.put(pressure(T0 + k * MS, p_of(T0 + k * MS)))
        f.put(js(T0 + k * MS))
    assert len(f.ready) == 121 and f.unpaired == 0
    np.testing.assert_allclose([p for _, p in f.ready], [p_of(s) for s, _ in f.ready], rtol=1e-12)
    # samples after the last pressure wait for a later one; once their wait is over, the
    # nearest pressure within the tolerance (50 ms back) goes with them, none with a farther one
    for k in range(121, 180):
        assert f.put(js(T0 + k * MS)) == []
    assert f.asm.pairing.waiting == 59
    assert f.wait(400 * MS) == [] and f.asm.pairing.waiting == 59  # 0.5 s is not over yet
    late = f.wait(200 * MS)
    assert late == [(T0 + k * MS, p_of(T0 + 120 * MS)) for k in range(121, 171)]
    assert f.unpaired == 9 and f.asm.pairing.waiting == 0  # 171..179: 51 to 59 ms from any pressure


def test_pressure_missing_for_a_stretch_counts_its_samples_and_solves_the_rest() -> None:
    f = Feed()
    lost = set(range(20, 30))
    for k in range(50):
        if k not in lost:
            f.put(pressure(T0 + k * MS, p_of(T0 + k * MS)))
        f.put(js(T0 + k * MS))
    # a hole of 11 ms > max_gap_s 2.5 ms: samples beyond the tolerance of either edge are dropped
    solved = [s for s, _ in f.ready]
    assert f.unpaired == 10
    assert solved == [T0 + k * MS for k in range(50) if k not in lost]
    assert all(p == p_of(s) for s, p in f.ready)  # never a stale pressure


def test_a_lost_pressure_inside_the_gap_limit_is_interpolated() -> None:
    f = Feed()
    for k in range(5):
        if k != 2:
            f.put(pressure(T0 + k * MS, p_of(T0 + k * MS)))
        f.put(js(T0 + k * MS))
    assert f.ready == [(T0 + k * MS, p_of(T0 + k * MS)) for k in range(5)] and f.unpaired == 0


def test_the_wait_is_bounded_and_the_samples_go_on_in_order() -> None:
    f = Feed()
    f.put(pressure(T0, p_of(T0)))
    f.put(js(T0))
    for k in (1, 2, 3):
        assert f.put(js(T0 + k * MS)) == []  # waiting for a pressure stamped at or after them
    assert f.wait(40 * MS) == []
    assert f.wait(20 * MS) == []  # over: none within the tolerance, all three counted
    assert f.unpaired == 3 and f.asm.pairing.waiting == 0
    # the stream has now been silent longer than the wait: no pressure stream, model pressure
    assert f.put(js(T0 + 100 * MS)) == [(T0 + 100 * MS, None)]
    assert f.unpaired == 3


def test_the_waiting_samples_are_bounded_and_the_oldest_decided_first() -> None:
    f = Feed(PairingSettings(tolerance_s=0.0005, max_gap_s=0.0015, wait_s=10.0, max_waiting=5))
    f.put(pressure(T0, p_of(T0)))
    for k in range(12):
        f.put(js(T0 + k * MS))
    # sample 0 is paired exactly; from then on at most 5 wait, the oldest decided without a partner
    assert f.ready == [(T0, p_of(T0))]
    assert f.asm.pairing.waiting == 5 and f.unpaired == 6
    f.put(pressure(T0 + 7 * MS, p_of(T0 + 7 * MS)))
    assert f.ready[1:] == [(T0 + 7 * MS, p_of(T0 + 7 * MS))]


def test_stamps_backwards_are_never_paired_with_a_stale_pressure() -> None:
    f = Feed()
    for k in range(5):
        f.put(pressure(T0 + k * MS, p_of(T0 + k * MS)))
        f.put(js(T0 + k * MS))
    assert f.unpaired == 0
    # a crank sample stamped 3 ms back: its pressures are gone, it is not solved with a newer one
    f.put(js(T0 + 1 * MS))
    assert f.ready[-1] == (T0 + 4 * MS, p_of(T0 + 4 * MS)) and f.unpaired == 1
    # a pressure stamped back (its source's clock jumped) pairs no later sample by mistake
    f.put(pressure(T0 - 500 * MS, 9e6))
    f.put(pressure(T0 + 5 * MS, p_of(T0 + 5 * MS)))
    f.put(js(T0 + 5 * MS))
    assert f.ready[-1] == (T0 + 5 * MS, p_of(T0 + 5 * MS))


def test_samples_still_waiting_at_the_end_are_decided_with_the_pressures_held() -> None:
    f = Feed()
    f.put(pressure(T0, p_of(T0)))
    f.put(js(T0))
    f.put(js(T0 + MS // 4))  # 0.25 ms after the last pressure: within the tolerance
    f.put(js(T0 + 2 * MS))  # 2 ms: beyond
    assert f.asm.pairing.waiting == 2
    assert [(s.stamp_ns, s.pressure_pa) for s in f.asm.finish()] == [(T0 + MS // 4, p_of(T0))]
    assert f.unpaired == 1 and f.asm.pairing.waiting == 0


def test_a_stopping_node_lets_the_waiting_samples_go_uncounted_here() -> None:
    f = Feed()
    f.put(pressure(T0, p_of(T0)))
    f.put(js(T0 + MS))
    assert f.asm.pairing.drop_waiting() == 1
    assert f.asm.pairing.waiting == 0 and f.unpaired == 0


def test_a_pressure_stream_that_falls_silent_is_counted_not_hidden() -> None:
    from piston_vib_ros.replay.pressure_pairing import STREAM_SILENT

    f = Feed()
    f.put(js(T0))  # before any pressure: the model's, not counted (no stream yet)
    assert f.asm.counters[STREAM_SILENT] == 0
    f.put(pressure(T0 + MS, p_of(T0 + MS)))
    f.put(js(T0 + MS))
    f.wait(int(TIGHT.wait_s * 1e9) + MS)  # the pressure source stops for longer than the wait
    got = f.put(js(T0 + 60 * MS)) + f.put(js(T0 + 61 * MS))
    assert got == [(T0 + 60 * MS, None), (T0 + 61 * MS, None)]  # solved with the model's pressure
    assert f.asm.counters[STREAM_SILENT] == 2 and f.unpaired == 0
