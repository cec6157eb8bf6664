"""piston-vib export: MDF4, CSV and MAT read back by asammdf, csv and scipy.io, value by value.

The recording is a live dynamics node's (its own recorder: inputs as received, outputs as
published, the parameters as metadata records, one more after a runtime change); a second,
synthetic file adds a type the bulk codec does not know (DiagnosticArray) and a namespace.
The expected values come from the MCAP file through an independent reader (mcap_ros2), with
the naming rules of docs/export.md written out here.
"""

from __future__ import annotations

import contextlib
import csv
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from _ros_harness import Harness
from mcap_util import assert_one_line_error, run_cli
from rclpy.parameter import Parameter
from sensor_msgs.msg import FluidPressure, JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from piston_vib_ros import topics

T0 = 1_797_000_000 * 1_000_000_000
MS = 1_000_000


def _joint_state(stamp: int, theta: float, omega: float, torque: float) -> JointState:
    msg = JointState(name=["crank"], position=[theta], velocity=[omega], effort=[torque])
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp), 1_000_000_000)
    return msg


def _batch(rows: np.ndarray) -> Float64MultiArray:
    msg = Float64MultiArray()
    msg.layout.dim = [
        MultiArrayDimension(label="samples", size=rows.shape[0], stride=rows.size),
        MultiArrayDimension(label=",".join(topics.BATCH_IN_FIELDS), size=rows.shape[1], stride=rows.shape[1]),
    ]
    msg.data = rows.ravel().tolist()
    return msg


@pytest.fixture
def live_recording(ros_context: object, ros_namespace: str, tmp_path: Path) -> Path:
    """A live node's recording: 120 JointState, a parameter change, 60 more, 2 batches, pressure."""
    path = tmp_path / "live.mcap"
    h = Harness(ros_context, ros_namespace, record_path=str(path))
    try:
        stamps = T0 + np.arange(200) * MS
        theta = np.mod(2 * math.pi * 25 * (stamps - T0) * 1e-9, 2 * math.pi)
        pub = h.publisher(topics.JOINT_STATE_TOPIC, JointState)
        ppub = h.publisher(topics.PRESSURE_TOPIC, FluidPressure)
        for k in range(120):
            if k % 40 == 0:
                p = FluidPressure(fluid_pressure=1e5 + 1e3 * k, variance=2.5)
                p.header.stamp.sec, p.header.stamp.nanosec = divmod(int(stamps[k]), 1_000_000_000)
                ppub.publish(p)
            pub.publish(_joint_state(stamps[k], theta[k], 157.0, 10 + 5 * math.sin(theta[k])))
        assert h.spin_until(lambda: len(h.outputs[topics.DISPLACEMENT_TOPIC]) == 120)
        h.node.set_parameters([Parameter("mass_lateral_kg", value=0.41)])
        for k in range(120, 180):
            pub.publish(_joint_state(stamps[k], theta[k], 157.0, 10 + 5 * math.sin(theta[k])))
        assert h.spin_until(lambda: len(h.outputs[topics.DISPLACEMENT_TOPIC]) == 180)
        bpub = h.publisher(topics.BATCH_TOPIC, Float64MultiArray)
        t = (T0 + 300 * MS) * 1e-9 + np.arange(60) * 1e-3
        rows = np.column_stack((t, np.mod(t * 157.0, 2 * math.pi), np.full(60, 157.0), np.linspace(5, 15, 60)))
        bpub.publish(_batch(rows[:30]))
        bpub.publish(_batch(rows[30:]))
        assert h.spin_until(lambda: len(h.outputs[topics.BATCH_OUT_TOPIC]) == 2)
    finally:
        h.close()
    return path


