"""Live-graph throughput and latency: source -> piston_dynamics_node -> sink, and a bare echo node.

Three processes on loopback (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, this run's ROS_DOMAIN_ID):
a paced source (bench/_bench_source.py), the node under test, and the sink (this process).
For each rate (500 Hz, 1 kHz, 2 kHz, 5 kHz single-sample JointState) it prints the achieved
rate at the sink, drops (sent - received), latency p50/p99/max (header stamp at send -> receipt
at the sink) and the node's CPU; then the same for the ceiling, a bare rclpy node that only
echoes JointState as Vector3Stamped (bench/_echo_node.py, same executor and QoS); then the
batched input (Float64MultiArray of 1200 samples per message at 500 Hz: 600 k samples/s
offered). All QoS reliable, so a drop is a real loss (history overflow), not best-effort's
licence to lose.

    .venv/bin/python bench/node_latency.py [--quick] [--executor events|single_threaded]
        [--model seed|squeeze|secondary] [--preset NAME] [--set KEY=VALUE ...]

--model secondary runs the node with model:=secondary on the moto_127cc preset (the source's torque of
10 + 5 sin(theta) N m at 3000 rpm: 18 deg per sample at 1 kHz) with film_solver table at the default
tolerances and steps (those of `solve`); --set KEY=VALUE changes any of it. The film table is built
before the timed runs (one offline pass over the same input into the cache the node reads, as a
deployment builds it once per geometry), and the node also publishes piston/secondary and
piston/cycle_summary. --seconds sets each run's length (default 4; 10 gives the 10 000 samples at 1 kHz
of the secondary target).

--preset runs the node on that preset instead (default: seed_127cc for seed, moto_127cc for the others); on
an engine (lu2018_i4, moto_v2_90) the sink listens to the last cylinder's topics (cylinder_N/piston/...),
which it publishes after every cylinder is solved, so the latency covers the whole engine.

--only-1khz N: only the 1 kHz single-sample run, N times in a row; RESULT gives the worst run's drops, p50
and p99.

--markers: only the 1 kHz single-sample run, alternately with piston/markers off (marker_rate_hz:=0) and
on (the default 30 Hz, the sink subscribed to them, so they are serialised and sent), twice each, in the
same minute: what the markers cost the dynamics path (with an engine --preset, every cylinder's markers
at their places; built in process against the engine's solve of one sample). Ends with RESULT
markers_p50_ms_off=... _on=...

Ends with: RESULT drops_1khz=... p50_ms_1khz=... p99_ms_1khz=... ratio_vs_echo=... batched_samples_per_s=...
"""

from __future__ import annotations

import argparse
import os
import struct
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import psutil
import rclpy
from geometry_msgs.msg import Vector3Stamped
from rclpy.experimental import EventsExecutor
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray

BENCH = Path(__file__).resolve().parent
NODE_EXE = Path(sys.prefix) / "bin" / "piston_dynamics_node"
STAMP = struct.Struct("<iI")  # header.stamp: int32 sec, uint32 nanosec (little-endian CDR)


@dataclass
class RunResult:
    label: str
    rate_hz: float
    sent: int
    received: int
    samples: int
    seconds: float
    latency_ms: np.ndarray
    cpu_pct: float

    @property
    def drops(self) -> int:
        return self.sent - self.received

    def line(self) -> str:
        lat = self.latency_ms
        p50, p99, mx = (np.percentile(lat, 50), np.percentile(lat, 99), lat.max()) if lat.size else (np.nan,) * 3
        return (
            f"{self.label:>10} {self.rate_hz:7.0f} Hz: achieved {self.received / self.seconds:8.0f} msg/s, "
            f"drops {self.drops:5d}/{self.sent}, latency p50 {p50:6.3f} ms p99 {p99:7.3f} ms max {mx:7.2f} ms, "
            f"node CPU {self.cpu_pct:5.1f} %"
        )


