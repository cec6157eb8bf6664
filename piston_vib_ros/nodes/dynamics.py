"""`piston_dynamics` (executable `piston_dynamics_node`): crank data in, piston forces and motion out.

Subscribes (relative names, so the node's namespace applies; see topics.py):
- crank/joint_state (JointState): one sample per message, stamped with header.stamp;
- crank/angle + crank/torque (Float64): latest-value pairing, one sample per torque message,
  stamped on the torque's arrival (node clock), since bare numbers carry no stamp;
- cylinder/pressure (FluidPressure): paired with JointState samples by stamp (interpolated
  between the two bracketing a sample, or the nearest within `pressure_tolerance_s`; a sample
  waits at most `pressure_wait_s` for it, then is dropped and counted `pressure_unpaired`:
  replay/pressure_pairing.py); the angle/torque pair and a batch without a pressure column
  take its latest value;
- crank/batch (Float64MultiArray, N x [t, theta, omega, T(, p)]): N samples per message.
`inputs.InputAssembler` turns messages into samples, `pipeline.DynamicsPipeline` checks them
and solves (the same code MCAP replay runs, so replay reproduces live outputs to float rounding:
the node takes single messages through `process_one`, replay whole chunks through `process`).

Publishes, per accepted single sample, stamped with its stamp: piston/force (Fx, Fy),
piston/wrench, piston/displacement, piston/velocity; per batch message: piston/batch (N rows,
t echoed); per completed engine cycle: piston/cycle (the outputs against crank angle, one row
per bin; replay/cycles.py says how the cycle's angle is found). With model:=secondary also
piston/secondary per sample (batch: per message) and piston/cycle_summary per cycle block, and the
counters slap_events, cycle_summaries and film_failures.<reason> (secondary_topics.py). For the viewers,
piston/markers (MarkerArray, markers/: the piston drawn in frame `marker_frame_id`) at most
`marker_rate_hz` times per second of stamp time, built after the sample's outputs are out, and a
short-lived marker per slap event. /diagnostics (DiagnosticArray)
every `diagnostics_period_s`: one status named "<node fqn>: dynamics" (WARN while inputs are
being dropped) whose values are the model, the last event, `dropped_total`, every counter
(`received.<topic>`, `samples_accepted`, `samples_solved`, `published.<topic>`,
`dropped.<reason>` for inputs.REJECT_REASONS and the pipeline's non_finite / out_of_range /
stamp_not_increasing, `gap_restarts`, `stamp_jump_restarts`, `solver_restarts`,
`stamped_on_arrival`, `output_non_finite`, `record_errors`, `cycles`, `input_gaps` and
`samples_missing`: steps in the input stamps that skipped samples, and how many, stamp_gaps.py;
`ignored_at_stop`: inputs let go once a stop signal came), the solve time per
callback over the last period (`solve_time_mean_us`, `solve_time_max_us`) and, per output
topic, how many subscriptions this node's publisher has matched (`subscribers.<topic>`: a
caller that sees its own count there knows that outputs published from now on reach it).

An engine (`cylinders` > 1, docs/engine.md): one node serves every cylinder from the one crank input.
Cylinder K's outputs are the topics above under cylinder_K/ (cylinder_K/piston/force, ...: one
`cylinder_outputs.CylinderOutputs` each, on `PistonParams.cylinder(K)`), fed its own crank angle, its
pressure and that pressure's crank torque, its crank angle being its cycle angle (from its own firing
TDC, as a single cylinder's) (engine/engine_stream.py). Its pressure is the one measured on
cylinder_K/pressure (FluidPressure, paired by stamp as cylinder/pressure is: replay/engine_pressures.py;
counters cylinder_K/pressure_unpaired, ...) while that topic streams, else its modelled one phased by the
firing order. The block's loads go to engine/forces (N rows of topics.ENGINE_FORCES_FIELDS per accepted
sample or batch, once every cylinder solved it). The crank speed is needed (a sample without it:
dropped.engine_speed_missing), cylinder/pressure is not subscribed (whose would it be?), a batch with a
pressure column is dropped (dropped.engine_pressure_column), and the engine description is fixed at
start.

Bad input never crashes the node and never reaches the outputs: each reason is counted and
logged as a throttled warning (once per `warn_period_s` per reason, with the count since).

Parameters (settings.DYNAMICS has units, ranges and defaults; `piston_dynamics_node --help`
prints them): every physical parameter (ros_params.py), plus
  model           solver model, one of piston_vib_core.stream.MODELS (runtime: restarts state)
  joint_name      JointState joint to use (runtime)
  frame_id        header.frame_id of the stamped outputs (runtime)
  max_gap_s       a longer gap between samples restarts the state; also how long the latest
                  angle/pressure stays valid for pairing (runtime)
  qos             input reliability: best_effort (default; matches best-effort AND reliable
                  publishers) or reliable (matches reliable publishers only; no sample of a
                  reliable publisher is lost, not even while discovery still runs) (read-only)
  qos_depth       input and output history depth, default 1000 (1 s at 1 kHz) (read-only)
  record_path     MCAP file to record inputs (as received) and outputs to; empty = off (read-only)
  record_compression  none | zstd (read-only)
  executor        events (default: rclpy.experimental.EventsExecutor; at 1 kHz JointState it
                  keeps up where single_threaded falls behind on a loaded 2-core machine) or
                  single_threaded (read-only)
  diagnostics_period_s, warn_period_s (read-only)
  pressure_max_gap_s, pressure_tolerance_s, pressure_wait_s, pressure_max_waiting
                  cylinder/pressure pairing with JointState samples by stamp: the widest pair
                  interpolated (0.1 s), the nearest one's largest distance otherwise (0.05 s),
                  the longest wait (0.5 s) and the samples waiting at once (20000) (read-only)
  cycle_deg, cycle_resolution_deg, cycle_offset_deg
                  piston/cycle: engine cycle (720), crank-angle bin (0.5; 0 = off) and the cycle
                  angle at input angle 0 (replay/cycles.py) (runtime)
  marker_rate_hz, marker_magnification, marker_frame_id
                  piston/markers: rate limit (30 Hz; 0 = off), lateral magnification (0: the
                  clearance drawn as a tenth of the bore), frame (engine) (read-only)
  force_layout, batch_in_layout, batch_out_layout, cycle_layout: the array layouts (informative:
                  an override is refused)
A runtime change of a physical parameter or the model is validated with the core (rejected
with its reason, the old value stays) and restarts the solver from rest at the next sample.
Start-up overrides (`-p`, `--params-file`) are checked before anything is declared: an unknown
name (with the nearest known one), a wrong type or an out-of-range value stops the node with
one line and exit code 2 (ros_params.check_start_overrides). A physical parameter the model
never reads (sweep.quantities.not_read_from_inputs, the table `solve --set` and `replay --set`
use: `film_solver` on a seed node, the combustion settings, which come with the inputs of one
cylinder and which an engine node reads, since it models its cylinders' pressures) stops
the node the same way when given by `-p`, and is named in one warning when it comes from a
params file (a preset carries every model's keys); a runtime change of one is refused. So does a
`-p` of a parameter whose feature the parameters switch off (`liner_temperature_c` with the thermal
clearance off and the film at the oil's temperature: sweep.quantities.SWITCHED, as `solve --set`).
"""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Callable, Iterable
from contextlib import nullcontext
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from rclpy.task import Future
from sensor_msgs.msg import FluidPressure, JointState
from std_msgs.msg import Float64, Float64MultiArray

