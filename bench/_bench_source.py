"""Bench traffic source (a subprocess of node_latency.py / soak.py): paced JointState or batches.

    python _bench_source.py NAMESPACE RATE_HZ COUNT [--batch N] [--reliable]

Waits (with a deadline) until its topic has a subscriber, publishes COUNT messages at RATE_HZ,
header.stamp = send time and the crank angle at that instant (a batch's t column: a steady sample clock
from the first send), then prints `SENT n` and exits. Loopback only (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
from the parent's environment).
"""

from __future__ import annotations

import argparse
import math
import time
from array import array

import numpy as np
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
    for i in range(args.count):
        target = t_start + i * period
        if (ahead := target - time.perf_counter()) > 0:
            time.sleep(ahead)  # not a spin: at 1 kHz spinning the last ms took a core from the node measured
        stamp = clock.now().to_msg()
        t = stamp.sec + stamp.nanosec * 1e-9
        if args.batch:
            n = args.batch
            dt = period / n
            if i == 0:
                t_first = t - (n - 1) * dt
            k = i * n + np.arange(n)
            th = np.fmod(omega * k * dt, 2 * math.pi)
            # a bench's sample clock: one steady period, whatever the send jitter; built with numpy so
            # that the source does not take the core the node is measured on
            rows = np.column_stack([t_first + k * dt, th, np.full(n, omega), 10.0 + 5.0 * np.sin(th)])
            b = Float64MultiArray()
            b.layout.dim = [
                MultiArrayDimension(label="samples", size=n, stride=4 * n),
                MultiArrayDimension(label="t_s,theta_rad,omega_rad_s,torque_n_m", size=4, stride=4),
            ]
            b.data = array("d", rows.tobytes())
            pub.publish(b)
        else:
            if i == 0:
                t_first = t
            # the angle at the stamp's instant, as a bench's acquisition pairs them: an angle of the send
            # index against a stamp of the send time would tell the model the crank's speed swings by the
            # send jitter (at 1 kHz, a millisecond late is twice the speed over that sample)
            th = math.fmod(omega * (t - t_first), 2 * math.pi)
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
