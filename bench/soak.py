"""Soak: the full graph with recording at 1 kHz, memory over time, nothing lost to the file.

bench_simulator_node (1 kHz JointState + pressure, reliable) feeds piston_dynamics_node, which
records its inputs and outputs to MCAP (`record_path`). Every few seconds this prints the
node's RSS; at the end it stops the node with SIGINT, reads the file back and compares, per
output topic, what the node says it published (its /diagnostics counters `published.<topic>`)
with what the file holds. Bounded: the simulator stops itself after the run time, everything
stays on loopback.

    .venv/bin/python bench/soak.py [--minutes N] [--quick]

Ends with: RESULT rss_growth_pct=... lost=...
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import psutil
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from mcap.reader import make_reader
from rclpy.executors import SingleThreadedExecutor

BIN = Path(sys.prefix) / "bin"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=5.0)
    ap.add_argument("--quick", action="store_true", help="a 15 s run: checks the script works, not the numbers")
    args = ap.parse_args()
    seconds = 15.0 if args.quick else args.minutes * 60.0
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    env.setdefault("ROS_DOMAIN_ID", str(50 + os.getpid() % 50))
    os.environ.update({k: env[k] for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID")})
    ns = f"/soak_{os.getpid()}"
    tmp = Path(tempfile.mkdtemp(prefix="piston_soak_"))
    bag = tmp / "soak.mcap"
    node = subprocess.Popen(
        [str(BIN / "piston_dynamics_node"), "--ros-args", "-r", f"__ns:={ns}", "-p", f"record_path:={bag}",
         "-p", "executor:=events", "-p", "qos:=reliable", "-p", "diagnostics_period_s:=1.0"],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    sim = subprocess.Popen(
        [str(BIN / "bench_simulator_node"), "--ros-args", "-r", f"__ns:={ns}", "-p", "rate_hz:=1000.0",
         "-p", f"duration_s:={seconds}", "-p", "wait_for_subscribers:=1", "-p", "executor:=events"],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    rclpy.init()
    watcher = rclpy.create_node("soak_watcher")
    latest: dict[str, int] = {}
    node_fqn = f"{ns}/piston_dynamics"

    def on_diag(msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name.startswith(node_fqn):
                for kv in status.values:
                    if kv.value.lstrip("-").isdigit():
                        latest[kv.key] = int(kv.value)

    watcher.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 50)
    executor = SingleThreadedExecutor()
    executor.add_node(watcher)
    ps = psutil.Process(node.pid)
    rss: list[tuple[float, float]] = []
    t0 = time.monotonic()
    next_sample = t0
    try:
        while sim.poll() is None and time.monotonic() - t0 < seconds + 60:
            executor.spin_once(timeout_sec=0.1)
            if time.monotonic() >= next_sample:
                rss.append((time.monotonic() - t0, ps.memory_info().rss / 2**20))
                print(f"t={rss[-1][0]:7.1f} s  RSS {rss[-1][1]:7.1f} MiB  accepted {latest.get('samples_accepted', 0)}")
                next_sample += max(2.0, seconds / 30)
        # The simulator is done: wait until the node's counters stop moving (deadline 15 s).
        stable_since, last = time.monotonic(), dict(latest)
        deadline = time.monotonic() + 15
        while time.monotonic() < deadline and time.monotonic() - stable_since < 2.5:
            executor.spin_once(timeout_sec=0.1)
            if latest != last:
                stable_since, last = time.monotonic(), dict(latest)
    finally:
        node.send_signal(signal.SIGINT)
        try:
            node.wait(timeout=30)
        except subprocess.TimeoutExpired:
            node.kill()
        if sim.poll() is None:
            sim.send_signal(signal.SIGINT)
            sim.wait(timeout=30)
        watcher.destroy_node()
        rclpy.try_shutdown()
    counts: Counter[str] = Counter()
    with open(bag, "rb") as fh:
        for _schema, channel, _message in make_reader(fh).iter_messages():
            counts[channel.topic] += 1
    lost = 0
    for key, published in sorted(latest.items()):
        if not key.startswith("published."):
            continue
        topic = key.removeprefix("published.")
        topic = topic if topic.startswith("/") else f"{ns}/{topic}"
        in_file = counts.get(topic, 0)
        lost += max(0, published - in_file)
        print(f"{topic}: published {published}, in file {in_file}")
    warm = [r for t, r in rss if t >= min(10.0, seconds * 0.25)]
    growth = (warm[-1] - warm[0]) / warm[0] * 100 if len(warm) >= 2 else 0.0
    first, last_rss = (warm[0], warm[-1]) if warm else (0.0, 0.0)
    size_mib = bag.stat().st_size / 2**20
    print(f"node exit code {node.returncode}; RSS after warm-up {first:.1f} -> {last_rss:.1f} MiB")
    print(f"file {size_mib:.1f} MiB, {sum(counts.values())} messages")
    if not any(k.startswith("published.") for k in latest):
        print("no diagnostics from the node: cannot compare published and recorded counts")
        lost = -1
    bag.unlink(missing_ok=True)
    tmp.rmdir()
    print(f"RESULT rss_growth_pct={growth:.2f} lost={lost}")


if __name__ == "__main__":
    main()
