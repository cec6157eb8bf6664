"""The engine graph as real processes: the bench simulator turning an inline-4's crank and publishing each
cylinder's pressure, the dynamics node answering for every cylinder and the block, everything recorded to
MCAP and read back by both readers."""

from __future__ import annotations

import signal
import subprocess
from pathlib import Path

import numpy as np
import pytest
from mcap_util import assert_valid_mcap, read_mcap_ros2, read_rosbags
from test_graph_processes import REPO, STARTUP_S, executable, finish

from piston_vib_core.engine.engine_stream import EngineCylinders
from piston_vib_core.params_files import load_preset
from piston_vib_ros import topics

pytestmark = [pytest.mark.ros, pytest.mark.slow]

ENGINE = REPO / "config" / "lu2018_i4.yaml"
SAMPLES = 200  # 1 s at 200 Hz: 2 deg per sample at 1680 rpm


def ros_node(name: str, namespace: str, env: dict[str, str], *params: str) -> subprocess.Popen[str]:
    cmd = [executable(name), "--ros-args", "-r", f"__ns:={namespace}", "--params-file", str(ENGINE)]
    for p in params:
        cmd += ["-p", p]
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_the_simulator_drives_an_inline_4_and_every_cylinder_and_the_block_are_recorded(
    ros_namespace: str, subprocess_env: dict[str, str], tmp_path: Path
) -> None:
    record = tmp_path / "engine.mcap"
    dyn = ros_node(
        "piston_dynamics_node", ros_namespace, subprocess_env, "model:=squeeze", "qos:=reliable",
        f"record_path:={record}", "marker_rate_hz:=0.0",
    )  # fmt: skip
    sim = ros_node(
        "bench_simulator_node", ros_namespace, subprocess_env, "rate_hz:=200.0", "duration_s:=1.0",
        "max_in_flight:=20", f"wait_timeout_s:={STARTUP_S}", f"pace_timeout_s:={STARTUP_S}",
    )  # fmt: skip
    try:
        sim_rc, sim_err = finish(sim, timeout_s=3 * STARTUP_S)  # paced: it ends once the node answered all
    finally:
        dyn.send_signal(signal.SIGINT)
        dyn_rc, dyn_err = finish(dyn)
    assert sim_rc == 0, sim_err
    assert dyn_rc == 0 and "Traceback" not in dyn_err, dyn_err
    assert "engine of 4 cylinders, model squeeze" in dyn_err
    recorded = assert_valid_mcap(record)
    by_rosbags, by_mcap = read_rosbags(record), read_mcap_ros2(record)
    assert sum(len(v) for v in by_rosbags.values()) == recorded == sum(len(v) for v in by_mcap.values())
    ns = ros_namespace
    assert f"{ns}/{topics.PRESSURE_TOPIC}" not in by_rosbags  # an engine's pressures come per cylinder
    joints = by_rosbags[f"{ns}/{topics.JOINT_STATE_TOPIC}"]
    assert len(joints) == SAMPLES
    stamps = [m["header"]["stamp"]["sec"] * 10**9 + m["header"]["stamp"]["nanosec"] for _, m in joints]
    # the simulator's default publish list gives each cylinder's pressure on its own topic, stamped as the crank
    cylinders = EngineCylinders(load_preset("lu2018_i4"), "squeeze")
    modelled = cylinders.model_pressures_pa(np.unwrap(thetas(joints)))
    for k in range(1, 5):
        pressures = by_mcap[f"{ns}/{topics.cylinder_pressure_topic(k)}"]
        got = [m["header"]["stamp"]["sec"] * 10**9 + m["header"]["stamp"]["nanosec"] for _, m in pressures]
        assert got == stamps, f"cylinder {k}"
        np.testing.assert_allclose([m["fluid_pressure"] for _, m in pressures], modelled[k - 1], rtol=1e-9)
    for k in range(1, 5):
        disp = by_rosbags[f"{ns}/{topics.cylinder_prefix(k)}{topics.DISPLACEMENT_TOPIC}"]
        got = [m["header"]["stamp"]["sec"] * 10**9 + m["header"]["stamp"]["nanosec"] for _, m in disp]
        assert got == stamps, f"cylinder {k}"
    rows = np.concatenate(
        [np.reshape(m["data"], (-1, len(topics.ENGINE_FORCES_FIELDS))) for _, m in by_mcap[f"{ns}/engine/forces"]]
    )
    assert rows.shape[0] == SAMPLES
    engine = dict(zip(topics.ENGINE_FORCES_FIELDS, rows.T, strict=True))
    # the bench's crank torque is the sum of its cylinders' (constant speed): the block feels minus it
    effort = np.array([m["effort"][0] for _, m in joints])
    np.testing.assert_allclose(engine["T_reaction_N_m"], -effort, rtol=1e-9, atol=1e-6 * np.abs(effort).max())
    assert np.abs(effort).max() > 100.0
    np.testing.assert_allclose(engine["theta_rad"], np.mod(np.unwrap(thetas(joints)), 4 * np.pi), atol=1e-9)

    # piston-vib plot: every cylinder's figures, on its own cycle, and the engine figure
    res = subprocess.run(
        [executable("piston-vib"), "plot", str(record), "--out", str(tmp_path / "plots")],
        capture_output=True, text=True, env=subprocess_env, timeout=300,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    per_cylinder = [
        f"engine_cylinder_{k}_{kind}.png" for k in range(1, 5) for kind in ("time", "crank_angle", "cycles")
    ]
    assert sorted(p.name for p in (tmp_path / "plots").iterdir()) == sorted([*per_cylinder, "engine_engine.png"])
    for k in range(1, 5):
        assert f"cylinder {k}: " in res.stdout and "firing TDC from the cylinder pressure" in res.stdout
        assert f"(pressure: its recorded {topics.cylinder_pressure_topic(k)})" in res.stdout  # what it ran on


def thetas(joints: list) -> np.ndarray:
    return np.array([m["position"][0] for _, m in joints])


def test_an_engine_simulator_asked_for_pressures_with_batches_only_says_why_and_exits_2(
    ros_namespace: str, subprocess_env: dict[str, str]
) -> None:
    sim = ros_node("bench_simulator_node", ros_namespace, subprocess_env, "publish:=[batch,pressure]")
    rc, err = finish(sim)
    lines = [line for line in err.splitlines() if line.strip()]
    assert rc == 2 and len(lines) == 1, err
    assert "cylinder_K/pressure beside joint_state or pair" in lines[0] and "['batch', 'pressure']" in lines[0]
