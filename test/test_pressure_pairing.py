"""Cylinder pressure paired with JointState samples by stamp (replay/pressure_pairing.py), through
InputAssembler's handlers as the dynamics node calls them, with real message types."""

from __future__ import annotations

from sensor_msgs.msg import FluidPressure, JointState

from piston_vib_ros import topics
from piston_vib_ros.replay.inputs import InputAssembler

MS = 1_000_000
T0 = 1_797_000_000 * 1_000_000_000


def js(stamp_ns: int, theta: float = 0.0) -> JointState:
    msg = JointState(name=["crank"], position=[theta], velocity=[], effort=[1.0])
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    return msg


def pressure(stamp_ns: int, p_pa: float) -> FluidPressure:
    msg = FluidPressure(fluid_pressure=p_pa)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    return msg


class Feed:
    """Messages in arrival order; `ready` collects (stamp, pressure) of every sample let go."""

    def __init__(self, tolerance_s: float = 0.0005, wait_samples: int = 3):
        self.asm = InputAssembler("crank", 0.5, tolerance_s, wait_samples)
        self.handlers = self.asm.handlers()
        self.ready: list[tuple[int, float | None]] = []
        self.t = T0

    def put(self, msg) -> list[tuple[int, float | None]]:
        self.t += MS // 10
        suffix = topics.JOINT_STATE_TOPIC if isinstance(msg, JointState) else topics.PRESSURE_TOPIC
        out = [(s.stamp_ns, s.pressure_pa) for s in self.handlers[suffix](msg, self.t)]
        self.ready += out
        return out

    @property
    def unpaired(self) -> int:
        return self.asm.counters["pressure_unpaired"]


def test_without_a_pressure_stream_samples_go_on_at_once_without_pressure() -> None:
    f = Feed()
    assert f.put(js(T0)) == [(T0, None)]
    assert f.put(js(T0 + MS)) == [(T0 + MS, None)]
    assert f.unpaired == 0


def test_in_order_and_out_of_order_arrivals_pair_by_stamp() -> None:
    in_order, shuffled = Feed(), Feed()
    for k in range(6):
        in_order.put(pressure(T0 + k * MS, 1e5 + k))
        in_order.put(js(T0 + k * MS))
    # the same messages, the crank samples overtaking their pressure by up to two messages
    shuffled.put(pressure(T0, 1e5))
    shuffled.put(js(T0))
    for k in (1, 3, 5):
        shuffled.put(js(T0 + k * MS))
        if k < 5:
            shuffled.put(js(T0 + (k + 1) * MS))
        shuffled.put(pressure(T0 + k * MS, 1e5 + k))
        if k < 5:
            shuffled.put(pressure(T0 + (k + 1) * MS, 1e5 + k + 1))
    expected = [(T0 + k * MS, 1e5 + k) for k in range(6)]
    assert in_order.ready == expected
    assert shuffled.ready == expected
    assert in_order.unpaired == shuffled.unpaired == 0


def test_a_pressure_arriving_after_its_sample_within_the_wait_is_paired() -> None:
    f = Feed(wait_samples=3)
    f.put(pressure(T0, 1e5))
    f.put(js(T0))
    assert f.put(js(T0 + MS)) == []  # waits for its pressure
    assert f.put(js(T0 + 2 * MS)) == []
    assert f.put(pressure(T0 + MS, 2e5)) == [(T0 + MS, 2e5)]  # the later sample still waits
    assert f.put(pressure(T0 + 2 * MS, 3e5)) == [(T0 + 2 * MS, 3e5)]
    assert f.unpaired == 0


def test_a_missing_pressure_drops_its_sample_after_the_wait_and_later_samples_go_on() -> None:
    f = Feed(wait_samples=2)
    f.put(pressure(T0, 1e5))
    f.put(js(T0))
    f.put(js(T0 + MS))  # its pressure never comes
    f.put(js(T0 + 2 * MS))
    assert f.put(js(T0 + 3 * MS)) == []  # 3 later samples > the wait of 2: T0 + MS dropped, not solved stale
    assert f.unpaired == 1
    assert f.put(pressure(T0 + 2 * MS, 3e5)) == [(T0 + 2 * MS, 3e5)]
    assert f.put(pressure(T0 + 3 * MS, 4e5)) == [(T0 + 3 * MS, 4e5)]
    assert [stamp for stamp, _ in f.ready] == [T0, T0 + 2 * MS, T0 + 3 * MS]
    assert f.unpaired == 1


def test_a_pressure_outside_the_tolerance_is_not_a_partner() -> None:
    f = Feed(tolerance_s=0.0005, wait_samples=3)
    f.put(pressure(T0, 1e5))
    f.put(js(T0))
    # stamped 0.6 ms after the sample: beyond the tolerance, and later than it, so it decides
    assert f.put(js(T0 + MS)) == []
    assert f.put(pressure(T0 + MS + 600_000, 2e5)) == []
    assert f.unpaired == 1
    # within the tolerance: three candidates (0.4, 0.3 ms before, 0.1 ms after), the nearest wins
    f.put(pressure(T0 + 2 * MS - 300_000, 3e5))
    assert f.put(js(T0 + 2 * MS)) == []  # no pressure stamped at or after it yet
    assert f.put(pressure(T0 + 2 * MS + 100_000, 4e5)) == [(T0 + 2 * MS, 4e5)]
    assert f.unpaired == 1


def test_samples_still_waiting_at_the_end_are_counted_unpaired() -> None:
    f = Feed(wait_samples=5)
    f.put(pressure(T0, 1e5))
    f.put(js(T0))
    f.put(js(T0 + MS))
    f.put(js(T0 + 2 * MS))
    assert f.asm.pairing.finish() == 2
    assert f.unpaired == 2
    assert f.ready == [(T0, 1e5)]


def test_a_stale_pressure_stream_is_no_stream() -> None:
    """Once no pressure arrived for stale_after_s the stream has stopped: samples go on without one."""
    f = Feed()
    f.put(pressure(T0, 1e5))
    f.t += 600 * MS
    assert f.put(js(T0 + 600 * MS)) == [(T0 + 600 * MS, None)]
    assert f.unpaired == 0
