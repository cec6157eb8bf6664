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
from piston_vib_ros.replay.inputs import NOTED, InputAssembler, Rejected
from piston_vib_ros.replay.pipeline import DynamicsPipeline
from piston_vib_ros.replay.pressure_pairing import DEFAULT_PAIRING, PairingSettings

CLASSES = {
    topics.JOINT_STATE_TOPIC: JointState,
    topics.ANGLE_TOPIC: Float64,
    topics.TORQUE_TOPIC: Float64,
    topics.PRESSURE_TOPIC: FluidPressure,
    topics.BATCH_TOPIC: Float64MultiArray,
}

NO_CYCLES = CycleSettings(resolution_deg=0.0)


def node_reference(
    path: Path,
    params=None,
    max_gap_s: float = 0.5,
    frame_id: str = topics.DEFAULT_FRAME_ID,
    model: str = "seed",
    pairing: PairingSettings = DEFAULT_PAIRING,
):
    """What DynamicsNode publishes for the inputs in `path`, fed in file order at their log time
    (`pairing`: its pressure_* settings); the samples still waiting for a pressure at the end
    are decided as once their wait is over (the node's timer)."""
    asm = InputAssembler(topics.DEFAULT_JOINT_NAME, max_gap_s, pairing)
    pipe = DynamicsPipeline(params or load_preset(), model, max_gap_s)
    handlers = asm.handlers()  # the node's wiring
    out: dict[str, list] = {}
    dropped: Counter[str] = Counter()

    def solve_singles(samples: list) -> None:
        for s in samples:
            one = pipe.process_one(s.stamp_ns, s.theta_rad, s.torque_n_m, s.omega_rad_s, s.pressure_pa)
            if isinstance(one, str):
                dropped[one] += 1
                continue
            if not math.isfinite(sum(one)):
                dropped["output_non_finite"] += 1
                pipe.reset()
                continue
            msgs = SampleMessages(frame_id).fill(s.stamp_ns, *one)
            for topic, m in zip(SAMPLE_TOPICS, msgs, strict=True):
                out.setdefault("/" + topic, []).append(plain(m))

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
            if isinstance(samples, list):  # the node's single-sample path (_solve_one), per ready sample
                solve_singles(samples)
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
    solve_singles(asm.finish())  # as replay at the end of the file
    dropped.update({k: v for k, v in asm.counters.items() if k not in NOTED})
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
    # pressure every ~10 messages, unstamped (stamped on arrival), too far apart to interpolate:
    # a tolerance of 2 ms pairs some JointState samples, leaves others unpaired, some decided by
    # a later pressure, others once their 3 ms wait is over, and the pairing's state crosses chunks
    pairing = PairingSettings(tolerance_s=0.002, max_gap_s=0.005, wait_s=0.003, max_waiting=4)
    report = replay_file(src, dst, load_preset(), cycles=NO_CYCLES, pairing=pairing)
    ref, ref_dropped = node_reference(src, pairing=pairing)
    for reason in ("torque_without_angle", "pressure_non_finite", "joint_missing", "length_mismatch",
                   "stamp_not_increasing", "non_finite", "batch_layout", "pressure_unpaired"):  # fmt: skip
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


PRESSURE_T0 = 1_700_000_000_000_000_000
TIGHT = PairingSettings(tolerance_s=0.0005, max_gap_s=0.0015, wait_s=0.05, max_waiting=100)  # a 1 kHz stream's


