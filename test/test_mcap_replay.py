"""Offline replay reproduces what the live dynamics node computes from the same messages.

The reference is the node's own logic, message by message (dynamics_node's callback): rclpy
deserialize, InputAssembler, DynamicsPipeline.process_one per single sample (process per
batch), the finite check, and messages.SampleMessages / batch_message. Replay does the same in bulk; its output file is
read by both independent readers (rosbags and mcap_ros2) and compared message by message.
"""

from __future__ import annotations

import math
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from geometry_msgs.msg import Vector3Stamped
from mcap_util import assert_messages_close, assert_valid_mcap, plain, read_mcap_ros2, read_rosbags, run_cli
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import FluidPressure, JointState
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension

from piston_vib_core import load_preset
from piston_vib_core.stream import MODELS
from piston_vib_ros import topics
from piston_vib_ros.bag import BagWriter, cdr, open_bag
from piston_vib_ros.demo.synthetic import write_joint_state_bag
from piston_vib_ros.nodes.messages import SAMPLE_TOPICS, SampleMessages, batch_message
from piston_vib_ros.replay.cycles import CycleSettings
from piston_vib_ros.replay.engine import find_inputs, replay_file
from piston_vib_ros.replay.inputs import InputAssembler, Rejected, Sample
from piston_vib_ros.replay.pipeline import DynamicsPipeline

CLASSES = {
    topics.JOINT_STATE_TOPIC: JointState,
    topics.ANGLE_TOPIC: Float64,
    topics.TORQUE_TOPIC: Float64,
    topics.PRESSURE_TOPIC: FluidPressure,
    topics.BATCH_TOPIC: Float64MultiArray,
}

NO_CYCLES = CycleSettings(resolution_deg=0.0)


def node_reference(
    path: Path, params=None, max_gap_s: float = 0.5, frame_id: str = topics.DEFAULT_FRAME_ID, model: str = "seed"
):
    """What DynamicsNode publishes for the inputs in `path`, fed in file order at their log time."""
    asm = InputAssembler(topics.DEFAULT_JOINT_NAME, max_gap_s)
    pipe = DynamicsPipeline(params or load_preset(), model, max_gap_s)
    handlers = {
        topics.JOINT_STATE_TOPIC: asm.joint_state,
        topics.ANGLE_TOPIC: asm.angle,
        topics.TORQUE_TOPIC: asm.torque,
        topics.PRESSURE_TOPIC: asm.pressure,
        topics.BATCH_TOPIC: asm.batch,
    }
    out: dict[str, list] = {}
    dropped: Counter[str] = Counter()
    with open_bag(path) as bag:
        for msg in bag.messages(log_time_order=False):
            suffix = next((s for s in handlers if msg.channel.topic.endswith("/" + s)), None)
            if suffix is None:
                continue
            try:
                samples = handlers[suffix](deserialize_message(msg.data, CLASSES[suffix]), msg.log_time)
            except Rejected:
                continue
            if samples is None:
                continue
            if isinstance(samples, Sample):  # the node's single-sample path (_solve_one)
                one = pipe.process_one(samples.stamp_ns, samples.theta_rad, samples.torque_n_m, samples.omega_rad_s,
                                       samples.pressure_pa)  # fmt: skip
                if isinstance(one, str):
                    dropped[one] += 1
                    continue
                if not math.isfinite(sum(one)):
                    dropped["output_non_finite"] += 1
                    pipe.reset()
                    continue
                msgs = SampleMessages(frame_id).fill(samples.stamp_ns, *one)
                for topic, m in zip(SAMPLE_TOPICS, msgs, strict=True):
                    out.setdefault("/" + topic, []).append(plain(m))
                continue
            res = pipe.process(samples.stamp_ns, samples.theta_rad, samples.torque_n_m, samples.omega_rad_s,
                               samples.pressure_pa)  # fmt: skip
            dropped.update(res.dropped)
            if not len(res):
                continue
            o = res.output
            if not all(
                np.isfinite(getattr(o, k)).all() for k in ("fx_n", "fy_n", "x_m", "y_m", "vx_m_per_s", "vy_m_per_s")
            ):
                dropped["output_non_finite"] += len(res)
                pipe.reset()
                continue
            if samples.source == "batch":
                out.setdefault("/" + topics.BATCH_OUT_TOPIC, []).append(
                    plain(batch_message(samples.t_column_s[res.index], o))
                )
                continue
            for i, stamp in enumerate(res.stamp_ns.tolist()):
                for topic, m in zip(SAMPLE_TOPICS, SampleMessages(frame_id).fill_row(stamp, o, i), strict=True):
                    out.setdefault("/" + topic, []).append(plain(m))
    dropped.update({k: v for k, v in asm.counters.items() if k != "stamped_on_arrival"})
    return out, dropped


