"""The engine of `piston-vib play`: a recording's messages on the ROS graph at recorded pace.

Messages go out in log-time order, as the CDR bytes stored (no re-serialisation), each at
start + (log_time - first log_time) / rate. Publishers offer the recorded QoS when the
recorded profiles agree (rosbag2's rule, graph_io.offer_qos). `remap_ns` replaces the
recording's namespace of every topic. Stops at the end (or after `loop` passes, `count`
messages, `duration_s` seconds) or on SIGINT/SIGTERM (the caller's StopRequest, as the nodes).
`wait_for_subscribers` holds the first message until every topic has a subscriber, for at most
`wait_s`; when that runs out nothing is played (PlayOutcome.gave_up names the topics). `delay_s`
adds a pause after that: a publisher sees a new subscriber before that subscriber has matched
the publisher, and DDS drops what the subscriber receives before then. At the end, reliable
subscribers get up to 2 s to acknowledge the last messages (as ros2 bag play).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from piston_vib_ros.bag.reader import BagReader, ChannelInfo
from piston_vib_ros.nodes.stop_signals import StopRequest

ACK_WAIT_S = 2.0


@dataclass
class PlayOptions:
    rate: float = 1.0
    loop: bool = False
    remap_ns: Sequence[str] | None = None
    count: int | None = None
    duration_s: float | None = None
    wait_for_subscribers: bool = False
    wait_s: float = 10.0
    delay_s: float = 0.0
    node_name: str = "piston_vib_player"
    ros_args: list[str] | None = None


@dataclass
class PlayOutcome:
    published: int = 0
    skipped: list[str] = field(default_factory=list)  # topics of a type that is not installed
    gave_up: list[str] = field(default_factory=list)  # topics still without a subscriber after wait_s
    stopped_by_signal: bool = False


def remap(topic: str, remap_ns: Sequence[str] | None) -> str:
    """`topic` with the namespace remap_ns[0] replaced by remap_ns[1]."""
    if not remap_ns:
        return topic
    old, new = ("/" + remap_ns[0].strip("/")).rstrip("/"), ("/" + remap_ns[1].strip("/")).rstrip("/")
    if old == "" or topic.startswith(old + "/"):
        return new + topic[len(old) :]
    return topic


def play(
    bag: BagReader,
    channels: Sequence[ChannelInfo],
    options: PlayOptions,
    stop: StopRequest,
    warn: Callable[[str], None] = print,
) -> PlayOutcome:
    """Publish `channels` of `bag`; rclpy is initialised and shut down here."""
    import rclpy
    from rclpy.duration import Duration
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    from piston_vib_ros.bag.qos import parse_profiles
    from piston_vib_ros.nodes.graph_io import UnknownType, message_class, offer_qos
    from piston_vib_ros.nodes.node_main import is_shutdown_error

    outcome = PlayOutcome()
    if stop.requested:
        outcome.stopped_by_signal = True
        return outcome
    context = rclpy.Context()
    rclpy.init(args=options.ros_args, context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    pubs: dict[int, Any] = {}

    def running() -> bool:
        return context.ok() and not stop.requested

    try:
        node = rclpy.create_node(options.node_name, context=context)
        for ch in channels:
            try:
                cls = message_class(ch.type_name)
                profiles = parse_profiles(ch.metadata.get("offered_qos_profiles", ""))
            except (UnknownType, ValueError) as exc:
                warn(f"{ch.topic}: {exc}; skipped")
                outcome.skipped.append(ch.topic)
                continue
            pubs[ch.id] = node.create_publisher(cls, remap(ch.topic, options.remap_ns), offer_qos(profiles))
        if not pubs:
            return outcome
        if options.wait_for_subscribers:
            until = time.monotonic() + options.wait_s
            while running() and any(p.get_subscription_count() == 0 for p in pubs.values()):
                if time.monotonic() >= until:
                    outcome.gave_up = sorted(p.topic_name for p in pubs.values() if p.get_subscription_count() == 0)
                    return outcome
                time.sleep(0.01)
        settle = time.monotonic() + max(options.delay_s, 0.0)
        while running() and time.monotonic() < settle:
            time.sleep(0.01)
        stop_at = None if options.duration_s is None else time.monotonic() + options.duration_s
        topics = [bag.channels[cid].topic for cid in pubs]
        while running():
            start_wall = time.monotonic()
            first: int | None = None
            for msg in bag.messages(topics):
                if first is None:
                    first = msg.log_time
                due = start_wall + (msg.log_time - first) / 1e9 / options.rate
                while running():
                    now = time.monotonic()
                    if stop_at is not None and now >= stop_at:
                        return outcome
                    if due - now <= 0:
                        break
                    time.sleep(min(due - now, 0.05))
                if not running():
                    return outcome
                pubs[msg.channel.id].publish(msg.data)
                outcome.published += 1
                if options.count is not None and outcome.published >= options.count:
                    return outcome
            if not options.loop:
                break
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:
        if not is_shutdown_error(exc, context):
            raise
    finally:
        outcome.stopped_by_signal = stop.requested
        if context.ok() and outcome.published:
            for pub in pubs.values():
                pub.wait_for_all_acked(Duration(seconds=ACK_WAIT_S))
        if node is not None:
            node.destroy_node()
        context.try_shutdown()
    return outcome