def environment() -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.setdefault("ROS_DOMAIN_ID", str(50 + os.getpid() % 50))
    env["PYTHONUNBUFFERED"] = "1"
    return env


NODE_ARGS: list[str] = []  # --model / --set: extra ROS arguments of the node under test
OUTPUT_PREFIX = [""]  # "cylinder_N/" on an engine: the last cylinder's topics
SECONDARY_NODE = {"film_solver": "table"}  # the tabulated film; tolerances and steps: the defaults


def start_under_test(
    kind: str, ns: str, executor: str, env: dict[str, str], extra: tuple[str, ...] = ()
) -> subprocess.Popen[str]:
    if kind == "node":
        cmd = [str(NODE_EXE), "--ros-args", "-r", f"__ns:={ns}", "-p", f"executor:={executor}", "-p", "qos:=reliable"]
        cmd += [*NODE_ARGS, *extra]
    else:
        cmd = [sys.executable, str(BENCH / "_echo_node.py"), ns, executor]
    return subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def measure(
    node: rclpy.node.Node,
    kind: str,
    rate_hz: float,
    seconds: float,
    executor: str,
    env: dict[str, str],
    batch: int = 0,
    markers: bool | None = None,
) -> RunResult:
    """One run; `markers` True/False: the node with piston/markers on (and subscribed) or off, None: as set."""
    tag = "" if markers is None else ("_markers" if markers else "_nomarkers")
    ns = f"/bench_{kind}_{int(rate_hz)}_{batch}{tag}_{os.getpid()}_{time.monotonic_ns() % 100000}"
    extra = () if markers is None else ("-p", f"marker_rate_hz:={30.0 if markers else 0.0}")
    proc = start_under_test(kind, ns, executor, env, extra)
    prefix = OUTPUT_PREFIX[0] if kind == "node" else ""
    topic = f"{ns}/{prefix}piston/batch" if batch else f"{ns}/{prefix}piston/displacement"
    lat: list[float] = []
    got = {"msgs": 0, "samples": 0}

    def on_disp(raw: bytes) -> None:  # the stamp read from the CDR bytes: the sink must not be the bottleneck
        now = time.time_ns()
        sec, nanosec = STAMP.unpack_from(raw, 4)  # after the 4-byte encapsulation header
        lat.append((now - (sec * 1_000_000_000 + nanosec)) * 1e-6)
        got["msgs"] += 1
        got["samples"] += 1

    def on_batch(msg: Float64MultiArray) -> None:
        now = time.time_ns()
        n = msg.layout.dim[0].size if msg.layout.dim else 0
        if n:
            t_last = msg.data[(n - 1) * (len(msg.data) // n)]
            lat.append((now * 1e-9 - t_last) * 1e3)
        got["msgs"] += 1
        got["samples"] += n

    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5000, reliability=ReliabilityPolicy.RELIABLE)
    sub = node.create_subscription(
        Float64MultiArray if batch else Vector3Stamped, topic, on_batch if batch else on_disp, qos, raw=not batch
    )
    marker_sub = None
    if markers:
        from visualization_msgs.msg import MarkerArray

        marker_sub = node.create_subscription(MarkerArray, f"{ns}/piston/markers", lambda _: None, qos)
    executor_ = EventsExecutor()  # a SingleThreadedExecutor sink falls behind at 1 kHz (p50 19-28 ms, echo too)
    executor_.add_node(node)
    try:
        deadline = time.monotonic() + 30
        while node.count_publishers(topic) < 1 and time.monotonic() < deadline:
            executor_.spin_once(timeout_sec=0.05)
        count = max(1, int(rate_hz * seconds))
        src_cmd = [sys.executable, str(BENCH / "_bench_source.py"), ns, str(rate_hz), str(count), "--reliable"]
        if batch:
            src_cmd += ["--batch", str(batch)]
        ps = psutil.Process(proc.pid)
        cpu0 = sum(ps.cpu_times()[:2])
        t0 = time.monotonic()
        src = subprocess.Popen(src_cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        last_rx, last_count, first_rx = time.monotonic(), 0, 0.0
        hard_stop = t0 + seconds * 3 + 40
        while time.monotonic() < hard_stop:
            executor_.spin_once(timeout_sec=0.01)
            if got["msgs"] != last_count:
                last_count, last_rx = got["msgs"], time.monotonic()
                first_rx = first_rx or last_rx
            if got["msgs"] >= count:
                break
            if src.poll() is not None and time.monotonic() - last_rx > 1.5:
                break  # the source is done and nothing more arrives: the rest was dropped
        wall = time.monotonic() - t0
        cpu = (sum(ps.cpu_times()[:2]) - cpu0) / wall * 100
        src.wait(timeout=30)
        out = src.stdout.read() if src.stdout else ""
        sent_line = [ln for ln in out.splitlines() if ln.startswith("SENT")]
        src_secs = float(sent_line[0].split()[3]) if sent_line else wall
        # achieved: over the sending time, or the receiving time when the node fell behind
        secs = max(src_secs, last_rx - first_rx + 1.0 / rate_hz, 1e-9)
        return RunResult(kind, rate_hz, count, got["msgs"], got["samples"], secs, np.array(lat), cpu)
    finally:
        executor_.remove_node(node)
        node.destroy_subscription(sub)
        if marker_sub is not None:
            node.destroy_subscription(marker_sub)
        proc.terminate()  # SIGTERM: our node's clean shutdown path
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def configure_node(model: str, overrides: list[str], preset: str | None = None) -> None:
    """NODE_ARGS for --model / --preset / --set; for secondary, the tabulated film, its table built first."""
    if model == "seed" and not overrides and preset is None:
        return
    from piston_vib_core.params_files import load_preset, parse_override, preset_path

    values: dict[str, object] = dict(SECONDARY_NODE) if model == "secondary" else {}
    values.update(dict(parse_override(text) for text in overrides))
    preset = preset or ("moto_127cc" if model != "seed" else "seed_127cc")
    NODE_ARGS.extend(["--params-file", str(preset_path(preset)), "-p", f"model:={model}"])
    for key, value in values.items():
        text = ("true" if value else "false") if isinstance(value, bool) else str(value)
        NODE_ARGS.extend(["-p", f"{key}:={text}"])
    params = load_preset(preset, **values)
    if params.cylinders > 1:
        OUTPUT_PREFIX[0] = f"cylinder_{params.cylinders}/"
    print(f"node under test: {preset} with model {model}, " + ", ".join(f"{k}={v}" for k, v in values.items()))
    if model == "secondary" and params.film_solver == "table":
        t0 = time.perf_counter()
        for own in {params.cylinder(k) for k in range(1, params.cylinders + 1)}:  # each cylinder's table
            warm_film_table(own)
        print(f"film table built in {time.perf_counter() - t0:.1f} s (cached for the node)")


def warm_film_table(params: object) -> None:
    """The bench source's input (omega 2 pi 50, torque 10 + 5 sin theta) through the secondary stream for
    as long as the timed runs last (40 cycles: the start transient and the settled motion), at the 1 kHz
    rate and at a 0.5 deg one, its table nodes saved to the cache."""
    from piston_vib_core.stream import make_stream

    omega = 2 * np.pi * 50.0
    for rate in (1000.0, 12000.0):
        stream = make_stream(params, "secondary")  # type: ignore[arg-type]
        t = np.arange(int(rate * 40 * 0.04)) / rate
        th = np.fmod(omega * t, 2 * np.pi)
        stream.process(t, th, 10.0 + 5.0 * np.sin(th), np.full(t.size, omega))
        stream.save_film_table()  # type: ignore[attr-defined]


def marker_build_cost(preset: str | None, model: str) -> tuple[float, float, int]:
    """In this process, the same minute: (us per moment's piston/markers, every cylinder's message built;
    us per sample of the solve path; cylinders), medians of 5. One cylinder (seed_127cc by default): its
    pipeline.process_one and its four messages serialised. An engine preset: its cylinders' markers,
    each at its place, against EngineStream.process of one sample (the engine's phasing, pressures,
    torques, every cylinder's solve and the block's loads; the node adds its messages to that)."""
    from rclpy.serialization import serialize_message

    from piston_vib_core.engine.engine_stream import EngineCylinders, EngineStream
    from piston_vib_core.params_files import load_preset
    from piston_vib_ros.markers.output import MarkerOutput, MarkerSettings
    from piston_vib_ros.markers.scene import CylinderPlace
    from piston_vib_ros.nodes.messages import SampleMessages
    from piston_vib_ros.replay.pipeline import DynamicsPipeline

    params = load_preset(preset or "seed_127cc")
    engine = params.cylinders > 1
    if engine:
        lay = EngineCylinders(params, model).layout
        markers = [
            MarkerOutput(
                params.cylinder(k), model, MarkerSettings(), CylinderPlace(k, lay.x_m[k - 1], lay.bank_deg[k - 1])
            )
            for k in range(1, params.cylinders + 1)
        ]
        stream = EngineStream(params, model)
    else:
        model = model if preset else "seed"
        markers = [MarkerOutput(params, model, MarkerSettings())]
        pipe, msgs = DynamicsPipeline(params, model), SampleMessages("cylinder")
    n = 200 if engine else 2000
    build, solve = [], []
    for rep in range(5):
        t0 = time.perf_counter()
        for k in range(n):
            for m in markers:
                m.sample_message(k, 0.001 * k, 1e-6, 1e-6, 1e-6)
        build.append((time.perf_counter() - t0) / n * 1e6)
        t0 = time.perf_counter()
        for k in range(n):
            stamp = 1_000_000 * (k + 1 + rep * n)
            if engine:
                th = np.array([0.0175 * (k + rep * n)])
                stream.process(th / 176.0, th, np.zeros(1), np.full(1, 176.0))
                continue
            out = pipe.process_one(stamp, 0.157 * (k % 40), 10.0, 157.0)
            assert not isinstance(out, str)
            for msg in msgs.fill(stamp, *out):
                serialize_message(msg)
        solve.append((time.perf_counter() - t0) / n * 1e6)
    return float(np.median(build)), float(np.median(solve)), len(markers)


def marker_runs(
    sink: rclpy.node.Node, seconds: float, executor: str, env: dict[str, str], preset: str | None, model: str
) -> None:
    """1 kHz single samples, markers off / on / off / on: latency percentiles of each and pooled; and the
    cost of building one moment's markers against the per-sample solve path, in this process."""
    build_us, solve_us, cylinders = marker_build_cost(preset, model)
    print(
        f"in process: one moment's piston/markers ({cylinders} cylinder(s)) {build_us:.0f} us to build, 30 per "
        f"second = {build_us * 30 / 1e4:.2f} % of a core; the per-sample solve path {solve_us:.0f} us, at 1 kHz "
        f"{solve_us * 1000 / 1e4:.1f} % of a core"
    )
    runs: dict[bool, list[RunResult]] = {False: [], True: []}
    for on in (False, True, False, True):
        r = measure(sink, "node", 1000.0, seconds, executor, env, markers=on)
        r.label = "markers" if on else "no markers"
        runs[on].append(r)
        print(r.line())
    pooled = {on: np.concatenate([r.latency_ms for r in rs]) for on, rs in runs.items()}
    drops = {on: sum(r.drops for r in rs) for on, rs in runs.items()}
    cpu = {on: float(np.mean([r.cpu_pct for r in rs])) for on, rs in runs.items()}
    p = {(on, q): float(np.percentile(pooled[on], q)) for on in pooled for q in (50, 99)}
    print(
        f"RESULT markers_p50_ms_off={p[False, 50]:.3f} markers_p50_ms_on={p[True, 50]:.3f} "
        f"markers_p99_ms_off={p[False, 99]:.3f} markers_p99_ms_on={p[True, 99]:.3f} "
        f"drops_off={drops[False]} drops_on={drops[True]} cpu_pct_off={cpu[False]:.1f} cpu_pct_on={cpu[True]:.1f} "
        f"marker_build_us={build_us:.0f} sample_path_us={solve_us:.0f}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short runs: checks the script works, not the numbers")
    ap.add_argument("--executor", default="events", choices=("events", "single_threaded"))
    ap.add_argument("--model", default="seed", choices=("seed", "squeeze", "secondary"))
    ap.add_argument("--markers", action="store_true", help="1 kHz with piston/markers off and on, twice each")
    ap.add_argument("--preset", default=None, help="the node's preset (default: by model)")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--seconds", type=float, default=None, help="length of each run (default 4, --quick 0.5)")
    ap.add_argument("--only-1khz", type=int, default=0, metavar="N",
                    help="only the 1 kHz single-sample run, N times (RESULT: the worst drops and p99)")  # fmt: skip
    args = ap.parse_args()
    configure_node(args.model, args.overrides, args.preset)
    env = environment()
    os.environ.update({k: env[k] for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID")})
    rates = [500.0, 1000.0] if args.quick else [500.0, 1000.0, 2000.0, 5000.0]
    seconds = args.seconds if args.seconds is not None else (0.5 if args.quick else 4.0)
    rclpy.init()
    sink = rclpy.create_node("bench_sink")
    try:
        print(
            f"executor {args.executor}, ROS_DOMAIN_ID {env['ROS_DOMAIN_ID']}, {seconds} s per run, model {args.model}"
        )
        if args.markers:
            marker_runs(sink, seconds, args.executor, env, args.preset, args.model)
            return
        if args.only_1khz:
            runs = [measure(sink, "node", 1000.0, seconds, args.executor, env) for _ in range(args.only_1khz)]
            for r in runs:
                print(r.line())
            pct = [(np.percentile(r.latency_ms, 50), np.percentile(r.latency_ms, 99)) if r.latency_ms.size
                   else (float("nan"),) * 2 for r in runs]  # fmt: skip
            print(
                f"RESULT drops_1khz={max(r.drops for r in runs)} p50_ms_1khz={max(p[0] for p in pct):.3f} "
                f"p99_ms_1khz={max(p[1] for p in pct):.3f} runs={len(runs)}"
            )
            return
        ours = {r: measure(sink, "node", r, seconds, args.executor, env) for r in rates}
        for r in rates:
            print(ours[r].line())
        echo = {r: measure(sink, "echo", r, seconds, args.executor, env) for r in rates}
        for r in rates:
            print(echo[r].line())
        top = rates[-1]
        ratio = (ours[top].received / ours[top].seconds) / max(echo[top].received / echo[top].seconds, 1e-9)
        batch = 1200  # x 500 messages/s: 600 k samples/s offered, above the 500 k/s target
        batch_rate = 100.0 if args.quick else 500.0
        b = measure(sink, "node", batch_rate, seconds, args.executor, env, batch=batch)
        print(b.line().replace("msg/s", f"msg/s ({b.samples / b.seconds:.0f} samples/s)"))
        one = ours[1000.0]
        p50 = float(np.percentile(one.latency_ms, 50)) if one.latency_ms.size else float("nan")
        p99 = float(np.percentile(one.latency_ms, 99)) if one.latency_ms.size else float("nan")
        print(f"single-sample rate at {top:.0f} Hz, ours / echo: {ratio:.2f}")
        print(
            f"RESULT drops_1khz={one.drops} p50_ms_1khz={p50:.3f} p99_ms_1khz={p99:.3f} "
            f"ratio_vs_echo={ratio:.2f} batched_samples_per_s={b.samples / b.seconds:.0f}"
        )
    finally:
        sink.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
