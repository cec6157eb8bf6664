"""The secondary model on the ROS graph and in the tools: node topics and counters, a runtime switch, and a
recording's replay, plot and export (docs/secondary.md; topics.py has the layouts).

The node runs moto_127cc on a coarse film grid (9 x 13 nodes per pad: the ROS path is under test, the film
has its own tests) fed two 720 deg cycles of JointState at 2 deg steps, 3000 rpm, torque from the preset's
cylinder pressure: one slap and one complete cycle block (-360..360 deg) in that span.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from _ros_harness import Harness
from mcap_util import read_mcap_ros2, read_rosbags, run_cli
from rcl_interfaces.msg import ParameterType
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from piston_vib_core.engine.cylinder_pressure import CylinderPressureModel
from piston_vib_core.engine.piston_forces import CrankTrainModel, torque_from_pressure
from piston_vib_core.models.secondary.stream import STEP_OUTPUTS
from piston_vib_core.params_files import load_preset
from piston_vib_core.stream import make_stream
from piston_vib_ros import topics
from piston_vib_ros.nodes import ros_params
from piston_vib_ros.replay.secondary_outputs import parse_cycle_crossings, parse_cycle_summary

pytestmark = [pytest.mark.ros, pytest.mark.slow]

CHANGES = {"grid_circumferential": 9, "grid_axial": 13}
STEP_DEG, RPM = 2.0, 3000.0
N = round(2 * 720 / STEP_DEG)
T0_NS = 1_700_000_000_000_000_000


def params() -> Any:
    return load_preset("moto_127cc", **CHANGES)


def samples() -> dict[str, np.ndarray]:
    p = params()
    omega = RPM * 2 * math.pi / 60
    theta = math.radians(-360.0) + np.radians(STEP_DEG) * np.arange(N)
    stamp = T0_NS + np.rint((theta - theta[0]) / omega * 1e9).astype(np.int64)
    pressure = CylinderPressureModel(p.cylinder_params()).pressure_pa(theta)
    torque = torque_from_pressure(CrankTrainModel.from_params(p), theta, omega, pressure)
    return {"stamp_ns": stamp, "theta": theta, "omega": np.full(N, omega), "torque": torque}


def offline() -> tuple[np.ndarray, list[dict[str, Any]], list[dict[str, Any]]]:
    """The core on the same samples, the node's way (step per sample): rows, blocks, events."""
    s = samples()
    stream = make_stream(params(), "secondary")
    rows = []
    for k in range(N):
        t = (int(s["stamp_ns"][k]) - T0_NS) * 1e-9
        stream.step(t, float(s["theta"][k]), float(s["torque"][k]), float(s["omega"][k]))  # type: ignore[attr-defined]
        rows.append(stream.last_outputs)  # type: ignore[attr-defined]
    return np.asarray(rows), stream.pop_cycle_summaries(), stream.pop_events()  # type: ignore[attr-defined]


def overrides(**extra: Any) -> dict[str, Any]:
    values = {name: ros_params.to_ros_value(name, v) for name, v in params().to_dict().items()}
    values.pop("skirt_profile_table")  # [] is null: the declared default
    return {**values, **extra}


@pytest.fixture
def secondary_node(ros_context: object, ros_namespace: str, tmp_path: Path) -> Iterator[Harness]:
    h = Harness(ros_context, ros_namespace, model="secondary", record_path=str(tmp_path / "live.mcap"), **overrides())
    subs = []
    for topic in topics.SECONDARY_MODEL_TOPICS:
        subs.append(h.probe.create_subscription(Float64MultiArray, topic, h._store(topic), 1000))
    yield h
    h.close()


def _publish_all(h: Harness) -> None:
    s = samples()
    pub = h.publisher(topics.JOINT_STATE_TOPIC, JointState)
    for sub in h.probe.subscriptions:  # the secondary topics matched too
        h.spin_until(lambda sub=sub: sub.get_publisher_count() >= 1)
    msg = JointState()
    msg.name = ["crank"]
    for k in range(N):
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(s["stamp_ns"][k]), 1_000_000_000)
        msg.position, msg.velocity, msg.effort = [float(s["theta"][k])], [float(s["omega"][k])], [float(s["torque"][k])]
        pub.publish(msg)
        h.executor.spin_once(timeout_sec=0)


