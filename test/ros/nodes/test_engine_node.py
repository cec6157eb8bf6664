"""piston_dynamics serving an engine (cylinders > 1) over real DDS: cylinder_K/ topics and engine/forces.

Expected values come from the core's EngineStream (engine/engine_stream.py), which
test/core/engine/test_engine_stream.py holds to single-cylinder streams and the offline engine solve.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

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


@pytest.mark.parametrize("preset", ["lu2018_i4", "moto_v2_90"])
def test_every_cylinder_draws_its_piston_at_its_place_and_it_is_recorded(
    ros_context: object, ros_namespace: str, tmp_path: Path, preset: str
) -> None:
    """cylinder_K/piston/markers, read back from the node's recording by mcap-ros2-support: namespaced
    cylinderK/, standing at the layout's place along the crank axis and bank angle, the pin at cylinder
    K's displacement (the same stamp's cylinder_K/piston/displacement) times the magnification."""
    from mcap_util import read_mcap_ros2

    from piston_vib_core.engine.cylinder_layout import CylinderLayout

    cylinders = pv.load_preset(preset).cylinders
    watched = {topics.cylinder_prefix(k) + topics.DISPLACEMENT_TOPIC: OUTPUT_TYPES[topics.DISPLACEMENT_TOPIC]
               for k in range(1, cylinders + 1)}  # fmt: skip
    live = tmp_path / "engine.mcap"
    h = Harness(ros_context, ros_namespace, watched, model="squeeze", marker_rate_hz=1000.0,
                marker_magnification=500.0, record_path=str(live), **preset_overrides(preset))  # fmt: skip
    n = 200
    data = crank(n, step_deg=3.6)
    try:
        pub = h.publisher(topics.JOINT_STATE_TOPIC, JointState)
        for k in range(n):
            msg = JointState(name=["crank"], position=[data["theta"][k]], effort=[0.0], velocity=[W])
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(data["stamp_ns"][k]), 1_000_000_000)
            pub.publish(msg)
            h.executor.spin_once(timeout_sec=0)
        assert h.spin_until(lambda: all(len(v) >= n for v in (h.outputs[t] for t in watched)))
        published = [h.counter(f"published.{topics.cylinder_prefix(k)}{topics.MARKERS_TOPIC}")
                     for k in range(1, cylinders + 1)]  # fmt: skip
        assert published[0] >= 20 and len(set(published)) == 1  # every cylinder at the same moments
        disp = {
            k: {int(m.header.stamp.sec) * 10**9 + m.header.stamp.nanosec: m.vector.x for m in h.outputs[t]}
            for k, t in enumerate(watched, start=1)
        }
    finally:
        h.close()
    recorded = read_mcap_ros2(live)
    layout = CylinderLayout.from_params(pv.load_preset(preset))
    for k in range(1, cylinders + 1):
        arrays = recorded[f"{ros_namespace}/{topics.cylinder_prefix(k)}{topics.MARKERS_TOPIC}"]
        assert len(arrays) == published[k - 1]
        b = math.radians(layout.bank_deg[k - 1])
        lateral = np.array([math.cos(b), math.sin(b)])  # the cylinder's own lateral in the frame's x-z
        moved = 0
        for _, arr in arrays:
            named = {mk["ns"]: mk for mk in arr["markers"]}
            assert all(ns.startswith(f"cylinder{k}/") for ns in named)
            assert all(mk["header"]["frame_id"] == "engine" for mk in arr["markers"])
            walls = named[f"cylinder{k}/bore"]["points"]
            np.testing.assert_allclose([p["y"] for p in walls], layout.x_m[k - 1], atol=1e-15)  # its place
            axis = np.array([walls[1]["x"] - walls[0]["x"], walls[1]["z"] - walls[0]["z"]])
            np.testing.assert_allclose(axis / np.linalg.norm(axis), (-math.sin(b), math.cos(b)), atol=1e-12)
            pin = named[f"cylinder{k}/pin"]
            stamp = int(pin["header"]["stamp"]["sec"]) * 10**9 + int(pin["header"]["stamp"]["nanosec"])
            x = disp[k][stamp]
            pos = np.array([pin["pose"]["position"]["x"], pin["pose"]["position"]["z"]])
            # the pin's lateral coordinate in its own cylinder is the magnified displacement (no pin offset here)
            assert float(pos @ lateral) == pytest.approx(500.0 * x, abs=1e-12)
            moved += abs(x) > 1e-7
        assert moved > 0  # the displacement shown is not all zero
    # the recording replays to what the node published: every cylinder, its markers, the block
    from piston_vib_ros.markers.output import MarkerSettings
    from piston_vib_ros.replay.engine import replay_file

    again = tmp_path / "replayed.mcap"
    replay_file(live, again, pv.load_preset(preset), "squeeze", markers=MarkerSettings(1000.0, 500.0))
    replayed = read_mcap_ros2(again)
    for topic in [f"{topics.cylinder_prefix(k)}{t}" for k in range(1, cylinders + 1)
                  for t in (topics.DISPLACEMENT_TOPIC, topics.FORCE_TOPIC, topics.MARKERS_TOPIC)] + [
                      topics.ENGINE_FORCES_TOPIC]:  # fmt: skip
        mine, node = replayed[f"{ros_namespace}/{topic}"], recorded[f"{ros_namespace}/{topic}"]
        assert len(mine) == len(node), topic
        for (_, a), (_, b) in zip(mine, node, strict=True):
            if "vector" in a:
                assert_close(np.array([a["vector"]["x"]]), np.array([b["vector"]["x"]]))
            elif "data" in a:
                assert_close(np.asarray(a["data"]), np.asarray(b["data"]))


def stamped_pressure(stamp_ns: int, p_pa: float) -> object:
    from sensor_msgs.msg import FluidPressure

    msg = FluidPressure(fluid_pressure=float(p_pa))
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return msg


def send_engine(h: Harness, data: dict[str, np.ndarray], measured: dict[int, np.ndarray], skip: set[int]) -> None:
    """Each sample's measured pressures (cylinder k: measured[k], but not sample `skip`'s of the first), then
    its JointState; the first sample's pressures are seen by the node before anything else is sent."""
    from sensor_msgs.msg import FluidPressure

    pubs = {k: h.publisher(topics.cylinder_pressure_topic(k), FluidPressure) for k in measured}
    seen = [f"received.{topics.cylinder_pressure_topic(k)}" for k in measured]
    js = h.publisher(topics.JOINT_STATE_TOPIC, JointState)
    first = min(measured)
    for i in range(data["stamp_ns"].size):
        for k, p in measured.items():
            if not (k == first and i in skip):
                pubs[k].publish(stamped_pressure(data["stamp_ns"][i], p[i]))
        if i == 0:  # the pressure streams are seen before the first sample: it waits for its pressures
            assert h.spin_until(lambda: all(h.counter(name) for name in seen))
        msg = JointState(name=["crank"], position=[data["theta"][i]], effort=[0.0], velocity=[W])
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(data["stamp_ns"][i]), 1_000_000_000)
        js.publish(msg)
        h.executor.spin_once(timeout_sec=0)


