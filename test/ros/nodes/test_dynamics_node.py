"""piston_dynamics over real DDS (loopback): outputs equal the offline core, QoS, parameters, bad input.

The node runs in this process next to a probe node (test/_ros_harness.py), each test in its
own namespace; the subprocess tests of the executables are in test_graph_processes.py.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from _ros_harness import Harness, batch_msg, stamp_ns
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from sensor_msgs.msg import FluidPressure, JointState
from std_msgs.msg import Float64, Float64MultiArray

from piston_vib_core.params import PistonParams
from piston_vib_core.stream import make_stream
from piston_vib_ros import topics
from piston_vib_ros.nodes.messages import parse_batch_out

T0 = 1_797_000_000 * 1_000_000_000
MS = 1_000_000


@pytest.fixture
def harness(ros_context: object, ros_namespace: str) -> Iterator[Harness]:
    h = Harness(ros_context, ros_namespace)
    yield h
    h.close()


def crank(n: int, rate_hz: float = 1000.0, start_ns: int = T0) -> dict[str, np.ndarray]:
    stamps = start_ns + np.rint(np.arange(n) * (1e9 / rate_hz)).astype(np.int64)
    t = (stamps - stamps[0]) * 1e-9
    theta = 2 * math.pi * 25 * t + 0.3 * np.sin(2 * math.pi * 12.5 * t)
    return {
        "stamp_ns": stamps,
        "theta": np.mod(theta, 2 * math.pi),  # wrapped, as an encoder gives it
        "omega": np.gradient(theta, t),
        "torque": 8 + 30 * np.sin(theta) ** 2 - 12 * np.cos(2 * theta),
    }


def joint_state(stamp: int, theta: float, torque: float, omega: float | None = None, name: str = "crank") -> JointState:
    msg = JointState(name=[name], position=[theta], effort=[torque], velocity=[] if omega is None else [omega])
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp), 1_000_000_000)
    return msg


def offline(stamps: np.ndarray, theta, torque, omega=None, pressure=None, params: PistonParams | None = None):
    return make_stream(params or PistonParams()).process((stamps - stamps[0]) * 1e-9, theta, torque, omega, pressure)


def assert_close(actual, expected) -> None:
    expected = np.asarray(expected)
    np.testing.assert_allclose(actual, expected, rtol=1e-9, atol=1e-12 * max(1.0, float(np.abs(expected).max())))


def collected(h: Harness) -> dict[str, np.ndarray]:
    disp = h.outputs[topics.DISPLACEMENT_TOPIC]
    vel = h.outputs[topics.VELOCITY_TOPIC]
    wrench = h.outputs[topics.WRENCH_TOPIC]
    force = h.outputs[topics.FORCE_TOPIC]
    return {
        "stamp_ns": np.array([stamp_ns(m) for m in disp], dtype=np.int64),
        "x": np.array([m.vector.x for m in disp]),
        "y": np.array([m.vector.y for m in disp]),
        "vx": np.array([m.vector.x for m in vel]),
        "vy": np.array([m.vector.y for m in vel]),
        "fx": np.array([m.wrench.force.x for m in wrench]),
        "fy": np.array([m.wrench.force.y for m in wrench]),
        "force": np.array([list(m.data) for m in force]).reshape(-1, 2),
        "wrench_stamp_ns": np.array([stamp_ns(m) for m in wrench], dtype=np.int64),
    }


@pytest.mark.parametrize("reliability", ["reliable", "best_effort"])
def test_joint_state_outputs_equal_the_offline_core(harness: Harness, reliability: str) -> None:
    n = 400
    data = crank(n)
    pub = harness.publisher(topics.JOINT_STATE_TOPIC, JointState, reliability)
    for k in range(n):
        pub.publish(joint_state(data["stamp_ns"][k], data["theta"][k], data["torque"][k], data["omega"][k]))
        harness.executor.spin_once(timeout_sec=0)  # paced: a best-effort burst may outrun any queue
    per_sample = [t for t in topics.OUTPUT_TOPICS if t not in (topics.BATCH_OUT_TOPIC, topics.CYCLE_TOPIC)]
    assert harness.spin_until(lambda: all(len(harness.outputs[t]) >= n for t in per_sample))
    out = collected(harness)
    np.testing.assert_array_equal(out["stamp_ns"], data["stamp_ns"])  # stamped with the input's stamp
    np.testing.assert_array_equal(out["wrench_stamp_ns"], data["stamp_ns"])
    ref = offline(data["stamp_ns"], data["theta"], data["torque"], data["omega"])
    for key, expected in (("x", ref.x_m), ("y", ref.y_m), ("vx", ref.vx_m_per_s), ("vy", ref.vy_m_per_s)):
        assert_close(out[key], expected)
    for key, expected in (("fx", ref.fx_n), ("fy", ref.fy_n)):
        assert_close(out[key], expected)
    assert_close(out["force"][:, 0], ref.fx_n)
    assert_close(out["force"][:, 1], ref.fy_n)
    first = harness.outputs[topics.FORCE_TOPIC][0]
    assert first.layout.dim[0].label == topics.FORCE_LAYOUT_LABEL and first.layout.dim[0].size == 2
    assert harness.outputs[topics.DISPLACEMENT_TOPIC][0].header.frame_id == topics.DEFAULT_FRAME_ID
    assert np.abs(out["x"]).max() > 0 and np.abs(out["y"]).max() > 0
    assert harness.diag_at_least({"samples_solved": n, f"received.{topics.JOINT_STATE_TOPIC}": n})
    assert harness.diagnostics["dropped_total"] == "0"


def test_angle_torque_pairs_are_solved_with_their_arrival_stamps(harness: Harness) -> None:
    n = 60
    data = crank(n)
    angle = harness.publisher(topics.ANGLE_TOPIC, Float64)
    torque = harness.publisher(topics.TORQUE_TOPIC, Float64)
    for k in range(n):
        angle.publish(Float64(data=float(data["theta"][k])))
        assert harness.spin_until(lambda k=k: harness.counter(f"received.{topics.ANGLE_TOPIC}") == k + 1)
        torque.publish(Float64(data=float(data["torque"][k])))
        assert harness.spin_until(lambda k=k: len(harness.outputs[topics.DISPLACEMENT_TOPIC]) == k + 1)
    out = collected(harness)
    assert np.all(np.diff(out["stamp_ns"]) > 0)
    # stamped on arrival: on a loaded machine two arrivals may lie more than max_gap_s (0.5 s) apart, and the
    # node restarts its run there as it must; the reference restarts at the same arrival gaps
    starts = [0, *(np.flatnonzero(np.diff(out["stamp_ns"]) > 0.5e9) + 1).tolist(), n]
    parts = [
        offline(out["stamp_ns"][a:b], data["theta"][a:b], data["torque"][a:b])  # no omega: the seed needs none
        for a, b in itertools.pairwise(starts)
    ]
    for got, name in (("x", "x_m"), ("y", "y_m"), ("fx", "fx_n")):
        assert_close(out[got], np.concatenate([getattr(part, name) for part in parts]))


def test_batches_give_batches_equal_to_the_offline_core(harness: Harness) -> None:
    per, count = 1500, 4
    n = per * count
    t = 1_797_000_000.0 + np.arange(n) / 20000.0  # epoch seconds as a float, 20 kHz
    stamps = np.rint(t * 1e9).astype(np.int64)  # what the node makes of them
    rel = (stamps - stamps[0]) * 1e-9
    theta = np.mod(2 * math.pi * 40 * rel, 2 * math.pi)
    torque = 10 + 25 * np.sin(theta) ** 2
    omega = np.full(n, 2 * math.pi * 40)
    pressure = 1e5 + 4e6 * np.exp(-(((theta - 0.3) / 0.4) ** 2))
    rows = np.column_stack((t, theta, omega, torque, pressure))
    pub = harness.publisher(topics.BATCH_TOPIC, Float64MultiArray)
    for i in range(count):
        pub.publish(batch_msg(rows[i * per : (i + 1) * per], topics.BATCH_IN_FIELDS_WITH_PRESSURE))
    assert harness.spin_until(lambda: len(harness.outputs[topics.BATCH_OUT_TOPIC]) >= count)
    parts = [parse_batch_out(m) for m in harness.outputs[topics.BATCH_OUT_TOPIC]]
    got = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    assert list(parts[0]) == list(topics.BATCH_OUT_FIELDS)
    np.testing.assert_array_equal(got["t_s"], t)  # rows matched to the input by t, echoed exactly
    ref = offline(stamps, theta, torque, omega, pressure)
    for field, expected in (("x_m", ref.x_m), ("y_m", ref.y_m), ("Fx_N", ref.fx_n), ("Fy_N", ref.fy_n)):
        assert_close(got[field], expected)
    assert_close(got["vy_m_per_s"], ref.vy_m_per_s)
    assert not harness.outputs[topics.DISPLACEMENT_TOPIC]  # batches answer on piston/batch only


def test_runtime_parameter_changes_over_the_parameter_service(harness: Harness) -> None:
    client = AsyncParameterClient(harness.probe, f"{harness.namespace}/piston_dynamics")
    assert harness.spin_until(lambda: client.services_are_ready(), 10.0)

    def call(*params: Parameter) -> list:
        future = client.set_parameters(list(params))
        assert harness.spin_until(future.done, 10.0)
        return list(future.result().results)

    def value(name: str) -> object:
        future = client.get_parameters([name])
        assert harness.spin_until(future.done, 10.0)
        return parameter_value_to_python(future.result().values[0])

    pub = harness.publisher(topics.JOINT_STATE_TOPIC, JointState)
    data = crank(100)
    for k in range(50):
        pub.publish(joint_state(data["stamp_ns"][k], data["theta"][k], data["torque"][k]))
    assert harness.spin_until(lambda: len(harness.outputs[topics.DISPLACEMENT_TOPIC]) == 50)

    rejected = {
        "rod_length_m": (0.02, "invalid parameter rod_length_m=0.02: must exceed crank_radius_m = 0.025 m"),
        "crank_radius_m": (5.0, "invalid parameter crank_radius_m=5.0: a finite number in (0, 1] [m]"),
        "viscosity_pa_s": (-0.5, "invalid parameter viscosity_pa_s=-0.5"),
        "model": ("bogus", "invalid parameter model='bogus'"),
        "max_gap_s": (0.0, "invalid parameter max_gap_s=0.0"),
    }
    for name, (bad, reason) in rejected.items():
        before = value(name)
        (res,) = call(Parameter(name, value=bad))
        assert not res.successful and res.reason.startswith(reason), (name, res.reason)
        assert value(name) == before
    (ro,) = call(Parameter("record_path", value="/tmp/x.mcap"))
    assert not ro.successful and "read-only" in ro.reason
    # `ros2 param set` of a misspelled name, of a wrong type: the rule and the nearest name
    (unknown,) = call(Parameter("clearence_m", value=1e-4))
    assert not unknown.successful and unknown.reason == "unknown parameter 'clearence_m': did you mean clearance_m?"
    (typed,) = call(Parameter("clearance_m", value="abc"))
    assert not typed.successful
    assert typed.reason.startswith("invalid parameter clearance_m='abc': a finite number in (0, 0.01] [m]"), (
        typed.reason
    )
    (as_int,) = call(Parameter("max_gap_s", value=2))  # `ros2 param set ... max_gap_s 2` sends an integer
    assert as_int.successful and value("max_gap_s") == 2.0
    (ok_gap,) = call(Parameter("max_gap_s", value=0.5))
    assert ok_gap.successful

    (ok,) = call(Parameter("oil_temperature_c", value=80.0))
    assert ok.successful and value("oil_temperature_c") == 80.0
    assert harness.counter("solver_restarts") == 1
    for k in range(50, 100):
        pub.publish(joint_state(data["stamp_ns"][k], data["theta"][k], data["torque"][k]))
    assert harness.spin_until(lambda: len(harness.outputs[topics.DISPLACEMENT_TOPIC]) == 100)
    # After the change the solver restarted from rest with the new oil: the offline core from k = 50.
    out = collected(harness)
    new = PistonParams(oil_temperature_c=80.0)
    ref = offline(data["stamp_ns"][50:], data["theta"][50:], data["torque"][50:], params=new)
    assert_close(out["x"][50:], ref.x_m)
    assert_close(out["y"][50:], ref.y_m)
    assert "solver restarted" in harness.node.last_event


def test_every_bad_input_is_dropped_counted_and_nothing_non_finite_is_published(
    harness: Harness, capfd: pytest.CaptureFixture[str]
) -> None:
    h = harness
    js = h.publisher(topics.JOINT_STATE_TOPIC, JointState)
    h.publisher(topics.ANGLE_TOPIC, Float64)  # subscribed and matched, never sent: torques come unpaired
    torque = h.publisher(topics.TORQUE_TOPIC, Float64)
    pressure = h.publisher(topics.PRESSURE_TOPIC, FluidPressure)
    batch = h.publisher(topics.BATCH_TOPIC, Float64MultiArray)
    received = f"received.{topics.JOINT_STATE_TOPIC}"

    def send_js(msg: JointState) -> None:
        before = h.counter(received)
        js.publish(msg)
        assert h.spin_until(lambda: h.counter(received) == before + 1)

    send_js(joint_state(T0, 0.1, 5.0))  # good: sets the stream's time
    for _ in range(3):
        send_js(joint_state(T0 + 1 * MS, 0.1, 5.0, name="wheel"))  # joint_missing x3
    bad_len = joint_state(T0 + 2 * MS, 0.1, 5.0)
    bad_len.position = [0.1, 0.2]
    send_js(bad_len)  # length_mismatch
    send_js(joint_state(T0 + 3 * MS, math.nan, 5.0))  # non_finite
    send_js(joint_state(T0 + 4 * MS, 0.2, math.inf))  # non_finite
    send_js(joint_state(T0 + 5 * MS, 0.2, 5.0))  # good
    send_js(joint_state(T0 + 4 * MS, 0.2, 5.0))  # stamp backwards
    send_js(joint_state(T0 + 5 * MS, 0.2, 5.0))  # stamp repeated
    send_js(joint_state(T0 + 1005 * MS, 0.3, 5.0))  # gap of 1 s > max_gap_s 0.5: restart, kept
    assert "gap of 1.000 s" in h.node.last_event

    torque.publish(Float64(data=5.0))  # no angle yet
    pressure.publish(FluidPressure(fluid_pressure=math.nan))
    assert h.spin_until(lambda: h.counter("dropped.torque_without_angle") == 1)
    assert h.spin_until(lambda: h.counter("dropped.pressure_non_finite") == 1)

    t1 = (T0 + 1100 * MS) * 1e-9

    def rows(n: int, t0: float = t1) -> np.ndarray:
        t = t0 + np.arange(n) * 1e-3
        return np.column_stack((t, np.full(n, 0.5), np.full(n, 100.0), np.full(n, 5.0)))

    empty = batch_msg(rows(0), topics.BATCH_IN_FIELDS)
    ragged = batch_msg(rows(3), topics.BATCH_IN_FIELDS)
    ragged.data = ragged.data[:-1]
    three = batch_msg(rows(3)[:, :3], ("t_s", "theta_rad", "torque_n_m"))
    wrong_label = batch_msg(rows(3), ("theta_rad", "t_s", "omega_rad_s", "torque_n_m"))
    one_dim = batch_msg(rows(3), topics.BATCH_IN_FIELDS)
    one_dim.layout.dim = one_dim.layout.dim[:1]
    with_nan = rows(3)
    with_nan[1, 3] = math.nan
    for msg in (empty, ragged, three, wrong_label, one_dim, batch_msg(with_nan, topics.BATCH_IN_FIELDS)):
        batch.publish(msg)
    assert h.spin_until(lambda: len(h.outputs[topics.BATCH_OUT_TOPIC]) == 1)
    assert len(parse_batch_out(h.outputs[topics.BATCH_OUT_TOPIC][0])["t_s"]) == 2  # the NaN row dropped

    send_js(joint_state(T0 + 1200 * MS, 0.6, 5.0))  # still alive
    assert h.spin_until(lambda: len(h.outputs[topics.DISPLACEMENT_TOPIC]) == 4)

    expected = {
        "dropped.joint_missing": 3,
        "dropped.length_mismatch": 1,
        "dropped.non_finite": 3,
        "dropped.stamp_not_increasing": 2,
        "gap_restarts": 1,
        "dropped.torque_without_angle": 1,
        "dropped.pressure_non_finite": 1,
        "dropped.batch_empty": 1,
        "dropped.batch_ragged": 1,
        "dropped.batch_layout": 3,
        "samples_solved": 6,
    }
    assert h.diag_at_least(expected), h.diagnostics
    assert {k: int(h.diagnostics[k]) for k in expected} == expected
    assert h.diagnostics["dropped_total"] == str(3 + 1 + 3 + 2 + 1 + 1 + 1 + 1 + 3)

    # Nothing non-finite ever reached a topic.
    for topic in topics.OUTPUT_TOPICS:
        for msg in h.outputs[topic]:
            if topic in (topics.FORCE_TOPIC, topics.BATCH_OUT_TOPIC, topics.CYCLE_TOPIC):
                assert np.isfinite(np.asarray(msg.data)).all()
            elif topic == topics.WRENCH_TOPIC:
                assert math.isfinite(msg.wrench.force.x) and math.isfinite(msg.wrench.force.y)
            else:
                assert math.isfinite(msg.vector.x) and math.isfinite(msg.vector.y)
    # The three joint_missing drops gave one (throttled) warning that names the joint.
    err = capfd.readouterr().err
    assert err.count("[joint_missing]") == 1 and "'crank'" in err
    assert err.count("[batch_layout]") == 1


def test_recording_hook_writes_inputs_as_received_and_outputs(
    ros_context: object, ros_namespace: str, tmp_path: Path
) -> None:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader

    path = tmp_path / "run.mcap"
    h = Harness(ros_context, ros_namespace, record_path=str(path))
    try:
        n = 120
        data = crank(n)
        pub = h.publisher(topics.JOINT_STATE_TOPIC, JointState)
        for k in range(n):
            pub.publish(joint_state(data["stamp_ns"][k], data["theta"][k], data["torque"][k]))
        h.publisher(topics.JOINT_STATE_TOPIC, JointState, "best_effort").publish(
            joint_state(T0 - MS, 0.0, 0.0, name="wheel")  # recorded although dropped (and counted)
        )
        assert h.spin_until(lambda: len(h.outputs[topics.DISPLACEMENT_TOPIC]) == n)
        assert h.spin_until(lambda: h.counter("dropped.joint_missing") == 1)
    finally:
        h.close()  # what main() does on SIGINT/SIGTERM: finalise the file
    assert path.is_file() and not path.with_name(path.name + ".part").exists()

    ns = ros_namespace
    by_topic: dict[str, list] = {}
    with path.open("rb") as f:
        for _, channel, message, decoded in make_reader(
            f, decoder_factories=[DecoderFactory()]
        ).iter_decoded_messages():
            by_topic.setdefault(channel.topic, []).append((message.log_time, decoded))
    js = by_topic[f"{ns}/{topics.JOINT_STATE_TOPIC}"]
    assert len(js) == n + 1
    assert [list(m.position) for _, m in js[:n]] == [[v] for v in data["theta"]]
    disp = by_topic[f"{ns}/{topics.DISPLACEMENT_TOPIC}"]
    live = h.outputs[topics.DISPLACEMENT_TOPIC]
    assert [(stamp_ns(m), m.vector.x) for _, m in disp] == [(stamp_ns(m), m.vector.x) for m in live]
    assert len(by_topic[f"{ns}/{topics.FORCE_TOPIC}"]) == n
    log_times = [t for t, _ in js]
    assert log_times == sorted(log_times) and log_times[0] > 0

    with AnyReader([path]) as reader:  # an independent reader agrees
        counts: dict[str, int] = {}
        for conn, _, raw in reader.messages():
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            if conn.topic.endswith(topics.WRENCH_TOPIC):
                assert reader.deserialize(raw, conn.msgtype).header.frame_id == topics.DEFAULT_FRAME_ID
    assert counts[f"{ns}/{topics.JOINT_STATE_TOPIC}"] == n + 1
    assert counts[f"{ns}/{topics.VELOCITY_TOPIC}"] == n


@pytest.mark.parametrize("where", ["under_a_file", "a_folder"])
def test_unusable_record_path_is_refused_at_start(ros_context: object, ros_namespace: str, tmp_path: Path, where: str):
    """Checked when the node starts, not at shutdown: StartupError (main prints one line, exit 2;
    test_graph_processes runs the executable). A read-only folder: test_graph_processes too."""
    from piston_vib_ros.nodes.node_main import StartupError

    blocker = tmp_path / "not_a_dir"
    blocker.write_text("a file where the recording's directory should be")
    path = {"under_a_file": blocker / "run.mcap", "a_folder": tmp_path}[where]
    with pytest.raises(StartupError, match="record_path") as err:
        Harness(ros_context, ros_namespace, record_path=str(path))
    assert str(path) in str(err.value) and "\n" not in str(err.value)
    assert not list(tmp_path.rglob("*.mcap*"))


def test_recording_creates_missing_folders(ros_context: object, ros_namespace: str, tmp_path: Path) -> None:
    path = tmp_path / "new" / "deeper" / "run.mcap"
    h = Harness(ros_context, ros_namespace, record_path=str(path))
    h.close()
    assert path.is_file()


def test_a_seed_run_fed_engine_excitation_is_warned_once(harness: Harness, capfd: pytest.CaptureFixture[str]) -> None:
    """The seed model under cylinder pressure gives y of metres: one warning saying why, not one per sample."""
    pres = harness.publisher(topics.PRESSURE_TOPIC, FluidPressure)
    js = harness.publisher(topics.JOINT_STATE_TOPIC, JointState)
    data = crank(200)
    for k in range(200):
        p = FluidPressure(fluid_pressure=40e5)
        p.header.stamp.sec, p.header.stamp.nanosec = divmod(int(data["stamp_ns"][k]), 1_000_000_000)
        pres.publish(p)
        js.publish(joint_state(data["stamp_ns"][k], data["theta"][k], data["torque"][k]))
    assert harness.spin_until(lambda: len(harness.outputs[topics.DISPLACEMENT_TOPIC]) == 200)
    assert harness.spin_until(lambda: harness.diagnostics.get("validity", "ok") != "ok", 5.0)
    assert "engine excitation" in harness.diagnostics["validity"]
    err = capfd.readouterr().err
    assert err.count("model outside its range of validity") == 1, err


def test_gaps_in_the_input_stamps_are_counted_in_diagnostics_and_warned_once(harness: Harness) -> None:
    """Samples lost before they reach the node: every one counted where it happens."""
    warnings: list[str] = []
    harness.node._warnings._log = warnings.append  # the node's throttled warnings, captured
    c = crank(300)
    lost = {40, 41, 100, 200, 201, 202}
    pub = harness.publisher(topics.JOINT_STATE_TOPIC, JointState)
    for k in range(300):
        if k not in lost:
            pub.publish(joint_state(c["stamp_ns"][k], c["theta"][k], c["torque"][k], c["omega"][k]))
    assert harness.diag_at_least({"samples_solved": 300 - len(lost), "samples_missing": len(lost)}, 30.0)
    assert harness.diagnostics["input_gaps"] == "3" and harness.diagnostics["samples_missing"] == "6"
    gap_warnings = [w for w in warnings if w.startswith("[input_gap]")]
    assert len(gap_warnings) == 1 and "2 sample(s) missing" in gap_warnings[0], warnings  # once per burst


def stamped_pressure(stamp: int, p_pa: float) -> FluidPressure:
    msg = FluidPressure(fluid_pressure=float(p_pa))
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp), 1_000_000_000)
    return msg


def test_pressure_arriving_after_its_samples_is_paired_by_stamp_and_a_lost_one_is_counted(
    ros_context: object, ros_namespace: str
) -> None:
    """Each cylinder/pressure is published two JointState samples late; one is never published:
    every other sample is solved with its own pressure, that one (the node told to interpolate
    over no hole: a 1 kHz stream's settings) is dropped and counted."""
    h = Harness(ros_context, ros_namespace, pressure_tolerance_s=0.0005, pressure_max_gap_s=0.0015)
    try:
        n, lost = 120, 40
        data = crank(n)
        pres = 1e5 + 4e6 * np.exp(-(((data["theta"] - 0.3) / 0.4) ** 2))
        js = h.publisher(topics.JOINT_STATE_TOPIC, JointState)
        pp = h.publisher(topics.PRESSURE_TOPIC, FluidPressure)

        def send_pressure(k: int) -> None:
            if k != lost:
                pp.publish(stamped_pressure(data["stamp_ns"][k], pres[k]))
                h.executor.spin_once(timeout_sec=0)

        send_pressure(0)
        assert h.spin_until(lambda: h.counter(f"received.{topics.PRESSURE_TOPIC}") == 1)
        for k in range(n):
            js.publish(joint_state(data["stamp_ns"][k], data["theta"][k], data["torque"][k]))
            h.executor.spin_once(timeout_sec=0)
            if k >= 3:
                send_pressure(k - 2)
        for k in (n - 2, n - 1):
            send_pressure(k)
        assert h.spin_until(lambda: len(h.outputs[topics.DISPLACEMENT_TOPIC]) >= n - 1)
        assert h.diag_at_least({"dropped.pressure_unpaired": 1, "samples_solved": n - 1})
        assert int(h.diagnostics["dropped.pressure_unpaired"]) == 1
        kept = np.delete(np.arange(n), lost)
        out = collected(h)
        np.testing.assert_array_equal(out["stamp_ns"], data["stamp_ns"][kept])
        ref = offline(data["stamp_ns"][kept], data["theta"][kept], data["torque"][kept], pressure=pres[kept])
        for key, expected in (("x", ref.x_m), ("y", ref.y_m), ("fx", ref.fx_n), ("fy", ref.fy_n)):
            assert_close(out[key], expected)
        # what the latest pressure received (two samples old) would have given: far from it
        stale = offline(data["stamp_ns"][kept], data["theta"][kept], data["torque"][kept], pressure=pres[kept - 2])
        assert np.abs(stale.fy_n - ref.fy_n).max() > 100.0
    finally:
        h.close()


def test_a_sparse_pressure_published_late_is_interpolated_for_every_sample(harness: Harness) -> None:
    """Pressure at 1/40 of the crank rate (the defaults take streams down to 10 Hz), each one
    published after the 40 crank samples up to it: every sample waits for it, then is solved with
    the pressure interpolated at its stamp."""
    h = harness
    n = 161
    data = crank(n)
    pres = 1e5 + 4e6 * np.exp(-(((data["theta"] - 0.3) / 0.4) ** 2))
    known = np.arange(0, n, 40)
    js = h.publisher(topics.JOINT_STATE_TOPIC, JointState)
    pp = h.publisher(topics.PRESSURE_TOPIC, FluidPressure)
    pp.publish(stamped_pressure(data["stamp_ns"][0], pres[0]))
    assert h.spin_until(lambda: h.counter(f"received.{topics.PRESSURE_TOPIC}") == 1)
    for k in range(n):
        js.publish(joint_state(data["stamp_ns"][k], data["theta"][k], data["torque"][k]))
        h.executor.spin_once(timeout_sec=0)
        if k and k % 40 == 0:
            assert h.spin_until(lambda k=k: h.counter(f"received.{topics.JOINT_STATE_TOPIC}") == k + 1)
            pp.publish(stamped_pressure(data["stamp_ns"][k], pres[k]))
    assert h.spin_until(lambda: len(h.outputs[topics.DISPLACEMENT_TOPIC]) >= n)
    out = collected(h)
    np.testing.assert_array_equal(out["stamp_ns"], data["stamp_ns"])
    t = data["stamp_ns"] - data["stamp_ns"][0]
    interpolated = np.interp(t, t[known], pres[known])
    ref = offline(data["stamp_ns"], data["theta"], data["torque"], pressure=interpolated)
    for key, expected in (("x", ref.x_m), ("y", ref.y_m), ("fx", ref.fx_n), ("fy", ref.fy_n)):
        assert_close(out[key], expected)
    assert h.counter("dropped.pressure_unpaired") == 0