def _decoded(path: Path) -> dict[str, list[tuple[int, Any]]]:
    """topic -> [(log_time, message)] in file order, by mcap's reader and mcap_ros2's decoder."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out: dict[str, list[tuple[int, Any]]] = {}
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, ch, msg, dec in reader.iter_decoded_messages(log_time_order=False):
            out.setdefault(ch.topic, []).append((msg.log_time, dec))
    return out


def _stamp(m: Any) -> int:
    return int(m.header.stamp.sec) * 1_000_000_000 + int(m.header.stamp.nanosec)


def expected_tables(path: Path) -> dict[str, tuple[np.ndarray, dict[str, np.ndarray], dict[str, str]]]:
    """topic -> (time_ns per row, {column: values}, {column: unit}) as docs/export.md describes."""
    out = {}
    for topic, msgs in _decoded(path).items():
        rel = topic.rsplit("/", 2)[-2] + "/" + topic.rsplit("/", 1)[-1] if topic.count("/") > 1 else topic
        if rel == topics.MARKERS_TOPIC:  # the viewers' drawing: not exported unless named (docs/export.md)
            continue
        cols: dict[str, list[float]] = {}
        units: dict[str, str] = {}
        times: list[int] = []

        def put(name: str, unit: str, value: float, _cols: dict = cols, _units: dict = units) -> None:
            _cols.setdefault(name, []).append(float(value))
            _units[name] = unit

        for log, m in msgs:
            if rel == topics.JOINT_STATE_TOPIC:
                times.append(_stamp(m))
                put("theta_rad", "rad", m.position[0])
                put("omega_rad_s", "rad/s", m.velocity[0])
                put("torque_n_m", "N m", m.effort[0])
            elif rel == topics.PRESSURE_TOPIC:
                times.append(_stamp(m))
                put("pressure_pa", "Pa", m.fluid_pressure)
                put("variance_pa2", "Pa^2", m.variance)
            elif rel == topics.FORCE_TOPIC:
                times.append(log)
                put("Fx_N", "N", m.data[0])
                put("Fy_N", "N", m.data[1])
            elif rel == topics.WRENCH_TOPIC:
                times.append(_stamp(m))
                for name, v in zip(("Fx_N", "Fy_N", "Fz_N"), ("x", "y", "z"), strict=True):
                    put(name, "N", getattr(m.wrench.force, v))
                for name, v in zip(("Tx_N_m", "Ty_N_m", "Tz_N_m"), ("x", "y", "z"), strict=True):
                    put(name, "N m", getattr(m.wrench.torque, v))
            elif rel in (topics.DISPLACEMENT_TOPIC, topics.VELOCITY_TOPIC):
                times.append(_stamp(m))
                names = (
                    ("x_m", "y_m", "z_m")
                    if rel == topics.DISPLACEMENT_TOPIC
                    else ("vx_m_per_s", "vy_m_per_s", "vz_m_per_s")
                )
                for name, v in zip(names, ("x", "y", "z"), strict=True):
                    put(name, "m" if rel == topics.DISPLACEMENT_TOPIC else "m/s", getattr(m.vector, v))
            elif rel in (topics.BATCH_TOPIC, topics.BATCH_OUT_TOPIC, topics.CYCLE_TOPIC):  # rows by t_s
                fields = m.layout.dim[1].label.split(",")
                table = np.asarray(m.data).reshape(-1, len(fields))
                times += np.rint(table[:, fields.index("t_s")] * 1e9).astype(np.int64).tolist()
                unit = {"t_s": "s", "theta_rad": "rad", "omega_rad_s": "rad/s", "torque_n_m": "N m"}
                unit.update({"Fx_N": "N", "Fy_N": "N", "x_m": "m", "y_m": "m"})
                unit.update({"vx_m_per_s": "m/s", "vy_m_per_s": "m/s", "crank_deg": "deg"})
                for k, name in enumerate(fields):
                    for v in table[:, k]:
                        put(name, unit[name], v)
            elif topic == topics.DIAGNOSTICS_TOPIC:
                times.append(_stamp(m))
                row = {}
                for s in m.status:
                    row[f"{s.name}/level"] = float(s.level if isinstance(s.level, int) else s.level[0])
                    for kv in s.values:
                        with contextlib.suppress(ValueError):  # numeric values only
                            row[f"{s.name}/{kv.key}"] = float(kv.value)
                for name in [*cols, *(k for k in row if k not in cols)]:
                    cols.setdefault(name, [math.nan] * (len(times) - 1)).append(row.get(name, math.nan))
                    units[name] = ""
            else:
                raise AssertionError(f"no expectation for {topic}")
        out[topic] = (np.asarray(times, np.int64), {k: np.asarray(v) for k, v in cols.items()}, units)
    return out


def _start_ns(path: Path) -> int:
    from mcap.reader import make_reader

    with path.open("rb") as f:
        return int(make_reader(f).get_summary().statistics.message_start_time)


def assert_equal_floats(got: np.ndarray, want: np.ndarray, what: str) -> None:
    got, want = np.asarray(got, float), np.asarray(want, float)
    assert got.shape == want.shape, (what, got.shape, want.shape)
    same = (got == want) | (np.isnan(got) & np.isnan(want))
    assert same.all(), (what, int((~same).sum()), got[~same][:3], want[~same][:3])


def read_mdf(path: Path) -> dict[str, tuple[np.ndarray, dict[str, np.ndarray], dict[str, str]]]:
    from asammdf import MDF

    out = {}
    with MDF(path) as mdf:
        for i, group in enumerate(mdf.groups):
            topic = group.channel_group.acq_name
            cols, units, t = {}, {}, None
            for ch in group.channels[1:]:
                sig = mdf.get(ch.name, group=i)
                cols[ch.name], units[ch.name], t = sig.samples, sig.unit, sig.timestamps
            out[topic] = (t, cols, units)
    return out


def test_live_recording_exports_to_mdf4_csv_and_mat_value_by_value(live_recording: Path, tmp_path: Path) -> None:
    from asammdf import MDF

    want = expected_tables(live_recording)
    start = _start_ns(live_recording)
    outs = {fmt: tmp_path / f"run.{fmt}" for fmt in ("mf4", "csv", "mat")}
    for fmt, out in outs.items():
        proc = run_cli("export", str(live_recording), "-o", str(out), "--format", fmt)
        assert proc.returncode == 0, proc.stderr
        assert "parameters: 2 record(s)" in proc.stdout
        assert "no messages, not exported:" in proc.stdout and topics.ANGLE_TOPIC in proc.stdout
        assert "drawings for the viewers, not exported" in proc.stdout and topics.MARKERS_TOPIC in proc.stdout
    assert {t.rsplit("/", 2)[-2] + "/" + t.rsplit("/", 1)[-1] for t in want} == {
        topics.JOINT_STATE_TOPIC,
        topics.PRESSURE_TOPIC,
        topics.BATCH_TOPIC,
        *topics.OUTPUT_TOPICS,  # piston/cycle too: 180 samples at 25 rev/s complete one cycle
    }

    mdf = read_mdf(outs["mf4"])
    assert set(mdf) == set(want)
    for topic, (t_ns, cols, units) in want.items():
        t, got, got_units = mdf[topic]
        assert list(got) == list(cols), topic
        assert got_units == units, topic
        assert_equal_floats(t, (t_ns - start) * 1e-9, f"{topic} time")
        for name in cols:
            assert_equal_floats(got[name], cols[name], f"{topic} {name}")
    with MDF(outs["mf4"]) as m:
        assert m.header.abs_time == start
        import xml.etree.ElementTree as ET

        props = ET.fromstring(m.header.comment).find("common_properties")
        trees = {tree.get("name"): {e.get("name"): e.text for e in tree} for tree in props.iter("tree")}
    assert trees["parameters"]["model"] == "seed" and trees["parameters"]["source"] == "piston_dynamics"
    assert trees["parameters"]["mass_lateral_kg"] == "0.33" and trees["parameters_1"]["mass_lateral_kg"] == "0.41"
    assert int(trees["parameters_1"]["valid_from_ns"]) > int(trees["parameters"]["valid_from_ns"]) > 0

    for topic, (t_ns, cols, units) in want.items():
        key = topic.strip("/").replace("/", "_")
        with (outs["csv"] / f"{key}.csv").open(newline="") as f:
            rows = list(csv.reader(f))
        header = [f"{n} [{units[n]}]" if units[n] else n for n in cols]
        assert rows[0] == ["time [s]", "stamp_ns", *header], topic
        body = list(zip(*rows[1:], strict=True))
        assert [int(v) for v in body[1]] == t_ns.tolist(), topic
        assert_equal_floats(np.array(body[0], float), (t_ns - start) * 1e-9, f"csv {topic} time")
        for k, name in enumerate(cols):
            assert_equal_floats(np.array(body[2 + k], float), cols[name], f"csv {topic} {name}")
    params_yaml = (outs["csv"] / "parameters.yaml").read_text()
    from piston_vib_core.params import from_mapping
    from piston_vib_ros.settings import read_engine_params

    physical, node_only = read_engine_params(outs["csv"] / "parameters.yaml")  # as --params reads it
    assert from_mapping(physical).mass_lateral_kg == 0.33 and node_only["model"] == "seed"
    assert "changed at log time" in params_yaml and "mass_lateral_kg=0.41" in params_yaml

    import scipy.io

    mat = scipy.io.loadmat(outs["mat"], simplify_cells=True)
    structs = {v["topic"]: v for k, v in mat.items() if isinstance(v, dict) and "topic" in v}
    assert set(structs) == set(want)
    assert all(len(k) <= 63 for k in mat)
    for topic, (t_ns, cols, units) in want.items():
        st = structs[topic]
        assert np.asarray(st["stamp_ns"]).astype(np.int64).tolist() == t_ns.tolist()
        assert_equal_floats(st["time"], (t_ns - start) * 1e-9, f"mat {topic} time")
        for name in cols:
            assert_equal_floats(st[name], cols[name], f"mat {topic} {name}")
            assert st["units"][name] == units[name]
    assert mat["parameters"]["model"] == "seed" and mat["parameters"]["mass_lateral_kg"] == 0.33
    assert mat["run"]["start_ns"] == start


@pytest.fixture
def foreign_recording(tmp_path: Path) -> Path:
    """A DiagnosticArray topic (no bulk codec) and replayed outputs under a namespace."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rclpy.serialization import serialize_message

    from piston_vib_ros.bag import BagWriter
    from piston_vib_ros.demo.synthetic import write_joint_state_bag

    crank = tmp_path / "crank.mcap"
    write_joint_state_bag(crank, 3000, rate_hz=1000.0, namespace="/bench1")
    replayed = tmp_path / "replayed.mcap"
    assert run_cli("replay", str(crank), "-o", str(replayed), "--quiet").returncode == 0
    path = tmp_path / "mixed.mcap"
    from piston_vib_ros.bag import open_bag

    with open_bag(replayed) as src, BagWriter(path) as w:
        ids = {cid: w.add_channel(info.topic, info.type_name) for cid, info in src.channels.items()}
        w.add_metadata("piston_vib.params", src.metadata["piston_vib.params"])
        for msg in src.messages():
            w.write(ids[msg.channel.id], msg.data, msg.log_time)
        diag = w.add_channel(topics.DIAGNOSTICS_TOPIC, topics.TYPE_DIAGNOSTIC_ARRAY)
        for k in range(4):
            status = DiagnosticStatus(name="/bench1/piston_dynamics: dynamics", level=b"\x01" if k == 2 else b"\x00")
            values = [KeyValue(key="samples_accepted", value=str(1000 * k)), KeyValue(key="model", value="seed")]
            if k >= 1:  # a counter that appears later: NaN before it
                values.append(KeyValue(key="dropped.non_finite", value=str(k)))
            status.values = values
            msg = DiagnosticArray(status=[status])
            msg.header.stamp.sec, msg.header.stamp.nanosec = 1_700_000_000 + k, 0
            w.write(diag, serialize_message(msg), 1_700_000_000_000_000_000 + k * 1_000_000_000)
    return path


