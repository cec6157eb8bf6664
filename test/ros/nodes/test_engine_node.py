"""piston_dynamics serving an engine (cylinders > 1) over real DDS: cylinder_K/ topics and engine/forces.

Expected values come from the core's EngineStream (engine/engine_stream.py), which
test/core/engine/test_engine_stream.py holds to single-cylinder streams and the offline engine solve.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
import pytest
from _ros_harness import OUTPUT_TYPES, Harness, batch_msg
from rcl_interfaces.msg import SetParametersResult
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

import piston_vib_core as pv
from piston_vib_core.engine.engine_stream import EngineStream
from piston_vib_core.params import PistonParams
from piston_vib_ros import topics
from piston_vib_ros.nodes.messages import parse_batch_out
from piston_vib_ros.nodes.ros_params import to_ros_value

T0 = 1_797_000_000 * 1_000_000_000
RPM = 1680.0
W = 2 * math.pi * RPM / 60
CYLINDERS = 4
PER_SAMPLE = (topics.DISPLACEMENT_TOPIC, topics.WRENCH_TOPIC)
WATCHED = {
    **{
        topics.cylinder_prefix(k) + t: OUTPUT_TYPES[t]
        for k in range(1, CYLINDERS + 1)
        for t in (*PER_SAMPLE, topics.BATCH_OUT_TOPIC, topics.CYCLE_TOPIC)
    },
    topics.ENGINE_FORCES_TOPIC: Float64MultiArray,
}


def preset_overrides(name: str) -> dict[str, object]:
    """The preset's parameters that differ from the defaults, as ROS parameter values."""
    values, defaults = pv.load_preset(name).to_dict(), PistonParams().to_dict()
    return {k: to_ros_value(k, v) for k, v in values.items() if v != defaults[k]}


@pytest.fixture
def harness(ros_context: object, ros_namespace: str) -> Iterator[Harness]:
    h = Harness(
        ros_context, ros_namespace, WATCHED, model="squeeze", marker_rate_hz=0.0, **preset_overrides("lu2018_i4")
    )
    yield h
    h.close()


def crank(n: int, step_deg: float = 2.0) -> dict[str, np.ndarray]:
    dt_ns = round(math.radians(step_deg) / W * 1e9)
    stamps = T0 + np.arange(n, dtype=np.int64) * dt_ns
    t = (stamps - stamps[0]) * 1e-9
    # wrapped to one revolution, as an encoder gives it: the node unwraps it (theta = 0 at cylinder 1's firing)
    return {"stamp_ns": stamps, "t": t, "theta": np.mod(W * t, 2 * math.pi), "omega": np.full(n, W)}


def engine_rows(h: Harness) -> dict[str, np.ndarray]:
    msgs = h.outputs[topics.ENGINE_FORCES_TOPIC]
    assert msgs[0].layout.dim[1].label == topics.ENGINE_FORCES_LABEL
    table = np.concatenate([np.asarray(m.data).reshape(-1, len(topics.ENGINE_FORCES_FIELDS)) for m in msgs])
    return {name: table[:, k] for k, name in enumerate(topics.ENGINE_FORCES_FIELDS)}


def assert_close(actual: np.ndarray, expected: np.ndarray) -> None:
    np.testing.assert_allclose(actual, expected, rtol=1e-9, atol=1e-12 * max(1.0, float(np.abs(expected).max())))


def test_joint_states_give_every_cylinder_and_the_block_equal_to_the_core(harness: Harness) -> None:
    n = 720  # two cycles: which revolution fires must come from the unwrapping
    data = crank(n)
    pub = harness.publisher(topics.JOINT_STATE_TOPIC, JointState)
    for k in range(n):
        msg = JointState(name=["crank"], position=[data["theta"][k]], effort=[0.0], velocity=[data["omega"][k]])
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(data["stamp_ns"][k]), 1_000_000_000)
        pub.publish(msg)
        harness.executor.spin_once(timeout_sec=0)
    watched = [topics.cylinder_prefix(k) + t for k in range(1, CYLINDERS + 1) for t in PER_SAMPLE]
    assert harness.spin_until(
        lambda: (
            all(len(harness.outputs[t]) >= n for t in watched) and len(harness.outputs[topics.ENGINE_FORCES_TOPIC]) >= n
        )
    )
    ref = EngineStream(pv.load_preset("lu2018_i4"), "squeeze").process(
        data["t"], W * data["t"], np.zeros(n), data["omega"]
    )
    for k in range(1, CYLINDERS + 1):
        disp = harness.outputs[topics.cylinder_prefix(k) + topics.DISPLACEMENT_TOPIC]
        wrench = harness.outputs[topics.cylinder_prefix(k) + topics.WRENCH_TOPIC]
        assert_close(np.array([m.vector.x for m in disp]), ref.cylinders[k - 1].x_m)
        assert_close(np.array([m.wrench.force.x for m in wrench]), ref.cylinders[k - 1].fx_n)
    got = engine_rows(harness)
    np.testing.assert_array_equal(got["t_s"], data["stamp_ns"] * 1e-9)
    np.testing.assert_allclose(got["theta_rad"], np.mod(W * data["t"], 4 * math.pi), atol=1e-9)
    for name in ("F_shake_z_N", "M_shake_x_N_m", "T_reaction_N_m", "F_side_sum_N"):
        assert_close(got[name], ref.engine[name])
    assert np.abs(got["F_shake_z_N"]).max() > 100.0  # a flat-crank 4 shakes at twice the crank speed
    assert harness.diag_at_least({"samples_solved": n, f"published.{topics.ENGINE_FORCES_TOPIC}": n})
    assert int(harness.diagnostics[f"published.{topics.cylinder_prefix(2)}{topics.DISPLACEMENT_TOPIC}"]) == n
    assert harness.diagnostics["dropped_total"] == "0"
    # no single-cylinder topics on an engine node; the pressures are modelled, so no cylinder/pressure input
    names = {name for name, _ in harness.node.get_topic_names_and_types()}
    assert f"{harness.namespace}/{topics.FORCE_TOPIC}" not in names
    assert not harness.node.get_subscriptions_info_by_topic(f"{harness.namespace}/{topics.PRESSURE_TOPIC}")