def outputs_of(read: dict[str, list]) -> dict[str, list]:
    outs = {"/" + t for t in topics.OUTPUT_TOPICS}
    return {t: [m for _, m in v] for t, v in read.items() if t in outs}


@pytest.mark.parametrize("model", [m for m in MODELS if m != "secondary"])  # secondary: test_secondary_ros.py
def test_joint_state_run_equals_the_node_logic(tmp_path: Path, model: str) -> None:
    src, dst = tmp_path / "in.mcap", tmp_path / "out.mcap"
    write_joint_state_bag(src, 2000, rate_hz=5000, chunk_size=48 * 1024)
    report = replay_file(src, dst, load_preset(), model, cycles=NO_CYCLES)  # piston/cycle: test_cycles.py
    assert report.input_messages == report.accepted == 2000 and report.output_messages == 4 * 2000
    ref, dropped = node_reference(src, model=model)
    assert not dropped
    for reader in (read_rosbags, read_mcap_ros2):
        got = reader(dst)
        assert [m for _, m in got["/crank/joint_state"]] == [m for _, m in read_rosbags(src)["/crank/joint_state"]]
        outs = outputs_of(got)
        assert sorted(outs) == sorted(ref)
        for topic in ref:
            assert_messages_close(outs[topic], ref[topic])
    # each input record is followed by its four outputs, at the input's log time
    with open_bag(dst) as bag:
        order = [(m.channel.topic, m.log_time) for m in bag.messages(log_time_order=False)][:10]
    assert [t for t, _ in order[:5]] == ["/crank/joint_state", *("/" + t for t in SAMPLE_TOPICS)]
    assert len({lt for _, lt in order[:5]}) == 1


def js(stamp_ns: int, theta: float, torque: float, omega: float | None = 300.0, names=("crank",)) -> JointState:
    m = JointState()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    m.name = list(names)
    n = len(names)
    j = list(names).index("crank") if "crank" in names else 0
    m.position = [theta if k == j else 9.0 for k in range(n)]
    m.effort = [torque if k == j else -9.0 for k in range(n)]
    m.velocity = [] if omega is None else [omega if k == j else 1.0 for k in range(n)]
    return m


def batch(t0: float, n: int, with_pressure: bool = False, label: str | None = None) -> Float64MultiArray:
    fields = 5 if with_pressure else 4
    t = t0 + np.arange(n) * 1e-4
    cols = [t, (t * 300) % (2 * math.pi), np.full(n, 300.0), 30 * np.sin(t * 300)]
    if with_pressure:
        cols.append(np.full(n, 2e5))
    m = Float64MultiArray()
    lab = ",".join((*topics.BATCH_IN_FIELDS, "pressure_pa")[:fields]) if label is None else label
    m.layout.dim = [MultiArrayDimension(label="samples", size=n, stride=n * fields),
                    MultiArrayDimension(label=lab, size=fields, stride=fields)]  # fmt: skip
    m.data = np.column_stack(cols).reshape(-1).tolist()
    return m


def wire_bytes(msg) -> bytes:
    """CDR as a subscription receives it: serialize_message's buffer can end with up to 8 spare
    bytes per empty sequence (Fast CDR's size estimate); on the wire the data ends where it ends."""
    data = serialize_message(msg)
    type_name = f"{type(msg).__module__.split('.')[0]}/msg/{type(msg).__name__}"
    return data[: cdr.parse_layout(type_name, data).trimmed().size]


