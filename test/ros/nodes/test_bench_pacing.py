"""The bench simulator's back-pressure (max_in_flight, nodes/pacing.py): never further ahead of the
consumer's answers than allowed, every sample delivered, a silent consumer released after the timeout."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import pytest
from geometry_msgs.msg import Vector3Stamped
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from sensor_msgs.msg import FluidPressure, JointState
from test_graph_processes import finish, start

from piston_vib_ros import topics
from piston_vib_ros.nodes.pacing import Pacer, sample_index, stamp_of_cdr_header

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def test_pacer_caps_what_may_be_published_at_the_answers_plus_max_in_flight() -> None:
    pacer = Pacer(max_in_flight=10, timeout_s=1.0)
    assert pacer.limit(published=0, wanted=50, now_s=0.0) == 10
    assert pacer.limit(published=10, wanted=50, now_s=0.1) == 10  # nothing answered: held
    pacer.answer(3)  # samples 0..3 answered
    assert pacer.limit(published=10, wanted=50, now_s=0.2) == 14
    pacer.answer(1)  # an older answer changes nothing
    assert pacer.answered == 4
    assert pacer.limit(published=14, wanted=16, now_s=0.3) == 14  # wanted 16 > 4 + 10
    pacer.answer(20)  # a later stamp answers the samples before it too (one the node dropped)
    assert pacer.limit(published=14, wanted=16, now_s=0.4) == 16
    assert pacer.released == 0 and pacer.held_s == pytest.approx(0.4)


def test_pacer_releases_the_samples_in_flight_after_the_timeout_without_an_answer() -> None:
    pacer = Pacer(max_in_flight=5, timeout_s=1.0)
    assert pacer.limit(0, 100, 0.0) == 5
    assert pacer.limit(5, 100, 0.5) == 5
    assert pacer.limit(5, 100, 0.99) == 5
    assert pacer.limit(5, 100, 1.01) == 10  # released: 5 samples given up on, 5 more allowed
    assert pacer.released == 5 and pacer.answered == 5
    pacer.answer(7)  # an answer (samples 0..7) restarts the timeout
    assert pacer.limit(10, 100, 1.5) == 13
    assert pacer.limit(13, 100, 2.4) == 13 and pacer.released == 5


def test_no_pacing_with_max_in_flight_0() -> None:
    pacer = Pacer(0, 1.0)
    assert not pacer.active and pacer.limit(0, 10**6, 0.0) == 10**6


def test_the_stamp_is_read_from_the_serialized_header() -> None:
    msg = Vector3Stamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = 1_700_000_123, 999_999_999
    msg.header.frame_id = "cylinder"
    raw = serialize_message(msg)
    assert stamp_of_cdr_header(raw) == 1_700_000_123_999_999_999
    start_ns = 1_700_000_000_000_000_000
    assert sample_index(start_ns + round(12345 * 1e9 / 3000.0), start_ns, 3000.0) == 12345


def _reliable(depth: int) -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE)


def test_simulator_stays_within_max_in_flight_of_a_slow_consumer_and_delivers_every_sample(
    ros_context: Any, ros_namespace: str, subprocess_env: dict[str, str]
) -> None:
    """A consumer that answers at a fraction of the bench rate: the simulator waits for it
    (never more than max_in_flight unanswered), loses nothing and says the real-time factor."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    n, limit = 600, 40
    node = Node("slow_consumer", namespace=ros_namespace, context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    received: list[int] = []
    answered = [0]
    in_flight_max = [0]
    answers = node.create_publisher(Vector3Stamped, topics.DISPLACEMENT_TOPIC, _reliable(1000))

    def on_joint(msg: JointState) -> None:
        received.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
        in_flight_max[0] = max(in_flight_max[0], len(received) - answered[0])

    def answer() -> None:  # 2 answers per 10 ms: 200 samples/s, a fifth of the bench rate
        for _ in range(2):
            if answered[0] < len(received):
                out = Vector3Stamped()
                stamp = received[answered[0]]
                out.header.stamp.sec, out.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
                answers.publish(out)
                answered[0] += 1

    node.create_subscription(JointState, topics.JOINT_STATE_TOPIC, on_joint, _reliable(10000))
    node.create_subscription(FluidPressure, topics.PRESSURE_TOPIC, lambda _: None, _reliable(10000))
    node.create_timer(0.01, answer)
    sim = start(
        "bench_simulator_node",
        ros_namespace,
        subprocess_env,
        f"duration_s:={n / 1000.0}",
        f"max_in_flight:={limit}",
        "wait_for_subscribers:=1",
    )
    try:
        deadline = time.monotonic() + 120.0
        while sim.poll() is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
        rc, err = finish(sim)
        while len(received) < n and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
    finally:
        if sim.poll() is None:
            sim.kill()
        executor.shutdown()
        node.destroy_node()
    assert rc == 0 and "Traceback" not in err, err
    assert len(received) == n, err
    assert np.all(np.diff(received) == 1_000_000)  # every sample once, stamps 1 / rate_hz apart
    assert in_flight_max[0] <= limit, in_flight_max[0]
    assert f"at most {limit} samples ahead of the node's answers" in err
    line = next(line for line in err.splitlines() if "real-time factor" in line)
    factor = float(line.split("real-time factor ")[1].split()[0])
    assert factor < 0.8, line  # held back by the consumer: well below real time
    assert "0 sample(s) released unanswered" in line, line


def test_a_consumer_that_never_answers_gets_the_samples_released_after_the_timeout(
    ros_context: Any, ros_namespace: str, subprocess_env: dict[str, str]
) -> None:
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    node = Node("mute_consumer", namespace=ros_namespace, context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    received: list[int] = []
    node.create_subscription(JointState, topics.JOINT_STATE_TOPIC, lambda m: received.append(1), _reliable(10000))
    node.create_subscription(FluidPressure, topics.PRESSURE_TOPIC, lambda _: None, _reliable(10000))
    sim = start(
        "bench_simulator_node",
        ros_namespace,
        subprocess_env,
        "duration_s:=0.1",
        "max_in_flight:=30",
        "pace_timeout_s:=0.5",
    )
    try:
        deadline = time.monotonic() + 120.0
        while sim.poll() is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
        rc, err = finish(sim)
        while len(received) < 100 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
    finally:
        if sim.poll() is None:
            sim.kill()
        executor.shutdown()
        node.destroy_node()
    assert rc == 0, err
    assert len(received) == 100
    assert "no answer from the dynamics node for 0.5 s: 30 sample(s) in flight released" in err, err
    assert "90 sample(s) released unanswered" in err, err  # 3 times 30; the last 10 end the run