@pytest.mark.slow
def test_foreign_types_and_namespaces_export_value_by_value(foreign_recording: Path, tmp_path: Path) -> None:
    want = expected_tables(foreign_recording)
    start = _start_ns(foreign_recording)
    diag = want[topics.DIAGNOSTICS_TOPIC][1]
    assert np.isnan(diag["/bench1/piston_dynamics: dynamics/dropped.non_finite"][0])
    out = tmp_path / "mixed.mf4"
    chosen = ["/diagnostics", "bench1/piston/wrench", "/bench1/crank/joint_state"]
    proc = run_cli("export", str(foreign_recording), "-o", str(out), "--topics", *chosen)
    assert proc.returncode == 0, proc.stderr
    assert "parameters: 1 record(s)" in proc.stdout  # replay's
    mdf = read_mdf(out)
    assert set(mdf) == {"/diagnostics", "/bench1/piston/wrench", "/bench1/crank/joint_state"}
    for topic in mdf:
        t_ns, cols, units = want[topic]
        t, got, got_units = mdf[topic]
        assert list(got) == list(cols) and got_units == units
        assert_equal_floats(t, (t_ns - start) * 1e-9, f"{topic} time")
        for name in cols:
            assert_equal_floats(got[name], cols[name], f"{topic} {name}")


