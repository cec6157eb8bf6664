"""`replay` of an engine recording (replay/engine_replay.py): every cylinder and the block, as an engine node.

The reference is the core's `EngineStream` fed the same crank, speed and measured pressures (the engine
node's own test, test/ros/nodes/test_engine_node.py, holds the node to the same reference); the output
files are read back by mcap-ros2-support and rosbags.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from mcap_util import assert_valid_mcap, read_mcap_ros2, read_rosbags, run_cli
from rclpy.serialization import serialize_message
from sensor_msgs.msg import FluidPressure, JointState

import piston_vib_core as pv
from piston_vib_core.engine.engine_stream import EngineStream
from piston_vib_ros import topics
from piston_vib_ros.bag import BagWriter
from piston_vib_ros.replay.engine import replay_file
from piston_vib_ros.replay.pressure_pairing import PairingSettings

T0 = 1_797_000_000 * 1_000_000_000
RPM = 1680.0
W = 2 * math.pi * RPM / 60
N = 240
PRESET = "lu2018_i4"


def crank(n: int = N, step_deg: float = 2.0) -> dict[str, np.ndarray]:
    dt_ns = round(math.radians(step_deg) / W * 1e9)
    stamps = T0 + np.arange(n, dtype=np.int64) * dt_ns
    t = (stamps - stamps[0]) * 1e-9
    # wrapped to one revolution, as an encoder gives it: replay unwraps it as the node does
    return {"stamp_ns": stamps, "t": t, "theta": np.mod(W * t, 2 * math.pi)}


def stamped(msg: object, stamp_ns: int) -> object:
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)  # type: ignore[attr-defined]
    return msg


def write_engine_recording(
    path: Path, data: dict[str, np.ndarray], measured: dict[int, np.ndarray], skip: frozenset[int] = frozenset()
) -> None:
    """Each sample's measured pressures (not sample `skip`'s of the first measured cylinder), then its
    JointState, 0.1 ms apart, in small chunks (samples wait for their pressures across chunk boundaries)."""
    t = T0
    with BagWriter(path, chunk_size=4096) as w:
        js = w.add_channel("/bench/" + topics.JOINT_STATE_TOPIC, topics.TYPE_JOINT_STATE)
        ps = {k: w.add_channel(f"/bench/{topics.cylinder_pressure_topic(k)}", topics.TYPE_FLUID_PRESSURE)
              for k in measured}  # fmt: skip
        first = min(measured) if measured else 0
        for i, stamp in enumerate(data["stamp_ns"].tolist()):
            for k, p in measured.items():
                if not (k == first and i in skip):
                    t += 100_000
                    w.write(ps[k], serialize_message(stamped(FluidPressure(fluid_pressure=float(p[i])), stamp)), t)
            msg = JointState(name=["crank"], position=[float(data["theta"][i])], effort=[0.0], velocity=[W])
            t += 100_000
            w.write(js, serialize_message(stamped(msg, stamp)), t)


def reference(data: dict[str, np.ndarray], measured: dict[int, np.ndarray], n: int = N):
    pressures = [measured.get(k) for k in range(1, 5)]
    return EngineStream(pv.load_preset(PRESET), "squeeze").process(
        data["t"], W * data["t"], np.zeros(n), np.full(n, W), pressures
    )


def close(actual: np.ndarray, expected: np.ndarray) -> None:
    np.testing.assert_allclose(actual, expected, rtol=1e-9, atol=1e-12 * max(1.0, float(np.abs(expected).max())))


def engine_table(messages: list) -> dict[str, np.ndarray]:
    width = len(topics.ENGINE_FORCES_FIELDS)
    assert all(m["layout"]["dim"][1]["label"] == topics.ENGINE_FORCES_LABEL for _, m in messages)
    table = np.concatenate([np.asarray(m["data"]).reshape(-1, width) for _, m in messages])
    return {name: table[:, k] for k, name in enumerate(topics.ENGINE_FORCES_FIELDS)}


def modelled(data: dict[str, np.ndarray]) -> list[np.ndarray]:
    return EngineStream(pv.load_preset(PRESET), "squeeze").cylinders.model_pressures_pa(W * data["t"])


def test_an_engine_recording_replays_every_cylinder_and_the_block_on_its_measured_pressures(tmp_path: Path) -> None:
    """cylinder_2 and cylinder_3 recorded 1.2 x their model, 1 and 4 modelled: every cylinder's outputs and
    the block's loads equal the core fed the same, read back by two independent readers."""
    data = crank()
    model = modelled(data)
    measured = {2: 1.2 * model[1], 3: 1.2 * model[2]}
    src, out = tmp_path / "engine.mcap", tmp_path / "replayed.mcap"
    write_engine_recording(src, data, measured)
    proc = run_cli("replay", str(src), "-o", str(out), "--preset", PRESET, "--model", "squeeze",
                   "--marker-rate-hz", "0")  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert f"{N} of {N} samples solved" in proc.stdout
    assert_valid_mcap(out)
    ref = reference(data, measured)
    for read in (read_mcap_ros2(out), read_rosbags(out)):
        for k in range(1, 5):
            prefix = f"/bench/{topics.cylinder_prefix(k)}"
            disp = read[prefix + topics.DISPLACEMENT_TOPIC]
            assert [m["header"]["stamp"]["sec"] * 10**9 + m["header"]["stamp"]["nanosec"] for _, m in disp] == (
                data["stamp_ns"].tolist()
            )
            close(np.array([m["vector"]["x"] for _, m in disp]), ref.cylinders[k - 1].x_m)
            force = read[prefix + topics.FORCE_TOPIC]
            close(np.array([m["data"][0] for _, m in force]), ref.cylinders[k - 1].fx_n)
        engine = read[f"/bench/{topics.ENGINE_FORCES_TOPIC}"]
        assert len(engine) == N  # one message per single sample, as the node
        got = engine_table(engine)
        np.testing.assert_array_equal(got["t_s"], data["stamp_ns"] * 1e-9)
        np.testing.assert_allclose(got["theta_rad"], np.mod(W * data["t"], 4 * math.pi), atol=1e-9)
        for name in ("F_shake_z_N", "M_shake_x_N_m", "T_reaction_N_m", "F_side_sum_N"):
            close(got[name], ref.engine[name])
        # the measured pressures were used: the block's torque differs from the all-model engine's
        plain = reference(data, {})
        assert np.abs(got["T_reaction_N_m"] - plain.engine["T_reaction_N_m"]).max() > 1.0
        # the inputs are copied as recorded; no single-cylinder topics are written
        assert len(read[f"/bench/{topics.cylinder_pressure_topic(2)}"]) == N
        assert f"/bench/{topics.FORCE_TOPIC}" not in read


