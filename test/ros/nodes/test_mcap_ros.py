"""Record and play on a real ROS graph (rclpy over loopback DDS, real subprocesses).

- `piston-vib record` stores what publishers sent, with their QoS and type hash, and stops on
  --count or SIGTERM with a finalised file; killed with SIGKILL it leaves a .part file whose
  complete chunks are readable.
- `piston-vib play` into a live dynamics node (recording with record_path): the node's outputs
  equal offline replay of the played file, and replaying the node's own recording reproduces
  its live outputs; the node's file reads back through both independent readers.
Every wait has a deadline; topics live under the test's own namespace.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from mcap_util import (
    REPO,
    assert_messages_close,
    assert_valid_mcap,
    plain,
    read_mcap_ros2,
    read_rosbags,
    run_cli,
    wait_for,
)

from piston_vib_core import load_preset
from piston_vib_ros import topics
from piston_vib_ros.bag import BagReader, message_schema, open_bag, part_path
from piston_vib_ros.demo.synthetic import write_joint_state_bag
from piston_vib_ros.nodes.messages import SAMPLE_TOPICS
from piston_vib_ros.replay.engine import replay_file

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def start(args: list[str], env: dict[str, str]) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, *args], cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def stop(proc: subprocess.Popen[str], sig: int = signal.SIGINT, timeout: float = 20) -> tuple[str, str]:
    if proc.poll() is None:
        proc.send_signal(sig)
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        raise AssertionError(f"process did not stop on signal {sig}: {err[-2000:]}") from None
    return out, err


def recorded_count(path: Path) -> int:
    """Messages readable so far from a recording in progress (its .part file), 0 if none yet."""
    part = part_path(path)
    try:
        with BagReader(part, recover=True) as bag:
            return bag.message_count
    except Exception:
        return 0


def make_publishers(ctx: object, ns: str):
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    node = rclpy.create_node("talker", namespace=ns, context=ctx)
    js = node.create_publisher(JointState, "crank/joint_state", QoSProfile(depth=50))
    be = QoSProfile(depth=50, reliability=ReliabilityPolicy.BEST_EFFORT)
    angle = node.create_publisher(Float64, "crank/angle", be)
    return node, js, angle


def joint_state(i: int):
    from sensor_msgs.msg import JointState

    m = JointState()
    m.header.stamp.sec, m.header.stamp.nanosec = 100 + i // 1000, (i % 1000) * 1_000_000
    m.name, m.position, m.velocity, m.effort = ["crank"], [0.01 * i], [3.0], [float(i)]
    return m


def test_record_stores_what_was_published(tmp_path: Path, ros_context, ros_namespace, subprocess_env) -> None:
    from std_msgs.msg import Float64

    out = tmp_path / "rec.mcap"
    node, js_pub, angle_pub = make_publishers(ros_context, ros_namespace)
    n = 60
    rec = start(
        ["-m", "piston_vib_ros", "record", "-o", str(out), f"{ros_namespace}/crank/joint_state",
         f"{ros_namespace}/crank/angle", "--count", str(2 * n)],
        subprocess_env,
    )  # fmt: skip
    try:
        wait_for(lambda: js_pub.get_subscription_count() and angle_pub.get_subscription_count(), 30, "the recorder")
        sent_js, sent_angle = [], []
        for i in range(n):
            m = joint_state(i)
            js_pub.publish(m)
            sent_js.append(plain(m))
            a = Float64(data=0.5 * i)
            angle_pub.publish(a)
            sent_angle.append(plain(a))
            time.sleep(0.002)  # pacing, so a best-effort topic is not overrun (not a wait for a condition)
        info_js = node.get_publishers_info_by_topic(f"{ros_namespace}/crank/joint_state")[0]
        wait_for(lambda: rec.poll() is not None, 30, "the recorder to stop after --count")
    finally:
        _out_text, err = stop(rec)
        node.destroy_node()
    assert rec.returncode == 0, err
    assert out.exists() and not part_path(out).exists()
    assert assert_valid_mcap(out) == 2 * n
    for reader in (read_rosbags, read_mcap_ros2):
        got = reader(out)
        assert [m for _, m in got[f"{ros_namespace}/crank/joint_state"]] == sent_js
        assert [m for _, m in got[f"{ros_namespace}/crank/angle"]] == sent_angle
    with open_bag(out) as bag:
        channels = {c.topic: c for c in bag.channels.values()}
        js = channels[f"{ros_namespace}/crank/joint_state"]
        assert js.type_name == topics.TYPE_JOINT_STATE and js.schema_text == message_schema(js.type_name).text
        expected_hash = "RIHS01_" + bytes(info_js.topic_type_hash.value).hex()
        assert js.metadata["topic_type_hash"] == expected_hash  # what the publisher announces
        assert "reliability: reliable" in js.metadata["offered_qos_profiles"]
        assert "reliability: best_effort" in channels[f"{ros_namespace}/crank/angle"].metadata["offered_qos_profiles"]
        times = [(m.log_time, m.publish_time) for m in bag.messages()]
        assert all(0 < pub <= log for log, pub in times)  # log time = receipt, after the send


def test_record_stops_on_sigterm_with_a_complete_file(tmp_path: Path, ros_context, ros_namespace, subprocess_env):
    out = tmp_path / "rec.mcap"
    node, js_pub, _ = make_publishers(ros_context, ros_namespace)
    rec = start(
        ["-m", "piston_vib_ros", "record", "-o", str(out), f"{ros_namespace}/crank/joint_state",
         "--chunk-interval", "0.1"],
        subprocess_env,
    )  # fmt: skip
    try:
        wait_for(lambda: js_pub.get_subscription_count() > 0, 30, "the recorder")
        for i in range(40):
            js_pub.publish(joint_state(i))
        wait_for(lambda: recorded_count(out) == 40, 20, "40 messages in the recording")
    finally:
        _, err = stop(rec, signal.SIGTERM)
        node.destroy_node()
    assert rec.returncode == 0, err
    assert "Traceback" not in err
    with open_bag(out) as bag:  # complete: footer, summary, statistics
        assert bag.complete and bag.message_count == 40


def test_record_killed_leaves_readable_chunks(tmp_path: Path, ros_context, ros_namespace, subprocess_env) -> None:
    """SIGKILL mid-recording: the complete chunks (all but the last --chunk-interval) survive."""
    out = tmp_path / "killed.mcap"
    node, js_pub, _ = make_publishers(ros_context, ros_namespace)
    rec = start(
        ["-m", "piston_vib_ros", "record", "-o", str(out), f"{ros_namespace}/crank/joint_state",
         "--chunk-interval", "0.2"],
        subprocess_env,
    )  # fmt: skip
    running = threading.Event()
    running.set()
    sent = [0]

    def publish() -> None:
        while running.is_set():
            js_pub.publish(joint_state(sent[0]))
            sent[0] += 1
            time.sleep(0.002)

    thread = threading.Thread(target=publish, daemon=True)
    try:
        wait_for(lambda: js_pub.get_subscription_count() > 0, 30, "the recorder")
        thread.start()
        wait_for(lambda: recorded_count(out) >= 200, 30, "200 messages in complete chunks")
        seen = recorded_count(out)
        rec.send_signal(signal.SIGKILL)
        rec.wait(timeout=10)
    finally:
        running.clear()
        thread.join(timeout=5)
        if rec.poll() is None:
            rec.kill()
        rec.communicate()
        node.destroy_node()
    assert rec.returncode == -signal.SIGKILL
    assert not out.exists()
    part = part_path(out)
    with open_bag(part, recover=True) as bag:
        recovered = bag.message_count
        stamps = [m.data for m in bag.messages()]
    assert seen <= recovered <= sent[0]
    assert len(stamps) == recovered
    proc = run_cli("info", "--recover", str(part))
    assert proc.returncode == 0 and "INCOMPLETE" in proc.stdout
    proc = run_cli("replay", "--recover", str(part), "-o", str(tmp_path / "replayed.mcap"), "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert len(read_rosbags(tmp_path / "replayed.mcap")[f"{ros_namespace}/{topics.WRENCH_TOPIC}"]) == recovered


def test_play_into_a_live_node_and_replay_its_recording(
    tmp_path: Path, ros_context, ros_namespace, subprocess_env
) -> None:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor

    played = tmp_path / "bench.mcap"
    n = 400
    write_joint_state_bag(played, n, rate_hz=1000.0, namespace=ros_namespace)
    node_rec = tmp_path / "node.mcap"
    node = start(
        ["-m", "piston_vib_ros.nodes.dynamics_node", "--ros-args", "-r", f"__ns:={ros_namespace}",
         "-p", f"record_path:={node_rec}", "-p", "qos:=reliable", "-p", "diagnostics_period_s:=0.2"],
        subprocess_env,
    )  # fmt: skip
    # The node's own counters, from its periodic /diagnostics (a late subscriber still gets them).
    listener = rclpy.create_node("listener", namespace=ros_namespace, context=ros_context)
    counters: dict[str, str] = {}

    def on_diagnostics(msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name.startswith(f"{ros_namespace}/piston_dynamics"):
                counters.update({kv.key: kv.value for kv in status.values})

    listener.create_subscription(DiagnosticArray, topics.DIAGNOSTICS_TOPIC, on_diagnostics, 10)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(listener)
    try:
        play = subprocess.run(
            [sys.executable, "-m", "piston_vib_ros", "play", str(played),
             "--wait-for-subscribers", "--wait", "30", "--delay", "1"],
            cwd=REPO, env=subprocess_env, capture_output=True, text=True, timeout=60, check=False,
        )  # fmt: skip
        assert play.returncode == 0, play.stderr
        assert f"played {n} messages" in play.stdout
        deadline = time.monotonic() + 20
        while counters.get("samples_solved") != str(n) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
    finally:
        _, err = stop(node)
        executor.shutdown()
        listener.destroy_node()
    assert node.returncode == 0, err
    assert counters.get("samples_solved") == str(n), f"node counters {counters}; {_summary(node_rec)}"
    live = read_rosbags(node_rec)
    assert live == read_mcap_ros2(node_rec)  # the node's file, through both independent readers
    assert [m for _, m in live[f"{ros_namespace}/{topics.JOINT_STATE_TOPIC}"]] == [
        m for _, m in read_rosbags(played)[f"{ros_namespace}/{topics.JOINT_STATE_TOPIC}"]
    ]  # received as played
    offline = tmp_path / "offline.mcap"
    replay_file(played, offline, load_preset())
    rerun = tmp_path / "rerun.mcap"
    replay_file(node_rec, rerun, load_preset())
    off, again = read_rosbags(offline), read_rosbags(rerun)
    for t in SAMPLE_TOPICS:
        topic = f"{ros_namespace}/{t}"
        got = [m for _, m in live[topic]]
        assert len(got) == n
        assert_messages_close(got, [m for _, m in off[topic]])  # play into the node == offline replay
        assert_messages_close([m for _, m in again[topic]], got)  # replay of the live recording == live


def _summary(path: Path) -> str:
    try:
        with open_bag(path) as bag:
            return ", ".join(f"{c.topic}: {c.message_count}" for c in bag.channels.values())
    except Exception as exc:
        return f"no recording ({exc})"


def test_record_with_a_missing_params_file_is_one_line_exit_2(tmp_path: Path, subprocess_env, monkeypatch) -> None:
    """rclpy would raise RCLError (a traceback) after rcl logged its own lines: one line, exit 2."""
    out = tmp_path / "rec.mcap"
    missing = tmp_path / "missing.yaml"
    proc = subprocess.run(
        [sys.executable, "-m", "piston_vib_ros", "record", "-o", str(out), "/x", "--ros-args", "--params-file",
         str(missing)],
        cwd=REPO, env=subprocess_env, capture_output=True, text=True, timeout=60, check=False,
    )  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert (
        len(lines) == 1 and "Traceback" not in proc.stderr and str(missing) in lines[0] and "No such file" in lines[0]
    )
    assert not out.exists() and not part_path(out).exists()
    bad = tmp_path / "bad.yaml"  # the same check in this process (the command reads sys.argv's --ros-args)
    bad.write_text("a: [1, 2\n")
    args = ["record", "-o", str(out), "/x", "--ros-args", "--params-file", str(bad)]
    monkeypatch.setattr(sys, "argv", ["piston-vib", *args])
    got = run_cli(*args)
    assert got.returncode == 2 and "not valid YAML" in got.stderr and len(got.stderr.strip().splitlines()) == 1
    assert not out.exists() and not part_path(out).exists()


def test_record_and_play_give_up_waiting_and_say_so(tmp_path: Path, ros_namespace, subprocess_env) -> None:
    """Bounded waits: no publisher for `record --wait`, no subscriber for `play --wait`: exit 1,
    one line naming the topic, nothing written."""
    out = tmp_path / "rec.mcap"
    topic = f"{ros_namespace}/nobody/publishes"
    rec = start(["-m", "piston_vib_ros", "record", "-o", str(out), topic, "--wait", "0.5"], subprocess_env)
    _, err = rec.communicate(timeout=60)
    assert rec.returncode == 1 and topic in err and "nothing recorded" in err, err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists() and not part_path(out).exists()

    src = tmp_path / "in.mcap"
    write_joint_state_bag(src, 50, namespace=ros_namespace)
    play = start(["-m", "piston_vib_ros", "play", str(src), "--wait-for-subscribers", "--wait", "0.5"], subprocess_env)
    _, err = play.communicate(timeout=60)
    assert play.returncode == 1 and f"{ros_namespace}/crank/joint_state" in err and "nothing played" in err, err
    assert len(err.strip().splitlines()) == 1


def test_play_stops_on_sigterm_cleanly(tmp_path: Path, ros_context, ros_namespace, subprocess_env) -> None:
    src = tmp_path / "in.mcap"
    write_joint_state_bag(src, 20_000, rate_hz=1000, namespace=ros_namespace)  # 20 s at recorded pace
    import rclpy
    from sensor_msgs.msg import JointState

    node = rclpy.create_node("listener", namespace=ros_namespace, context=ros_context)
    got: list[object] = []
    node.create_subscription(JointState, "crank/joint_state", got.append, 100)
    from rclpy.executors import SingleThreadedExecutor

    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    play = start(["-m", "piston_vib_ros", "play", str(src)], subprocess_env)
    try:
        deadline = time.monotonic() + 60
        while len(got) < 20 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        assert len(got) >= 20, "nothing played"
        out, err = stop(play, signal.SIGTERM)
    finally:
        if play.poll() is None:
            play.kill()
        executor.shutdown()
        node.destroy_node()
    assert play.returncode == 0 and "Traceback" not in err, err
    assert out.startswith("played ")
