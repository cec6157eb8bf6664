"""`bench_simulator` (executable `bench_simulator_node`): a stand-in for an engine test bench.

Publishes what a bench would measure (bench_signals.py has the physics) on the dynamics node's
input topics, at `rate_hz` samples per second:
- joint_state: crank/joint_state (JointState: position theta, velocity omega, effort torque);
- pair: crank/angle then crank/torque (Float64 each);
- pressure: cylinder/pressure (FluidPressure [Pa]), published before the crank message of the
  same sample (not in step mode);
- batch: crank/batch (Float64MultiArray, `batch_size` rows of t, theta, omega, T and, with
  "pressure" selected, p). Its t column is the sample's stamp as float epoch seconds
  (`batch_time` = epoch; ~0.2 us resolution, restarts stay monotonic) or seconds since the
  simulator started (`batch_time` = relative: exact sample times).
`publish` lists which of these (default joint_state and pressure).

Timing: sample k has the stamp start + k / rate_hz (integer ns, start = the first timer tick)
and is published once the clock reaches it. A timer of at most 1 kHz publishes every sample
that is due, so a late tick catches up and the published rate stays right on a loaded machine
(at most 0.1 s of samples per tick, the rest follows on the next).

Start: the run (sample 0) waits until every publisher has `wait_for_subscribers` subscribers
(default 1: a simulator started against a running node would otherwise publish its first
0.5-2 s into the void while discovery runs), at most `wait_timeout_s` (default 30 s): then it
says on which topics nobody listens and exits with code 1. 0 starts at once. Delivery is
reliable by default (`qos`), with 1 s of history at 1 kHz (`qos_depth`): a reliable subscriber
that is matched on our side receives every sample, even those published while it was still
discovering us; a best-effort one can miss those (a warning says so). With `duration_s` > 0
the node publishes exactly round(duration_s * rate_hz) samples, waits (up to 2 s) until
reliable subscribers acknowledged them, and exits by itself (exit code 0).

Back-pressure (`max_in_flight` = N > 0; 0, the default, runs in real time): the simulator
subscribes to the dynamics node's piston/displacement (piston/batch when it publishes batches
only) and keeps at most N samples published but not yet answered there (pacing.py), so a node
that gets only a fraction of a core loses nothing: the run goes at the rate the node sustains,
the stamps stay 1 / rate_hz apart, and the last line says the real-time factor reached. A node
that answers nothing for `pace_timeout_s` gets the samples in flight released (warned, counted).

An engine preset (`cylinders` > 1, docs/engine.md): one crank, the torque the sum of the cylinders'
(bench_signals.py), no step mode. "pressure" publishes each cylinder's on its own topic,
cylinder_K/pressure, before the crank message of the same sample; a batch carries no pressure column
then (one column could not say whose), so "pressure" needs joint_state or pair beside it.

Step mode turns one revolution per `step_period_s` (60 / step_period_s rpm: 600 rpm for the
seed preset); `rpm` and the speed variation are not used there (a warning says so if given).

Parameters (all read-only; restart the node to change them): settings.SIMULATOR lists them
with units, ranges and defaults (`bench_simulator_node --help` prints them), and every physical
parameter (ros_params.py), so one preset file serves both nodes. The cylinder's combustion
settings are physical parameters too (compression_ratio, heat_release_j, burn_start_deg, ...:
PistonParams.cylinder_params(), what `solve --excitation engine` and a sweep's load use); the
retired cylinder.* settings, such as cylinder.heat_release_j or cylinder.polytropic_exponent,
stop the node with one line naming what replaced them.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from geometry_msgs.msg import Vector3Stamped
from rclpy.duration import Duration
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from sensor_msgs.msg import FluidPressure, JointState
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension

from piston_vib_ros import settings, topics
from piston_vib_ros.nodes import ros_params
from piston_vib_ros.nodes.bench_signals import BenchSignals, CrankMotion
from piston_vib_ros.nodes.messages import stamp_msg, to_float64_array
from piston_vib_ros.nodes.node_main import StartupError
from piston_vib_ros.nodes.pacing import Pacer, sample_index, stamp_of_cdr_header

NODE_NAME = settings.SIMULATOR_NODE
OUTPUTS = settings.SIMULATOR_OUTPUTS
_MAX_TICK_S = 0.1  # most samples one tick publishes, in seconds of data
_ACK_TIMEOUT_S = 2.0
_STEP_UNUSED = ("rpm", "speed_variation", "speed_variation_order")  # step mode has its own speed


class BenchSimulatorNode(ros_params.CoreReasonsNode):
    """Publishes simulated bench data in real time (see the module docstring)."""

    settings_table = settings.SIMULATOR

    def __init__(self, **kwargs: Any):
        super().__init__(NODE_NAME, **kwargs)
        self.done: Future | None = Future()  # set when the run is over (duration_s) or given up
        self.exit_code = 0
        foreign = ros_params.check_start_overrides(self, NODE_NAME)  # before anything is declared
        given = set(self._parameter_overrides)  # what the user set (for the warnings below)
        ros_params.declare_settings(self, settings.SIMULATOR)
        ros_params.declare_physical_parameters(self, read_only=True)
        ros_params.declare_cylinder_overrides(self)  # cylinder_K.NAME of an engine
        if foreign:
            self.get_logger().warning(f"{', '.join(foreign)}: {settings.DYNAMICS_NODE} parameter(s), not used here")
        params = ros_params.params_from_node(self)
        v = {name: self.get_parameter(name).value for name in settings.SIMULATOR}
        self.executor_kind = v["executor"]
        try:
            motion = CrankMotion(v["rpm"], v["speed_variation"], v["speed_variation_order"])
            self.signals = BenchSignals(params, v["mode"], motion)  # the cylinder: the physical parameters
        except ValueError as exc:
            raise StartupError(f"invalid parameters: {exc}") from None
        self.rate_hz = float(v["rate_hz"])
        self.batch_size = int(v["batch_size"])
        self.outputs = set(v["publish"])
        self.step_mode = v["mode"] == "step"
        if self.step_mode and "pressure" in self.outputs:
            self.outputs.discard("pressure")
            if not self.outputs:
                raise StartupError("publish=['pressure'] in step mode: the step excitation has no cylinder pressure")
        if params.cylinders > 1 and "pressure" in self.outputs and not self.outputs & {"joint_state", "pair"}:
            raise StartupError(
                f"publish={sorted(self.outputs)} on an engine of {params.cylinders} cylinders: each cylinder's "
                "pressure goes on cylinder_K/pressure beside joint_state or pair samples (a batch has no "
                "column for each cylinder's); add joint_state or leave out pressure"
            )
        unused = sorted(given & set(_STEP_UNUSED)) if self.step_mode else []
        if unused:
            self.get_logger().warning(
                f"{', '.join(unused)} not used in step mode: it turns one revolution per step_period_s"
            )
        self.batch_relative = v["batch_time"] == "relative"
        self.wrap = bool(v["wrap_angle"])
        self.total = round(v["duration_s"] * self.rate_hz) if v["duration_s"] > 0 else 0

        reliability = ReliabilityPolicy.RELIABLE if v["qos"] == "reliable" else ReliabilityPolicy.BEST_EFFORT
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=int(v["qos_depth"]), reliability=reliability)
        self._reliable = v["qos"] == "reliable"
        self._pubs: dict[str, Any] = {}
        if "joint_state" in self.outputs:
            self._pubs["joint_state"] = self.create_publisher(JointState, topics.JOINT_STATE_TOPIC, qos)
        if "pair" in self.outputs:
            self._pubs["angle"] = self.create_publisher(Float64, topics.ANGLE_TOPIC, qos)
            self._pubs["torque"] = self.create_publisher(Float64, topics.TORQUE_TOPIC, qos)
        self._cylinder_pubs: list[Any] = []
        if "pressure" in self.outputs and params.cylinders > 1:
            self._cylinder_pubs = [
                self.create_publisher(FluidPressure, topics.cylinder_pressure_topic(k), qos)
                for k in range(1, params.cylinders + 1)
            ]
            self._pubs.update({f"pressure_{k}": pub for k, pub in enumerate(self._cylinder_pubs, start=1)})
        elif "pressure" in self.outputs:
            self._pubs["pressure"] = self.create_publisher(FluidPressure, topics.PRESSURE_TOPIC, qos)
        if "batch" in self.outputs:
            self._pubs["batch"] = self.create_publisher(Float64MultiArray, topics.BATCH_TOPIC, qos)

        self._wait_for = int(v["wait_for_subscribers"])
        self._wait_timeout_s = float(v["wait_timeout_s"])
        self._wait_since_s: float | None = None
        self._joint = JointState()
        self._joint.name = [v["joint_name"]]
        self._start_ns: int | None = None
        self._next = 0  # next sample index to publish
        self._batch_rows: list[np.ndarray] = []
        self.published = 0  # samples
        self.messages = 0
        self._pacer = Pacer(int(v["max_in_flight"]), float(v["pace_timeout_s"]))
        self._released_warned = 0
        self._run_started_s = 0.0
        if self._pacer.active:
            self._subscribe_answers()
        singles = self.outputs - {"batch"}
        message_rate = self.rate_hz if singles else self.rate_hz / self.batch_size
        self._timer = self.create_timer(max(1.0 / message_rate, 1e-3), self._tick)
        self.get_logger().info(self._describe(v, params.step_period_s))

    def _describe(self, v: dict[str, Any], step_period_s: float) -> str:
        """One line saying what runs: mode, speed, rate, outputs, span, start condition."""
        if self.step_mode:
            what = f"mode step (the source's step excitation): {60.0 / step_period_s:g} rpm = 60 / step_period_s"
        else:
            what = f"mode {v['mode']}: {v['rpm']:g} rpm"
            if v["speed_variation"]:
                what += f" +- {50 * v['speed_variation']:g} % ({v['speed_variation_order']:g} per revolution)"
        span = f"for {v['duration_s']:g} s ({self.total} samples)" if self.total else "until stopped"
        if self._pacer.active:
            span += f", at most {self._pacer.max_in_flight} samples ahead of the node's answers"
        start = (
            f"starts once each topic has {self._wait_for} subscriber(s) (gives up after {self._wait_timeout_s:g} s)"
            if self._wait_for
            else "starts at once"
        )
        return (
            f"{what}, {self.rate_hz:g} samples/s, {v['qos']}, publishing {', '.join(sorted(self.outputs))} "
            f"{span}; {start}"
        )

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _subscribe_answers(self) -> None:
        """The node's per-sample output (its stamps), or piston/batch (its t column) when only
        batches are published: what it has answered, for the back-pressure (pacing.py)."""
        # depth 1: only the latest answer matters, and a slow executor here then takes one callback
        # per turn, not one per sample (at 1 kHz that alone would hold the run back)
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE)
        # an engine answers on each cylinder's topics, the last cylinder's after all are solved
        n = self.signals.params.cylinders
        prefix = topics.cylinder_prefix(n) if n > 1 else ""
        if self.outputs - {"batch"}:
            self._answers = self.create_subscription(
                Vector3Stamped, prefix + topics.DISPLACEMENT_TOPIC, self._on_answer_raw, qos, raw=True
            )
        else:
            self._answers = self.create_subscription(
                Float64MultiArray, prefix + topics.BATCH_OUT_TOPIC, self._on_batch_answer, qos
            )

    def _on_answer_raw(self, raw: bytes) -> None:
        if self._start_ns is not None:
            self._pacer.answer(sample_index(stamp_of_cdr_header(raw), self._start_ns, self.rate_hz))

    def _on_batch_answer(self, msg: Float64MultiArray) -> None:
        if self._start_ns is None or not msg.data:
            return
        t_s = float(msg.data[-len(topics.BATCH_OUT_FIELDS)])  # the last row's t column
        if self.batch_relative:
            self._pacer.answer(math.floor(t_s * self.rate_hz + 0.5))
        else:
            self._pacer.answer(sample_index(round(t_s * 1e9), self._start_ns, self.rate_hz))

    def _tick(self) -> None:
        if self.done is not None and self.done.done():
            return
        now = self._now_ns()
        if self._start_ns is None:
            if not self._ready_to_start():
                return  # samples published before the subscribers match would be lost
            self._start_ns = now
            self._run_started_s = time.monotonic()
        due = int((now - self._start_ns) * 1e-9 * self.rate_hz) + 1  # samples whose stamp has come
        due = min(due, self._next + max(1, int(_MAX_TICK_S * self.rate_hz)))
        if self.total:
            due = min(due, self.total)
        due = self._pacer.limit(self._next, due, time.monotonic())
        if self._pacer.released > self._released_warned:
            self.get_logger().warning(
                f"no answer from the dynamics node for {self._pacer.timeout_s:g} s: "
                f"{self._pacer.released - self._released_warned} sample(s) in flight released "
                f"({self._pacer.released} in all)"
            )
            self._released_warned = self._pacer.released
        if due > self._next:
            self._emit(self._next, due)
            self._next = due
        if self.total and self._next >= self.total:
            self._flush_batch()
            assert self.done is not None
            self.get_logger().info(self._finished())
            self.done.set_result(True)

    def _finished(self) -> str:
        """The last line: what was published, and (paced) how fast the node let the run go."""
        text = f"published {self.published} samples in {self.messages} messages"
        if self._pacer.active:
            wall_s = max(time.monotonic() - self._run_started_s, 1e-9)
            text += (
                f" in {wall_s:.2f} s for {self.published / self.rate_hz:g} s of bench time: real-time factor "
                f"{self.published / self.rate_hz / wall_s:.2f} (held back by the node's answers for "
                f"{self._pacer.held_s:.2f} s, {self._pacer.released} sample(s) released unanswered)"
            )
        return text + "; done"

    def _ready_to_start(self) -> bool:
        """Every publisher has its subscribers (bounded by wait_timeout_s: then exit code 1)."""
        if not self._wait_for:
            return True
        now = time.monotonic()
        if self._wait_since_s is None:
            self._wait_since_s = now
        waited_s = now - self._wait_since_s
        missing = {name: pub for name, pub in self._pubs.items() if pub.get_subscription_count() < self._wait_for}
        if not missing:
            self.get_logger().info(f"subscribers matched after {waited_s:.2f} s: run starts")
            self._warn_best_effort_subscribers()
            return True
        if waited_s >= self._wait_timeout_s:
            topics_missing = ", ".join(pub.topic_name for pub in missing.values())
            self.get_logger().error(
                f"gave up after {self._wait_timeout_s:g} s: fewer than {self._wait_for} subscriber(s) on "
                f"{topics_missing} (is the dynamics node running, in this namespace and ROS_DOMAIN_ID?)"
            )
            self.exit_code = 1
            assert self.done is not None
            self.done.set_result(False)
        return False

    def _warn_best_effort_subscribers(self) -> None:
        """A best-effort subscriber gets no repair: what it misses while it still discovers this
        publisher (and any sample lost on the way) is gone. Say so once."""
        if not self._reliable:
            return
        for pub in self._pubs.values():
            infos = self.get_subscriptions_info_by_topic(pub.topic_name)
            lossy = sorted({i.node_name for i in infos if i.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT})
            if lossy:
                self.get_logger().warning(
                    f"{pub.topic_name}: best-effort subscriber(s) {', '.join(lossy)} may miss the first samples "
                    "(and any lost on the way); run the dynamics node with qos:=reliable for a lossless run"
                )
                return

    def _emit(self, start: int, stop: int) -> None:
        assert self._start_ns is not None
        k = np.arange(start, stop)
        t = k / self.rate_hz
        stamps = self._start_ns + np.rint(k * (1e9 / self.rate_hz)).astype(np.int64)
        s = self.signals.at(t)
        theta = np.mod(s.theta_rad, 2 * math.pi) if self.wrap else s.theta_rad
        if self.outputs - {"batch"}:
            self._emit_singles(stamps, theta, s.omega_rad_s, s.torque_n_m, s.pressure_pa, s.cylinder_pressures_pa)
        if "batch" in self._pubs:
            t_col = t if self.batch_relative else stamps * 1e-9
            cols = [t_col, theta, s.omega_rad_s, s.torque_n_m]
            if "pressure" in self.outputs and s.pressure_pa is not None:
                cols.append(s.pressure_pa)
            self._batch_rows.append(np.column_stack(cols))
            pending = sum(len(r) for r in self._batch_rows)
            if pending >= self.batch_size:
                table = np.concatenate(self._batch_rows)
                full = (len(table) // self.batch_size) * self.batch_size
                for i in range(0, full, self.batch_size):
                    self._publish_batch(table[i : i + self.batch_size])
                self._batch_rows = [table[full:]] if full < len(table) else []
        self.published += stop - start

    def _emit_singles(
        self,
        stamps: np.ndarray,
        theta: np.ndarray,
        omega: np.ndarray,
        torque: np.ndarray,
        pressure: np.ndarray | None,
        cylinder_pressures: list[np.ndarray] | None = None,
    ) -> None:
        js, pair, pres = self._pubs.get("joint_state"), "angle" in self._pubs, self._pubs.get("pressure")
        each = list(zip(self._cylinder_pubs, cylinder_pressures or [], strict=True)) if self._cylinder_pubs else []
        for i, stamp_ns in enumerate(stamps.tolist()):
            stamp = stamp_msg(stamp_ns)
            if pres is not None and pressure is not None:
                msg = FluidPressure(fluid_pressure=float(pressure[i]))
                msg.header.stamp = stamp
                pres.publish(msg)
                self.messages += 1
            for pub, p in each:  # an engine: each cylinder's on its own topic
                msg = FluidPressure(fluid_pressure=float(p[i]))
                msg.header.stamp = stamp
                pub.publish(msg)
                self.messages += 1
            if js is not None:
                self._joint.header.stamp = stamp
                self._joint.position = [float(theta[i])]
                self._joint.velocity = [float(omega[i])]
                self._joint.effort = [float(torque[i])]
                js.publish(self._joint)
                self.messages += 1
            if pair:
                self._pubs["angle"].publish(Float64(data=float(theta[i])))
                self._pubs["torque"].publish(Float64(data=float(torque[i])))
                self.messages += 2

    def _publish_batch(self, table: np.ndarray) -> None:
        rows, fields = table.shape
        labels = topics.BATCH_IN_FIELDS_WITH_PRESSURE if fields == 5 else topics.BATCH_IN_FIELDS
        msg = Float64MultiArray()
        msg.layout.dim = [
            MultiArrayDimension(label=topics.SAMPLES_LABEL, size=rows, stride=rows * fields),
            MultiArrayDimension(label=",".join(labels), size=fields, stride=fields),
        ]
        msg.data = to_float64_array(table)
        self._pubs["batch"].publish(msg)
        self.messages += 1

    def _flush_batch(self) -> None:
        if self._batch_rows:
            table = np.concatenate(self._batch_rows)
            self._batch_rows = []
            if len(table):
                self._publish_batch(table)

    def close(self) -> None:
        """Give reliable subscribers the chance to acknowledge the last samples."""
        if self._reliable and self.done is not None and self.done.done():
            for pub in self._pubs.values():
                pub.wait_for_all_acked(Duration(seconds=_ACK_TIMEOUT_S))
