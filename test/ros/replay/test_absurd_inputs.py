"""Finite but absurd inputs (beyond what an engine gives) are one bad sample each: refused by the
core, dropped and counted by the pipeline (the node's and replay's), skipped by the cycle binner;
nothing allocates in proportion to an input value."""

from __future__ import annotations

import math
import resource
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import piston_vib_core as pv
from piston_vib_core.core_types import INPUT_LIMITS, StreamInput
from piston_vib_core.stream import make_stream
from piston_vib_ros.replay.cycles import CycleBinner, CycleSettings
from piston_vib_ros.replay.pipeline import DynamicsPipeline

EXE = Path(sys.prefix) / "bin" / "piston-vib"
MOTO = pv.load_preset("moto_127cc")
GLITCHES = {"torque_n_m": (1e308, 1e200), "theta_rad": (1e308, math.radians(1e20)), "omega_rad_s": (1e308, 1e5)}


def crank(n: int, rate_hz: float = 2000.0) -> dict[str, np.ndarray]:
    stamps = 1_765_000_000_000_000_000 + (np.arange(n) * (1e9 / rate_hz)).astype(np.int64)
    t = (stamps - stamps[0]) * 1e-9
    theta = 2 * np.pi * 50 * t
    return {
        "stamp_ns": stamps,
        "theta_rad": np.mod(theta, 2 * np.pi),
        "torque_n_m": 5 + 20 * np.sin(theta) ** 2,
        "omega_rad_s": np.full(n, 2 * np.pi * 50),
    }


def test_the_core_refuses_a_value_no_engine_gives_naming_it() -> None:
    for limit, unit in INPUT_LIMITS.values():
        assert limit > 0 and unit
    with pytest.raises(ValueError, match=r"torque_n_m 1e\+200 is beyond what an engine gives .* at index 1"):
        StreamInput.from_arrays([0.0, 1e-3], [0.0, 0.1], [1.0, 1e200])
    with pytest.raises(ValueError, match="theta_rad"):
        make_stream(MOTO, "squeeze").process([0.0, 1e-3], [0.0, 1e308], [1.0, 1.0])


@pytest.mark.parametrize("model", ["seed", "squeeze"])
@pytest.mark.parametrize("field", sorted(GLITCHES))
def test_the_pipeline_drops_and_counts_each_absurd_sample(model: str, field: str) -> None:
    s = crank(400)
    bad = s.copy()
    bad[field] = s[field].copy()
    rows = (100, 250)
    for row, value in zip(rows, GLITCHES[field], strict=True):
        bad[field][row] = value
    params = MOTO if model == "squeeze" else pv.PistonParams()
    res = DynamicsPipeline(params, model).process(**bad)
    assert res.dropped == {"out_of_range": 2}
    assert len(res) == 398 and not np.isin(rows, res.index).any()
    assert np.isfinite(res.output.x_m).all() and np.abs(res.output.x_m).max() < 1.0
    # the one-sample path (the node's) says the same, sample by sample
    one = DynamicsPipeline(params, model)
    verdicts = [
        one.process_one(*(bad[k][i] for k in ("stamp_ns", "theta_rad", "torque_n_m", "omega_rad_s")))
        for i in range(400)
    ]
    assert [i for i, v in enumerate(verdicts) if isinstance(v, str)] == list(rows)
    assert {verdicts[r] for r in rows} == {"out_of_range"} and one.counters["out_of_range"] == 2
    assert all(math.isfinite(sum(v)) for v in verdicts if not isinstance(v, str))


def test_nan_and_absurd_values_are_counted_apart() -> None:
    s = crank(50)
    s["torque_n_m"][[5, 6]] = [math.nan, 1e250]
    res = DynamicsPipeline(pv.PistonParams()).process(**s)
    assert res.dropped == {"non_finite": 1, "out_of_range": 1}