def test_a_sample_one_cylinder_cannot_pair_is_dropped_for_the_whole_engine(tmp_path: Path) -> None:
    n, lost = 200, 100
    data = crank(n)
    model = modelled(data)
    src, out = tmp_path / "engine.mcap", tmp_path / "replayed.mcap"
    write_engine_recording(src, data, {1: model[0], 4: model[3]}, frozenset({lost}))
    strict = PairingSettings(tolerance_s=1e-6, max_gap_s=1e-6, wait_s=30.0)
    report = replay_file(src, out, pv.load_preset(PRESET), "squeeze", pairing=strict)
    assert (report.samples, report.accepted) == (n, n - 1)
    assert report.dropped == {f"{topics.cylinder_prefix(1)}pressure_unpaired": 1}
    read = read_mcap_ros2(out)
    stamps = engine_table(read[f"/bench/{topics.ENGINE_FORCES_TOPIC}"])["t_s"]
    assert stamps.size == n - 1 and data["stamp_ns"][lost] * 1e-9 not in stamps
    for k in range(1, 5):
        assert len(read[f"/bench/{topics.cylinder_prefix(k)}{topics.DISPLACEMENT_TOPIC}"]) == n - 1


def test_batches_give_each_cylinder_its_batch_and_the_block_its_rows(tmp_path: Path) -> None:
    """crank/batch of 60 rows: per cylinder one piston/batch per message, engine/forces one per message with
    its rows (t echoed), equal to the core; a batch with a pressure column is refused, as the node refuses it."""
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    data = crank()
    rows, fields = 60, list(topics.BATCH_IN_FIELDS)
    src, out = tmp_path / "batches.mcap", tmp_path / "replayed.mcap"
    with BagWriter(src) as w:
        cid = w.add_channel("/" + topics.BATCH_TOPIC, topics.TYPE_FLOAT64_MULTI_ARRAY)
        for b in range(N // rows):
            s = slice(b * rows, (b + 1) * rows)
            columns = {"t_s": data["t"][s], "theta_rad": data["theta"][s], "omega_rad_s": np.full(rows, W),
                       "torque_n_m": np.zeros(rows)}  # fmt: skip
            table = np.column_stack([columns[f] for f in fields])
            msg = Float64MultiArray(data=table.reshape(-1).tolist())
            msg.layout.dim = [
                MultiArrayDimension(label=topics.SAMPLES_LABEL, size=rows, stride=rows * len(fields)),
                MultiArrayDimension(label=",".join(fields), size=len(fields), stride=len(fields)),
            ]
            w.write(cid, serialize_message(msg), T0 + b * 10**7)
        with_pressure = list(topics.BATCH_IN_FIELDS_WITH_PRESSURE)
        msg = Float64MultiArray(data=[0.25, 0.0, W, 0.0, 1e5][: len(with_pressure)])
        msg.layout.dim = [
            MultiArrayDimension(label=topics.SAMPLES_LABEL, size=1, stride=len(with_pressure)),
            MultiArrayDimension(label=",".join(with_pressure), size=len(with_pressure), stride=len(with_pressure)),
        ]
        w.write(cid, serialize_message(msg), T0 + 10**9)
    report = replay_file(src, out, pv.load_preset(PRESET), "squeeze")
    assert report.accepted == N and report.dropped == {"engine_pressure_column": 1}
    ref = reference(data, {})
    read = read_rosbags(out)
    for k in range(1, 5):
        batches = read[f"/{topics.cylinder_prefix(k)}{topics.BATCH_OUT_TOPIC}"]
        assert len(batches) == N // rows
        table = np.concatenate([np.asarray(m["data"]).reshape(-1, len(topics.BATCH_OUT_FIELDS)) for _, m in batches])
        np.testing.assert_array_equal(table[:, 0], data["t"])
        close(table[:, topics.BATCH_OUT_FIELDS.index("x_m")], ref.cylinders[k - 1].x_m)
    engine = read[f"/{topics.ENGINE_FORCES_TOPIC}"]
    assert len(engine) == N // rows
    got = engine_table(engine)
    np.testing.assert_array_equal(got["t_s"], data["t"])
    close(got["T_reaction_N_m"], ref.engine["T_reaction_N_m"])


def test_piston_cycle_of_each_cylinder_starts_at_its_own_firing(tmp_path: Path) -> None:
    """Two engine cycles at 2 deg: each cylinder's piston/cycle tables, binned on its own cycle angle."""
    n = 720
    data = crank(n)
    src, out = tmp_path / "engine.mcap", tmp_path / "replayed.mcap"
    write_engine_recording(src, data, {})
    report = replay_file(src, out, pv.load_preset(PRESET), "squeeze")
    assert report.accepted == n
    read = read_mcap_ros2(out)
    ref = reference(data, {}, n)
    phase_deg = EngineStream(pv.load_preset(PRESET), "squeeze").cylinders.layout.firing_phase_deg
    t_abs = data["stamp_ns"] * 1e-9
    for k in range(1, 5):
        cycles = read[f"/bench/{topics.cylinder_prefix(k)}{topics.CYCLE_TOPIC}"]
        assert len(cycles) >= 1
        fields = cycles[0][1]["layout"]["dim"][1]["label"].split(",")
        table = np.asarray(cycles[0][1]["data"]).reshape(-1, len(fields))
        t_s, crank_deg = table[:, fields.index("t_s")], table[:, fields.index("crank_deg")]
        # bin 0 is this cylinder's own firing: its cycle angle theta - phi_k
        own_deg = np.mod(np.degrees(W * (t_s - t_abs[0])) - phase_deg[k - 1], 720.0)
        # (t_s of 1.8e9 s holds 0.24 us: 0.003 deg at this speed; the cylinders are 180 deg apart)
        np.testing.assert_allclose(np.mod(own_deg - crank_deg + 360.0, 720.0) - 360.0, 0.0, atol=0.01)
        # the values are this cylinder's outputs there (linear between its samples), not another's
        x = table[:, fields.index("x_m")]
        psi_bins = crank_deg + 720.0 * np.round((np.degrees(W * (t_s - t_abs[0])) - phase_deg[k - 1] - crank_deg) / 720)
        psi_samples = np.degrees(W * data["t"]) - phase_deg[k - 1]
        np.testing.assert_allclose(x, np.interp(psi_bins, psi_samples, ref.cylinders[k - 1].x_m), rtol=1e-9, atol=1e-15)


def test_an_engine_replay_refuses_samples_without_speed_and_says_so(tmp_path: Path) -> None:
    src = tmp_path / "no_speed.mcap"
    with BagWriter(src) as w:
        cid = w.add_channel("/" + topics.JOINT_STATE_TOPIC, topics.TYPE_JOINT_STATE)
        for i in range(10):
            msg = JointState(name=["crank"], position=[0.01 * i], effort=[0.0])
            w.write(cid, serialize_message(stamped(msg, T0 + i * 10**6)), T0 + i * 10**6)
    proc = run_cli("replay", str(src), "-o", str(tmp_path / "o.mcap"), "--preset", PRESET)
    assert proc.returncode == 1
    assert "no sample solved of 10 (engine_speed_missing 10)" in proc.stderr
    assert not (tmp_path / "o.mcap").exists()


@pytest.mark.parametrize(
    ("setting", "changed", "same"),
    [("cylinder_3.clearance_m=60e-6", 3, 1), ("heat_release_j=300", 1, None)],  # cylinder 1 fires at 0 deg
)
def test_an_engine_replay_takes_cylinder_overrides_and_its_combustion_settings(
    tmp_path: Path, setting: str, changed: int, same: int | None
) -> None:
    data = crank(60)
    src = tmp_path / "engine.mcap"
    write_engine_recording(src, data, {})
    base, other = tmp_path / "base.mcap", tmp_path / "changed.mcap"
    assert run_cli("replay", str(src), "-o", str(base), "--preset", PRESET, "--quiet").returncode == 0
    proc = run_cli("replay", str(src), "-o", str(other), "--preset", PRESET, "--quiet", "--set", setting)
    assert proc.returncode == 0, proc.stderr
    a, b = read_mcap_ros2(base), read_mcap_ros2(other)

    def x(read: dict, k: int) -> np.ndarray:
        return np.array(
            [m["vector"]["x"] for _, m in read[f"/bench/{topics.cylinder_prefix(k)}{topics.DISPLACEMENT_TOPIC}"]]
        )

    assert np.abs(x(a, changed) - x(b, changed)).max() > 1e-9  # the setting reached the cylinder
    if same is not None:
        np.testing.assert_array_equal(x(a, same), x(b, same))  # and only that one


def test_plot_of_a_replayed_engine_draws_each_cylinder_on_the_pressure_it_ran_on(tmp_path: Path) -> None:
    """cylinder_2/pressure recorded, cylinder 1 modelled: `piston-vib plot` says which each figure shows, and
    cylinder 2's crank-angle pressure is the recorded one at every sample."""
    from piston_vib_ros.bag import open_bag
    from piston_vib_ros.commands import plot

    data = crank()
    model = modelled(data)
    measured = {2: 1.2 * model[1]}
    src, out = tmp_path / "engine.mcap", tmp_path / "replayed.mcap"
    write_engine_recording(src, data, measured)
    assert run_cli("replay", str(src), "-o", str(out), "--preset", PRESET, "--quiet").returncode == 0
    proc = run_cli("plot", str(out), "--out", str(tmp_path / "plots"))
    assert proc.returncode == 0, proc.stderr
    notes: dict[str, str] = {}
    for line in proc.stdout.splitlines():
        if line.startswith("cylinder "):
            notes[line.split(":")[0]] = notes.get(line.split(":")[0], "") + line
    assert f"its recorded {topics.cylinder_pressure_topic(2)}" in notes["cylinder 2"]
    assert "its modelled pressure" in notes["cylinder 1"]
    with open_bag(out) as bag:
        space = plot._read_space(bag, "/bench/cylinder_2", plot_args(out), engine_of(bag, plot))
        np.testing.assert_allclose(space.inputs[2], measured[2], rtol=1e-12)
        space = plot._read_space(bag, "/bench/cylinder_1", plot_args(out), engine_of(bag, plot))
        np.testing.assert_allclose(space.inputs[2], model[0], rtol=1e-9)


def plot_args(path: Path) -> object:
    from types import SimpleNamespace

    return SimpleNamespace(file=path, cycle_offset_deg=0.0)


def engine_of(bag: object, plot: object) -> object:
    spaces = {f"/bench/cylinder_{k}" for k in range(1, 5)}
    return plot._engine_recording(bag, spaces, Path("replayed.mcap"))  # type: ignore[attr-defined]


def test_a_sample_still_waiting_at_the_end_of_the_file_is_decided_with_the_pressures_held(tmp_path: Path) -> None:
    """The last sample's cylinder-1 pressure never comes: at the end of the file it is paired with the nearest
    one held (0.2 ms before it, within the default tolerance), as the node's timer decides it once its wait is
    over; nothing is dropped and every cylinder writes it."""
    n = 50
    data = crank(n)
    model = modelled(data)
    src, out = tmp_path / "engine.mcap", tmp_path / "replayed.mcap"
    write_engine_recording(src, data, {1: model[0]}, frozenset({n - 1}))
    report = replay_file(src, out, pv.load_preset(PRESET), "squeeze", pairing=PairingSettings(wait_s=30.0))
    assert (report.samples, report.accepted, dict(report.dropped)) == (n, n, {})
    read = read_mcap_ros2(out)
    stamps = engine_table(read[f"/bench/{topics.ENGINE_FORCES_TOPIC}"])["t_s"]
    np.testing.assert_array_equal(stamps, data["stamp_ns"] * 1e-9)


def test_an_engine_recording_replayed_as_one_cylinder_says_its_pressures_are_not_read(tmp_path: Path) -> None:
    data = crank(20)
    src = tmp_path / "engine.mcap"
    write_engine_recording(src, data, {2: modelled(data)[1]})
    proc = run_cli("replay", str(src), "-o", str(tmp_path / "one.mcap"), "--preset", "lu2018")
    assert proc.returncode == 0, proc.stderr
    assert (
        f"event: /bench/{topics.cylinder_pressure_topic(2)} not read: one cylinder reads {topics.PRESSURE_TOPIC}"
        in proc.stdout
    )
