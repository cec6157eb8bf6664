"""The executables as real processes: they talk, pace, stop by themselves, and stop cleanly on signals."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections import defaultdict
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from geometry_msgs.msg import Vector3Stamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import FluidPressure, JointState
from std_msgs.msg import Float64, Float64MultiArray

from piston_vib_ros import topics
from piston_vib_ros.demo.graph import run_demo

pytestmark = [pytest.mark.ros, pytest.mark.slow]

BIN = Path(sys.prefix) / "bin"
REPO = Path(__file__).resolve().parents[3]
PRESET = REPO / "config" / "seed_127cc.yaml"
# A deadline for a process to start and match (imports alone took 25 s at load 15 on 2 cores).
STARTUP_S = 120.0


def executable(name: str) -> str:
    """The installed executable: the virtualenv's console script, or where `colcon build` puts
    it (<prefix>/lib/piston_vib_ros, found through AMENT_PREFIX_PATH, as `ros2 run` looks)."""
    candidates = [BIN / name] + [
        Path(prefix) / "lib" / "piston_vib_ros" / name
        for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)
        if prefix
    ]
    for path in candidates:
        if path.exists():
            return str(path)
    raise AssertionError(f"{name} missing in {', '.join(map(str, candidates))}: run `make setup` or `colcon build`")


def start(name: str, namespace: str, env: dict[str, str], *params: str) -> subprocess.Popen[str]:
    cmd = [executable(name), "--ros-args", "-r", f"__ns:={namespace}", "--params-file", str(PRESET)]
    for p in params:
        cmd += ["-p", p]
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def finish(proc: subprocess.Popen[str], timeout_s: float = 90.0) -> tuple[int, str]:
    try:
        _, err = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
        pytest.fail(f"{proc.args[0]} did not stop within {timeout_s} s:\n{err}")
    return proc.returncode, err


class Observer:
    def __init__(self, context: Any, namespace: str, types: dict[str, type]):
        self.node = Node("observer", namespace=namespace, context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.msgs: dict[str, list[tuple[float, Any]]] = defaultdict(list)
        for topic, t in types.items():
            self.node.create_subscription(t, topic, self._cb(topic), QoSProfile(depth=10000))

    def _cb(self, topic: str) -> Any:
        return lambda msg: self.msgs[topic].append((time.monotonic(), msg))

    def spin_until(self, condition: Any, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if condition():
                return True
            self.executor.spin_once(timeout_sec=0.02)
        return bool(condition())

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


@pytest.fixture
def observer_factory(ros_context: object, ros_namespace: str) -> Iterator[Any]:
    made: list[Observer] = []

    def make(types: dict[str, type]) -> Observer:
        made.append(Observer(ros_context, ros_namespace, types))
        return made[-1]

    yield make
    for o in made:
        o.close()


def test_demo_runs_the_graph_and_stops_by_itself(tmp_path: Path, ros_namespace: str) -> None:
    """Every sample arrives, the first and the last: a loss of one fails (it did, 1 run in 2)."""
    summary = run_demo(tmp_path, duration_s=1.0, rate_hz=500.0, namespace=ros_namespace)
    counts = summary["messages_received"]
    detail = f"{summary}"
    for topic in (topics.FORCE_TOPIC, topics.WRENCH_TOPIC, topics.DISPLACEMENT_TOPIC, topics.VELOCITY_TOPIC):
        assert counts[topic] == 500, detail
    assert summary["exit_codes"] == {"bench_simulator": 0, "piston_dynamics": 0}, detail
    assert summary["stderr_tracebacks"] == [], detail
    assert summary["diagnostics"]["samples_solved"] == "500", detail
    assert summary["diagnostics"]["dropped_total"] == "0", detail
    assert summary["samples_received_by_node"] == 500 and summary["samples_lost"] == 0, detail
    for key in ("peak_abs_x_m", "peak_abs_fx_n", "peak_abs_y_m", "peak_abs_fy_n"):
        assert np.isfinite(summary[key]) and summary[key] > 0
    assert (tmp_path / "graph_demo.json").is_file()
    rows = (tmp_path / "graph_demo.csv").read_text().splitlines()[1:]
    stamps = np.array([int(row.split(",")[0]) for row in rows])
    assert len(stamps) == 500 and np.all(np.diff(stamps) == 2_000_000), detail  # none missing, none twice


@pytest.mark.parametrize(
    ("sig", "executor"),
    [(signal.SIGINT, "events"), (signal.SIGTERM, "events"), (signal.SIGINT, "single_threaded")],
    ids=["SIGINT-events", "SIGTERM-events", "SIGINT-single_threaded"],
)
def test_executables_talk_and_stop_cleanly_on_signals(
    observer_factory: Any, ros_namespace: str, subprocess_env: dict[str, str], tmp_path: Path, sig: int, executor: str
) -> None:
    from mcap.reader import make_reader

    record = tmp_path / "live.mcap"
    obs = observer_factory({topics.DISPLACEMENT_TOPIC: Vector3Stamped, topics.BATCH_OUT_TOPIC: Float64MultiArray})
    dyn = start(
        "piston_dynamics_node", ros_namespace, subprocess_env, f"executor:={executor}", f"record_path:={record}"
    )
    sim = start(
        "bench_simulator_node",
        ros_namespace,
        subprocess_env,
        "publish:=[joint_state,pressure,batch]",
        "batch_size:=50",
        f"executor:={executor}",
        "wait_for_subscribers:=1",
        f"wait_timeout_s:={STARTUP_S}",
    )
    try:
        talking = obs.spin_until(
            lambda: len(obs.msgs[topics.DISPLACEMENT_TOPIC]) >= 100 and len(obs.msgs[topics.BATCH_OUT_TOPIC]) >= 2,
            STARTUP_S,
        )
    finally:
        for proc in (sim, dyn):
            proc.send_signal(sig)
        (sim_rc, sim_err), (dyn_rc, dyn_err) = finish(sim), finish(dyn)
    assert talking, f"no outputs\nsimulator:\n{sim_err}\ndynamics:\n{dyn_err}"
    assert (sim_rc, dyn_rc) == (0, 0), f"simulator:\n{sim_err}\ndynamics:\n{dyn_err}"
    assert "Traceback" not in sim_err and "Traceback" not in dyn_err, sim_err + dyn_err
    # The recording was finalised by the signal's shutdown: complete file, summary readable.
    assert record.is_file() and not record.with_name(record.name + ".part").exists(), dyn_err
    with record.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None and summary.statistics.message_count > 100
    topics_recorded = {c.topic for c in summary.channels.values()}
    assert f"{ros_namespace}/{topics.JOINT_STATE_TOPIC}" in topics_recorded
    assert f"{ros_namespace}/{topics.DISPLACEMENT_TOPIC}" in topics_recorded


def test_simulator_publishes_every_sample_at_its_rate_and_stops_by_itself(
    observer_factory: Any, ros_namespace: str, subprocess_env: dict[str, str]
) -> None:
    types = {
        topics.JOINT_STATE_TOPIC: JointState,
        topics.ANGLE_TOPIC: Float64,
        topics.TORQUE_TOPIC: Float64,
        topics.PRESSURE_TOPIC: FluidPressure,
        topics.BATCH_TOPIC: Float64MultiArray,
    }
    obs = observer_factory(types)
    rate, seconds, n = 2000.0, 0.5, 1000
    sim = start(
        "bench_simulator_node",
        ros_namespace,
        subprocess_env,
        f"rate_hz:={rate}",
        f"duration_s:={seconds}",
        "publish:=[joint_state,pair,pressure,batch]",
        "batch_size:=128",
        "wait_for_subscribers:=1",
        "speed_variation:=0.05",
    )
    done = obs.spin_until(lambda: sim.poll() is not None, STARTUP_S)
    singles = (topics.JOINT_STATE_TOPIC, topics.ANGLE_TOPIC, topics.TORQUE_TOPIC, topics.PRESSURE_TOPIC)
    obs.spin_until(lambda: all(len(obs.msgs[t]) >= n for t in singles), STARTUP_S)  # a loaded observer drains late
    rc, err = finish(sim)
    assert done and rc == 0 and "Traceback" not in err, err
    js = [m for _, m in obs.msgs[topics.JOINT_STATE_TOPIC]]
    assert len(js) == n
    stamps = np.array([m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for m in js])
    np.testing.assert_array_equal(np.diff(stamps), 500_000)  # exactly 1 / rate_hz apart
    arrivals = [t for t, _ in obs.msgs[topics.JOINT_STATE_TOPIC]]
    assert arrivals[-1] - arrivals[0] >= 0.8 * seconds  # paced in real time, not dumped at once
    theta = np.array([m.position[0] for m in js])
    assert theta.min() >= 0 and theta.max() < 2 * np.pi  # wrapped
    for topic in (topics.ANGLE_TOPIC, topics.TORQUE_TOPIC, topics.PRESSURE_TOPIC):
        assert len(obs.msgs[topic]) == n, topic
    np.testing.assert_array_equal([m.data for _, m in obs.msgs[topics.ANGLE_TOPIC]], theta)
    np.testing.assert_array_equal([m.data for _, m in obs.msgs[topics.TORQUE_TOPIC]], [m.effort[0] for m in js])
    batches = [m for _, m in obs.msgs[topics.BATCH_TOPIC]]
    assert [b.layout.dim[1].label for b in batches[:1]] == [",".join(topics.BATCH_IN_FIELDS_WITH_PRESSURE)]
    table = np.concatenate([np.asarray(b.data).reshape(-1, 5) for b in batches])
    assert len(table) == n and [b.layout.dim[0].size for b in batches[:-1]] == [128] * (len(batches) - 1)
    np.testing.assert_array_equal(table[:, 1], theta)
    np.testing.assert_allclose(table[:, 0], stamps * 1e-9, rtol=0, atol=1e-6)  # epoch seconds
    pressure = np.array([m.fluid_pressure for _, m in obs.msgs[topics.PRESSURE_TOPIC]])
    np.testing.assert_array_equal(table[:, 4], pressure)
    assert pressure.max() > 30e5  # it fires: 0.5 s at 3000 rpm is 12 cycles


@pytest.mark.parametrize(
    ("name", "param", "text"),
    [
        (
            "piston_dynamics_node",
            "crank_radius_m:=2.0",
            "invalid parameter crank_radius_m=2.0: a finite number in (0, 1]",
        ),
        ("piston_dynamics_node", "rod_length_m:=0.02", "must exceed crank_radius_m"),
        ("piston_dynamics_node", "qos:=sometimes", "invalid parameter qos='sometimes'"),
        # a folder even root cannot write to (sysfs): refused at start, not at shutdown
        ("piston_dynamics_node", "record_path:=/sys/fs/run.mcap", "record_path: cannot write /sys/fs/run.mcap"),
        ("piston_dynamics_node", "record_path:=/tmp", "it is a folder"),
        ("bench_simulator_node", "mode:=fired", "mode='fired'"),
        ("bench_simulator_node", "rate_hz:=-5.0", "invalid parameter rate_hz=-5.0"),
        # the cases: a string for a double, a misspelled name (both nodes), an int for an int
        ("piston_dynamics_node", "clearance_m:=abc", "invalid parameter clearance_m='abc': a finite number in"),
        (
            "piston_dynamics_node",
            "clearence_m:=0.001",
            "unknown parameter clearence_m=0.001: did you mean clearance_m?",
        ),
        (
            "bench_simulator_node",
            "clearence_m:=0.001",
            "unknown parameter clearence_m=0.001: did you mean clearance_m?",
        ),
        ("bench_simulator_node", "rmp:=3000", "unknown parameter rmp=3000: did you mean rpm?"),
        ("bench_simulator_node", "batch_size:=0", "invalid parameter batch_size=0: an integer in [1, 1e+07]"),
    ],
)
def test_bad_startup_parameters_give_one_line_and_exit_2(
    ros_namespace: str, subprocess_env: dict[str, str], name: str, param: str, text: str
) -> None:
    proc = start(name, ros_namespace, subprocess_env, param)
    rc, err = finish(proc)
    assert rc == 2, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and text in lines[0], err


def _wait_until_caught(pid: int, sig: int, timeout_s: float = 60.0) -> None:
    """Until process `pid` has a handler for `sig` (its SigCgt mask in /proc/PID/status)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            status = Path(f"/proc/{pid}/status").read_text()
        except OSError:
            return  # gone already: the test's own assertions say why
        caught = int(next(line.split()[1] for line in status.splitlines() if line.startswith("SigCgt:")), 16)
        if caught >> (sig - 1) & 1:
            return
        time.sleep(0.001)
    pytest.fail(f"process {pid} installed no handler for {signal.Signals(sig).name} within {timeout_s} s")