def test_node_publishes_the_secondary_topics_and_counts_slaps(secondary_node: Harness, tmp_path: Path) -> None:
    h = secondary_node
    _publish_all(h)
    assert h.spin_until(lambda: len(h.outputs[topics.SECONDARY_TOPIC]) >= N, 60.0)
    assert h.spin_until(lambda: len(h.outputs[topics.CYCLE_SUMMARY_TOPIC]) >= 1, 10.0)
    rows_ref, blocks_ref, events_ref = offline()
    msgs = h.outputs[topics.SECONDARY_TOPIC]
    assert all(m.layout.dim[1].label == topics.SECONDARY_LABEL and m.layout.dim[0].size == 1 for m in msgs)
    got = np.array([list(m.data) for m in msgs])
    np.testing.assert_allclose(got[:, 0], samples()["stamp_ns"] * 1e-9, rtol=0, atol=1e-6)
    np.testing.assert_allclose(got[:, 1:], rows_ref, rtol=1e-9, atol=1e-12 * np.abs(rows_ref).max())
    assert ("t_s", *STEP_OUTPUTS) == topics.SECONDARY_FIELDS  # one list (core_types), with the stamp first
    # one complete cycle block (-360 .. 360 deg), with the core's events
    assert len(blocks_ref) == 1 and len(events_ref) >= 1
    (summary_msg,) = h.outputs[topics.CYCLE_SUMMARY_TOPIC]
    dims = summary_msg.layout.dim
    summary, events = parse_cycle_summary([d.label for d in dims], [d.size for d in dims], summary_msg.data)
    block = blocks_ref[0]
    assert summary["slap_count"] == len(block["slap_events"]) == len(events) and summary["complete"] == 1.0
    assert summary["fmep_pa"] == pytest.approx(block["fmep_pa"], rel=1e-9)
    assert summary["min_film_m"] == pytest.approx(block["min_film_m"], rel=1e-9)
    assert summary["t_s"] == pytest.approx(T0_NS * 1e-9 + block["end_t_s"], abs=1e-6)
    assert [e["crank_deg"] for e in events] == [e["crank_deg"] for e in block["slap_events"]]
    assert summary["friction_loss_pin_j"] == block["friction_loss_pin_j"]
    crossings = parse_cycle_crossings([d.label for d in dims], [d.size for d in dims], summary_msg.data)
    assert len(crossings) == len(block["crossings"]) >= len(events)  # every crossing, impact or not
    for got_c, want_c in zip(crossings, block["crossings"], strict=True):
        assert got_c["crank_deg"] == want_c["crank_deg"] and got_c["impact"] == float(want_c["impact"])
        assert got_c["peak_kinetic_energy_j"] == want_c["peak_kinetic_energy_j"]
        assert got_c["end"] == (1.0 if want_c["end"] == "top" else -1.0)
    # /diagnostics counts what the stream found; nothing dropped
    want = {"slap_events": len(events_ref), "cycle_summaries": 1, "samples_solved": N}
    assert h.diag_at_least(want), h.diagnostics
    assert {k: int(h.diagnostics[k]) for k in want} == want
    assert h.diagnostics["dropped_total"] == "0" and h.diagnostics["model"] == "secondary"
    # piston/cycle: the cycle from 0 to 720 deg, with the secondary's outputs as columns
    (cycle,) = h.outputs[topics.CYCLE_TOPIC]
    fields = cycle.layout.dim[1].label.split(",")
    assert fields[: len(topics.CYCLE_FIELDS)] == list(topics.CYCLE_FIELDS)
    assert sorted(fields[len(topics.CYCLE_FIELDS) :]) == sorted(topics.SECONDARY_FIELDS[1:])
    assert np.isfinite(np.asarray(cycle.data)).all()


