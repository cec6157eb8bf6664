"""The ceiling for node_latency.py: a bare rclpy node that only echoes JointState as Vector3Stamped.

Same executor choice and QoS as piston_dynamics, nothing else: what rclpy itself costs per
message on this machine.

    python _echo_node.py NAMESPACE [events|single_threaded]
"""

from __future__ import annotations

import sys

import rclpy
from geometry_msgs.msg import Vector3Stamped
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState


def main() -> None:
    ns = sys.argv[1]
    kind = sys.argv[2] if len(sys.argv) > 2 else "events"
    rclpy.init()
    node = rclpy.create_node("echo", namespace=ns)
    in_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=200, reliability=ReliabilityPolicy.RELIABLE)
    out_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=200, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(Vector3Stamped, "piston/displacement", out_qos)

    def echo(msg: JointState) -> None:
        out = Vector3Stamped()
        out.header = msg.header
        out.vector.x = msg.position[0]
        pub.publish(out)

    node.create_subscription(JointState, "crank/joint_state", echo, in_qos)
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        executor = EventsExecutor()
    else:
        executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.25)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