def mixed_recording(path: Path) -> None:
    """Every input kind and every rejection rule, with held values crossing chunk boundaries."""
    rng = np.random.default_rng(5)
    t = 1_700_000_000_000_000_000
    with BagWriter(path, chunk_size=2048) as w:
        ids = {s: w.add_channel("/bench/" + s, topics.INPUT_TOPICS[s]) for s in CLASSES}
        ids["other"] = w.add_channel("/bench/piston/displacement", topics.TYPE_VECTOR3_STAMPED)

        def put(suffix: str, msg, dt_ns: int = 1_000_000) -> None:
            nonlocal t
            t += dt_ns
            w.write(ids[suffix], wire_bytes(msg), t)

        put(topics.TORQUE_TOPIC, Float64(data=1.0))  # no angle yet: torque_without_angle
        for k in range(300):
            theta = (k * 0.05) % (2 * math.pi)
            kind = k % 10
            if kind == 0:
                put(topics.PRESSURE_TOPIC, FluidPressure(fluid_pressure=float(1e5 + k)))
            if kind == 1 and k % 30 == 1:
                put(topics.PRESSURE_TOPIC, FluidPressure(fluid_pressure=float("nan")))  # pressure_non_finite
            if k == 57:
                put(topics.JOINT_STATE_TOPIC, js(t, theta, 5.0, names=("other",)))  # joint_missing
            elif k == 58:
                bad = js(t, theta, 5.0)
                bad.effort = []
                put(topics.JOINT_STATE_TOPIC, bad)  # length_mismatch
            elif k == 59:
                put(topics.JOINT_STATE_TOPIC, js(0, theta, 5.0))  # stamped_on_arrival
            elif k == 61:
                put(topics.JOINT_STATE_TOPIC, js(t - 50_000_000, theta, 5.0))  # stamp_not_increasing
            elif k == 62:
                put(topics.JOINT_STATE_TOPIC, js(t, float("nan"), 5.0))  # non_finite
            elif k == 90:
                put(topics.JOINT_STATE_TOPIC, js(t + 900_000_000, theta, 5.0), dt_ns=900_000_000)  # gap, stale holds
            elif k in (120, 121):
                put(
                    topics.BATCH_TOPIC,
                    batch((t - 1_700_000_000_000_000_000) * 1e-9 + 1.7e9, 40, with_pressure=k == 121),
                )
                t += 5_000_000
            elif k == 122:
                put(topics.BATCH_TOPIC, batch(1.7e9 + 500.0, 10, label="t,a,b,c"))  # batch_layout
            elif kind in (2, 3):
                put(topics.ANGLE_TOPIC, Float64(data=theta))
                put(topics.TORQUE_TOPIC, Float64(data=float(rng.normal() * 20)))
            elif k % 7 == 0:
                put(topics.JOINT_STATE_TOPIC, js(t, theta, 3.0, omega=None, names=("x", "crank")))
            else:
                put(topics.JOINT_STATE_TOPIC, js(t, theta, float(rng.normal() * 30)))
            if k % 25 == 0:
                put("other", Vector3Stamped())  # not an input: not copied


def test_every_input_kind_and_rejection_equals_the_node_logic(tmp_path: Path) -> None:
    src, dst = tmp_path / "mixed.mcap", tmp_path / "out.mcap"
    mixed_recording(src)
    with open_bag(src) as bag:
        assert find_inputs(bag).namespace == "/bench"
    report = replay_file(src, dst, load_preset(), cycles=NO_CYCLES)
    ref, ref_dropped = node_reference(src)
    for reason in ("torque_without_angle", "pressure_non_finite", "joint_missing", "length_mismatch",
                   "stamp_not_increasing", "non_finite", "batch_layout"):  # fmt: skip
        assert ref_dropped[reason] > 0, reason  # the recording exercises every rule
    assert dict(report.dropped) == dict(ref_dropped)
    assert any("gap of" in e for e in report.events)
    got = read_rosbags(dst)
    assert "/bench/piston/displacement" not in {t for t in got if not got[t]} and len(
        got["/bench/piston/displacement"]
    ) == len(ref["/piston/displacement"])
    ref = {"/bench" + t: v for t, v in ref.items()}
    # the model's outputs; piston/markers (drawn from them) are test_markers.py's
    outs = {t: [m for _, m in v] for t, v in got.items() if "piston/" in t and not t.endswith(topics.MARKERS_TOPIC)}
    assert sorted(outs) == sorted(ref)
    for topic in ref:
        assert_messages_close(outs[topic], ref[topic])
    # inputs are copied byte for byte (a copy, not a re-serialisation: bytes may be compared)
    inputs = ["/bench/" + s for s in CLASSES]
    with open_bag(src) as a, open_bag(dst) as b:
        copied = [(m.channel.topic, m.log_time, m.data) for m in b.messages(inputs, log_time_order=False)]
        assert copied == [(m.channel.topic, m.log_time, m.data) for m in a.messages(inputs, log_time_order=False)]
    assert read_mcap_ros2(dst).keys() == got.keys()