from piston_vib_core.engine.engine_stream import EngineCylinders
from piston_vib_core.engine.shaking import OUTPUT_COLUMNS
from piston_vib_core.params import ENGINE_NAMES, PARAM_SPECS, ParameterError, PistonParams
from piston_vib_core.results.validity import WARNING_PREFIX
from piston_vib_core.stream import check_model_params
from piston_vib_ros import settings, topics
from piston_vib_ros.bag import cdr
from piston_vib_ros.bag.run_params import PARAMS_METADATA, params_metadata
from piston_vib_ros.markers.output import MarkerSettings
from piston_vib_ros.markers.scene import ONE_CYLINDER, CylinderPlace
from piston_vib_ros.nodes import ros_params
from piston_vib_ros.nodes.cylinder_outputs import CylinderOutputs
from piston_vib_ros.nodes.engine_angle import EngineAngle
from piston_vib_ros.nodes.messages import engine_message
from piston_vib_ros.nodes.node_main import StartupError
from piston_vib_ros.nodes.stamp_gaps import StampGaps
from piston_vib_ros.nodes.stop_signals import StopInterrupt, StopRequest
from piston_vib_ros.replay.bulk_outputs import EngineForcesBytes, SampleBytes
from piston_vib_ros.replay.cycles import CycleSettings
from piston_vib_ros.replay.engine_pressures import EnginePressures
from piston_vib_ros.replay.inputs import NOTED, Handler, InputAssembler, Rejected, Sample, Samples
from piston_vib_ros.replay.pipeline import DynamicsPipeline, PipelineResult
from piston_vib_ros.replay.pressure_pairing import UNPAIRED, PairingSettings
from piston_vib_ros.sweep.quantities import not_read_from_inputs, switched_off

NODE_NAME = settings.DYNAMICS_NODE
_CYCLE_SETTINGS = {"cycle_deg", "cycle_resolution_deg", "cycle_offset_deg"}
_PIPELINE_COUNTERS = {  # others are drop reasons
    "accepted": "samples_accepted",
    "gap_restarts": "gap_restarts",
    "stamp_jump_restarts": "stamp_jump_restarts",
}
_INPUTS: tuple[tuple[str, type], ...] = (
    (topics.JOINT_STATE_TOPIC, JointState),
    (topics.ANGLE_TOPIC, Float64),
    (topics.TORQUE_TOPIC, Float64),
    (topics.PRESSURE_TOPIC, FluidPressure),
    (topics.BATCH_TOPIC, Float64MultiArray),
)


