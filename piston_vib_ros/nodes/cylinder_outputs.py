"""One cylinder on the dynamics node: its pipeline, its solve and its output topics.

A single-cylinder node has one `CylinderOutputs` with an empty prefix: the topics of topics.py. An
engine node (`cylinders` > 1) has one per cylinder, prefixed `cylinder_K/` (cylinder_2/piston/force,
...), each with today's messages, so every tool reads a cylinder as it reads a single one. The node
(`host`) owns the counters, the throttled warnings, the recording and the stop signal; this class
owns what is the cylinder's: its DynamicsPipeline, its piston/cycle binner, the secondary model's
topics and its piston/markers (drawn at the cylinder's place along the crank axis, markers/scene.py).
"""

from __future__ import annotations

import math
from typing import Any, Protocol

import numpy as np
from geometry_msgs.msg import Vector3Stamped, WrenchStamped
from rclpy.qos import QoSProfile
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64MultiArray
from visualization_msgs.msg import MarkerArray

from piston_vib_core.params import PistonParams
from piston_vib_core.stream import StreamOutput
from piston_vib_ros import topics
from piston_vib_ros.markers.output import MarkerOutput, MarkerSettings
from piston_vib_ros.markers.scene import ONE_CYLINDER, CylinderPlace
from piston_vib_ros.nodes.messages import SAMPLE_TOPICS, batch_message, cycle_message
from piston_vib_ros.nodes.secondary_topics import SecondaryTopics
from piston_vib_ros.replay.bulk_outputs import SampleBytes
from piston_vib_ros.replay.cycles import Cycle, CycleBinner, CycleSettings
from piston_vib_ros.replay.pipeline import DynamicsPipeline, PipelineResult

OUTPUT_TYPES: dict[str, type] = {
    topics.FORCE_TOPIC: Float64MultiArray,
    topics.WRENCH_TOPIC: WrenchStamped,
    topics.DISPLACEMENT_TOPIC: Vector3Stamped,
    topics.VELOCITY_TOPIC: Vector3Stamped,
    topics.BATCH_OUT_TOPIC: Float64MultiArray,
    topics.CYCLE_TOPIC: Float64MultiArray,
}
Outputs = tuple[float, float, float, float, float, float]  # fx, fy, x, y, vx, vy
_SECONDARY_NAMES = tuple(sorted(topics.SECONDARY_FIELDS[1:]))
_E_TOP = topics.SECONDARY_FIELDS[1:].index("e_top_m")
_E_BOTTOM = topics.SECONDARY_FIELDS[1:].index("e_bottom_m")
_SECONDARY_ORDER = tuple(topics.SECONDARY_FIELDS[1:].index(name) for name in _SECONDARY_NAMES)


class Host(Protocol):
    """What a cylinder needs of its node (DynamicsNode)."""

    counters: Any
    recorder: Any

    def create_publisher(self, msg_type: Any, topic: str, qos: Any) -> Any: ...
    def warn(self, reason: str, text: str) -> None: ...
    def event(self, text: str) -> None: ...
    def now_ns(self) -> int: ...
    def log_warning(self, text: str) -> None: ...