def test_one_glitched_angle_is_one_skipped_sample_for_the_binner() -> None:
    n = 4000  # 2 kHz, 25 rev/s: 2 s = 25 cycles of 720 deg
    stamps = (np.arange(n) * 500_000).astype(np.int64)
    theta = np.mod(2 * np.pi * 25 * stamps * 1e-9, 2 * np.pi)
    outs = [np.sin(theta), np.cos(theta), theta, theta]
    ref = CycleBinner(CycleSettings()).add(stamps, theta, outs)
    glitched = theta.copy()
    glitched[1234] = math.radians(1e20)
    binner = CycleBinner(CycleSettings())
    got = binner.add(stamps, glitched, outs)
    assert binner.skipped == 1 and len(got) <= len(ref) and len(got) >= len(ref) - 1
    one = CycleBinner(CycleSettings())
    done = [c for i in range(n) if (c := one.add_one(int(stamps[i]), float(glitched[i]), [float(o[i]) for o in outs]))]
    assert one.skipped == 1 and len(done) == len(got)


def _limited_memory() -> None:  # a regression must fail here, not take the machine's memory
    resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))


def test_replay_and_plot_of_a_csv_with_absurd_values(tmp_path: Path, subprocess_env: dict[str, str]) -> None:
    t = np.arange(3000) / 1000.0
    angle = (3000 * 6 * t) % 720
    torque = 50 * np.sin(np.radians(angle))
    angle[700] = 1e20  # deg
    torque[900] = 1e308
    csv = tmp_path / "bench.csv"
    csv.write_text(
        "time,angle,torque\n"
        + "".join(f"{a!r},{b!r},{c!r}\n" for a, b, c in zip(t.tolist(), angle.tolist(), torque.tolist(), strict=True))
    )
    out = tmp_path / "out.mcap"
    cmd = [str(EXE), "replay", "--input", str(csv), "--map", "theta_rad=angle[deg]", "torque_n_m=torque[N m]"]
    res = subprocess.run(
        [*cmd, "-o", str(out)],
        capture_output=True,
        text=True,
        env=subprocess_env,
        timeout=300,
        preexec_fn=_limited_memory,
    )
    assert res.returncode == 0, res.stderr
    assert "2998 of 3000 samples solved" in res.stdout and "dropped: out_of_range 2" in res.stdout, res.stdout
    assert "Traceback" not in res.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bench.csv", "out.mcap"]  # no .part, no temporary input
    res = subprocess.run(
        [str(EXE), "plot", str(out), "--out", str(tmp_path / "plots")],
        capture_output=True,
        text=True,
        env=subprocess_env,
        timeout=300,
        preexec_fn=_limited_memory,
    )
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr and any((tmp_path / "plots").glob("*crank_angle.png"))


@pytest.mark.parametrize("model", ["seed", "squeeze"])
def test_the_live_node_drops_and_counts_absurd_joint_states(ros_context: object, ros_namespace: str, model: str):
    """JointState effort 1e308 / 1e200 and position 1e308 over real DDS: counted, nothing published for them."""
    from _ros_harness import Harness
    from sensor_msgs.msg import FluidPressure, JointState

    from piston_vib_ros import topics

    h = Harness(ros_context, ros_namespace, model=model)
    try:
        js = h.publisher(topics.JOINT_STATE_TOPIC, JointState)
        pressure = h.publisher(topics.PRESSURE_TOPIC, FluidPressure)
        t0 = 1_797_000_000 * 1_000_000_000
        samples = [(0.1, 5.0), (0.2, 1e308), (0.3, 1e200), (1e308, 5.0), (0.4, 5.0)]
        for i, (theta, effort) in enumerate(samples):
            msg = JointState(name=["crank"], position=[theta], effort=[effort])
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t0 + i * 1_000_000, 1_000_000_000)
            js.publish(msg)
        pressure.publish(FluidPressure(fluid_pressure=1e300))
        assert h.spin_until(lambda: h.counter("dropped.out_of_range") == 3 and h.counter("samples_solved") == 2)
        assert h.spin_until(lambda: h.counter("dropped.pressure_out_of_range") == 1)
        assert h.diag_at_least({"dropped.out_of_range": 3})
        forces = h.outputs[topics.FORCE_TOPIC]
        assert h.spin_until(lambda: len(forces) == 2)
        assert all(math.isfinite(v) for m in forces for v in m.data)
    finally:
        h.close()
