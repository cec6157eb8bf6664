"""A dynamics node and a probe node in one process, one executor, under a test's own namespace.

The probe publishes inputs and records every output and the node's /diagnostics status; all
waiting is `spin_until(condition, timeout)`, never a fixed sleep (60 s by default: a loaded
2-core machine, load 15, took more than 10 s for a few hundred samples).
"""

from __future__ import annotations

import time
from collections import defaultdict
from collections.abc import Callable
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from piston_vib_ros import topics
from piston_vib_ros.nodes.cylinder_outputs import OUTPUT_TYPES
from piston_vib_ros.nodes.dynamics import DynamicsNode

__all__ = ["OUTPUT_TYPES", "Harness", "batch_msg", "stamp_ns"]


def batch_msg(rows: Any, fields: tuple[str, ...]) -> Float64MultiArray:
    """A crank/batch message of these rows (N x fields), dims labelled as topics.py says."""
    msg = Float64MultiArray()
    msg.layout.dim = [
        MultiArrayDimension(label="samples", size=rows.shape[0], stride=rows.size),
        MultiArrayDimension(label=",".join(fields), size=rows.shape[1], stride=rows.shape[1]),
    ]
    msg.data = rows.ravel().tolist()
    return msg


def stamp_ns(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


class Harness:
    def __init__(self, context: Any, namespace: str, output_types: dict[str, type] | None = None, **params: Any):
        """`output_types`: the output topics the probe records (default: the single cylinder's OUTPUT_TYPES)."""
        self.context = context
        self.namespace = namespace
        overrides = [Parameter(k, value=v) for k, v in {"diagnostics_period_s": 0.2, **params}.items()]
        self.node = DynamicsNode(context=context, namespace=namespace, parameter_overrides=overrides)
        self.probe = Node("probe", namespace=namespace, context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.probe)
        self.outputs: dict[str, list[Any]] = defaultdict(list)
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=20000, reliability=ReliabilityPolicy.RELIABLE)
        self._subs = [
            self.probe.create_subscription(t, topic, self._store(topic), qos)
            for topic, t in (OUTPUT_TYPES if output_types is None else output_types).items()
        ]
        self.diagnostics: dict[str, str] = {}
        self.status_name = f"{namespace}/piston_dynamics: dynamics"
        self.probe.create_subscription(DiagnosticArray, topics.DIAGNOSTICS_TOPIC, self._on_diag, 10)
        self._pubs: dict[tuple[str, str], Any] = {}

    def _store(self, topic: str) -> Callable[[Any], None]:
        return lambda msg: self.outputs[topic].append(msg)

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == self.status_name:
                self.diagnostics = {kv.key: kv.value for kv in status.values}
                self.diagnostics["_level"] = str(int.from_bytes(status.level, "little"))

    def spin_until(self, condition: Callable[[], bool], timeout_s: float = 60.0) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if condition():
                return True
            self.executor.spin_once(timeout_sec=0.01)
        return condition()

    def publisher(self, topic: str, msg_type: type, reliability: str = "reliable") -> Any:
        key = (topic, reliability)
        if key not in self._pubs:
            rel = ReliabilityPolicy.RELIABLE if reliability == "reliable" else ReliabilityPolicy.BEST_EFFORT
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5000, reliability=rel)
            pub = self.probe.create_publisher(msg_type, topic, qos)
            assert self.spin_until(lambda: pub.get_subscription_count() >= 1), f"{topic}: node never subscribed"
            for sub in self._subs:  # outputs must be matched too before anything is published
                assert self.spin_until(lambda s=sub: s.get_publisher_count() >= 1)
            self._pubs[key] = pub
        return self._pubs[key]

    def counter(self, name: str) -> int:
        return int(self.node.all_counters().get(name, 0))

    def diag_at_least(self, expected: dict[str, int], timeout_s: float = 60.0) -> bool:
        def ok() -> bool:
            return all(int(self.diagnostics.get(k, "0")) >= v for k, v in expected.items())

        return self.spin_until(ok, timeout_s)

    def close(self) -> None:
        self.node.close()
        self.executor.shutdown()
        self.node.destroy_node()
        self.probe.destroy_node()