def pressure_trace(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(stamp [ns], theta [rad], torque [N m], pressure [Pa]) of a 1 kHz run."""
    rng = np.random.default_rng(19)
    stamps = PRESSURE_T0 + np.arange(n, dtype=np.int64) * 1_000_000
    theta = (np.arange(n) * 0.1) % (4 * math.pi)
    p = 1e5 + 4e6 * np.maximum(0.0, np.cos(theta / 2)) ** 8
    return stamps, theta, rng.normal(size=n) * 30, p


def pressure_recording(path: Path, order: str, n: int = 600, lose: frozenset[int] = frozenset()) -> None:
    """JointState at 1 kHz with its cylinder pressure stamped alike, logged `in_order` (the
    pressure just before its sample) or `shuffled` (each pressure logged up to 3.5 samples away
    from its sample, before or after, as two topics arrive under load; each topic in its own order); `lose`: sample
    indices whose pressure is not in the file."""
    rng = np.random.default_rng(19)
    stamps, theta, torque, pres = pressure_trace(n)
    events: list[tuple[float, str, object]] = []  # (position in the log, topic, message)
    shift = np.zeros(n) if order == "in_order" else rng.integers(-3, 4, n) + 0.5
    shift[:2] = 0.0
    where = np.sort(np.arange(n) - 0.25 + shift)  # one topic arrives in its own order
    for k in range(n):
        stamp = int(stamps[k])
        p = FluidPressure(fluid_pressure=float(pres[k]))
        p.header.stamp.sec, p.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
        if k not in lose:
            events.append((float(where[k]), topics.PRESSURE_TOPIC, p))
        events.append((float(k), topics.JOINT_STATE_TOPIC, js(stamp, float(theta[k]), float(torque[k]))))
    events.sort(key=lambda e: e[0])
    with BagWriter(path, chunk_size=4096) as w:  # small chunks: waiting samples cross chunk boundaries
        ids = {
            s: w.add_channel("/" + s, topics.INPUT_TOPICS[s]) for s in (topics.PRESSURE_TOPIC, topics.JOINT_STATE_TOPIC)
        }
        for i, (_, suffix, msg) in enumerate(events):
            w.write(ids[suffix], wire_bytes(msg), PRESSURE_T0 + 500_000 * i)


def by_stamp_reference(n: int, pressure_pa: np.ndarray | None) -> np.ndarray:
    """Fx, Fy of the run solved in one call with the given pressure per sample (no pairing at all)."""
    stamps, theta, torque, _ = pressure_trace(n)
    res = DynamicsPipeline(load_preset(), "seed", 0.5).process(stamps, theta, torque, np.full(n, 300.0), pressure_pa)
    assert len(res) == n
    return np.column_stack((res.output.fx_n, res.output.fy_n))


def forces(read: dict[str, list]) -> np.ndarray:
    return np.array([m["data"][:2] for m in outputs_of(read)["/piston/force"]])


def test_pressure_logged_out_of_order_pairs_by_stamp_as_in_order(tmp_path: Path) -> None:
    outs = {}
    for order in ("in_order", "shuffled"):
        src, dst = tmp_path / f"{order}.mcap", tmp_path / f"{order}.out.mcap"
        pressure_recording(src, order)
        report = replay_file(src, dst, load_preset(), cycles=NO_CYCLES)
        assert report.accepted == 600 and not report.dropped, (order, report.dropped)
        ref, ref_dropped = node_reference(src)  # the node, message by message, agrees
        assert not ref_dropped
        outs[order] = outputs_of(read_rosbags(dst))
        for topic in ref:
            assert_messages_close(outs[order][topic], ref[topic])
    # the shuffled file does have crank samples logged before their pressure, and after a later one
    seen: set[int] = set()
    early = late = 0
    latest: list[float] = []  # the pressure an arrival-order pairing would take
    held = math.nan
    with open_bag(tmp_path / "shuffled.mcap") as bag:
        for m in bag.messages(log_time_order=False):
            msg = deserialize_message(m.data, CLASSES[m.channel.topic[1:]])
            stamp = plain(msg)["header"]["stamp"]["nanosec"]
            if m.channel.topic.endswith(topics.PRESSURE_TOPIC):
                seen.add(stamp)
                held = msg.fluid_pressure
            else:
                early += stamp not in seen
                late += stamp + 1_000_000 in seen
                latest.append(held)
    assert early > 100 and late > 10, (early, late)  # 429 and 39: the latest pressure would be wrong
    assert sorted(outs["in_order"]) == sorted(outs["shuffled"])
    for topic, msgs in outs["in_order"].items():
        assert_messages_close(outs["shuffled"][topic], msgs)
    # both equal the run solved with each sample's own pressure; the arrival order's is far off
    got = forces(read_rosbags(tmp_path / "shuffled.out.mcap"))
    expected = by_stamp_reference(600, pressure_trace(600)[3])
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())
    by_arrival = by_stamp_reference(600, np.nan_to_num(np.array(latest), nan=1e5))
    assert np.abs(by_arrival - expected).max() > 100.0  # newtons
    # the pressure reaches the solution: without it, the axial force Fy differs
    src, dst = tmp_path / "none.mcap", tmp_path / "none.out.mcap"
    pressure_recording(src, "in_order", lose=frozenset(range(600)))
    replay_file(src, dst, load_preset(), cycles=NO_CYCLES)
    fy = [m["data"][1] for m in outputs_of(read_rosbags(dst))["/piston/force"]]
    assert len(fy) == 600 and fy != [m["data"][1] for m in outs["in_order"]["/piston/force"]]


def test_a_sample_whose_pressure_is_lost_is_counted_unpaired_not_solved_stale(tmp_path: Path) -> None:
    lose = frozenset({50, 51, 300, 599})
    src, dst = tmp_path / "lossy.mcap", tmp_path / "out.mcap"
    pressure_recording(src, "shuffled", lose=lose)
    report = replay_file(src, dst, load_preset(), cycles=NO_CYCLES, pairing=TIGHT)
    ref, ref_dropped = node_reference(src, pairing=TIGHT)
    assert dict(report.dropped) == dict(ref_dropped) == {"pressure_unpaired": len(lose)}
    assert report.accepted == 600 - len(lose)
    got = outputs_of(read_rosbags(dst))
    for topic in ref:
        assert_messages_close(got[topic], ref[topic])
    stamps = {
        (m["header"]["stamp"]["nanosec"] - PRESSURE_T0 % 1_000_000_000) // 1_000_000 for m in got["/piston/wrench"]
    }
    assert stamps.isdisjoint(lose) and len(stamps) == 600 - len(lose)
    # with the defaults (pressure_max_gap_s 0.1 s) the holes of one and two samples are
    # interpolated, and the last sample, 1 ms after the last pressure, takes that one
    report = replay_file(src, tmp_path / "default.mcap", load_preset(), cycles=NO_CYCLES)
    assert report.accepted == 600 and not report.dropped


def test_pressure_at_one_fortieth_of_the_crank_rate_is_interpolated_in_replay(tmp_path: Path) -> None:
    n = 400
    src, dst = tmp_path / "sparse.mcap", tmp_path / "out.mcap"
    pressure_recording(src, "shuffled", n=n, lose=frozenset(k for k in range(n) if k % 40))
    report = replay_file(src, dst, load_preset(), cycles=NO_CYCLES)
    assert report.accepted == n and not report.dropped
    stamps, _, _, pres = pressure_trace(n)
    known = np.arange(0, n, 40)
    expected = by_stamp_reference(n, np.interp(stamps - stamps[0], stamps[known] - stamps[0], pres[known]))
    # after the last pressure (sample 360) the samples take it (within pressure_tolerance_s, 50 ms)
    np.testing.assert_allclose(forces(read_rosbags(dst)), expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())


def random_recording(path: Path, seed: int, n: int = 400) -> None:
    """`n` input messages of every kind in random order with random faults (the bulk path and the
    message-by-message path must agree on any stream, not only on the scripted ones above):
    JointState valid or with a wrong joint, lengths that disagree, a zero stamp, a stamp back in
    time, NaN or absurd values, no velocity; angle/torque pairs and lone torques; pressures
    stamped near a sample, unstamped, NaN or negative; batches with and without pressure or with
    a bad layout; gaps and stale partners from a fraction of a millisecond to a second; chunks of a random size."""
    rng = np.random.default_rng(seed)
    t = PRESSURE_T0
    stamp = t
    with BagWriter(path, chunk_size=int(rng.integers(512, 16384))) as w:
        ids = {s: w.add_channel("/bench/" + s, topics.INPUT_TOPICS[s]) for s in CLASSES}
        for _ in range(n):
            t += int(
                rng.choice([200_000, 1_000_000, 3_000_000, 300_000_000, 900_000_000], p=[0.44, 0.44, 0.07, 0.03, 0.02])
            )
            stamp += int(rng.integers(200_000, 2_000_000))
            theta = float(rng.uniform(0.0, 4 * math.pi))
            torque = float(rng.normal() * 30)
            roll = rng.random()
            if roll < 0.45:
                fault = rng.random()
                if fault < 0.04:
                    msg = js(stamp, theta, torque, names=("other",))
                elif fault < 0.08:
                    msg = js(stamp, theta, torque)
                    msg.effort = []
                elif fault < 0.12:
                    msg = js(0, theta, torque)
                elif fault < 0.16:
                    msg = js(stamp - int(rng.integers(1, 50_000_000)), theta, torque)
                elif fault < 0.2:
                    msg = js(stamp, float(rng.choice([math.nan, math.inf, 1e20])), torque)
                elif fault < 0.23:
                    msg = js(stamp, theta, float(rng.choice([math.nan, 1e308])))
                elif fault < 0.3:
                    msg = js(stamp, theta, torque, omega=None, names=("x", "crank"))
                else:
                    msg = js(stamp, theta, torque)
                w.write(ids[topics.JOINT_STATE_TOPIC], wire_bytes(msg), t)
            elif roll < 0.6:
                if rng.random() < 0.8:
                    w.write(ids[topics.ANGLE_TOPIC], wire_bytes(Float64(data=theta)), t)
                    t += int(
                        rng.choice([rng.integers(1, 3_000_000), rng.integers(100_000_000, 700_000_000)], p=[0.9, 0.1])
                    )
                w.write(ids[topics.TORQUE_TOPIC], wire_bytes(Float64(data=torque)), t)
            elif roll < 0.95:
                value = float(rng.choice([1e5 + rng.uniform(0, 5e6), math.nan, -1e9], p=[0.9, 0.05, 0.05]))
                p = FluidPressure(fluid_pressure=value)
                if rng.random() < 0.8:  # stamped near the latest sample, before or after it
                    near = stamp + int(rng.integers(-3_000_000, 3_000_000))
                    p.header.stamp.sec, p.header.stamp.nanosec = divmod(near, 1_000_000_000)
                w.write(ids[topics.PRESSURE_TOPIC], wire_bytes(p), t)
            else:
                kind = rng.random()
                t0 = stamp * 1e-9 + 1e-3
                if kind < 0.2:
                    msg = batch(t0, int(rng.integers(1, 30)), label="t,a,b,c")
                else:
                    msg = batch(t0, int(rng.integers(1, 30)), with_pressure=kind > 0.6)
                stamp += int((msg.layout.dim[0].size + 1) * 1e5)
                w.write(ids[topics.BATCH_TOPIC], wire_bytes(msg), t)


@pytest.mark.parametrize("seed", range(6))
def test_random_input_streams_equal_the_node_logic(tmp_path: Path, seed: int) -> None:
    """replay's bulk assembly (bulk_inputs) against InputAssembler message by message, on random
    streams: the same samples solved, the same outputs, the same counts of every reason."""
    src, dst = tmp_path / "random.mcap", tmp_path / "out.mcap"
    random_recording(src, seed)
    pairing = (
        DEFAULT_PAIRING
        if seed % 2
        else PairingSettings(tolerance_s=0.001, max_gap_s=0.004, wait_s=0.002, max_waiting=3)
    )
    report = replay_file(src, dst, load_preset(), cycles=NO_CYCLES, pairing=pairing)
    ref, ref_dropped = node_reference(src, pairing=pairing)
    assert sum(ref_dropped.values()) > 0 and report.accepted > 50  # faults and solved samples both
    assert dict(report.dropped) == dict(ref_dropped)
    got = read_rosbags(dst)
    outs = {t: [m for _, m in v] for t, v in got.items() if "piston/" in t and not t.endswith(topics.MARKERS_TOPIC)}
    ref = {"/bench" + t: v for t, v in ref.items()}
    assert sorted(outs) == sorted(ref)
    for topic in ref:
        assert_messages_close(outs[topic], ref[topic])
