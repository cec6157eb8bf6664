"""InputAssembler: messages -> samples, and every message-level rejection (real message types)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from sensor_msgs.msg import FluidPressure, JointState
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension

from piston_vib_ros.replay.inputs import InputAssembler, Rejected

MS = 1_000_000
T0 = 1_797_000_000 * 1_000_000_000


def joint_state(stamp_ns: int, names=("crank",), position=(1.0,), velocity=(), effort=(2.0,)) -> JointState:
    msg = JointState(name=list(names), position=list(position), velocity=list(velocity), effort=list(effort))
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    return msg


def batch(rows: np.ndarray, label: str | None = None, dims: int = 2, strides: tuple[int, int] | None = None):
    msg = Float64MultiArray()
    n, f = rows.shape
    s0, s1 = strides or (n * f, f)
    layout = [
        MultiArrayDimension(label="samples", size=n, stride=s0),
        MultiArrayDimension(label=label if label is not None else "", size=f, stride=s1),
    ]
    msg.layout.dim = layout[:dims]
    msg.data = rows.ravel().tolist()
    return msg


def test_joint_state_picks_the_configured_joint_and_keeps_the_stamp() -> None:
    a = InputAssembler("crank")
    msg = joint_state(T0 + 5, names=("wheel", "crank"), position=(9.0, 1.5), velocity=(0.0, 300.0), effort=(0, 7.0))
    s = a.joint_state(msg, arrival_ns=T0 + 999)
    assert (s.source, s.stamp_ns, s.theta_rad, s.torque_n_m, s.omega_rad_s, s.pressure_pa) == (
        "joint_state", T0 + 5, 1.5, 7.0, 300.0, None
    )  # fmt: skip
    assert a.joint_state(joint_state(T0), arrival_ns=T0).omega_rad_s is None  # empty velocity: derive it


def test_unstamped_joint_state_is_stamped_on_arrival_and_counted() -> None:
    a = InputAssembler()
    s = a.joint_state(joint_state(0), arrival_ns=T0 + 42)
    assert s.stamp_ns == T0 + 42
    assert a.counters["stamped_on_arrival"] == 1


@pytest.mark.parametrize(
    ("msg", "reason"),
    [
        (joint_state(T0, names=("wheel",)), "joint_missing"),
        (joint_state(T0, names=()), "joint_missing"),
        (joint_state(T0, position=(1.0, 2.0)), "length_mismatch"),
        (joint_state(T0, effort=()), "length_mismatch"),
        (joint_state(T0, velocity=(1.0, 2.0)), "length_mismatch"),
    ],
)
def test_bad_joint_states_are_rejected_and_counted(msg: JointState, reason: str) -> None:
    a = InputAssembler("crank")
    with pytest.raises(Rejected) as info:
        a.joint_state(msg, arrival_ns=T0)
    assert info.value.reason == reason
    assert a.counters[reason] == 1
    assert "crank" in info.value.text or "length" in info.value.text


def test_angle_torque_pairing_is_latest_value_stamped_on_torque_arrival() -> None:
    a = InputAssembler(stale_after_s=0.5)
    with pytest.raises(Rejected, match="no crank/angle yet") as info:
        a.torque(Float64(data=1.0), arrival_ns=T0)
    assert info.value.reason == "torque_without_angle"
    a.angle(Float64(data=0.1), arrival_ns=T0)
    a.angle(Float64(data=0.2), arrival_ns=T0 + MS)
    s = a.torque(Float64(data=3.0), arrival_ns=T0 + 2 * MS)
    assert (s.source, s.stamp_ns, s.theta_rad, s.torque_n_m) == ("pair", T0 + 2 * MS, 0.2, 3.0)
    with pytest.raises(Rejected, match="old"):
        a.torque(Float64(data=3.0), arrival_ns=T0 + 600 * MS)  # the angle went stale
    assert a.counters["torque_without_angle"] == 2


def test_latest_pressure_goes_with_later_unstamped_samples_until_stale_and_nan_keeps_the_old_one() -> None:
    """The angle/torque pair and a batch without a pressure column take the latest pressure;
    JointState samples pair by stamp instead (test_pressure_pairing.py)."""
    a = InputAssembler(stale_after_s=0.5)
    a.pressure(FluidPressure(fluid_pressure=2.0e5), arrival_ns=T0)
    with pytest.raises(Rejected) as info:
        a.pressure(FluidPressure(fluid_pressure=math.nan), arrival_ns=T0 + MS)
    assert info.value.reason == "pressure_non_finite"
    a.angle(Float64(data=0.1), arrival_ns=T0 + MS)
    assert a.torque(Float64(data=3.0), arrival_ns=T0 + 2 * MS).pressure_pa == 2.0e5
    rows = np.array([[1.0, 0.1, 300.0, 5.0], [1.001, 0.2, 300.0, 6.0]])
    np.testing.assert_array_equal(a.batch(batch(rows), arrival_ns=T0 + 3 * MS).pressure_pa, [2.0e5, 2.0e5])
    a.angle(Float64(data=0.1), arrival_ns=T0 + 899 * MS)
    assert a.torque(Float64(data=3.0), arrival_ns=T0 + 900 * MS).pressure_pa is None
    assert a.batch(batch(rows), arrival_ns=T0 + 900 * MS).pressure_pa is None


def test_batch_rows_become_samples_with_t_as_stamp_and_t_echoed() -> None:
    a = InputAssembler()
    t = 1_797_000_000.0 + np.arange(3) * 1e-3
    rows = np.column_stack((t, [0.1, 0.2, 0.3], [300.0] * 3, [1.0, 2.0, 3.0], [1e5, 2e5, 3e5]))
    s = a.batch(batch(rows, label="t_s,theta_rad,omega_rad_s,torque_n_m,pressure_pa"), arrival_ns=T0)
    np.testing.assert_array_equal(s.stamp_ns, np.rint(t * 1e9).astype(np.int64))
    np.testing.assert_array_equal(s.t_column_s, t)
    np.testing.assert_array_equal(s.theta_rad, [0.1, 0.2, 0.3])
    np.testing.assert_array_equal(s.torque_n_m, [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(s.omega_rad_s, [300.0] * 3)
    np.testing.assert_array_equal(s.pressure_pa, [1e5, 2e5, 3e5])


def test_batch_row_with_non_finite_t_is_handed_on_as_non_finite() -> None:
    rows = np.array([[0.0, 0.1, 1.0, 1.0], [math.nan, 0.2, 1.0, 1.0], [1e12, 0.2, 1.0, 1.0]])
    s = InputAssembler().batch(batch(rows), arrival_ns=T0)
    assert np.isfinite(s.theta_rad).tolist() == [True, False, False]


def _ragged() -> Float64MultiArray:
    msg = batch(np.ones((3, 4)))
    msg.data = [1.0] * 11
    return msg


def _empty() -> Float64MultiArray:
    msg = batch(np.ones((0, 4)))
    msg.layout.dim[0].stride = 0
    return msg


@pytest.mark.parametrize(
    ("msg", "reason"),
    [
        (_empty(), "batch_empty"),
        (_ragged(), "batch_ragged"),
        (batch(np.ones((3, 3))), "batch_layout"),  # 3 fields
        (batch(np.ones((3, 4)), dims=1), "batch_layout"),
        (batch(np.ones((3, 4)), label="theta_rad,t_s,omega_rad_s,torque_n_m"), "batch_layout"),
        (batch(np.ones((3, 4)), strides=(12, 3)), "batch_layout"),
    ],
)
def test_bad_batches_are_rejected_and_counted(msg: Float64MultiArray, reason: str) -> None:
    a = InputAssembler()
    with pytest.raises(Rejected) as info:
        a.batch(msg, arrival_ns=T0)
    assert info.value.reason == reason
    assert a.counters[reason] == 1