def test_batches_give_per_cylinder_batches_and_the_block_and_bad_rows_are_dropped(harness: Harness) -> None:
    per, count = 180, 2
    n = per * count
    data = crank(n)
    t_col = data["stamp_ns"] * 1e-9
    rows = np.column_stack((t_col, data["theta"], data["omega"], np.zeros(n)))
    rows[5, 2] = math.nan  # a NaN speed: dropped by every cylinder alike, no engine row
    pub = harness.publisher(topics.BATCH_TOPIC, Float64MultiArray)
    for i in range(count):
        pub.publish(batch_msg(rows[i * per : (i + 1) * per], topics.BATCH_IN_FIELDS))
    with_pressure = np.column_stack((rows[:3], np.full(3, 2e5)))
    with_pressure[:, 0] += 10.0  # later stamps: only the pressure column can be what is refused
    pub.publish(batch_msg(with_pressure, topics.BATCH_IN_FIELDS_WITH_PRESSURE))
    batch_topics = [topics.cylinder_prefix(k) + topics.BATCH_OUT_TOPIC for k in range(1, CYLINDERS + 1)]
    assert harness.spin_until(
        lambda: (
            all(len(harness.outputs[t]) >= count for t in batch_topics)
            and len(harness.outputs[topics.ENGINE_FORCES_TOPIC]) >= count  # published after the cylinders'
            and harness.counter("dropped.engine_pressure_column") == 1
        )
    )
    keep = np.ones(n, dtype=bool)
    keep[5] = False
    stamps = np.rint(t_col * 1e9).astype(np.int64)  # what the node makes of the t column
    t_ref = ((stamps - stamps[0]) * 1e-9)[keep]
    ref = EngineStream(pv.load_preset("lu2018_i4"), "squeeze").process(
        t_ref, (W * data["t"])[keep], np.zeros(n - 1), data["omega"][keep]
    )
    for k, topic in enumerate(batch_topics, start=1):
        parts = [parse_batch_out(m) for m in harness.outputs[topic]]
        got = {name: np.concatenate([p[name] for p in parts]) for name in parts[0]}
        np.testing.assert_array_equal(got["t_s"], t_col[keep])
        assert_close(got["x_m"], ref.cylinders[k - 1].x_m)
    got = engine_rows(harness)
    np.testing.assert_array_equal(got["t_s"], t_col[keep])
    for name in ("F_shake_y_N", "T_reaction_N_m", "F_side_sum_N"):
        assert_close(got[name], ref.engine[name])
    assert harness.counter("dropped.non_finite") == 1


def test_a_joint_state_without_speed_is_dropped_and_named(harness: Harness) -> None:
    pub = harness.publisher(topics.JOINT_STATE_TOPIC, JointState)
    msg = JointState(name=["crank"], position=[0.1], effort=[0.0], velocity=[])
    msg.header.stamp.sec = T0 // 1_000_000_000
    pub.publish(msg)
    assert harness.spin_until(lambda: harness.counter("dropped.engine_speed_missing") == 1)
    assert not harness.outputs[topics.ENGINE_FORCES_TOPIC]


def test_the_engine_description_is_fixed_at_start_and_a_combustion_setting_is_read(harness: Harness) -> None:
    results: list[SetParametersResult] = harness.node.set_parameters([Parameter("cylinders", value=2)])
    assert not results[0].successful and "fixed at start" in results[0].reason
    results = harness.node.set_parameters([Parameter("heat_release_j", value=1500.0)])
    assert results[0].successful  # the engine node models its cylinders' pressures: the burn is read
    assert harness.node.engine is not None and harness.node.params.heat_release_j == 1500.0
    assert harness.node.engine.params[2].heat_release_j == 1500.0


def test_a_cylinder_override_runs_that_cylinder_on_its_own_parameters(ros_context: object, ros_namespace: str) -> None:
    overrides = {**preset_overrides("lu2018_i4"), "cylinder_3.clearance_m": 80e-6}
    h = Harness(ros_context, ros_namespace, WATCHED, model="squeeze", marker_rate_hz=0.0, **overrides)
    try:
        assert h.node.params.cylinder(3).clearance_m == 80e-6 and h.node.params.cylinder(2).clearance_m == 50e-6
        assert h.node.cylinders[2].pipeline.params.clearance_m == 80e-6
        assert h.node.cylinders[1].pipeline.params.clearance_m == 50e-6
        assert h.node.get_parameter("cylinder_3.clearance_m").value == 80e-6
        refused = h.node.set_parameters([Parameter("cylinder_3.clearance_m", value=70e-6)])
        assert not refused[0].successful  # read-only: the engine's description is fixed at start
    finally:
        h.close()


def test_a_misspelled_cylinder_override_stops_the_node_naming_the_nearest(
    ros_context: object, ros_namespace: str
) -> None:
    from piston_vib_core.params import UnknownParameterError

    overrides = {**preset_overrides("lu2018_i4"), "cylinder_3.clearence_m": 80e-6}
    with pytest.raises(UnknownParameterError, match=r"cylinder_3\.clearence_m.*cylinder_3\.clearance_m"):
        Harness(ros_context, ros_namespace, WATCHED, model="squeeze", **overrides)
