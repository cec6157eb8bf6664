"""The engine of `piston-vib record`: topics from the ROS graph into a BagWriter, as rosbag2 records.

Each topic is subscribed raw with the type its publishers announce (looked up on the graph
every DISCOVERY_PERIOD_S, so a topic may appear after the recorder started) and the CDR bytes
are stored as received; log_time is the receive time on the node's clock, publish_time the
publisher's source timestamp. The subscription QoS adapts to the publishers as rosbag2's does
(graph_io.request_qos), and their offered profiles are stored in `offered_qos_profiles`.

Stopping: on SIGINT/SIGTERM (the caller's StopRequest, the nodes' handling: stop_signals.py,
node_main.py), after `duration_s`, after `count` messages, or when the writer fails. The
caller closes the writer (finalised file) whatever ended the loop. `wait_s` bounds the wait
for every topic to have a publisher: when it runs out the recorder says which topics it gave
up on and goes on with the others, or stops if it found none.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from piston_vib_ros.bag.writer import BagWriter
from piston_vib_ros.nodes.stop_signals import StopRequest

DISCOVERY_PERIOD_S = 0.2
SPIN_SLICE_S = 0.05


@dataclass
class RecordOptions:
    topics: Sequence[str]
    duration_s: float | None = None
    count: int | None = None
    chunk_interval_s: float = 1.0
    wait_s: float | None = None  # longest wait for every topic's publisher (None: as long as it runs)
    node_name: str = "piston_vib_recorder"
    ros_args: list[str] | None = None


@dataclass
class RecordOutcome:
    subscribed: list[str] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)  # topics that never had a publisher
    gave_up: bool = False  # the wait for publishers ran out with no topic found
    stopped_by_signal: bool = False


class TopicRecorder:
    """Discovery, raw subscriptions and writing for one rclpy node."""

    def __init__(self, node: Any, writer: BagWriter, topics: Sequence[str], count: int | None = None):
        from rclpy.expand_topic_name import expand_topic_name

        self.node, self.writer, self.count = node, writer, count
        self.pending = {expand_topic_name(t, node.get_name(), node.get_namespace()) for t in topics}
        self.subs: dict[str, Any] = {}
        self.received = 0
        self.done = False
        self.problems: list[str] = []

    def discover(self) -> None:
        """Subscribe to each pending topic that has publishers now."""
        from piston_vib_ros.bag.qos import profile_from_rclpy
        from piston_vib_ros.nodes.graph_io import UnknownType, message_class, request_qos

        if not self.pending:
            return
        types = dict(self.node.get_topic_names_and_types())
        for topic in sorted(self.pending):
            names = types.get(topic)
            endpoints = self.node.get_publishers_info_by_topic(topic) if names else []
            if not names or not endpoints:
                continue
            type_name = names[0]
            if len(names) > 1:
                self.problems.append(f"{topic} has several types {names}; recording {type_name}")
            try:
                cls = message_class(type_name)
                cid = self.writer.add_channel(topic, type_name, [profile_from_rclpy(e.qos_profile) for e in endpoints])
            except (UnknownType, ValueError) as exc:
                self.problems.append(f"{topic}: {exc}; not recorded")
                self.pending.discard(topic)
                continue
            self.subs[topic] = self.node.create_subscription(
                cls, topic, self._callback(cid), request_qos(endpoints), raw=True
            )
            self.pending.discard(topic)

    def _callback(self, cid: int) -> Callable[[bytes, Any], None]:
        clock = self.node.get_clock()

        def callback(raw: bytes, info: Any) -> None:
            now = clock.now().nanoseconds
            sent = info.get("source_timestamp") if isinstance(info, dict) else None
            self.writer.write(cid, raw, now, sent if sent else now)
            self.received += 1
            if self.count is not None and self.received >= self.count:
                self.done = True

        return callback


def record(
    writer: BagWriter, options: RecordOptions, stop: StopRequest, warn: Callable[[str], None] = print
) -> RecordOutcome:
    """Record until a stop; the caller closes `writer`. rclpy is initialised and shut down here."""
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from piston_vib_ros.nodes.node_main import is_shutdown_error

    outcome = RecordOutcome()
    if stop.requested:
        outcome.stopped_by_signal = True
        return outcome
    context = rclpy.Context()
    rclpy.init(args=options.ros_args, context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    executor = None
    recorder: TopicRecorder | None = None
    try:
        node = rclpy.create_node(options.node_name, context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        recorder = TopicRecorder(node, writer, options.topics, options.count)
        start = time.monotonic()
        deadline = None if options.duration_s is None else start + options.duration_s
        wait_until = None if options.wait_s is None else start + options.wait_s
        next_discovery = 0.0
        last_flush = start
        while context.ok() and not recorder.done and writer.error is None and not stop.requested:
            now = time.monotonic()
            if deadline is not None and now >= deadline:
                break
            if now >= next_discovery:
                recorder.discover()
                for text in recorder.problems:
                    warn(text)
                recorder.problems.clear()
                next_discovery = now + DISCOVERY_PERIOD_S
            if wait_until is not None and now >= wait_until and recorder.pending:
                if not recorder.subs:
                    outcome.gave_up = True
                    break
                warn(f"gave up waiting for publishers of {', '.join(sorted(recorder.pending))}; recording the others")
                wait_until = None
            if now - last_flush >= options.chunk_interval_s:  # an idle topic must not sit in memory
                writer.flush()
                last_flush = now
            left = SPIN_SLICE_S if deadline is None else max(0.0, min(SPIN_SLICE_S, deadline - now))
            executor.spin_once(timeout_sec=left)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:
        if not is_shutdown_error(exc, context):
            raise
    finally:
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        context.try_shutdown()
    outcome.stopped_by_signal = stop.requested
    if recorder is not None:
        outcome.subscribed = sorted(recorder.subs)
        outcome.missing = sorted(recorder.pending)
    return outcome