class CylinderOutputs:
    """One cylinder's solve and topics (module docstring); `prefix` is "" or "cylinder_K/"."""

    def __init__(
        self,
        host: Host,
        prefix: str,
        params: PistonParams,
        model: str,
        max_gap_s: float,
        frame_id: str,
        cycle_settings: CycleSettings,
        marker_settings: MarkerSettings,
        out_qos: QoSProfile,
        place: CylinderPlace = ONE_CYLINDER,
    ):
        self.host, self.prefix, self.out_qos = host, prefix, out_qos
        self.label = f"{prefix.rstrip('/')}: " if prefix else ""
        self.pipeline = DynamicsPipeline(params, model, max_gap_s)
        self.sample_bytes = SampleBytes(frame_id)  # published and recorded as they are
        self.cycles = CycleBinner(cycle_settings, max_gap_s)
        self.pubs = {t: host.create_publisher(m, prefix + t, out_qos) for t, m in OUTPUT_TYPES.items()}
        self._sample_pubs = [self.pubs[t] for t in SAMPLE_TOPICS]
        # the secondary model's (published with model:=secondary only; recorded once they publish)
        self._model_pubs = {
            t: host.create_publisher(Float64MultiArray, prefix + t, out_qos) for t in topics.SECONDARY_MODEL_TOPICS
        }
        self._recorded_model_topics: set[str] = set()
        self.secondary = SecondaryTopics(
            lambda: self.pipeline, self._publish_model_topic, host.counters, host.log_warning, on_slaps=self._slaps
        )
        self.marker_settings, self.place = marker_settings, place
        self.markers = MarkerOutput(params, model, marker_settings, place)
        self.marker_pub = host.create_publisher(MarkerArray, prefix + topics.MARKERS_TOPIC, out_qos)
        self.secondary.restarted()

    # ---- parameters -------------------------------------------------------------------------

    def set_params(self, params: PistonParams, model: str) -> None:
        """New parameters or model: the solver restarts from rest at the next sample."""
        self.pipeline.set_params(params, model)
        self.markers = MarkerOutput(params, self.pipeline.model, self.marker_settings, self.place)
        self.secondary.restarted()
        self.cycles.reset()

    def set_max_gap(self, max_gap_s: float, cycle_settings: CycleSettings) -> None:
        self.pipeline.max_gap_s = max_gap_s
        self.cycles = CycleBinner(cycle_settings, max_gap_s)

    def record_channels(self, recorder: Any) -> None:
        for topic, pub in self.pubs.items():
            recorder.add_channel(pub.topic_name, topics.OUTPUT_TOPICS[topic], self.out_qos)
        if self.markers.enabled:
            recorder.add_channel(self.marker_pub.topic_name, topics.TYPE_MARKER_ARRAY, self.out_qos)

    # ---- one sample ---------------------------------------------------------------------------

    def solve_one(self, stamp_ns: int, theta_rad: float, torque_n_m: float, omega_rad_s: float | None,
                  pressure_pa: float | None, source: str) -> Outputs | None:  # fmt: skip
        """Solve one sample (the caller holds the stop signal's interruptible section): the outputs, or
        None when it was dropped (counted and warned) or not finite (counted, state reset)."""
        out = self.pipeline.process_one(stamp_ns, theta_rad, torque_n_m, omega_rad_s, pressure_pa)
        for event in self.pipeline.last_events:
            self.host.event(self.label + event)
        if isinstance(out, str):
            self.host.warn(out, f"{self.label}a sample from {source} dropped ({out})")
            return None
        if not math.isfinite(sum(out)):  # a diverging model must not put NaN on the graph
            self.non_finite_output(1)
            return None
        return out

    def publish_one(self, stamp_ns: int, theta_rad: float, out: Outputs) -> bool:
        """Publish one solved sample's topics; False (counted, state reset) if the model's row is not finite."""
        extra: tuple[float, ...] = ()
        if self.secondary.active:
            row = self.secondary.row()
            if row is None:
                self.non_finite_output(1)
                return False
            extra = row
        for pub, topic, data in zip(
            self._sample_pubs, SAMPLE_TOPICS, self.sample_bytes.encode(stamp_ns, *out), strict=True
        ):
            self.publish_bytes(pub, topic, data)
        if extra:
            self.secondary.publish_one(stamp_ns, extra)
        if self.markers.enabled and self.markers.due(stamp_ns):  # after the outputs: off their path
            e_top, e_bottom = (extra[_E_TOP], extra[_E_BOTTOM]) if extra else (out[2], out[2])
            self.publish_markers(self.markers.sample_message(stamp_ns, theta_rad, out[2], e_top, e_bottom))
        if extra:
            extra = tuple(extra[i] for i in _SECONDARY_ORDER)  # piston/cycle: by name, as for batches
        names = _SECONDARY_NAMES if self.secondary.active else ()
        cycle = self.cycles.add_one(stamp_ns, theta_rad, out + extra, names)
        if cycle is not None:
            self._publish_cycle(cycle)
        return True

    # ---- a batch ------------------------------------------------------------------------------

    def solve(self, stamp_ns: Any, theta_rad: Any, torque_n_m: Any, omega_rad_s: Any, pressure_pa: Any,
              source: str) -> PipelineResult | None:  # fmt: skip
        """Solve a batch's samples: the result, or None when nothing is left to publish (all dropped, or
        not finite: counted, state reset)."""
        result = self.pipeline.process(stamp_ns, theta_rad, torque_n_m, omega_rad_s, pressure_pa)
        for reason, n in result.dropped.items():
            self.host.warn(reason, f"{self.label}{n} sample(s) from {source} dropped ({reason})")
        for event in result.events:
            self.host.event(self.label + event)
        if not len(result):
            return None
        out = result.output
        # One pass: NaN and +-Inf survive the sum (inf - inf = NaN), finite values stay finite.
        finite = np.isfinite(out.fx_n + out.fy_n + out.x_m + out.y_m + out.vx_m_per_s + out.vy_m_per_s)
        if not finite.all():  # a diverging model must not put NaN on the graph
            self.non_finite_output(int((~finite).sum()))
            return None
        return result

    def batch_extra(self, t_column: Any, result: PipelineResult) -> dict[str, Any] | None:
        """The columns piston/cycle carries beyond the common ones (the secondary's), None if not finite."""
        if not self.secondary.active:
            return result.output.extra
        columns = self.secondary.columns(t_column, result.output)
        if columns is None:
            self.non_finite_output(len(result))
        return columns

    def publish_batch(self, t_column: Any, theta_rad: Any, result: PipelineResult, extra: dict[str, Any]) -> None:
        """piston/batch (t echoed), the secondary's batch, markers and completed piston/cycle tables."""
        out: StreamOutput = result.output
        topic = topics.BATCH_OUT_TOPIC
        self.publish(self.pubs[topic], topic, batch_message(t_column, out))
        secondary = self.secondary.active
        if secondary:
            self.secondary.publish_batch(t_column, extra)
        if self.markers.enabled:
            for _, raw in self.markers.due_messages(
                result.stamp_ns,
                theta_rad,
                out.x_m,
                extra["e_top_m"] if secondary else None,
                extra["e_bottom_m"] if secondary else None,
            ):
                self.publish_markers(raw)
        outputs = [out.fx_n, out.fy_n, out.x_m, out.y_m, out.vx_m_per_s, out.vy_m_per_s]
        for cycle in self.cycles.add(result.stamp_ns, theta_rad, outputs, extra):
            self._publish_cycle(cycle)

    # ---- publishing ---------------------------------------------------------------------------

    def non_finite_output(self, n: int) -> None:
        self.host.counters["output_non_finite"] += n
        self.host.warn(
            "output_non_finite", f"{self.label}the solver produced non-finite outputs: not published, state reset"
        )
        self.pipeline.reset()
        self.cycles.reset()

    def _publish_cycle(self, cycle: Cycle) -> None:
        topic = topics.CYCLE_TOPIC
        self.host.counters["cycles"] += 1
        self.publish(self.pubs[topic], topic, cycle_message(cycle.fields, cycle.table))

    def publish_markers(self, raw: bytes) -> None:
        """A MarkerArray, serialised by markers/cdr.py, published and recorded as it is."""
        self.publish_bytes(self.marker_pub, topics.MARKERS_TOPIC, raw)

    def _slaps(self, events: list[dict[str, Any]]) -> None:
        raw = self.markers.slap_message(events)
        if raw is not None:
            self.publish_markers(raw)

    def _publish_model_topic(self, topic: str, msg: Any) -> None:
        """Publish a message (or its serialised bytes) on a model-specific topic; a recording gets its channel
        at the first message."""
        pub = self._model_pubs[topic]
        recorder = self.host.recorder
        if recorder is not None and topic not in self._recorded_model_topics:
            recorder.add_channel(pub.topic_name, topics.SECONDARY_MODEL_TOPICS[topic], self.out_qos)
            self._recorded_model_topics.add(topic)
        if isinstance(msg, bytes):
            self.publish_bytes(pub, topic, msg)
        else:
            self.publish(pub, topic, msg)

    def publish(self, pub: Any, topic: str, msg: Any) -> None:
        self.publish_bytes(pub, topic, serialize_message(msg))

    def publish_bytes(self, pub: Any, topic: str, data: bytes) -> None:
        """Publish a serialised message (rclpy sends the bytes as they are) and record the same bytes."""
        pub.publish(data)
        self.host.counters[f"published.{self.prefix}{topic}"] += 1
        recorder = self.host.recorder
        if recorder is not None:
            recorder.write(pub.topic_name, data, self.host.now_ns())

    def subscriber_counts(self) -> dict[str, str]:
        """Per output topic, the subscriptions this cylinder's publisher has matched."""
        return {f"subscribers.{self.prefix}{t}": str(pub.get_subscription_count()) for t, pub in self.pubs.items()}
