"""piston/cycle: outputs per engine cycle against crank angle (binner, live node, replay, plot).

The binner is checked on outputs that are known functions of the crank angle (linear in the
cycle angle, so interpolation at the bin centres is exact); the node's cycles equal the binner
run on the node's own per-sample outputs, and a replay of the node's recording gives the same
cycle messages; `plot` draws the overlay and the mean.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from _ros_harness import Harness
from mcap_util import assert_one_line_error, read_mcap_ros2, run_cli
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from piston_vib_core.params_files import load_preset
from piston_vib_ros import topics
from piston_vib_ros.replay.cycles import CycleBinner, CycleSettings
from piston_vib_ros.replay.engine import replay_file

T0 = 1_797_000_000 * 1_000_000_000


def _run(n: int, rate_hz: float, rpm: float, theta0_deg: float = 0.0, jitter: float = 0.0, seed: int = 1):
    rng = np.random.default_rng(seed)
    dt = np.full(n, 1.0 / rate_hz) * (1 + jitter * rng.uniform(-1, 1, n))
    t = np.concatenate(([0.0], np.cumsum(dt[:-1])))
    phi_deg = theta0_deg + rpm * 6.0 * t  # unwrapped crank angle [deg]
    stamps = T0 + np.rint(t * 1e9).astype(np.int64)
    return stamps, phi_deg


def _outputs(phi_deg: np.ndarray) -> list[np.ndarray]:
    """Six outputs that are linear in the unwrapped angle: interpolation reproduces them exactly."""
    return [phi_deg * k + 3.0 for k in (1.0, -2.0, 1e-6, 5e-3, 0.5, 7.0)]


def test_bins_are_the_outputs_at_the_bin_centres_of_each_complete_cycle() -> None:
    stamps, phi = _run(20_000, 10_000.0, 3000.0, theta0_deg=100.0, jitter=0.4)  # 2 s: 100 rev, 50 cycles
    settings = CycleSettings(720.0, 0.5, 0.0)
    b = CycleBinner(settings)
    cycles = b.add(stamps, np.radians(np.mod(phi, 360.0)), _outputs(phi))  # wrapped to one revolution
    # starts at 100 deg: cycle 0 was not seen whole; then every cycle that ends before the last sample
    assert [c.index for c in cycles] == list(range(1, int(phi[-1] // 720)))
    assert len(cycles) == 49  # 100 + 36 000 deg: cycles 1..49
    for c in cycles:
        assert c.fields == topics.CYCLE_FIELDS
        assert c.table.shape == (1440, len(topics.CYCLE_FIELDS))
        centres = (np.arange(1440) + 0.5) * 0.5
        np.testing.assert_array_equal(c.table[:, 0], centres)
        unwrapped = c.index * 720.0 + centres
        for k, want in enumerate(_outputs(unwrapped)):
            np.testing.assert_allclose(c.table[:, 2 + k], want, rtol=1e-12, atol=1e-9)
        # t_s: the time the crank was at the bin centre (constant speed: linear in the angle)
        t_want = (T0 + np.rint((unwrapped - 100.0) / 18_000.0 * 1e9)) * 1e-9
        np.testing.assert_allclose(c.table[:, 1], t_want, rtol=0, atol=2e-6)  # jitter: 0.1 ms steps, linear
    assert b.dropped == 0


def test_single_samples_chunks_and_phase() -> None:
    stamps, phi = _run(6000, 5000.0, 1800.0)  # 1.2 s: 36 rev, 18 cycles
    theta = np.radians(np.mod(phi, 360.0))
    outs = _outputs(phi)
    whole = CycleBinner(CycleSettings()).add(stamps, theta, outs)
    one = CycleBinner(CycleSettings())
    singles = [
        c for i in range(len(stamps)) if (c := one.add_one(int(stamps[i]), float(theta[i]), [o[i] for o in outs]))
    ]
    chunked = CycleBinner(CycleSettings())
    parts = [
        chunked.add(stamps[a : a + 777], theta[a : a + 777], [o[a : a + 777] for o in outs])
        for a in range(0, 6000, 777)
    ]
    for got in (singles, [c for p in parts for c in p]):
        assert [c.index for c in got] == [c.index for c in whole] == list(range(17))
        for a, b in zip(got, whole, strict=True):  # the unwrapping sums in another order: rounding only
            np.testing.assert_allclose(a.table, b.table, rtol=1e-12)
    # the same run with the firing revolution declared to be the second: shifted by 360 deg
    shifted = CycleBinner(CycleSettings(offset_deg=360.0)).add(stamps, theta, outs)
    assert shifted[0].index == 1  # 0 deg input = 360 deg of cycle 0, which was not seen whole
    np.testing.assert_allclose(shifted[0].table[:, 2], 720.0 + shifted[0].table[:, 0] - 360.0 + 3.0, rtol=1e-12)
    # a 2-stroke: 360 deg cycles at 1 deg
    two = CycleBinner(CycleSettings(360.0, 1.0)).add(stamps, theta, outs)
    assert len(two) == 35 and two[0].table.shape == (360, 8)


def test_gaps_reversals_and_restarts_drop_the_cycle_being_collected() -> None:
    """After a restart the phase comes from the raw angle again (+ offset): the revolutions turned
    during a gap are unknown. Here a cycle is 160 samples and the wrapped angle is 0 at sample 0."""
    stamps, phi = _run(4000, 4000.0, 3000.0)  # 1 s: 50 rev, 4.5 deg per sample
    theta = np.radians(np.mod(phi, 360.0))
    outs = _outputs(phi)
    gapped = stamps.copy()
    gapped[1000:] += 2_000_000_000  # a 2 s gap inside cycle 6 (samples 960..1119)
    b = CycleBinner(CycleSettings(), max_gap_s=0.5)
    got = b.add(gapped, theta, outs)
    assert [c.index for c in got][:7] == [0, 1, 2, 3, 4, 5, 1]  # sample 1000 is at 180 deg: cycle 0 not whole
    assert b.dropped == 1
    assert got[6].end_sample in (1280, 1281)  # the first sample at or past 1440 deg (1280 lands on it: rounding)
    np.testing.assert_allclose(got[6].table[:, 2], 720 + got[6].table[:, 0] + 4500 - 180 + 3.0, rtol=1e-12)
    back = theta.copy()
    back[2000] = back[1999] - 0.01  # the angle steps back: unwrapping would be a guess
    b = CycleBinner(CycleSettings())
    got = b.add(stamps, back, outs)
    assert [c.index for c in got][:13] == [*range(12), 1] and b.dropped == 1  # cycle 12: samples 1920..2079 cut
    b = CycleBinner(CycleSettings())
    first = b.add(stamps[:1500], theta[:1500], [o[:1500] for o in outs])
    b.reset()  # the solver restarted
    later = b.add(stamps[1500:], theta[1500:], [o[1500:] for o in outs])
    assert len(first) == 9 and later[0].index == 1  # cycle 9 (1440..1599) cut; 1500 is at 270 deg
    assert later[0].end_sample in (260, 261)  # at 1440 deg, counted within that add() call


@pytest.mark.parametrize(
    ("settings", "fragment"),
    [
        (CycleSettings(0.0), "cycle_deg=0.0: must be a number > 0"),
        (CycleSettings(720.0, 0.7), "cycle_resolution_deg=0.7: must divide cycle_deg=720.0"),
        (CycleSettings(720.0, -1.0), "cycle_resolution_deg=-1.0: must be >= 0"),
        (CycleSettings(720.0, 0.5, math.nan), "cycle_offset_deg=nan"),
    ],
)
def test_invalid_settings_say_why(settings: CycleSettings, fragment: str) -> None:
    assert fragment in (settings.problem() or "")
    with pytest.raises(ValueError, match="cycle"):
        CycleBinner(settings)


def _joint_state(stamp: int, theta: float, torque: float, omega: float) -> JointState:
    msg = JointState(name=["crank"], position=[theta], velocity=[omega], effort=[torque])
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp), 1_000_000_000)
    return msg


def test_live_node_publishes_cycles_and_replay_of_its_recording_gives_the_same(
    ros_context: object, ros_namespace: str, tmp_path: Path
) -> None:
    from std_msgs.msg import Float64MultiArray

    path = tmp_path / "live.mcap"
    h = Harness(ros_context, ros_namespace, record_path=str(path), cycle_resolution_deg=2.0)
    n = 800  # 2 kHz at 3000 rpm: 9 deg per sample, 0.4 s = 20 rev = 10 cycles
    stamps = T0 + np.arange(n) * 500_000
    theta = np.mod(2 * math.pi * 50 * (stamps - T0) * 1e-9, 2 * math.pi)
    torque = 10 + 25 * np.sin(theta) ** 2
    try:
        (bad,) = h.node.set_parameters([Parameter("cycle_resolution_deg", value=0.7)])
        assert not bad.successful and "cycle_resolution_deg=0.7: must divide cycle_deg=720.0" in bad.reason
        pub = h.publisher(topics.JOINT_STATE_TOPIC, JointState)
        for k in range(n):
            pub.publish(_joint_state(stamps[k], theta[k], torque[k], 2 * math.pi * 50))
            h.executor.spin_once(timeout_sec=0)
        per_sample = (topics.WRENCH_TOPIC, topics.DISPLACEMENT_TOPIC, topics.VELOCITY_TOPIC)
        assert h.spin_until(lambda: all(len(h.outputs[t]) == n for t in per_sample))
        assert h.spin_until(lambda: len(h.outputs[topics.CYCLE_TOPIC]) == 9)
        assert h.counter("cycles") == 9
    finally:
        h.close()
    live: list[Float64MultiArray] = h.outputs[topics.CYCLE_TOPIC]
    assert [d.label for d in live[0].layout.dim] == [topics.CYCLE_BINS_LABEL, ",".join(topics.CYCLE_FIELDS)]
    assert live[0].layout.dim[0].size == 360
    tables = [np.asarray(m.data).reshape(360, len(topics.CYCLE_FIELDS)) for m in live]
    # the same binning of the node's own per-sample outputs
    wrench, disp, vel = (h.outputs[t] for t in (topics.WRENCH_TOPIC, topics.DISPLACEMENT_TOPIC, topics.VELOCITY_TOPIC))
    outs = [
        np.array([m.wrench.force.x for m in wrench]),
        np.array([m.wrench.force.y for m in wrench]),
        np.array([m.vector.x for m in disp]),
        np.array([m.vector.y for m in disp]),
        np.array([m.vector.x for m in vel]),
        np.array([m.vector.y for m in vel]),
    ]
    ref = CycleBinner(CycleSettings(720.0, 2.0)).add(stamps, theta, outs)
    assert len(ref) == 9
    for got, want in zip(tables, ref, strict=True):
        np.testing.assert_allclose(got, want.table, rtol=1e-12, atol=1e-15)
    assert np.ptp(tables[-1][:, 2]) > 0  # a real force trace

    replayed = tmp_path / "replayed.mcap"
    replay_file(path, replayed, load_preset(), cycles=CycleSettings(720.0, 2.0))
    again = [m for _, m in read_mcap_ros2(replayed)[f"{ros_namespace}/{topics.CYCLE_TOPIC}"]]
    assert len(again) == 9
    for got, msg in zip(tables, again, strict=True):
        arr = np.asarray(msg["data"]).reshape(got.shape)
        scale = np.maximum(np.abs(got).max(axis=0), 1e-300)
        assert (np.abs(arr - got) / scale).max() < 1e-9  # the core's array path vs its one-sample path
    recorded = [m for _, m in read_mcap_ros2(path)[f"{ros_namespace}/{topics.CYCLE_TOPIC}"]]
    assert len(recorded) == 9  # the node's recorder has them too


@pytest.mark.slow
def test_plot_draws_cycle_overlays_and_the_mean(tmp_path: Path) -> None:
    from piston_vib_ros.demo.synthetic import write_joint_state_bag

    crank = tmp_path / "crank.mcap"
    write_joint_state_bag(crank, 6000, rate_hz=10_000.0)  # 3000 rpm, 0.6 s: 15 cycles
    run = tmp_path / "run.mcap"
    assert run_cli("replay", str(crank), "-o", str(run), "--quiet").returncode == 0
    proc = run_cli("plot", str(run), "-o", str(tmp_path / "plots"))
    assert proc.returncode == 0, proc.stderr
    png = tmp_path / "plots" / "run_cycles.png"
    assert png.is_file() and png.stat().st_size > 20_000
    # a file without piston/cycle: binned by plot itself
    old = tmp_path / "old.mcap"
    assert run_cli("replay", str(crank), "-o", str(old), "--quiet", "--cycle-resolution-deg", "0").returncode == 0
    assert "/piston/cycle" not in read_mcap_ros2(old)
    proc = run_cli("plot", str(old), "-o", str(tmp_path / "plots"), "--cycle-resolution-deg", "1")
    assert proc.returncode == 0 and (tmp_path / "plots" / "old_cycles.png").is_file(), proc.stderr
    assert_one_line_error(
        run_cli("replay", str(crank), "-o", str(tmp_path / "x.mcap"), "--cycle-resolution-deg", "0.7"),
        "cycle_resolution_deg=0.7",
    )