def test_runtime_switch_to_secondary_is_validated_by_the_model(ros_context: object, ros_namespace: str) -> None:
    h = Harness(ros_context, ros_namespace, **overrides())
    try:
        assert h.node.pipeline.model == "seed"
        # a pin below the skirt: every value in range, but not a secondary model's geometry
        res = h.node.set_parameters_atomically(
            [Parameter("skirt_top_from_pin_m", value=0.05), Parameter("model", value="secondary")]
        )
        assert not res.successful and "skirt_top_from_pin_m=0.05" in res.reason and "on the skirt" in res.reason
        assert h.node.pipeline.model == "seed" and h.node.get_parameter("skirt_top_from_pin_m").value == 0.012
        (ok,) = h.node.set_parameters([Parameter("model", value="secondary")])
        assert ok.successful and h.node.pipeline.model == "secondary" and h.counter("solver_restarts") == 1
        # the profile table as a flat double array; a ragged one is the core's reason
        bad = h.node.set_parameters([Parameter("skirt_profile_table", Parameter.Type.DOUBLE_ARRAY, [0.0, 1e-5, 0.03])])
        assert not bad[0].successful and "even length" in bad[0].reason
        good = h.node.set_parameters(
            [Parameter("skirt_profile_table", Parameter.Type.DOUBLE_ARRAY, [0.0, 2e-5, 0.03, 0.0])]
        )
        assert good[0].successful and h.node.params.skirt_profile_table == ((0.0, 2e-5), (0.03, 0.0))
        assert h.node.describe_parameter("film_solver").type == ParameterType.PARAMETER_STRING
        assert h.node.describe_parameter("tilt_locked").type == ParameterType.PARAMETER_BOOL
    finally:
        h.close()


def test_recording_replays_plots_and_exports(secondary_node: Harness, tmp_path: Path) -> None:
    h = secondary_node
    _publish_all(h)
    assert h.spin_until(lambda: len(h.outputs[topics.SECONDARY_TOPIC]) >= N, 60.0)
    h.node.close()  # finalise the recording
    live = tmp_path / "live.mcap"
    ns = h.namespace
    recorded = read_rosbags(live)
    assert (
        len(recorded[f"{ns}/{topics.SECONDARY_TOPIC}"]) == N
        and len(recorded[f"{ns}/{topics.CYCLE_SUMMARY_TOPIC}"]) == 1
    )
    # replay with the same parameters gives the same secondary outputs and block
    pfile = tmp_path / "params.yaml"
    pfile.write_text(yaml.safe_dump({k: v for k, v in params().to_dict().items()}))
    out = tmp_path / "replayed.mcap"
    proc = run_cli("replay", str(live), "-o", str(out), "--params", str(pfile), "--model", "secondary", "--quiet")
    assert proc.returncode == 0, proc.stderr
    for reader in (read_rosbags, read_mcap_ros2):
        got = reader(out)
        live_rows = np.array([list(m["data"]) for _, m in recorded[f"{ns}/{topics.SECONDARY_TOPIC}"]])
        rows = np.array([list(m["data"]) for _, m in got[f"{ns}/{topics.SECONDARY_TOPIC}"]])
        np.testing.assert_allclose(rows, live_rows, rtol=1e-9, atol=1e-12 * np.abs(live_rows).max())
        (summary,) = [m for _, m in got[f"{ns}/{topics.CYCLE_SUMMARY_TOPIC}"]]
        ((_, live_summary),) = recorded[f"{ns}/{topics.CYCLE_SUMMARY_TOPIC}"]
        np.testing.assert_allclose(np.asarray(summary["data"]), np.asarray(live_summary["data"]), rtol=1e-9, atol=1e-15)
    # plot: the secondary figure of the last complete cycle
    proc = run_cli("plot", str(out), "-o", str(tmp_path / "plots"))
    assert proc.returncode == 0, proc.stderr
    figure = tmp_path / "plots" / "replayed_secondary.png"
    assert figure.is_file() and figure.stat().st_size > 20_000
    # export: the rows of both topics with units from their names
    proc = run_cli("export", str(out), "-o", str(tmp_path / "csv"), "--format", "csv")
    assert proc.returncode == 0, proc.stderr
    csvs = {p.name: p for p in (tmp_path / "csv").glob("*.csv")}
    sec = next(p for n, p in csvs.items() if n.endswith("piston_secondary.csv"))
    head = sec.read_text().splitlines()[:2]
    assert "e_top_m [m]" in head[0] and "F_film_N [N]" in head[0] and "P_friction_W [W]" in head[0], head[0]
    assert len(sec.read_text().splitlines()) >= N + 1
    summ = next(p for n, p in csvs.items() if n.endswith("piston_cycle_summary.csv"))
    text = summ.read_text().splitlines()
    assert "fmep_pa [Pa]" in text[0] and "slap_count" in text[0] and len(text) >= 2


