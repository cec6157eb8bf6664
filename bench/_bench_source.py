"""Bench traffic source (a subprocess of node_latency.py / soak.py): paced JointState or batches.

    python _bench_source.py NAMESPACE RATE_HZ COUNT [--batch N] [--reliable]

Waits (with a deadline) until its topic has a subscriber, publishes COUNT messages at RATE_HZ,
header.stamp (or the batch's t column) = send time, then prints `SENT n` and exits. Loopback
only (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST from the parent's environment).
"""

from __future__ import annotations

import argparse
import math
import time

import rclpy
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("namespace")
    ap.add_argument("rate_hz", type=float)
    ap.add_argument("count", type=int)
    ap.add_argument("--batch", type=int, default=0, help="samples per Float64MultiArray (0: JointState)")
    ap.add_argument("--reliable", action="store_true")
    ap.add_argument("--wait-subscribers", type=int, default=1)
    args = ap.parse_args()
    rclpy.init()
    node = rclpy.create_node("bench_source", namespace=args.namespace)
    qos = QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=1000,
        reliability=ReliabilityPolicy.RELIABLE if args.reliable else ReliabilityPolicy.BEST_EFFORT,
    )
    if args.batch:
        pub = node.create_publisher(Float64MultiArray, "crank/batch", qos)
    else:
        pub = node.create_publisher(JointState, "crank/joint_state", qos)
    deadline = time.monotonic() + 30
    while pub.get_subscription_count() < args.wait_subscribers and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(0.2)  # discovery of the reverse path (node -> sink) settles too
    omega = 2 * math.pi * 50.0
    period = 1.0 / args.rate_hz
    t_start = time.perf_counter()
    clock = node.get_clock()
    msg = JointState()
    msg.name = ["crank"]
    k = 0
    for i in range(args.count):
        target = t_start + i * period
        while (now := time.perf_counter()) < target:
            if target - now > 0.002:
                time.sleep(target - now - 0.001)
        stamp = clock.now().to_msg()
        t = stamp.sec + stamp.nanosec * 1e-9
        if args.batch:
            n = args.batch
            rows = []
            dt = period / n
            for j in range(n):
                tj = t - (n - 1 - j) * dt
                th = math.fmod(omega * (k * dt), 2 * math.pi)
                rows.extend((tj, th, omega, 10.0 + 5.0 * math.sin(th)))
                k += 1
            b = Float64MultiArray()
            b.layout.dim = [
                MultiArrayDimension(label="samples", size=n, stride=4 * n),
                MultiArrayDimension(label="t_s,theta_rad,omega_rad_s,torque_n_m", size=4, stride=4),
            ]
            b.data = rows
            pub.publish(b)
        else:
            th = math.fmod(omega * i * period, 2 * math.pi)
            msg.header.stamp = stamp
            msg.position = [th]
            msg.velocity = [omega]
            msg.effort = [10.0 + 5.0 * math.sin(th)]
            pub.publish(msg)
    elapsed = time.perf_counter() - t_start
    print(f"SENT {args.count} in {elapsed:.3f} s", flush=True)
    time.sleep(0.5)  # let the last messages leave before the participant goes away
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
