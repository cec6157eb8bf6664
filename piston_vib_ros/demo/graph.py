"""The live graph on the default engine: bench_simulator -> piston_dynamics, observed, for a few s.

`run_demo()` starts both nodes as subprocesses (`python -m piston_vib_ros.<node>`: the same
`main()` as the installed executables, wherever those were installed; separate processes, as
on a real bench, so neither node's timing is distorted by the other's or by the observer's
GIL, and so the SIGINT shutdown path is the real one). Everything runs in the namespace
/piston_vib_demo (the one the Foxglove and PlotJuggler layouts in share/piston_vib_ros/views
name), with discovery on localhost and a ROS_DOMAIN_ID of its own unless the caller set one.
The observer (a node in this process) counts what comes out; the simulator waits until the
dynamics node subscribes, publishes `duration_s` of data and exits by itself; the dynamics
node is then stopped with SIGINT.

Returns (and writes to out_dir/graph_demo.json) the message counts, peak |x|, |y|, |Fx|, |Fy|,
both exit codes and the dynamics node's last diagnostics counters; the outputs are written to
out_dir/graph_demo.csv (stamp_ns, Fx_N, Fy_N, x_m, y_m), the nodes' logs to
out_dir/bench_simulator.log and out_dir/piston_dynamics.log.

Nothing may be lost, on a loaded machine too: the simulator publishes reliably, the dynamics
node subscribes reliably (`qos:=reliable`), the simulator starts once it has matched the node,
the node's outputs are matched both ways before it starts, and the simulator has back-pressure
(`max_in_flight`, pacing.py): it stays at most MAX_IN_FLIGHT samples ahead of what the node has
answered, so the run goes at the rate the node sustains instead of overflowing its input
history. The observer's history holds the whole run. The summary says the real-time factor
reached (`real_time_factor`: bench seconds per wall second, from the first output to the
last), how many samples the node received and how many outputs did not reach the observer
(`samples_lost`: a real loss is still reported).
"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from piston_vib_core.params import DEFAULT_PRESET
from piston_vib_core.params_files import preset_path
from piston_vib_ros import topics

# The demo's topics live here (share/piston_vib_ros/views name them); runs stay apart by ROS_DOMAIN_ID.
DEMO_NAMESPACE = "/piston_vib_demo"
_STARTUP_TIMEOUT_S = 120.0  # a node's imports alone took 25 s at load 15 on 2 cores
_DRAIN_TIMEOUT_S = 5.0
# Back-pressure: 0.2 s of samples at 1 kHz, a fifth of the node's input history (qos_depth 1000).
MAX_IN_FLIGHT = 200


def _ros_env() -> dict[str, str]:
    """Discovery on this machine only; a domain of our own unless the caller chose one."""
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 100)))
    env = dict(os.environ)
    env["PYTHONUNBUFFERED"] = "1"
    return env


def _start(module: str, namespace: str, params: dict[str, Any], params_file: Path, env: dict[str, str]) -> Any:
    cmd = [sys.executable, "-m", f"piston_vib_ros.nodes.{module}", "--ros-args", "-r", f"__ns:={namespace}"]
    cmd += ["--params-file", str(params_file)]
    for key, value in params.items():
        cmd += ["-p", f"{key}:={value}"]
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _stop(proc: Any, timeout_s: float = 10.0) -> tuple[int, str]:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
    return int(proc.returncode), err


def run_demo(
    out_dir: Path,
    duration_s: float = 3.0,
    rate_hz: float = 1000.0,
    *,
    mode: str = "pressure",
    model: str = "seed",
    record_path: Path | None = None,
    namespace: str = DEMO_NAMESPACE,
) -> dict[str, Any]:
    """Run the graph for `duration_s` of simulated bench data at `rate_hz`; summary dict.

    `mode` is the simulator's (pressure: the fired engine at 3000 rpm; step: the source's
    step excitation at one revolution per step_period_s), `model` the dynamics node's (one of
    piston_vib_core.stream.MODELS); with `record_path` the dynamics node records its inputs
    and outputs there (MCAP, finalised when it stops). Everything runs under `namespace`
    (default DEMO_NAMESPACE; the recording's topics carry it)."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import Vector3Stamped, WrenchStamped
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import QoSProfile
    from std_msgs.msg import Float64MultiArray

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    env = _ros_env()
    preset = preset_path(DEFAULT_PRESET)
    samples = round(duration_s * rate_hz)
    context = Context()
    rclpy.init(context=context)
    procs: dict[str, Any] = {}
    try:
        node = Node("graph_demo_observer", namespace=namespace, context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        qos = QoSProfile(depth=max(1000, samples + 100))  # the whole run: a slow observer loses nothing either
        counts = dict.fromkeys(topics.OUTPUT_TOPICS, 0)
        arrivals: list[float] = []  # monotonic arrival times of piston/displacement (the real-time factor)
        rows: list[tuple[int, float, float]] = []
        forces: dict[int, tuple[float, float]] = {}
        diag: dict[str, str] = {}

        def count(topic: str) -> Any:
            def cb(msg: Any) -> None:
                counts[topic] += 1
                if topic == topics.WRENCH_TOPIC:
                    st = msg.header.stamp
                    forces[st.sec * 1_000_000_000 + st.nanosec] = (msg.wrench.force.x, msg.wrench.force.y)
                elif topic == topics.DISPLACEMENT_TOPIC:
                    arrivals.append(time.monotonic())
                    st = msg.header.stamp
                    rows.append((st.sec * 1_000_000_000 + st.nanosec, msg.vector.x, msg.vector.y))

            return cb

        types = {topics.FORCE_TOPIC: Float64MultiArray, topics.BATCH_OUT_TOPIC: Float64MultiArray}
        types |= {topics.CYCLE_TOPIC: Float64MultiArray}
        types |= {topics.WRENCH_TOPIC: WrenchStamped}
        types |= {topics.DISPLACEMENT_TOPIC: Vector3Stamped, topics.VELOCITY_TOPIC: Vector3Stamped}
        subs = [node.create_subscription(msg_type, topic, count(topic), qos) for topic, msg_type in types.items()]
        status_name = f"{namespace}/piston_dynamics: dynamics"

        def on_diag(msg: Any) -> None:
            for status in msg.status:
                if status.name == status_name:
                    diag.clear()
                    diag.update({kv.key: kv.value for kv in status.values})

        node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS_TOPIC, on_diag, 10)

        def spin_until(cond: Any, timeout_s: float) -> bool:
            deadline = time.monotonic() + timeout_s
            while time.monotonic() < deadline:
                if cond():
                    return True
                executor.spin_once(timeout_sec=0.02)
            return bool(cond())

        def spin_while_progress(cond: Any, stall_s: float) -> bool:
            """Spin until `cond()`, or until no output arrived for `stall_s` (a paced run is as
            long as the node makes it: no fixed deadline)."""
            last, last_change = -1, time.monotonic()
            while not cond():
                n = counts[topics.DISPLACEMENT_TOPIC]
                if n != last:
                    last, last_change = n, time.monotonic()
                elif time.monotonic() - last_change > stall_s:
                    return False
                executor.spin_once(timeout_sec=0.02)
            return True

        # Reliable end to end: a reliable reader loses no sample of a reliable writer that has
        # matched it, even one sent while the reader itself is still discovering the writer (a
        # best-effort reader dropped the first samples here in 1 run of 10 on a loaded machine).
        dyn_params: dict[str, Any] = {"diagnostics_period_s": 0.5, "model": model, "qos": "reliable"}
        if mode == "step":  # the step excitation repeats every revolution: its "cycle" is 360 deg
            dyn_params["cycle_deg"] = 360.0
        if record_path is not None:
            dyn_params["record_path"] = str(Path(record_path).resolve())
        procs["dynamics"] = _start("dynamics_node", namespace, dyn_params, preset, env)
        sim_params = {
            "duration_s": duration_s,
            "rate_hz": rate_hz,
            "wait_for_subscribers": 1,
            "mode": mode,
            "max_in_flight": MAX_IN_FLIGHT,
            # the demo's node answers every sample: one starved for seconds must not see the
            # samples in flight released (they would overrun its input history)
            "pace_timeout_s": _STARTUP_TIMEOUT_S,
            "wait_timeout_s": _STARTUP_TIMEOUT_S,
        }

        # Before the simulator starts (it starts its clock once the dynamics node subscribes), the
        # dynamics node's outputs must be matched both ways: we see its publishers, and its
        # diagnostics report our subscriptions (its writers would drop outputs for a reader they
        # do not know yet).
        watched = list(topics.SAMPLE_TOPICS)  # one message per sample (piston/batch, piston/cycle are not)

        def dynamics_up() -> bool:
            if procs["dynamics"].poll() is not None:
                return True
            seen = all(s.get_publisher_count() >= 1 for s in subs)
            return seen and all(int(diag.get(f"subscribers.{t}", "0")) >= 1 for t in types)

        if not spin_until(dynamics_up, _STARTUP_TIMEOUT_S):
            raise RuntimeError("piston_dynamics did not come up (or did not match our subscriptions)")
        if procs["dynamics"].poll() is not None:
            raise RuntimeError("piston_dynamics exited: " + _stop(procs["dynamics"])[1].strip()[-500:])
        t0 = time.monotonic()
        procs["simulator"] = _start("bench_simulator_node", namespace, sim_params, preset, env)
        spin_while_progress(lambda: procs["simulator"].poll() is not None, _STARTUP_TIMEOUT_S)
        spin_until(lambda: min(counts[t] for t in watched) >= samples, _DRAIN_TIMEOUT_S)
        wall_s = time.monotonic() - t0
        # the diagnostics round after the last sample (period 0.5 s): the node's own counts
        spin_until(lambda: int(diag.get("samples_solved", "0")) >= samples, 2.0)
        sim_code, sim_err = _stop(procs.pop("simulator"))
        dyn_code, dyn_err = _stop(procs.pop("dynamics"))
        executor.shutdown()
        node.destroy_node()
    finally:
        for proc in procs.values():
            _stop(proc)
        context.try_shutdown()

    # the nodes' own logs, for a run that went wrong
    (out_dir / "bench_simulator.log").write_text(sim_err)
    (out_dir / "piston_dynamics.log").write_text(dyn_err)
    rows.sort()
    stamps = np.array([r[0] for r in rows], dtype=np.int64)  # ns since the epoch: too big for float64
    table = np.array([(*forces.get(r[0], (np.nan, np.nan)), r[1], r[2]) for r in rows], dtype=float).reshape(-1, 4)
    with (out_dir / "graph_demo.csv").open("w") as f:
        f.write("stamp_ns,Fx_N,Fy_N,x_m,y_m\n")
        for stamp, row in zip(stamps.tolist(), table.tolist(), strict=True):
            f.write(f"{stamp}," + ",".join(f"{v:.17g}" for v in row) + "\n")

    def peak(col: int) -> float:
        values = table[:, col]
        values = values[np.isfinite(values)]
        return float(np.abs(values).max()) if values.size else float("nan")

    span_s = arrivals[-1] - arrivals[0] + 1.0 / rate_hz if arrivals else float("nan")
    summary: dict[str, Any] = {
        "namespace": namespace,
        "samples_published": samples,
        "rate_hz": rate_hz,
        "wall_time_s": round(wall_s, 3),
        "real_time_factor": round(len(arrivals) / rate_hz / span_s, 3) if arrivals else float("nan"),
        "max_in_flight": MAX_IN_FLIGHT,
        "messages_received": counts,
        "mode": mode,
        "model": model,
        "peak_abs_x_m": peak(2),
        "peak_abs_y_m": peak(3),
        "peak_abs_fx_n": peak(0),
        "peak_abs_fy_n": peak(1),
        "exit_codes": {"bench_simulator": sim_code, "piston_dynamics": dyn_code},
        "diagnostics": diag,
        "samples_received_by_node": int(diag.get(f"received.{topics.JOINT_STATE_TOPIC}", "0")),
        "samples_lost": samples - min(counts[t] for t in watched),
        "record_path": None if record_path is None else str(record_path),
        "simulator_summary": next((line for line in sim_err.splitlines() if "published" in line), ""),
        "stderr_tracebacks": [name for name, err in (("sim", sim_err), ("dyn", dyn_err)) if "Traceback" in err],
    }
    (out_dir / "graph_demo.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def print_summary(summary: dict[str, Any]) -> None:
    c = summary["messages_received"]
    print(
        f"live graph: bench_simulator ({summary['mode']}) -> piston_dynamics ({summary['model']}), "
        f"{summary['samples_published']} samples at {summary['rate_hz']:g} Hz in {summary['wall_time_s']:.2f} s"
    )
    print(
        f"  real-time factor {summary['real_time_factor']:.2f} (bench seconds per wall second, paced by the "
        f"node's answers: at most {summary['max_in_flight']} samples in flight)"
    )
    for topic in topics.OUTPUT_TOPICS:
        print(f"  {topic:<22} {c[topic]:>7} messages")
    print(f"  peak |x| = {summary['peak_abs_x_m'] * 1e6:.4g} um, peak |y| = {summary['peak_abs_y_m'] * 1e3:.4g} mm")
    print(f"  peak |Fx| = {summary['peak_abs_fx_n']:.4g} N, peak |Fy| = {summary['peak_abs_fy_n']:.4g} N")
    d = summary["diagnostics"]
    print(
        f"  the node received {summary['samples_received_by_node']} of {summary['samples_published']} samples, "
        f"dropped {d.get('dropped_total', '?')}; {summary['samples_lost']} lost on the way to us; "
        f"exit codes: {summary['exit_codes']}"
    )


def main() -> int:
    summary = run_demo(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("demo_out"))
    print_summary(summary)
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