def test_parameters_change_the_outputs(tmp_path: Path) -> None:
    src = tmp_path / "in.mcap"
    write_joint_state_bag(src, 2000)
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    assert run_cli("replay", str(src), "-o", str(a), "--quiet").returncode == 0
    proc = run_cli("replay", str(src), "-o", str(b), "--set", "clearance_m=0.0002", "--set", "oil_temperature_c=90")
    assert proc.returncode == 0, proc.stderr
    assert "2000 of 2000 samples solved" in proc.stdout
    xa = [m["vector"]["x"] for _, m in read_rosbags(a)["/piston/displacement"]]
    xb = [m["vector"]["x"] for _, m in read_rosbags(b)["/piston/displacement"]]
    assert len(xa) == len(xb) == 2000 and xa != xb
    ref, _ = node_reference(src, load_preset(clearance_m=0.0002, oil_temperature_c=90))
    assert_messages_close([m for _, m in read_rosbags(b)["/piston/displacement"]], ref["/piston/displacement"])


def test_zstd_output_and_plot(tmp_path: Path) -> None:
    src, dst = tmp_path / "in.mcap", tmp_path / "out.mcap"
    write_joint_state_bag(src, 6000, rate_hz=5000)
    assert run_cli("replay", str(src), "-o", str(dst), "--compression", "zstd", "--quiet").returncode == 0
    with open_bag(dst) as bag:
        assert bag.compressions() == ["zstd"]
    # 1.2 s at 3000 rpm: 29 complete piston/cycle messages; 36 piston/markers (30 Hz, the default)
    assert assert_valid_mcap(dst) == 6000 * 5 + 29 + 36
    proc = run_cli("plot", str(dst), "-o", str(tmp_path / "plots"))
    assert proc.returncode == 0, proc.stderr
    for name in ("out_time.png", "out_crank_angle.png"):
        png = tmp_path / "plots" / name
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    info = run_cli("info", str(dst))
    assert info.returncode == 0 and "/piston/wrench" in info.stdout and "5000.0" in info.stdout


@pytest.mark.parametrize("namespace", [None, "/other"])
def test_several_namespaces_need_a_choice(tmp_path: Path, namespace: str | None) -> None:
    src = tmp_path / "two.mcap"
    with BagWriter(src) as w:
        for ns in ("/a", "/b"):
            cid = w.add_channel(f"{ns}/crank/joint_state", topics.TYPE_JOINT_STATE)
            w.write(cid, serialize_message(js(10**9, 0.1, 1.0)), 10**9)
    args = ["replay", str(src), "-o", str(tmp_path / "o.mcap")] + (
        [] if namespace is None else ["--namespace", namespace]
    )
    proc = run_cli(*args)
    assert proc.returncode == 2 and "'/a', '/b'" in proc.stderr
    assert run_cli("replay", str(src), "-o", str(tmp_path / "o.mcap"), "--namespace", "b", "--quiet").returncode == 0
    namespaced = {"/b/crank/joint_state", *("/b/" + t for t in (*SAMPLE_TOPICS, topics.MARKERS_TOPIC))}
    assert set(read_rosbags(tmp_path / "o.mcap")) == namespaced


@pytest.mark.parametrize("where", ["read_only_folder", "under_read_only_folder", "under_a_file"])
def test_plot_into_a_folder_that_cannot_be_written(tmp_path: Path, where: str) -> None:
    """One line, exit 1, no traceback; sysfs is a folder that even root cannot write to."""
    from mcap_util import assert_one_line_error

    src, dst = tmp_path / "in.mcap", tmp_path / "out.mcap"
    write_joint_state_bag(src, 500, rate_hz=5000)
    assert run_cli("replay", str(src), "-o", str(dst), "--quiet").returncode == 0
    (tmp_path / "file").write_text("x")
    out = {"read_only_folder": "/sys/fs", "under_read_only_folder": "/sys/fs/plots", "under_a_file": "file/p"}[where]
    proc = run_cli("plot", str(dst), "-o", str(tmp_path / out) if where == "under_a_file" else out)
    assert_one_line_error(proc, "cannot write")
    assert proc.returncode == 1
    assert not list(Path("/sys/fs").glob("*.png")) and not list(Path("/sys/fs").glob(".*.part"))
    # a missing folder is created
    assert run_cli("plot", str(dst), "-o", str(tmp_path / "new" / "plots")).returncode == 0
    written = sorted(p.name for p in (tmp_path / "new" / "plots").iterdir())
    assert written == ["out_crank_angle.png", "out_cycles.png", "out_time.png"]