class ThrottledWarnings:
    """At most one warning per reason per period, saying how many were suppressed since."""

    def __init__(self, log: Callable[[str], None], period_s: float, now_s: Callable[[], float]):
        self._log, self._period_s, self._now_s = log, period_s, now_s
        self._last: dict[str, float] = {}
        self._suppressed: Counter[str] = Counter()

    def warn(self, reason: str, text: str) -> None:
        now = self._now_s()
        last = self._last.get(reason)
        if last is not None and now - last < self._period_s:
            self._suppressed[reason] += 1
            return
        more = self._suppressed.pop(reason, 0)
        self._last[reason] = now
        self._log(f"[{reason}] {text}" + (f" ({more} more since the last report)" if more else ""))


class CallbackTiming:
    """Count, mean and max of the input-to-output processing time per diagnostics period."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.count, self.total_ns, self.max_ns = 0, 0, 0

    def add(self, ns: int) -> None:
        self.count += 1
        self.total_ns += ns
        self.max_ns = max(self.max_ns, ns)

    def values(self) -> dict[str, str]:
        mean_us = self.total_ns / self.count / 1e3 if self.count else 0.0
        return {
            "solve_callbacks_last_period": str(self.count),
            "solve_time_mean_us": f"{mean_us:.1f}",
            "solve_time_max_us": f"{self.max_ns / 1e3:.1f}",
        }


class DynamicsNode(ros_params.CoreReasonsNode):
    """The ROS wrapper of DynamicsPipeline (see the module docstring)."""

    settings_table = settings.DYNAMICS

    def __init__(self, command_line: Iterable[str] = (), **kwargs: Any):
        """`command_line`: the parameters given by `-p` (node_cli.command_line_names); a
        parameter the model never reads is refused there, only warned about from a params file."""
        super().__init__(NODE_NAME, **kwargs)
        foreign = ros_params.check_start_overrides(self, NODE_NAME)  # before anything is declared
        self.done: Future | None = None
        self.stop_request: StopRequest | None = None  # set by node_main.run: a stop abandons a long solve
        self._interrupted = False
        self.counters: Counter[str] = Counter(cycles=0)  # reported from the start: dashboards plot it
        self.last_event = ""
        self.validity_warning = ""
        self._last_dropped = 0
        self._timing = CallbackTiming()
        self.recorder: Any = None
        ros_params.declare_settings(self, settings.DYNAMICS)
        ros_params.declare_physical_parameters(self)
        ros_params.declare_cylinder_overrides(self)  # cylinder_K.NAME of an engine
        if foreign:
            self.get_logger().warning(f"{', '.join(foreign)}: {settings.SIMULATOR_NODE} parameter(s), not used here")
        self.params: PistonParams = ros_params.params_from_node(self)
        if problem := self._cycle_settings({}).problem():  # the joint rule of the cycle settings
            raise StartupError(f"invalid parameter {problem}")
        for k, own in enumerate(self._cylinder_params(self.params), start=1):  # an engine: each with its overrides
            try:
                check_model_params(own, self._p("model"))
            except ParameterError as exc:
                which = f"cylinder {k}: " if self.params.cylinders > 1 else ""
                raise StartupError(f"model {self._p('model')}: {which}{exc}") from None
        unread = self._check_not_read(set(command_line))
        self.executor_kind = self._p("executor")
        pairing = settings.pairing_settings({name: self._p(name) for name in settings.PAIRING_SETTINGS})
        self.assembler = InputAssembler(self._p("joint_name"), self._p("max_gap_s"), pairing)
        self._stamp_gaps = StampGaps(self._p("max_gap_s"))
        self._warnings = ThrottledWarnings(
            self.get_logger().warning, self._p("warn_period_s"), lambda: self._now_ns() * 1e-9
        )

        depth = int(self._p("qos_depth"))
        reliability = ReliabilityPolicy.BEST_EFFORT if self._p("qos") == "best_effort" else ReliabilityPolicy.RELIABLE
        in_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=reliability)
        out_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE)
        # one cylinder: today's topics; an engine: cylinder_K/ + today's topics, and engine/forces
        self.engine: EngineCylinders | None = None
        self._engine_pub: Any = None
        self._engine_angle = EngineAngle(float(self._p("cycle_offset_deg")), float(self._p("max_gap_s")))
        if self.params.cylinders > 1:
            self.engine = EngineCylinders(self.params, self._p("model"))
            self._engine_pub = self.create_publisher(Float64MultiArray, topics.ENGINE_FORCES_TOPIC, out_qos)
        self._engine_bytes = EngineForcesBytes()  # one sample's engine/forces, serialised without rclpy
        self.cylinders = [
            CylinderOutputs(
                self,
                topics.cylinder_prefix(k) if self.engine is not None else "",
                own,
                self._p("model"),
                float(self._p("max_gap_s")),
                self._p("frame_id"),
                self._cylinder_cycle_settings(),
                self._marker_settings(),
                out_qos,
                self._marker_place(k),
            )
            for k, own in enumerate(self._cylinder_params(self.params), start=1)
        ]
        self._diag_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS_TOPIC, 10)

        handlers = self.assembler.handlers()
        inputs = dict(_INPUTS)
        self.engine_pressures: EnginePressures | None = None
        if self.engine is not None:  # each cylinder's pressure on its own topic, else modelled (docs/engine.md)
            handlers, inputs = self._engine_handlers(handlers, inputs, pairing)
        warm_up = getattr(self.pipeline.stream, "warm_up", None)
        if warm_up is not None:
            warm_up()  # the model's compiled kernels, before any input arrives (once per installed version)
        self._subs = {}
        # an engine's cylinder_K/pressure topics carry FluidPressure as cylinder/pressure does
        self._input_types = {t: topics.INPUT_TOPICS.get(t, topics.TYPE_FLUID_PRESSURE) for t in inputs}
        for topic, msg_type in inputs.items():
            callback = self._make_callback(topic, msg_type, handlers[topic])
            self._subs[topic] = self.create_subscription(msg_type, topic, callback, in_qos, raw=True)

        record_path = self._p("record_path")
        if record_path:
            self._start_recording(record_path, in_qos, out_qos)

        self._pending: tuple[PistonParams, str] | None = None
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self._diag_timer = self.create_timer(float(self._p("diagnostics_period_s")), self.publish_diagnostics)
        # samples waiting for a pressure that does not come leave when their wait is over
        self._pairing_timer = self.create_timer(min(max(pairing.wait_s / 5, 0.005), 0.1), self._pairing_expired)
        if unread:
            self.get_logger().warning(unread)
        self.get_logger().info(
            (f"engine of {self.params.cylinders} cylinders, " if self.engine is not None else "")
            + f"model {self.pipeline.model}, joint {self.assembler.joint_name!r}, inputs "
            f"{self._p('qos')} depth {depth}, executor {self.executor_kind}"
            + (f", recording to {record_path}" if record_path else "")
        )

    # ---- parameters -------------------------------------------------------------------------

    def _p(self, name: str) -> Any:
        return self.get_parameter(name).value

    @property
    def pipeline(self) -> DynamicsPipeline:
        """The (first) cylinder's pipeline: the model, the input verdicts every cylinder shares."""
        return self.cylinders[0].pipeline

    @staticmethod
    def _cylinder_params(params: PistonParams) -> list[PistonParams]:
        """What each cylinder runs: the parameters themselves for one, `params.cylinder(k)` for an engine."""
        if params.cylinders == 1:
            return [params]
        return [params.cylinder(k) for k in range(1, params.cylinders + 1)]

    def _engine_handlers(
        self, handlers: dict[str, Handler], inputs: dict[str, type], pairing: PairingSettings
    ) -> tuple[dict[str, Handler], dict[str, type]]:
        """An engine's inputs: no cylinder/pressure (whose would it be?), each cylinder's own pressure topic,
        and every crank sample through their pairings (replay/engine_pressures.py)."""
        assert self.engine is not None
        joined = EnginePressures(self.engine.count, pairing, float(self._p("max_gap_s")))
        self.engine_pressures = joined
        a = self.assembler
        out: dict[str, Handler] = {
            topics.JOINT_STATE_TOPIC: lambda msg, t: joined.add(a.paired(a.joint_state(msg, t), t), t),
            topics.ANGLE_TOPIC: handlers[topics.ANGLE_TOPIC],
            topics.TORQUE_TOPIC: lambda msg, t: [joined.latest(a.torque(msg, t), t)],
            topics.BATCH_TOPIC: lambda msg, t: joined.latest_for(a.batch(msg, t), t),
            **joined.handlers(),
        }
        inputs = {t: m for t, m in inputs.items() if t != topics.PRESSURE_TOPIC}
        return out, inputs | {t: FluidPressure for t in joined.handlers()}

    def _marker_place(self, k: int) -> CylinderPlace:
        """Where cylinder k's piston is drawn: the one cylinder at the origin, an engine's at its place in the
        layout (position along the crank axis, bank angle)."""
        if self.engine is None:
            return ONE_CYLINDER
        layout = self.engine.layout
        return CylinderPlace(k, layout.x_m[k - 1], layout.bank_deg[k - 1])

    def _marker_settings(self) -> MarkerSettings:
        return MarkerSettings(
            float(self._p("marker_rate_hz")), float(self._p("marker_magnification")), self._p("marker_frame_id")
        )

    def _not_read(self, model: str) -> set[str]:
        """What the node never reads: sweep.quantities' table for crank inputs from outside (an engine reads
        the combustion settings: a cylinder without its pressure topic runs on its modelled pressure)."""
        return not_read_from_inputs(model, self.params.cylinders)

    # ---- what the cylinders need of the node (cylinder_outputs.Host) ----------------------------

    def warn(self, reason: str, text: str) -> None:
        self._warnings.warn(reason, text)

    def event(self, text: str) -> None:
        self._event(text)

    def now_ns(self) -> int:
        return self._now_ns()

    def log_warning(self, text: str) -> None:
        self.get_logger().warning(text)

    def _check_not_read(self, command_line: set[str]) -> str:
        """Parameters the model never reads (sweep.quantities, the table `solve --set` uses):
        given by `-p`, the node refuses to start; from a params file, the warning returned names
        them (logged once the node has started: a start that fails says only why)."""
        model = self._p("model")
        unused = sorted(set(self._parameter_overrides) & self._not_read(model))
        refused = [name for name in unused if name in command_line]
        if refused:
            raise StartupError(f"{', '.join(refused)}: not read by the {model} model (it would change nothing)")
        base = self.params.to_dict()  # a feature switched off by these parameters (`solve --set`'s rule)
        for name in sorted(command_line & set(self._parameter_overrides)):
            if (why := switched_off(name, base, ())) is not None:
                raise StartupError(f"{name}: not read: {why}")
        if not unused:
            return ""
        return f"{len(unused)} parameter(s) of the params file not read by the {model} model, ignored: " + ", ".join(
            unused
        )

    def _cycle_settings(self, changes: dict[str, Any]) -> CycleSettings:
        def get(name: str) -> float:
            return float(changes[name] if name in changes else self._p(name))

        return CycleSettings(get("cycle_deg"), get("cycle_resolution_deg"), get("cycle_offset_deg"))

    def _cylinder_cycle_settings(self) -> CycleSettings:
        """A cylinder's piston/cycle binning: the node's; an engine's cylinders run on their cycle angles,
        cycle_offset_deg already in them (engine_angle.py)."""
        settings_ = self._cycle_settings({})
        if self.params.cylinders > 1:
            settings_ = CycleSettings(settings_.cycle_deg, settings_.resolution_deg, 0.0)
        return settings_

    def _validate_parameters(self, params: list[Parameter]) -> SetParametersResult:
        values = {p.name: p.value for p in params}
        for name, value in values.items():
            problem = self.rule_reason(name, value) if name in settings.DYNAMICS else None
            if problem:
                return SetParametersResult(successful=False, reason=problem)
        if values.keys() & _CYCLE_SETTINGS:  # their joint rule (the bin must divide the cycle)
            problem = self._cycle_settings(values).problem()
            if problem:
                return SetParametersResult(successful=False, reason=f"invalid parameter {problem}")
        engine = sorted(values.keys() & set(ENGINE_NAMES))
        if engine:  # the topics are made for the engine at start
            return SetParametersResult(
                successful=False, reason=f"{', '.join(engine)}: the engine's description is fixed at start"
            )
        model = values.get("model", self.pipeline.model)
        unused = sorted(values.keys() & self._not_read(model))
        if unused:  # as `-p` at start: a change that would change nothing is refused
            return SetParametersResult(
                successful=False, reason=f"{', '.join(unused)}: not read by the {model} model (it would change nothing)"
            )
        try:
            new_params = ros_params.with_changes(self.params, params)
            for own in self._cylinder_params(new_params):  # the model's own rules (the secondary's skirt geometry)
                check_model_params(own, model)
        except ParameterError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self._pending = (new_params, model)
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        names = {p.name for p in params}
        pending, self._pending = self._pending, None
        if "joint_name" in names:
            self.assembler.joint_name = self._p("joint_name")
        if "frame_id" in names:
            for cylinder in self.cylinders:
                cylinder.sample_bytes = SampleBytes(self._p("frame_id"))
        if "max_gap_s" in names:
            self.assembler.stale_after_s = float(self._p("max_gap_s"))
            if self.engine_pressures is not None:
                self.engine_pressures.stale_after_s = float(self._p("max_gap_s"))
            self._stamp_gaps.max_gap_ns = int(float(self._p("max_gap_s")) * 1e9)
        if names & {"max_gap_s", *_CYCLE_SETTINGS}:
            for cylinder in self.cylinders:
                cylinder.set_max_gap(float(self._p("max_gap_s")), self._cylinder_cycle_settings())
            self._engine_angle = EngineAngle(float(self._p("cycle_offset_deg")), float(self._p("max_gap_s")))
        if pending is not None and (names & set(PARAM_SPECS) or "model" in names):
            self.params, model = pending
            for cylinder, own in zip(self.cylinders, self._cylinder_params(self.params), strict=True):
                cylinder.set_params(own, model)
            if self.engine is not None:
                self.engine = EngineCylinders(self.params, model)
            self._record_params()
            self.validity_warning = ""  # the new parameter set is judged afresh
            self.counters["solver_restarts"] += 1
            self._event(f"parameters {', '.join(sorted(names))} changed: solver restarted from rest ({model})")

    # ---- inputs -----------------------------------------------------------------------------

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _make_callback(self, topic: str, msg_type: type, handler: Handler) -> Callable[[bytes], None]:
        received = f"received.{topic}"
        decode: Callable[[bytes], Any] = (
            cdr.decode_joint_state  # the crank samples: read directly, a fraction of rclpy's cost
            if msg_type is JointState
            else lambda raw: deserialize_message(raw, msg_type)
        )

        def callback(raw: bytes) -> None:
            if self.stop_request is not None and self.stop_request.requested:
                # stopping: an events executor hands the whole queue to one turn; let it go at once
                self.counters["ignored_at_stop"] += 1
                return
            t0 = time.perf_counter_ns()
            now = self._now_ns()
            self.counters[received] += 1
            if self.recorder is not None:
                self.recorder.write(self._subs[topic].topic_name, raw, now)
            unpaired = self._unpaired()
            try:
                samples = handler(decode(raw), now)
            except Rejected as exc:
                self._warnings.warn(exc.reason, exc.text)
                return
            except cdr.CdrError as exc:  # bytes that are not the topic's type (typed DDS never delivers them)
                self.counters["malformed"] += 1
                self._warnings.warn("malformed", f"a {topic} message dropped: {exc}")
                return
            self._warn_unpaired(unpaired)
            if samples is None:
                return
            if self._solve_samples(samples):
                self._timing.add(time.perf_counter_ns() - t0)

        return callback

    def _solve_samples(self, samples: list[Sample] | Samples) -> bool:
        """Solve and publish; False if a stop signal abandoned the solve."""
        try:
            if isinstance(samples, Samples):
                self._solve(samples)
            else:
                for one in samples:
                    self._solve_one(one)
        except StopInterrupt:  # a stop signal during the solve: its result is abandoned
            self._interrupted = True
            return False
        return True

    def _unpaired(self) -> int:
        """Samples dropped so far for want of a pressure near enough (cylinder/pressure, an engine's cylinders')."""
        joined = self.engine_pressures
        return self.assembler.counters[UNPAIRED] + (joined.unpaired() if joined is not None else 0)

    def _warn_unpaired(self, before: int) -> None:
        if (n := self._unpaired() - before) > 0:
            where = "cylinder_K/pressure" if self.engine_pressures is not None else "cylinder/pressure"
            self._warnings.warn(
                UNPAIRED,
                f"{n} crank/joint_state sample(s) dropped: no {where} stamped near enough to them "
                f"came within pressure_wait_s (pressure_max_gap_s, pressure_tolerance_s)",
            )

    def _pairing_expired(self) -> None:
        """Timer: the JointState samples whose wait for a pressure is over, decided and solved."""
        joined = self.engine_pressures
        waiting = self.assembler.pairing.waiting + (joined.waiting if joined is not None else 0)
        if not waiting or (self.stop_request is not None and self.stop_request.requested):
            return
        unpaired = self._unpaired()
        now = self._now_ns()
        released = self.assembler.expire(now)
        if joined is not None:
            released = joined.add(released, now) + joined.expire(now)
        self._warn_unpaired(unpaired)
        if released:
            self._solve_samples(released)

    def _interruptible(self) -> Any:
        """The solve alone (never publishing or recording) may be abandoned by a stop signal."""
        return self.stop_request.interruptible() if self.stop_request is not None else nullcontext()

    def _input_gap(self, skipped: int, source: str) -> None:
        if skipped:
            self._warnings.warn(
                "input_gap",
                f"{skipped} sample(s) missing before this {source} sample (a gap in the input stamps): lost "
                f"before they reached the node ({self._stamp_gaps.missing} in {self._stamp_gaps.gaps} gap(s) so far)",
            )

    def _solve_one(self, s: Sample) -> None:
        if s.source != "pair":  # the pair is stamped on arrival: no bench time to check
            self._input_gap(self._stamp_gaps.add(s.stamp_ns), s.source)
        if self.engine is not None:
            self._solve_engine_one(s)
            return
        cylinder = self.cylinders[0]
        with self._interruptible():
            out = cylinder.solve_one(s.stamp_ns, s.theta_rad, s.torque_n_m, s.omega_rad_s, s.pressure_pa, s.source)
        if out is not None:
            self.counters["samples_solved"] += 1
            cylinder.publish_one(s.stamp_ns, s.theta_rad, out)

    def _solve_engine_one(self, s: Sample) -> None:
        """Every cylinder on its own crank angle, pressure and torque, then the block's row when all
        solved (engine/engine_stream.py says what each gets)."""
        assert self.engine is not None
        if s.omega_rad_s is None:
            self._speed_missing(s.source)
            return
        cylinders, omega = self.engine, s.omega_rad_s
        theta_e = self._engine_angle.one(s.stamp_ns, s.theta_rad)  # over the 720 deg cycle
        # one sample in plain floats (the array path's arithmetic: test/core/engine/test_shaking_one.py)
        pressures = [float(p[0]) for p in self._engine_pressures(np.array([theta_e]), s.cylinder_pressures_pa)]
        torques = cylinders.torques_one(theta_e, omega, pressures)
        thetas = [cylinders.cycle_angle_one(c, theta_e) for c in range(1, cylinders.count + 1)]
        solved: list[Any] = []
        with self._interruptible():
            for cylinder, theta_c, p_c, torque_c in zip(self.cylinders, thetas, pressures, torques, strict=True):
                solved.append(cylinder.solve_one(s.stamp_ns, theta_c, torque_c, omega, p_c, s.source))
        for c, (cylinder, theta_c, out) in enumerate(zip(self.cylinders, thetas, solved, strict=True)):
            if out is not None and not cylinder.publish_one(s.stamp_ns, theta_c, out):
                solved[c] = None
        if any(out is None for out in solved):  # the block's loads need every cylinder
            return
        self.counters["samples_solved"] += 1
        row = [s.stamp_ns * 1e-9, theta_e % (4.0 * math.pi),
               *cylinders.outputs_one(theta_e, omega, torques, [out[0] for out in solved])]  # fmt: skip
        if not math.isfinite(sum(row)):
            self._engine_not_finite(1)
            return
        self._publish_engine_bytes(self._engine_bytes.encode(row))

    def _engine_pressures(self, theta: Any, measured: Any) -> list[Any]:
        """Each cylinder's pressure at the engine angles `theta`: measured where its topic gave one (an array
        or a float per cylinder, None entries: none), else its model's."""
        assert self.engine is not None
        if measured is None or all(p is None for p in measured):
            return self.engine.model_pressures_pa(theta)
        modelled = self.engine.model_pressures_pa(theta) if any(p is None for p in measured) else []
        return [
            modelled[c] if p is None else np.broadcast_to(np.asarray(p, dtype=float), theta.shape)
            for c, p in enumerate(measured)
        ]

    def _speed_missing(self, source: str) -> None:
        self.counters["dropped.engine_speed_missing"] += 1
        self._warnings.warn(
            "engine_speed_missing",
            f"a {source} sample without the crank speed dropped: an engine's torques and shaking forces follow "
            "it (JointState velocity)",
        )

    def _publish_engine(self, t_s: Any, theta_rad: Any, loads: dict[str, Any]) -> None:
        """engine/forces: one row per sample, t_s, the engine's angle in [0, 720) deg (in rad) from the first
        cylinder's firing TDC, then the loads (topics.ENGINE_FORCES_FIELDS)."""
        cycle = np.mod(theta_rad, 4.0 * np.pi)  # the engine's angle over its 720 deg cycle
        table = np.column_stack([t_s, cycle, *(loads[name] for name in OUTPUT_COLUMNS)])
        if not np.isfinite(table).all():
            self._engine_not_finite(int((~np.isfinite(table).all(axis=1)).sum()))
            return
        self._publish_engine_bytes(serialize_message(engine_message(table)))

    def _engine_not_finite(self, rows: int) -> None:
        self.counters["output_non_finite"] += rows
        self._warnings.warn("output_non_finite", "non-finite engine loads: not published")

    def _publish_engine_bytes(self, data: bytes) -> None:
        self._engine_pub.publish(data)
        self.counters[f"published.{topics.ENGINE_FORCES_TOPIC}"] += 1
        if self.recorder is not None:
            self.recorder.write(self._engine_pub.topic_name, data, self._now_ns())

    def _solve(self, samples: Samples) -> None:
        """A batch message's samples: validated and solved together, one piston/batch out (per cylinder)."""
        self._input_gap(self._stamp_gaps.add_many(samples.stamp_ns), samples.source)
        # Only batches come here (single samples take _solve_one): one output batch per input.
        assert samples.t_column_s is not None
        if self.engine is None:
            cylinder = self.cylinders[0]
            with self._interruptible():
                result = cylinder.solve(samples.stamp_ns, samples.theta_rad, samples.torque_n_m, samples.omega_rad_s,
                                        samples.pressure_pa, samples.source)  # fmt: skip
            if result is not None and self._publish_batch(cylinder, samples, result, samples.theta_rad):
                self.counters["samples_solved"] += len(result)
            return
        self._solve_engine(samples)

    def _solve_engine(self, samples: Samples) -> None:
        assert self.engine is not None and samples.t_column_s is not None
        if samples.pressure_pa is not None:  # one pressure column for several cylinders: whose?
            self.counters["dropped.engine_pressure_column"] += 1
            self._warnings.warn(
                "engine_pressure_column",
                f"a {samples.source} message with a pressure column dropped: an engine models each "
                "cylinder's pressure (docs/engine.md)",
            )
            return
        cylinders = self.engine
        theta, omega = self._engine_angle.many(samples.stamp_ns, samples.theta_rad), samples.omega_rad_s
        if omega is None:  # a batch always has the column; kept for the types
            self._speed_missing(samples.source)
            return
        pressures = self._engine_pressures(theta, samples.cylinder_pressures_pa)
        # NaN speeds give NaN torques: every cylinder drops those rows alike (non_finite)
        torques = cylinders.torques_n_m(theta, omega, pressures)
        thetas = [cylinders.cycle_angle_rad(c, theta) for c in range(1, cylinders.count + 1)]
        with self._interruptible():
            results = [
                cylinder.solve(samples.stamp_ns, theta_c, torque, omega, pressure, samples.source)
                for cylinder, theta_c, torque, pressure in zip(self.cylinders, thetas, torques, pressures, strict=True)
            ]
        sides, kept = [], []
        for cylinder, result, theta_c in zip(self.cylinders, results, thetas, strict=True):
            if result is not None and self._publish_batch(cylinder, samples, result, theta_c):
                sides.append(result.output.fx_n)
                kept.append(result)
        if len(kept) < len(results):  # the block's loads need every cylinder
            return
        rows = kept[0].index  # every cylinder judged the same stamps and values alike: the same rows
        self.counters["samples_solved"] += rows.size
        loads = cylinders.outputs(theta[rows], omega[rows], [torque[rows] for torque in torques], sides)
        self._publish_engine(samples.t_column_s[rows], theta[rows], loads)

    @staticmethod
    def _publish_batch(cylinder: CylinderOutputs, samples: Samples, result: PipelineResult, theta_rad: Any) -> bool:
        """A cylinder's solved batch out (its piston/batch, t echoed, and what goes with it); False when its
        extra outputs were not finite (counted, state reset: nothing published)."""
        assert samples.t_column_s is not None
        t_column = samples.t_column_s[result.index]
        extra = cylinder.batch_extra(t_column, result)
        if extra is None:
            return False
        cylinder.publish_batch(t_column, theta_rad[result.index], result, extra)
        return True

    def _event(self, text: str) -> None:
        if text.startswith(WARNING_PREFIX):  # once per parameter set (the pipeline's monitor)
            self.validity_warning = text  # in /diagnostics as `validity`
            self.get_logger().warning(text)
            return
        self.last_event = text
        self.get_logger().info(text)

    # ---- recording --------------------------------------------------------------------------

    def _start_recording(self, path: str, in_qos: QoSProfile, out_qos: QoSProfile) -> None:
        from piston_vib_ros.nodes.recording import Recorder, RecorderError

        try:
            recorder = Recorder(path, self._p("record_compression"), on_error=self._recording_failed)
        except RecorderError as exc:
            raise StartupError(f"record_path: {exc}") from None
        except (OSError, ValueError) as exc:
            raise StartupError(f"record_path: cannot record to {path}: {exc}") from None
        for topic, sub in self._subs.items():
            recorder.add_channel(sub.topic_name, self._input_types[topic], in_qos)
        for cylinder in self.cylinders:
            cylinder.record_channels(recorder)
        if self._engine_pub is not None:
            recorder.add_channel(self._engine_pub.topic_name, topics.TYPE_FLOAT64_MULTI_ARRAY, out_qos)
        self.recorder = recorder
        self._record_params()

    def _record_params(self) -> None:
        """The parameters in force from now on, as a metadata record of the recording."""
        if self.recorder is not None:
            meta = params_metadata(self.params, self.pipeline.model, NODE_NAME, self._now_ns())
            self.recorder.add_metadata(PARAMS_METADATA, meta)

    def _recording_failed(self, text: str) -> None:
        self.counters["record_errors"] += 1
        self.get_logger().error(text)

    def close(self) -> None:
        """Finalise the recording and keep the film table's new nodes (called by main on any shutdown)."""
        self.counters["ignored_at_stop"] += self.assembler.pairing.drop_waiting()  # still waiting for a pressure
        if self.engine_pressures is not None:
            self.counters["ignored_at_stop"] += self.engine_pressures.drop_waiting()
        for cylinder in self.cylinders:
            if not self._interrupted and self.context.ok():  # a shut-down context publishes nothing
                cylinder.secondary.flush()  # the last samples' slaps and blocks, published and recorded
            save_table = getattr(cylinder.pipeline.stream, "save_film_table", None)
            if save_table is not None and not self._interrupted:  # an abandoned solve may have left it half-way
                save_table()
        recorder, self.recorder = self.recorder, None
        if recorder is not None:
            recorder.close()
            if recorder.error is None:
                self.get_logger().info(f"recording finalised: {recorder.path} ({recorder.messages} messages)")

    # ---- diagnostics ------------------------------------------------------------------------

    def all_counters(self) -> dict[str, int]:
        """Every counter: the node's, the assembler's (message-level drops) and the pipeline's (an engine's
        first cylinder's: every cylinder judges the same stamps and crank values alike)."""
        merged: dict[str, int] = dict(self.counters)
        merged["input_gaps"], merged["samples_missing"] = self._stamp_gaps.gaps, self._stamp_gaps.missing
        counted = self.assembler.counters
        if self.engine_pressures is not None:
            counted = counted + self.engine_pressures.counters
        for key, value in counted.items():
            merged[key if key.rsplit("/", 1)[-1] in NOTED else f"dropped.{key}"] = value
        for key, value in self.pipeline.counters.items():
            merged[_PIPELINE_COUNTERS.get(key, f"dropped.{key}")] = value
        return merged

    def publish_diagnostics(self) -> None:
        if self.recorder is not None:
            self.recorder.flush()
        counters = self.all_counters()
        dropped = sum(v for k, v in counters.items() if k.startswith("dropped.")) + counters.get("output_non_finite", 0)
        status = DiagnosticStatus()
        status.name = f"{self.get_fully_qualified_name()}: dynamics"
        status.hardware_id = "piston_vib"
        new_drops = dropped - self._last_dropped
        self._last_dropped = dropped
        status.level = DiagnosticStatus.WARN if new_drops or counters.get("record_errors") else DiagnosticStatus.OK
        status.message = (f"{new_drops} bad input(s) dropped since the last report" if new_drops else "ok") + (
            ", recording failed" if counters.get("record_errors") else ""
        )
        values = {"model": self.pipeline.model, "last_event": self.last_event, "dropped_total": str(dropped)}
        values["validity"] = self.validity_warning or "ok"
        values.update({k: str(v) for k, v in sorted(counters.items())})
        # who listens: lets a caller see that its subscriptions are matched on this side too
        for cylinder in self.cylinders:
            values.update(cylinder.subscriber_counts())
        if self._engine_pub is not None:
            values[f"subscribers.{topics.ENGINE_FORCES_TOPIC}"] = str(self._engine_pub.get_subscription_count())
        values.update(self._timing.values())
        self._timing.reset()
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [status]
        self._diag_pub.publish(msg)