def test_measured_cylinder_pressures_are_paired_per_cylinder_and_the_others_modelled(
    ros_context: object, ros_namespace: str
) -> None:
    """cylinder_2/pressure and cylinder_3/pressure stream (1.2 x the model, so they are seen to be used),
    cylinders 1 and 4 run on their model: every cylinder and the block equal to the core fed the same."""
    n = 240
    watched = {**WATCHED}
    h = Harness(ros_context, ros_namespace, watched, model="squeeze", marker_rate_hz=0.0, pressure_wait_s=30.0,
                **preset_overrides("lu2018_i4"))  # fmt: skip
    try:
        data = crank(n)
        modelled = EngineStream(pv.load_preset("lu2018_i4"), "squeeze").cylinders.model_pressures_pa(W * data["t"])
        measured = {2: 1.2 * modelled[1], 3: 1.2 * modelled[2]}
        send_engine(h, data, measured, set())
        assert h.spin_until(lambda: len(h.outputs[topics.ENGINE_FORCES_TOPIC]) >= n)
        ref = EngineStream(pv.load_preset("lu2018_i4"), "squeeze").process(
            data["t"], W * data["t"], np.zeros(n), data["omega"], [None, measured[2], measured[3], None]
        )
        for k in range(1, CYLINDERS + 1):
            disp = h.outputs[topics.cylinder_prefix(k) + topics.DISPLACEMENT_TOPIC]
            assert_close(np.array([m.vector.x for m in disp]), ref.cylinders[k - 1].x_m)
        got = engine_rows(h)
        assert_close(got["T_reaction_N_m"], ref.engine["T_reaction_N_m"])
        plain = EngineStream(pv.load_preset("lu2018_i4"), "squeeze").process(
            data["t"], W * data["t"], np.zeros(n), data["omega"]
        )
        assert np.abs(got["T_reaction_N_m"] - plain.engine["T_reaction_N_m"]).max() > 1.0  # the measured were used
        assert h.counter("received." + topics.cylinder_pressure_topic(2)) == n
        # a pressure that is not finite is refused, named and counted under its cylinder; nothing else moves
        from sensor_msgs.msg import FluidPressure

        h.publisher(topics.cylinder_pressure_topic(3), FluidPressure).publish(stamped_pressure(T0, math.nan))
        assert h.spin_until(lambda: h.counter(f"dropped.{topics.cylinder_prefix(3)}pressure_non_finite") == 1)
        assert h.diag_at_least({"samples_solved": n})
        assert "dropped.pressure_non_finite" not in h.node.all_counters()
    finally:
        h.close()


def test_a_sample_one_cylinder_cannot_pair_is_dropped_for_the_engine(ros_context: object, ros_namespace: str) -> None:
    """cylinder_1/pressure streams but misses sample 100's pressure, and the pairing may not bridge it: that
    sample leaves no cylinder's output and no block row, counted under cylinder 1; the others are solved."""
    n, lost = 200, 100
    h = Harness(ros_context, ros_namespace, WATCHED, model="squeeze", marker_rate_hz=0.0, pressure_wait_s=30.0,
                pressure_max_gap_s=1e-6, pressure_tolerance_s=1e-6, **preset_overrides("lu2018_i4"))  # fmt: skip
    try:
        data = crank(n)
        modelled = EngineStream(pv.load_preset("lu2018_i4"), "squeeze").cylinders.model_pressures_pa(W * data["t"])
        send_engine(h, data, {1: modelled[0], 4: modelled[3]}, {lost})
        assert h.spin_until(lambda: len(h.outputs[topics.ENGINE_FORCES_TOPIC]) >= n - 1)
        assert h.diag_at_least({"samples_solved": n - 1, f"dropped.{topics.cylinder_prefix(1)}pressure_unpaired": 1})
        stamps = engine_rows(h)["t_s"]
        assert stamps.size == n - 1 and data["stamp_ns"][lost] * 1e-9 not in stamps
        for k in range(1, CYLINDERS + 1):
            assert len(h.outputs[topics.cylinder_prefix(k) + topics.DISPLACEMENT_TOPIC]) == n - 1
    finally:
        h.close()