@pytest.mark.slow
def test_bad_requests_are_one_line_and_leave_nothing(foreign_recording: Path, tmp_path: Path) -> None:
    out = tmp_path / "x.mf4"
    proc = run_cli("export", str(foreign_recording), "-o", str(out), "--topics", "piston/nope")
    assert proc.returncode == 2
    assert_one_line_error(proc, "no topic 'piston/nope'", "/bench1/piston/wrench")
    broken = tmp_path / "broken.mcap"
    data = foreign_recording.read_bytes()
    broken.write_bytes(data[: len(data) * 9 // 10])  # cut inside the last chunk: no footer
    proc = run_cli("export", str(broken), "-o", str(out))
    assert proc.returncode == 2
    assert_one_line_error(proc, "readable with --recover")
    assert_one_line_error(run_cli("export", str(foreign_recording), "-o", str(tmp_path / "x.xlsx")), "--format")
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    proc = run_cli("export", str(foreign_recording), "-o", str(blocker / "x.mat"))
    assert proc.returncode == 1
    assert_one_line_error(proc, "cannot write")
    blocker.unlink()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["broken.mcap", "crank.mcap", "mixed.mcap", "replayed.mcap"]
    recovered = run_cli("export", str(broken), "-o", str(tmp_path / "new" / "r.mf4"), "--recover")
    assert recovered.returncode == 0, recovered.stderr  # the complete chunks; the folder is created
    rows = {t: v[0].size for t, v in read_mdf(tmp_path / "new" / "r.mf4").items()}
    assert 0 < sum(rows.values()) < sum(len(v[0]) for v in expected_tables(foreign_recording).values())


_RSS_CHILD = """
import re, sys
import asammdf, mcap.reader, mcap_ros2.decoder, yaml  # imports are not the export's memory
from piston_vib_ros.export.exporter import export_file

def status(key):
    with open("/proc/self/status") as f:
        return int(re.search(key + r":\\s+(\\d+) kB", f.read())[1])

with open("/proc/self/clear_refs", "w") as f:
    f.write("5")  # reset the peak (VmHWM) to the current RSS
before = status("VmRSS")
export_file(sys.argv[1], sys.argv[2], sys.argv[3])
print(status("VmHWM") - before)
"""


def _peak_growth_kib(src: Path, out: Path, fmt: str) -> int:
    """Peak RSS an export adds [KiB], in a fresh interpreter with its imports done."""
    import subprocess
    import sys

    proc = subprocess.run(
        [sys.executable, "-c", _RSS_CHILD, str(src), str(out), fmt],
        capture_output=True, text=True, timeout=300, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    return int(proc.stdout.split()[-1])


@pytest.fixture(scope="module")
def long_recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A replayed run of 200 k JointState samples: 1 M messages (without the cycle topic)."""
    from piston_vib_ros.demo.synthetic import write_joint_state_bag

    folder = tmp_path_factory.mktemp("long")
    write_joint_state_bag(folder / "crank.mcap", 200_000)
    proc = run_cli(
        "replay", str(folder / "crank.mcap"), "-o", str(folder / "run.mcap"), "--quiet", "--cycle-resolution-deg", "0"
    )
    assert proc.returncode == 0, proc.stderr
    return folder / "run.mcap"


@pytest.mark.parametrize("fmt", ["mf4", "mat", "csv"])
@pytest.mark.slow
def test_memory_stays_bounded_by_a_chunk(long_recording: Path, tmp_path: Path, fmt: str) -> None:
    """1 M messages hold 44 MB of values (time, stamp and 17 value columns); an export that held
    them at once would add that much RSS or more. One chunk (768 KiB of messages) at a time adds
    about 6 MiB (csv, mat) to 11 MiB (mf4: asammdf's blocks), whatever the file's length
    (bench/export_throughput.py measures 1 M and the time)."""
    growth = _peak_growth_kib(long_recording, tmp_path / ("out" if fmt == "csv" else f"out.{fmt}"), fmt)
    assert growth < 25_000, f"{fmt}: peak RSS grew by {growth} KiB"


@pytest.mark.slow
def test_node_core_and_cli_never_load_the_bench_format_libraries() -> None:
    import subprocess
    import sys

    code = (
        "import sys; import piston_vib_core, piston_vib_ros.nodes.dynamics, piston_vib_ros.replay.engine, "
        "piston_vib_ros.export, piston_vib_ros.export.exporter, piston_vib_ros.replay.measurement, piston_vib_ros.cli; "
        "piston_vib_ros.cli.build_parser(); "
        "print(sorted(m for m in ('asammdf', 'pandas', 'pythonfmu', 'fmpy') if m in sys.modules))"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"