@pytest.mark.parametrize("delay_s", [0.2, 0.7])
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_during_start_up_still_stops_cleanly(
    ros_namespace: str, subprocess_env: dict[str, str], sig: int, delay_s: float
) -> None:
    """Imports, rclpy.init and node construction take about a second: no signal is lost there.

    The executable installs its stop handlers first thing in main(), before any heavy import; a
    signal before that (the interpreter's own start-up, longer on a loaded machine) is the
    interpreter's. So the test waits until the handlers are in place (SIGTERM caught, in /proc),
    then lets the signal land `delay_s` later, inside the imports and the node's construction."""
    proc = start("piston_dynamics_node", ros_namespace, subprocess_env)
    _wait_until_caught(proc.pid, signal.SIGTERM)
    time.sleep(delay_s)  # the point of the test is *when* the signal lands, not waiting for a condition
    proc.send_signal(sig)
    rc, err = finish(proc, timeout_s=15.0)
    assert rc == 0 and "Traceback" not in err, err


@pytest.mark.parametrize("name", ["piston_dynamics_node", "bench_simulator_node"])
@pytest.mark.parametrize(
    ("content", "text"),
    [
        (None, "missing.yaml: cannot be read (No such file or directory)"),
        ("/**:\n  ros__parameters:\n    clearance_m: [1,\n", "is not valid YAML ("),
        ("clearance_m: 1.0e-4\n", "not a ROS params file"),
        ("/**:\n  ros__parameters:\n    clearence_m: 1.0e-4\n", "unknown parameter clearence_m=0.0001: did you mean"),
    ],
    ids=["missing", "broken", "plain", "misspelled"],
)
def test_a_missing_or_broken_params_file_gives_one_line_and_exit_2(
    ros_namespace: str, subprocess_env: dict[str, str], tmp_path: Path, name: str, content: str | None, text: str
) -> None:
    path = tmp_path / "missing.yaml"
    if content is not None:
        path.write_text(content)
    cmd = [executable(name), "--ros-args", "-r", f"__ns:={ros_namespace}", "--params-file", str(path)]
    proc = subprocess.Popen(cmd, env=subprocess_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    rc, err = finish(proc)
    lines = [line for line in err.splitlines() if line.strip()]
    assert rc == 2 and len(lines) == 1 and text in lines[0], err
    if content is not None and "unknown" not in text:
        assert str(path) in lines[0]


@pytest.mark.parametrize("name", ["piston_dynamics_node", "bench_simulator_node"])
def test_help_prints_usage_and_starts_nothing(name: str, subprocess_env: dict[str, str]) -> None:
    module = "dynamics_node" if name == "piston_dynamics_node" else "bench_simulator_node"
    probe = (
        f"import sys; from piston_vib_ros.nodes.{module} import main; rc = main(sys.argv[1:]); "
        "print('rclpy loaded' if 'rclpy' in sys.modules else 'no rclpy'); sys.exit(rc)"
    )
    # `ros2 run` appends --ros-args after the user's arguments: help still wins before them
    for args in (["--help"], ["-h", "--ros-args", "-r", "__node:=x"]):
        res = subprocess.run(
            [sys.executable, "-c", probe, *args], env=subprocess_env, capture_output=True, text=True, timeout=60
        )
        assert res.returncode == 0, res.stderr
        assert res.stdout.startswith(f"usage: {name}") and res.stdout.rstrip().endswith("no rclpy"), res.stdout
        assert "clearance_m (double, default 0.0005): a finite number in (0, 0.01] [m]" in res.stdout
        # what the node declares for a null: "" for text, [] for a list (not the numbers' -1)
        assert "  firing_order (string, default ''): " in res.stdout
        assert "  skirt_profile_table (double array, default []): " in res.stdout
        assert "crank/joint_state" in res.stdout and res.stderr == ""
    res = subprocess.run([executable(name), "--help"], env=subprocess_env, capture_output=True, text=True, timeout=60)
    assert res.returncode == 0 and "Exit codes:" in res.stdout
    stray = subprocess.run([executable(name), "clearance_m:=1e-4"], env=subprocess_env, capture_output=True, text=True)
    assert stray.returncode == 2 and "parameters go after --ros-args" in stray.stderr


def test_simulator_started_against_a_running_node_loses_nothing(
    observer_factory: Any, ros_namespace: str, subprocess_env: dict[str, str]
) -> None:
    """The run starts once the node is matched (wait_for_subscribers defaults to 1): no sample
    goes into the void while discovery runs, and the step mode's log says what it runs."""
    obs = observer_factory({topics.DISPLACEMENT_TOPIC: Vector3Stamped})
    dyn = start("piston_dynamics_node", ros_namespace, subprocess_env, "qos:=reliable")
    sim: subprocess.Popen[str] | None = None
    try:
        displacement = f"{ros_namespace}/{topics.DISPLACEMENT_TOPIC}"
        assert obs.spin_until(lambda: obs.node.count_publishers(displacement), STARTUP_S)
        sim = start("bench_simulator_node", ros_namespace, subprocess_env, "mode:=step", "duration_s:=0.5")
        done = obs.spin_until(lambda: sim is not None and sim.poll() is not None, STARTUP_S)
        sim_rc, sim_err = finish(sim)
        assert done and sim_rc == 0, sim_err
        assert obs.spin_until(lambda: len(obs.msgs[topics.DISPLACEMENT_TOPIC]) >= 500, STARTUP_S)
    finally:
        dyn.send_signal(signal.SIGINT)
        dyn_rc, dyn_err = finish(dyn)
    assert "600 rpm = 60 / step_period_s" in sim_err and "3000 rpm" not in sim_err, sim_err
    assert "subscribers matched after" in sim_err
    stamps = sorted(
        m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for _, m in obs.msgs[topics.DISPLACEMENT_TOPIC]
    )
    assert len(stamps) == 500 and np.all(np.diff(stamps) == 1_000_000)  # every sample, the first one too
    assert dyn_rc == 0, dyn_err


def test_simulator_says_when_it_gives_up_waiting(ros_namespace: str, subprocess_env: dict[str, str]) -> None:
    sim = start("bench_simulator_node", ros_namespace, subprocess_env, "wait_timeout_s:=1.0")
    rc, err = finish(sim)
    assert rc == 1, err
    assert f"gave up after 1 s: fewer than 1 subscriber(s) on {ros_namespace}/{topics.JOINT_STATE_TOPIC}" in err


def test_unknown_ros_arguments_give_one_line_and_exit_2(ros_namespace: str, subprocess_env: dict[str, str]) -> None:
    """rclpy raises UnknownROSArgsError (not an RCLError) for `--ros-args -x`: one line, no traceback."""
    for name in ("piston_dynamics_node", "bench_simulator_node"):
        cmd = [executable(name), "--ros-args", "-r", f"__ns:={ros_namespace}", "-x"]
        res = subprocess.run(cmd, env=subprocess_env, capture_output=True, text=True, timeout=60)
        lines = [line for line in res.stderr.splitlines() if line.strip()]
        assert res.returncode == 2 and len(lines) == 1, res.stderr
        assert lines[0].startswith(f"{name}: error: unknown ROS argument(s) ['-x']"), res.stderr


def test_a_parameter_the_model_never_reads_is_refused_from_p_and_named_from_a_params_file(
    ros_namespace: str, subprocess_env: dict[str, str], tmp_path: Path
) -> None:
    """`-p film_solver:=table` on a seed node is refused as `solve --set` refuses it; the same key
    in a params file (a preset carries every model's keys) is named in one warning and ignored."""
    proc = start("piston_dynamics_node", ros_namespace, subprocess_env, "film_solver:=table")
    rc, err = finish(proc)
    lines = [line for line in err.splitlines() if line.strip()]
    assert rc == 2 and len(lines) == 1, err
    assert "film_solver: not read by the seed model" in lines[0], err
    # a parameter whose feature is off (the film at the oil's temperature, no thermal clearance): named with it
    proc = start("piston_dynamics_node", ros_namespace, subprocess_env, "liner_temperature_c:=120.0")
    rc, err = finish(proc)
    lines = [line for line in err.splitlines() if line.strip()]
    assert rc == 2 and len(lines) == 1, err
    assert "liner_temperature_c: not read: the thermal clearance is off" in lines[0], err
    # from a params file: a warning naming it, and the node runs (stopped once it is up)
    params = tmp_path / "extra.yaml"
    params.write_text("/**:\n  ros__parameters:\n    film_solver: table\n")
    cmd = [executable("piston_dynamics_node"), "--ros-args", "-r", f"__ns:={ros_namespace}"]
    cmd += ["--params-file", str(PRESET), "--params-file", str(params)]
    proc = subprocess.Popen(cmd, env=subprocess_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    seen: list[str] = []
    deadline = time.monotonic() + 60.0
    assert proc.stderr is not None
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        if not line:
            break
        seen.append(line)
        if "model seed" in line:  # the start-up line: the warnings came before it
            break
    proc.send_signal(signal.SIGINT)
    rc, rest = finish(proc)
    err = "".join(seen) + rest
    assert rc == 0, err
    warned = [line for line in err.splitlines() if "not read by the seed model" in line]
    assert len(warned) == 1 and "film_solver" in warned[0] and "params file" in warned[0], err


def test_an_overloaded_node_stops_within_2_s_of_sigint_with_its_recording_finalised(
    observer_factory: Any, ros_namespace: str, subprocess_env: dict[str, str], tmp_path: Path
) -> None:
    """The secondary model at 1 kHz cannot keep up: its input queue is full and one sample may take
    seconds. SIGINT still ends it within 2 s (the solve in progress is abandoned, the queue let go)
    and the recording is complete for both independent readers."""
    from mcap_util import assert_valid_mcap, read_rosbags

    record = tmp_path / "overload.mcap"
    moto = REPO / "config" / "moto_127cc.yaml"
    obs = observer_factory({topics.JOINT_STATE_TOPIC: JointState, topics.PRESSURE_TOPIC: FluidPressure})
    cmd = [executable("piston_dynamics_node"), "--ros-args", "-r", f"__ns:={ros_namespace}"]
    cmd += ["--params-file", str(moto), "-p", "model:=secondary", "-p", "qos:=reliable", "-p", f"record_path:={record}"]
    dyn = subprocess.Popen(cmd, env=subprocess_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    sim_cmd = [executable("bench_simulator_node"), "--ros-args", "-r", f"__ns:={ros_namespace}"]
    sim_cmd += ["--params-file", str(moto), "-p", "wait_for_subscribers:=2"]  # the node and our observer
    sim_cmd += ["-p", f"wait_timeout_s:={STARTUP_S}"]
    sim = subprocess.Popen(sim_cmd, env=subprocess_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        # 2 s of bench data sent: the node is far behind (its queue of 1000 full), and busy solving
        assert obs.spin_until(lambda: len(obs.msgs[topics.JOINT_STATE_TOPIC]) >= 2000, 2 * STARTUP_S)
        t0 = time.monotonic()
        dyn.send_signal(signal.SIGINT)
        dyn_rc, dyn_err = finish(dyn, timeout_s=30.0)
        stopped_s = time.monotonic() - t0
    finally:
        sim.send_signal(signal.SIGINT)
        finish(sim)
        if dyn.poll() is None:
            dyn.kill()
    assert dyn_rc == 0 and "Traceback" not in dyn_err, dyn_err
    assert stopped_s < 2.0, f"stopped {stopped_s:.2f} s after SIGINT\n{dyn_err}"
    assert "recording finalised" in dyn_err and not record.with_name(record.name + ".part").exists()
    recorded = assert_valid_mcap(record)  # mcap's readers (CRCs, indexes, statistics) and rosbags
    assert recorded > 0
    by_rosbags = read_rosbags(record)
    assert sum(len(v) for v in by_rosbags.values()) == recorded
    assert by_rosbags[f"{ros_namespace}/{topics.JOINT_STATE_TOPIC}"], by_rosbags.keys()


def test_samples_waiting_for_a_pressure_are_bounded_and_the_node_stops_within_2_s_of_sigint(
    observer_factory: Any, ros_namespace: str, subprocess_env: dict[str, str]
) -> None:
    """One cylinder/pressure, then crank samples after it that no later pressure brackets, the
    node told to wait ~forever: at most `pressure_max_waiting` wait, the oldest beyond are decided
    (the first 50 ms take the pressure, within pressure_tolerance_s; the rest are counted
    unpaired), and SIGINT still ends the node within 2 s."""
    from diagnostic_msgs.msg import DiagnosticArray

    n, waiting = 2000, 300
    obs = observer_factory({topics.DIAGNOSTICS_TOPIC: DiagnosticArray})
    dyn = start(
        "piston_dynamics_node", ros_namespace, subprocess_env,
        "qos:=reliable", "pressure_wait_s:=1000.0", f"pressure_max_waiting:={waiting}", "diagnostics_period_s:=0.2",
    )  # fmt: skip
    qos = QoSProfile(depth=n + 10)
    qos.reliability = qos.reliability.RELIABLE
    js_pub = obs.node.create_publisher(JointState, topics.JOINT_STATE_TOPIC, qos)
    p_pub = obs.node.create_publisher(FluidPressure, topics.PRESSURE_TOPIC, qos)

    def last_diag() -> dict[str, str]:
        for _, msg in reversed(obs.msgs[topics.DIAGNOSTICS_TOPIC]):
            for status in msg.status:
                if status.name.startswith(f"{ros_namespace}/"):
                    return {kv.key: kv.value for kv in status.values}
        return {}

    try:
        matched = lambda: js_pub.get_subscription_count() > 0 and p_pub.get_subscription_count() > 0  # noqa: E731
        assert obs.spin_until(matched, STARTUP_S), "the node's subscriptions never matched"
        t0 = 1_790_000_000 * 1_000_000_000
        p = FluidPressure(fluid_pressure=2.0e5)
        p.header.stamp.sec, p.header.stamp.nanosec = divmod(t0, 1_000_000_000)
        p_pub.publish(p)
        assert obs.spin_until(lambda: last_diag().get(f"received.{topics.PRESSURE_TOPIC}") == "1", STARTUP_S)
        for k in range(1, n + 1):
            m = JointState(name=["crank"], position=[(k * 0.05) % 6.28], velocity=[], effort=[5.0])
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(t0 + k * 1_000_000, 1_000_000_000)
            js_pub.publish(m)
            if k % 200 == 0:  # paced by what the node took: its reader's history is 1000 deep
                got = lambda k=k: last_diag().get(f"received.{topics.JOINT_STATE_TOPIC}") == str(k)  # noqa: E731
                assert obs.spin_until(got, STARTUP_S), last_diag()
        diag = last_diag()
        assert diag["dropped.pressure_unpaired"] == str(n - 50 - waiting), diag
        assert diag["samples_solved"] == "50", diag
        t_sig = time.monotonic()
        dyn.send_signal(signal.SIGINT)
        rc, err = finish(dyn, timeout_s=30.0)
        stopped_s = time.monotonic() - t_sig
    finally:
        if dyn.poll() is None:
            dyn.kill()
            dyn.communicate()
    assert rc == 0 and "Traceback" not in err, err
    assert stopped_s < 2.0, f"stopped {stopped_s:.2f} s after SIGINT\n{err}"
    assert "[pressure_unpaired]" in err, err