def test_cli_solve_secondary_periodic_writes_its_columns_block_and_figure(
    tmp_path: Path, subprocess_env: dict[str, str]
) -> None:
    import csv
    import subprocess
    import sys

    exe = Path(sys.prefix) / "bin" / "piston-vib"
    args = ["solve", "--preset", "moto_127cc", "--model", "secondary", "--method", "periodic", "--samples", "720"]
    sets = [x for k, v in CHANGES.items() for x in ("--set", f"{k}={v}")]
    res = subprocess.run([str(exe), *args, *sets, "--out", str(tmp_path)], capture_output=True, text=True,
                         env=subprocess_env, timeout=300, check=False)  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert "secondary/periodic" in res.stdout and "slap event" in res.stdout
    with open(tmp_path / "solution.csv") as fh:
        rows = list(csv.reader(fh))
    header = rows[0]
    assert header[:6] == ["t_s", "theta_rad", "Fx_N", "Fy_N", "x_m", "y_m"]
    for name in ("e_top_m", "e_bottom_m", "tilt_rad", "h_min_m", "F_film_N", "M_film_N_m", "F_contact_N",
                 "F_friction_N", "P_friction_W"):  # fmt: skip
        assert name in header, name
    assert len(rows) == 721 and np.isfinite(np.array(rows[1:], dtype=float)).all()
    summary = json.loads((tmp_path / "summary.json").read_text())
    cycle = summary["cycle"]
    for key in ("slap_events", "transverse_kinetic_energy_j", "friction_loss_j", "fmep_pa", "min_film_m",
                "min_film_crank_deg", "max_contact_pressure_pa", "max_tilt_rad", "cycles_used"):  # fmt: skip
        assert key in cycle, key
    assert cycle["cycles_used"] == summary["periodic"]["cycles"] and summary["periodic"]["converged"]
    assert summary["periodic"]["change"] <= summary["params"]["periodic_tol_ratio"]
    for ev in cycle["slap_events"]:
        assert {"crank_deg", "end", "side", "impact_velocity_m_per_s", "kinetic_energy_j"} <= set(ev)
    assert summary["kpis"]["fmep_pa"] == cycle["fmep_pa"] > 0
    png = (tmp_path / "solution.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    # bad geometry and a step excitation: one line, exit 2
    for extra, fragment in (
        (["--set", "skirt_top_from_pin_m=0.05"], "skirt_top_from_pin_m=0.05"),
        (["--set", "surface_roughness_m=-1e-6"], "surface_roughness_m=-1e-06"),
        (["--set", "skirt_arc_rad=3.2"], "skirt_arc_rad=3.2"),
        (["--excitation", "step"], "engine excitation only"),
    ):
        bad = subprocess.run([str(exe), *args, *extra, "--out", str(tmp_path / "bad")], capture_output=True,
                             text=True, env=subprocess_env, timeout=120, check=False)  # fmt: skip
        lines = bad.stderr.strip().splitlines()
        assert bad.returncode == 2 and len(lines) == 1 and fragment in lines[0], bad.stderr


@pytest.mark.timeout(900)
def test_a_tiny_secondary_sweep(tmp_path: Path, subprocess_env: dict[str, str]) -> None:
    from sweep_util import environ, read_table, run_sweep, write_spec

    from piston_vib_core.results.kpis import MODEL_KPIS

    spec = {"preset": "moto_127cc", "model": "secondary", "method": "periodic", "samples": 360,
            "set": {**CHANGES, "max_cycles": 6}, "vary": {"clearance_m": [22e-6, 30e-6]}}  # fmt: skip
    out = tmp_path / "out"
    # two periodic secondary cases, each worker compiling or loading the kernels: minutes on a loaded
    # machine, so the deadline is for a hang, not a speed
    res = run_sweep(write_spec(tmp_path, spec), out, "--workers", "2", env=environ(subprocess_env), timeout_s=600)
    assert res.returncode == 0, res.stderr
    header, rows = read_table(out / "results.csv")
    assert header == ["case", "key", "clearance_m", *MODEL_KPIS["secondary"], "status", "reason", "seconds"]
    assert [r[header.index("status")] for r in rows] == ["ok", "ok"], rows
    ref = __import__("piston_vib_core").solve(
        load_preset("moto_127cc", **CHANGES, max_cycles=6, clearance_m=30e-6),
        model="secondary", method="periodic", samples_per_period=360,
    )  # fmt: skip
    row = rows[1]
    for name in ("fmep_pa", "min_film_m", "side_force_max_abs_n"):
        assert float(row[header.index(name)]) == pytest.approx(ref.kpis()[name], rel=1e-12), name


def test_node_counts_failed_film_solves_reports_each_reason_once_and_publishes_no_nan(
    ros_context: object, ros_namespace: str, monkeypatch: pytest.MonkeyPatch, capfd: pytest.CaptureFixture[str]
) -> None:
    from piston_vib_core.models.secondary.reynolds import ReynoldsSolver
    from piston_vib_core.models.secondary.reynolds_kernel import B_CALLS

    real = ReynoldsSolver.solve
    calls = {"n": 0}

    def flaky(self: ReynoldsSolver, *a: object, **k: object) -> object:  # the numpy solve: LAPACK fails
        calls["n"] += 1
        if calls["n"] % 5 == 0:
            raise np.linalg.LinAlgError("injected")
        return real(self, *a, **k)  # type: ignore[arg-type]

    monkeypatch.setattr(ReynoldsSolver, "solve", flaky)
    h = Harness(ros_context, ros_namespace, model="secondary", **overrides())
    ck = getattr(h.node.pipeline.stream.film, "_compiled", None)  # type: ignore[attr-defined]
    before = 0  # the calls of the node's start-up (its kernels' warm-up) before the injection
    if ck is not None:  # the compiled solve, inside the integrator's kernel: its own fault injection
        before = int(ck.book[B_CALLS])
        ck.fail_every(5)
    h.probe.create_subscription(Float64MultiArray, topics.SECONDARY_TOPIC, h._store(topics.SECONDARY_TOPIC), 1000)
    try:
        s = samples()
        pub = h.publisher(topics.JOINT_STATE_TOPIC, JointState)
        msg = JointState()
        msg.name = ["crank"]
        n = 60
        for k in range(n):
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(s["stamp_ns"][k]), 1_000_000_000)
            msg.position, msg.velocity = [float(s["theta"][k])], [float(s["omega"][k])]
            msg.effort = [float(s["torque"][k])]
            pub.publish(msg)
            h.executor.spin_once(timeout_sec=0)
        assert h.spin_until(lambda: len(h.outputs[topics.SECONDARY_TOPIC]) >= n, 30.0)
        failed = h.node.pipeline.stream.film_failures["linalg_error"]  # type: ignore[attr-defined]
        injected = int(ck.book[B_CALLS]) // 5 - before // 5 if ck is not None else calls["n"] // 5
        assert failed > 0 and failed == injected
        assert h.diag_at_least({"film_failures.linalg_error": failed, "samples_solved": n}), h.diagnostics
        assert int(h.diagnostics["film_failures.linalg_error"]) == failed and "output_non_finite" not in h.diagnostics
        for m in h.outputs[topics.SECONDARY_TOPIC]:
            assert np.isfinite(np.asarray(m.data)).all()
        err = capfd.readouterr().err
        assert err.count("[film_linalg_error]") == 1, err  # reported once per reason
    finally:
        h.close()
