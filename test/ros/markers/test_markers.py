"""piston/markers: the scene's geometry on its own, its CDR bytes against rclpy, and markers read back from
replayed recordings by independent readers (rosbags, mcap-ros2-support) against the model's outputs."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from mcap_util import assert_one_line_error, read_mcap_ros2, read_rosbags, run_cli
from rclpy.serialization import deserialize_message
from visualization_msgs.msg import Marker as RosMarker
from visualization_msgs.msg import MarkerArray

from piston_vib_core.engine.kinematics import pin_position_m
from piston_vib_core.params_files import load_preset
from piston_vib_ros import topics
from piston_vib_ros.demo.synthetic import write_joint_state_bag
from piston_vib_ros.markers.cdr import encode_marker_array
from piston_vib_ros.markers.output import MarkerOutput, MarkerSettings
from piston_vib_ros.markers.scene import (
    LINE_STRIP,
    CylinderPlace,
    MarkerThrottle,
    PistonScene,
    PistonState,
    default_magnification,
    film_colour,
)
from piston_vib_ros.replay.cycles import CycleSettings
from piston_vib_ros.replay.engine import replay_file

SECONDARY = {"grid_circumferential": 9, "grid_axial": 13}
T0_NS = 1_797_000_000 * 1_000_000_000


def crank(n: int, rate_hz: float = 1000.0, start_ns: int = T0_NS) -> dict[str, np.ndarray]:
    """n crank samples at rate_hz, 25 rev/s, the angle wrapped as an encoder gives it."""
    stamps = start_ns + np.rint(np.arange(n) * (1e9 / rate_hz)).astype(np.int64)
    t = (stamps - stamps[0]) * 1e-9
    theta = 2 * math.pi * 25 * t
    return {"stamp_ns": stamps, "theta": np.mod(theta, 2 * math.pi), "omega": np.full(n, 2 * math.pi * 25),
            "torque": 8 + 30 * np.sin(theta) ** 2}  # fmt: skip


def joint_state(stamp: int, theta: float, torque: float, omega: float) -> object:
    from sensor_msgs.msg import JointState

    msg = JointState(name=["crank"], position=[theta], effort=[torque], velocity=[omega])
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp), 1_000_000_000)
    return msg


def fired_cycles(step_deg: float = 2.0, rpm: float = 3000.0) -> dict[str, np.ndarray]:
    """Two fired cycles of the secondary preset at `step_deg` per sample: torque from the cylinder pressure."""
    from piston_vib_core.engine.cylinder_pressure import CylinderPressureModel
    from piston_vib_core.engine.piston_forces import CrankTrainModel, torque_from_pressure

    p = load_preset("moto_127cc", **SECONDARY)
    n = round(2 * 720 / step_deg)
    omega = rpm * 2 * math.pi / 60
    theta = math.radians(-360.0) + np.radians(step_deg) * np.arange(n)
    stamp = T0_NS + np.rint((theta - theta[0]) / omega * 1e9).astype(np.int64)
    pressure = CylinderPressureModel(p.cylinder_params()).pressure_pa(theta)
    torque = torque_from_pressure(CrankTrainModel.from_params(p), theta, omega, pressure)
    return {"stamp_ns": stamp, "theta": theta, "omega": np.full(n, omega), "torque": torque}


def by_ns(markers: list) -> dict[str, object]:
    return {m.ns.split("/", 1)[1]: m for m in markers if m.ns.split("/", 1)[1] != "slap"}


# -- the scene, pure geometry ---------------------------------------------------------------------------


def test_default_magnification_draws_the_clearance_as_a_tenth_of_the_bore() -> None:
    p = load_preset("moto_127cc")
    scene = PistonScene(p)
    assert scene.magnification == pytest.approx(default_magnification(p))
    assert (scene.wall_x_m - p.piston_radius_m) == pytest.approx(0.1 * 2 * p.piston_radius_m, rel=1e-12)
    assert PistonScene(p, magnification=50.0).magnification == 50.0
    text = by_ns(scene.markers(PistonState(0, 0.0, 0.0, 0.0, 0.0)))["text"].text
    assert f"x{scene.magnification:.0f}" in text and f"{p.clearance_m * 1e6:.1f} um" in text


@pytest.mark.parametrize("theta_deg", [0.0, 37.0, 90.0, 181.0, 300.0])
def test_skirt_pin_rod_and_crank_positions(theta_deg: float) -> None:
    p = load_preset("moto_127cc")
    scene = PistonScene(p, magnification=200.0, cylinder=1, cylinder_y_m=0.08)
    th = math.radians(theta_deg)
    e_t, e_b, x = 7e-6, -3e-6, 2e-6
    m = by_ns(scene.markers(PistonState(5, th, x, e_t, e_b)))
    z_pin = float(pin_position_m(th, p.crank_radius_m, p.rod_length_m))
    thrust, anti = m["skirt_thrust"].points, m["skirt_anti_thrust"].points
    r, mag = p.piston_radius_m, 200.0
    z_top = z_pin + p.skirt_top_from_pin_m
    assert thrust[0] == pytest.approx((mag * e_t + r, 0.08, z_top), abs=1e-12)
    assert thrust[-1] == pytest.approx((mag * e_b + r, 0.08, z_top - p.skirt_length_m), abs=1e-12)
    assert anti[0] == pytest.approx((mag * e_t - r, 0.08, z_top), abs=1e-12)
    assert m["pin"].position == pytest.approx((mag * x + p.pin_offset_m, 0.08, z_pin), abs=1e-12)
    crank_pin = np.array(m["crank"].points[1])
    assert np.hypot(crank_pin[0], crank_pin[2]) == pytest.approx(p.crank_radius_m, rel=1e-12)
    assert m["crank"].points[0] == (0.0, 0.08, 0.0)
    assert m["rod"].points[0] == m["crank"].points[1]
    # with the pin on the axis the rod keeps its true length (exact slider-crank)
    m0 = by_ns(scene.markers(PistonState(5, th, 0.0, 0.0, 0.0)))
    if p.pin_offset_m == 0.0:
        assert math.dist(*m0["rod"].points) == pytest.approx(p.rod_length_m, rel=1e-12)
    assert all(mk.ns.startswith("cylinder1/") for mk in scene.markers(PistonState(5, th, x, e_t, e_b)))
    # the bore walls contain the skirt's travel
    walls = np.array(m["bore"].points)
    assert walls[:, 2].min() < z_top - p.skirt_length_m - 1e-3 and walls[:, 2].max() > z_top + 1e-3


def engine_scenes(preset: str) -> tuple[list[PistonScene], object]:
    """Each cylinder's scene at its place in the preset's layout, as the engine node builds them, and the engine."""
    from piston_vib_core.engine.engine_stream import EngineCylinders

    params = load_preset(preset)
    engine = EngineCylinders(params, "seed")
    lay = engine.layout
    scenes = [
        PistonScene.for_model(params.cylinder(k), "seed", 300.0, CylinderPlace(k, lay.x_m[k - 1], lay.bank_deg[k - 1]))
        for k in range(1, lay.cylinders + 1)
    ]
    return scenes, engine


@pytest.mark.parametrize("preset", ["lu2018_i4", "moto_v2_90"])
@pytest.mark.parametrize("theta_deg", [0.0, 71.0, 200.0, 555.0])
def test_an_engines_cylinders_stand_at_their_places_on_one_crank(preset: str, theta_deg: float) -> None:
    """Fed its own cycle angle psi_c (what the engine node gives it), every cylinder draws its crank pin at
    the engine's crank angle plus its throw: cylinders that share a throw draw one crank pin."""
    scenes, engine = engine_scenes(preset)
    lay = engine.layout
    theta = math.radians(theta_deg)
    pins = []
    for k, scene in enumerate(scenes, start=1):
        m = by_ns(scene.markers(PistonState(0, engine.cycle_angle_one(k, theta), 2e-6, 2e-6, 2e-6)))
        assert all(mk.ns.startswith(f"cylinder{k}/") for mk in scene.markers(PistonState(0, 0.0, 0.0, 0.0, 0.0)))
        walls = np.array(m["bore"].points)
        np.testing.assert_allclose(walls[:, 1], lay.x_m[k - 1], atol=1e-15)  # its place along the crank axis
        # the bore walls run along the cylinder's own axis, turned by its bank angle
        axis = walls[1] - walls[0]
        b = math.radians(lay.bank_deg[k - 1])
        np.testing.assert_allclose(axis / np.linalg.norm(axis), (-math.sin(b), 0.0, math.cos(b)), atol=1e-12)
        # turning keeps every true length: the crank radius, the rod with the pin on the axis
        crank_pin = np.array(m["crank"].points[1])
        assert m["crank"].points[0] == (0.0, lay.x_m[k - 1], 0.0)
        assert math.hypot(crank_pin[0], crank_pin[2]) == pytest.approx(scene.params.crank_radius_m, rel=1e-12)
        m0 = by_ns(scene.markers(PistonState(0, engine.cycle_angle_one(k, theta), 0.0, 0.0, 0.0)))
        assert math.dist(*m0["rod"].points) == pytest.approx(scene.params.rod_length_m, rel=1e-12)
        # the pin lies on the cylinder's axis, shifted by the magnified displacement along its own lateral
        pin = np.array(m["pin"].position) - np.array(m0["pin"].position)
        np.testing.assert_allclose(pin, 300.0 * 2e-6 * np.array([math.cos(b), 0.0, math.sin(b)]), atol=1e-12)
        pins.append(crank_pin)
    # the crank pin's angle from z (x = -r sin a, z = r cos a) is the engine's plus its throw
    first = math.atan2(-pins[0][0], pins[0][2])
    for k in range(2, lay.cylinders + 1):
        a = math.atan2(-pins[k - 1][0], pins[k - 1][2]) - first
        turned = (math.degrees(a) - lay.throw_deg[k - 1] + 180.0) % 360.0 - 180.0
        assert turned == pytest.approx(0.0, abs=1e-9), f"cylinder {k}: crank pin {turned} deg off its throw"


def test_the_v_twins_two_cylinders_share_one_crank_pin() -> None:
    scenes, engine = engine_scenes("moto_v2_90")
    for theta_deg in (0.0, 45.0, 300.0):
        pins = [
            by_ns(s.markers(PistonState(0, engine.cycle_angle_one(k, math.radians(theta_deg)), 0.0, 0.0, 0.0)))[
                "crank"
            ].points[1]
            for k, s in enumerate(scenes, start=1)
        ]
        assert pins[0] == pytest.approx(pins[1], abs=1e-12)
    # the banks stand 90 deg apart, symmetric about z
    tops = [np.array(by_ns(s.markers(PistonState(0, 0.0, 0.0, 0.0, 0.0)))["text"].position) for s in scenes]
    assert tops[0][0] == pytest.approx(-tops[1][0]) and tops[0][0] < 0 < tops[1][0]
    assert tops[0][2] == pytest.approx(tops[1][2]) and tops[0][0] == pytest.approx(-tops[0][2])


def test_a_slap_marker_is_turned_with_its_cylinder() -> None:
    scenes, _ = engine_scenes("moto_v2_90")
    ev = {"crank_deg": 10.0, "end": "top", "side": "thrust", "stamp_ns": 1}
    flat = PistonScene(load_preset("moto_v2_90").cylinder(1), 300.0).slap_marker(ev).position
    b = math.radians(45.0)
    turned = (flat[0] * math.cos(b) - flat[2] * math.sin(b), flat[1], flat[0] * math.sin(b) + flat[2] * math.cos(b))
    assert scenes[0].slap_marker(ev).position == pytest.approx(turned, abs=1e-12)


def test_film_colour_runs_from_contact_to_two_clearances() -> None:
    c = 20e-6
    assert film_colour(-1e-6, c) == film_colour(0.0, c) == (1.0, 0.0, 0.0, 1.0)
    assert film_colour(c, c) == pytest.approx((1.0, 1.0, 0.0, 1.0))
    assert film_colour(2 * c, c) == film_colour(5 * c, c) == (0.0, 0.0, 1.0, 1.0)


def test_secondary_sides_are_coloured_by_the_film_and_seed_sides_are_grey() -> None:
    p = load_preset("moto_127cc", **SECONDARY)
    c = p.clearance_m
    sec = PistonScene.for_model(p, "secondary")
    m = by_ns(sec.markers(PistonState(0, 0.0, 0.0, 0.95 * c, -0.95 * c)))  # top near thrust, bottom near anti
    thrust_top, thrust_bottom = m["skirt_thrust"].colors[0], m["skirt_thrust"].colors[-1]
    assert thrust_top[0] == 1.0 and thrust_top[2] == 0.0  # thin film: red-yellow
    assert thrust_bottom[2] > 0.5  # thick film: blue
    assert m["skirt_anti_thrust"].colors[-1][2] == 0.0 and m["skirt_anti_thrust"].colors[0][2] > 0.5
    seed = by_ns(PistonScene.for_model(load_preset(), "seed").markers(PistonState(0, 0.0, 1e-6, 1e-6, 1e-6)))
    assert len(set(seed["skirt_thrust"].colors)) == 1


def test_slap_marker_sits_at_the_wall_of_its_side_at_its_end() -> None:
    p = load_preset("moto_127cc")
    scene = PistonScene(p)
    event = {"crank_deg": 11.0, "end": "top", "side": "thrust", "stamp_ns": 123}
    mk = scene.slap_marker(event)
    z = float(pin_position_m(math.radians(11.0), p.crank_radius_m, p.rod_length_m)) + p.skirt_top_from_pin_m
    assert mk.position == pytest.approx((scene.wall_x_m, 0.0, z))
    assert 0 < mk.lifetime_ns <= 1_000_000_000 and mk.stamp_ns == 123
    low = scene.slap_marker({**event, "end": "bottom", "side": "anti-thrust"})
    assert low.position == pytest.approx((-scene.wall_x_m, 0.0, z - p.skirt_length_m)) and low.id != mk.id


def test_throttle_limits_the_rate_whatever_the_input_rate() -> None:
    stamps = 1_700_000_000_000_000_000 + np.arange(0, 2_000_000_000, 1_000_000)  # 2 s at 1 kHz
    loop = MarkerThrottle(30.0)
    singles = [i for i, s in enumerate(stamps.tolist()) if loop.due(s)]
    assert len(singles) in (60, 61)
    chunked = MarkerThrottle(30.0)
    rows = np.concatenate([lo + chunked.due_rows(stamps[lo : lo + 333]) for lo in range(0, stamps.size, 333)])
    assert rows.tolist() == singles
    assert not MarkerThrottle(0.0).enabled and MarkerThrottle(0.0).due_rows(stamps).size == 0
    fast = MarkerThrottle(30.0)
    assert sum(fast.due(s) for s in (stamps[::100]).tolist()) == 20  # 10 Hz input: every sample


# -- the bytes --------------------------------------------------------------------------------------------


def test_cdr_bytes_read_back_by_rclpy() -> None:
    p = load_preset("moto_127cc", **SECONDARY)
    scene = PistonScene.for_model(p, "secondary")
    markers = [*scene.markers(PistonState(0, 0.3, 1e-6, 2e-6, -1e-6))]
    markers.append(scene.slap_marker({"crank_deg": 11.0, "end": "top", "side": "thrust", "stamp_ns": 7_000_000_123}))
    raw = encode_marker_array(markers, 1_700_000_000_123_456_789, "engine")
    msg = deserialize_message(raw, MarkerArray)
    assert len(msg.markers) == len(markers)
    for got, want in zip(msg.markers, markers, strict=True):
        stamp = got.header.stamp.sec * 1_000_000_000 + got.header.stamp.nanosec
        assert stamp == (1_700_000_000_123_456_789 if want.stamp_ns is None else want.stamp_ns)
        assert got.header.frame_id == "engine" and got.ns == want.ns and got.id == want.id
        assert got.type == want.type and got.action == RosMarker.ADD
        assert (got.pose.position.x, got.pose.position.y, got.pose.position.z) == want.position
        assert got.pose.orientation.w == 1.0
        assert (got.scale.x, got.scale.y, got.scale.z) == want.scale
        assert [(q.x, q.y, q.z) for q in got.points] == want.points
        got_colours = [v for c in got.colors for v in (c.r, c.g, c.b, c.a)]
        assert got_colours == pytest.approx([v for c in want.colors for v in c], abs=1e-7)  # float32
        assert (got.color.r, got.color.g, got.color.b, got.color.a) == pytest.approx(want.color)
        assert got.lifetime.sec * 1_000_000_000 + got.lifetime.nanosec == want.lifetime_ns
        assert got.text == want.text


# -- recordings -----------------------------------------------------------------------------------------


@pytest.mark.parametrize("model", ["seed", "squeeze"])
@pytest.mark.slow
def test_replay_records_rate_limited_markers_at_the_models_displacement(tmp_path: Path, model: str) -> None:
    src, dst = tmp_path / "in.mcap", tmp_path / "out.mcap"
    n, rate = 3000, 5000.0  # 0.6 s at 5 kHz
    write_joint_state_bag(src, n, rate_hz=rate, chunk_size=48 * 1024, namespace="/eng")
    report = replay_file(src, dst, load_preset(), model, cycles=CycleSettings(resolution_deg=0.0))
    assert report.output_messages == 4 * n  # markers are counted apart
    stamps = 1_700_000_000_000_000_000 + np.rint(np.arange(n) * (1e9 / rate)).astype(np.int64)
    expected = MarkerThrottle(30.0).due_rows(stamps).size
    assert report.marker_messages == expected and 17 <= expected <= 19
    scene = PistonScene(load_preset())
    for reader in (read_rosbags, read_mcap_ros2):
        got = reader(dst)
        markers = got["/eng/" + topics.MARKERS_TOPIC]
        assert len(markers) == expected
        disp = {
            m["header"]["stamp"]["sec"] * 1_000_000_000 + m["header"]["stamp"]["nanosec"]: m["vector"]
            for _, m in got["/eng/" + topics.DISPLACEMENT_TOPIC]
        }
        crank = {
            m["header"]["stamp"]["sec"] * 1_000_000_000 + m["header"]["stamp"]["nanosec"]: m["position"][0]
            for _, m in got["/eng/" + topics.JOINT_STATE_TOPIC]
        }
        for _, arr in markers:
            named = {mk["ns"]: mk for mk in arr["markers"]}
            assert len(named) == 8 and all(mk["header"]["frame_id"] == "engine" for mk in arr["markers"])
            skirt = named["cylinder0/skirt_thrust"]
            assert skirt["type"] == LINE_STRIP
            stamp = skirt["header"]["stamp"]["sec"] * 1_000_000_000 + skirt["header"]["stamp"]["nanosec"]
            x = disp[stamp]["x"]  # the sample the markers show
            pts = skirt["points"]
            assert pts[0]["x"] == pytest.approx(scene.magnification * x + scene.radius_m, abs=1e-12)
            assert pts[-1]["x"] == pytest.approx(pts[0]["x"], abs=1e-12)  # no tilt in this model
            theta = crank[stamp]  # and the crank angle of its input
            z_pin = float(pin_position_m(theta, scene.params.crank_radius_m, scene.params.rod_length_m))
            assert named["cylinder0/pin"]["pose"]["position"]["z"] == pytest.approx(z_pin, abs=1e-12)


@pytest.mark.slow
def test_replay_markers_off_and_bad_marker_options(tmp_path: Path) -> None:
    src = tmp_path / "in.mcap"
    write_joint_state_bag(src, 500, rate_hz=5000)
    proc = run_cli("replay", str(src), "-o", str(tmp_path / "off.mcap"), "--marker-rate-hz", "0", "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert "/" + topics.MARKERS_TOPIC not in read_rosbags(tmp_path / "off.mcap")
    proc = run_cli("replay", str(src), "-o", str(tmp_path / "m.mcap"), "--marker-frame-id", "world", "--quiet")
    assert proc.returncode == 0, proc.stderr
    arrays = read_rosbags(tmp_path / "m.mcap")["/" + topics.MARKERS_TOPIC]
    assert arrays and all(mk["header"]["frame_id"] == "world" for _, a in arrays for mk in a["markers"])
    bad = tmp_path / "bad.mcap"
    proc = run_cli("replay", str(src), "-o", str(bad), "--marker-rate-hz", "-1")
    assert_one_line_error(proc, "--marker-rate-hz")
    assert proc.returncode == 2 and not bad.exists() and not Path(str(bad) + ".part").exists()


@pytest.mark.slow
def test_secondary_replay_markers_follow_eccentricities_tilt_and_slaps(tmp_path: Path) -> None:
    """The secondary model on a fired cycle: each marker's skirt ends against piston/secondary's e_top and
    e_bottom at the same stamp times the magnification, the drawn tilt against tilt_rad, slap markers."""
    from rclpy.serialization import serialize_message

    from piston_vib_ros.bag import BagWriter

    s = fired_cycles()
    n = s["stamp_ns"].size
    src, dst = tmp_path / "in.mcap", tmp_path / "out.mcap"
    with BagWriter(src) as w:
        cid = w.add_channel("/" + topics.JOINT_STATE_TOPIC, topics.TYPE_JOINT_STATE)
        for k in range(n):
            msg = joint_state(s["stamp_ns"][k], float(s["theta"][k]), float(s["torque"][k]), float(s["omega"][k]))
            w.write(cid, serialize_message(msg), int(s["stamp_ns"][k]))
    settings = MarkerSettings(rate_hz=1000.0, magnification=300.0)  # 2 deg at 3000 rpm: every 9th sample
    p = load_preset("moto_127cc", **SECONDARY)
    report = replay_file(src, dst, p, "secondary", markers=settings, cycles=CycleSettings(resolution_deg=0.0))
    for reader in (read_rosbags, read_mcap_ros2):
        got = reader(dst)
        rows = np.array([list(m["data"]) for _, m in got["/" + topics.SECONDARY_TOPIC]])
        col = {name: i for i, name in enumerate(topics.SECONDARY_FIELDS)}
        by_stamp = {round(r[0] * 1e9): r for r in rows}
        arrays = [a for _, a in got["/" + topics.MARKERS_TOPIC]]
        shown = [a for a in arrays if any(mk["ns"].endswith("skirt_thrust") for mk in a["markers"])]
        slaps = [mk for a in arrays for mk in a["markers"] if mk["ns"].endswith("/slap")]
        assert report.accepted == n and len(shown) == MarkerThrottle(1000.0).due_rows(s["stamp_ns"]).size == 80
        assert len(slaps) == report.slap_events
        for a in shown:
            named = {mk["ns"].split("/", 1)[1]: mk for mk in a["markers"]}
            top, bottom = named["skirt_thrust"]["points"][0], named["skirt_thrust"]["points"][-1]
            stamp = named["skirt_thrust"]["header"]["stamp"]
            row = by_stamp.get(stamp["sec"] * 1_000_000_000 + stamp["nanosec"])
            if row is None:  # float seconds in the table: match the nearest row
                key = stamp["sec"] + stamp["nanosec"] * 1e-9
                row = rows[np.argmin(np.abs(rows[:, 0] - key))]
            assert top["x"] - p.piston_radius_m == pytest.approx(300.0 * row[col["e_top_m"]], abs=1e-12)
            assert bottom["x"] - p.piston_radius_m == pytest.approx(300.0 * row[col["e_bottom_m"]], abs=1e-12)
            drawn_tilt = (top["x"] - bottom["x"]) / 300.0 / p.skirt_length_m
            assert drawn_tilt == pytest.approx(row[col["tilt_rad"]], rel=1e-3, abs=1e-9)
    if report.slap_events:
        assert all(abs(abs(mk["pose"]["position"]["x"]) - PistonScene(p, 300.0).wall_x_m) < 1e-12 for mk in slaps)


def test_marker_output_rebuilds_nothing_per_sample() -> None:
    out = MarkerOutput(load_preset(), "seed", MarkerSettings())
    raw = out.sample_message(1, 0.5, 1e-6, 1e-6, 1e-6)
    assert len(deserialize_message(raw, MarkerArray).markers) == 8
    assert out.slap_message([]) is None


# -- the live node --------------------------------------------------------------------------------------


def test_node_publishes_and_records_rate_limited_markers(
    ros_context: object, ros_namespace: str, tmp_path: Path
) -> None:
    """1 kHz JointState for 1 s, then a 1000-row crank/batch: 30 Hz of markers each (by stamp), on the topic
    and in the node's recording, showing the displacement of the sample they carry the stamp of."""
    from _ros_harness import Harness, stamp_ns
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    live = tmp_path / "live.mcap"
    # reliable inputs: the 1000 samples are published in one burst, which a best-effort reader on a
    # loaded machine may partly lose (the markers are what is tested here, not best-effort delivery)
    h = Harness(ros_context, ros_namespace, record_path=str(live), qos="reliable")
    try:
        got: list[MarkerArray] = []
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        sub = h.probe.create_subscription(MarkerArray, topics.MARKERS_TOPIC, got.append, qos)
        assert h.spin_until(lambda: sub.get_publisher_count() >= 1)
        n = 1000
        data = crank(n)
        pub = h.publisher(topics.JOINT_STATE_TOPIC, JointState)
        for k in range(n):
            pub.publish(joint_state(data["stamp_ns"][k], data["theta"][k], data["torque"][k], data["omega"][k]))
            h.executor.spin_once(timeout_sec=0)
        expected = MarkerThrottle(30.0).due_rows(data["stamp_ns"]).size
        assert expected in (30, 31)
        assert h.spin_until(lambda: len(h.outputs[topics.DISPLACEMENT_TOPIC]) >= n and len(got) >= expected, 30.0)
        disp = {stamp_ns(m): m.vector.x for m in h.outputs[topics.DISPLACEMENT_TOPIC]}
        scene = PistonScene(load_preset("seed_127cc"))  # the node's default parameters
        for arr in got:
            named = {m.ns: m for m in arr.markers}
            skirt = named["cylinder0/skirt_thrust"]
            assert skirt.header.frame_id == "engine"
            x = disp[stamp_ns(skirt)]
            assert skirt.points[0].x == pytest.approx(scene.magnification * x + scene.radius_m, abs=1e-12)
        # a batch: its rows are rate-limited the same way (a later second, so a new run after the gap)
        later = crank(n, start_ns=int(data["stamp_ns"][-1]) + 2_000_000_000)
        rows = np.column_stack([later["stamp_ns"] * 1e-9, later["theta"], later["omega"], later["torque"]])
        msg = Float64MultiArray()
        msg.layout.dim = [MultiArrayDimension(label="samples", size=n, stride=n * 4),
                          MultiArrayDimension(label=",".join(topics.BATCH_IN_FIELDS), size=4, stride=4)]  # fmt: skip
        msg.data = rows.reshape(-1).tolist()
        h.publisher(topics.BATCH_TOPIC, Float64MultiArray).publish(msg)
        more = expected + MarkerThrottle(30.0).due_rows(np.rint(rows[:, 0] * 1e9).astype(np.int64)).size
        assert h.spin_until(lambda: len(got) >= more, 30.0), (len(got), more)
        assert h.counter(f"published.{topics.MARKERS_TOPIC}") == more
    finally:
        h.close()
    recorded = read_rosbags(live)[f"{ros_namespace}/{topics.MARKERS_TOPIC}"]
    assert len(recorded) == more
    assert all(mk["header"]["frame_id"] == "engine" for _, a in recorded for mk in a["markers"])


def test_node_markers_off(ros_context: object, ros_namespace: str) -> None:
    from _ros_harness import Harness
    from sensor_msgs.msg import JointState

    h = Harness(ros_context, ros_namespace, marker_rate_hz=0.0)
    try:
        got: list[MarkerArray] = []
        h.probe.create_subscription(MarkerArray, topics.MARKERS_TOPIC, got.append, 100)
        data = crank(200)
        pub = h.publisher(topics.JOINT_STATE_TOPIC, JointState)
        for k in range(200):
            pub.publish(joint_state(data["stamp_ns"][k], data["theta"][k], data["torque"][k], data["omega"][k]))
        assert h.spin_until(lambda: len(h.outputs[topics.DISPLACEMENT_TOPIC]) >= 200, 30.0)
        assert not got and h.counter(f"published.{topics.MARKERS_TOPIC}") == 0
    finally:
        h.close()


@pytest.mark.parametrize("model", ["seed", "secondary"])
@pytest.mark.slow
def test_the_cached_encoder_gives_the_reference_bytes_on_random_states(model: str) -> None:
    """MarkerArrayEncoder (the node's: constant bytes kept, the moving fields rewritten in place) against
    encode_marker_array (every field laid out anew), byte for byte, over random states: the text's length
    changes, a cylinder is reconfigured in between, stamps cross second boundaries."""
    rng = np.random.default_rng(23)
    params = load_preset("moto_127cc", **SECONDARY) if model == "secondary" else load_preset("seed_127cc")
    from piston_vib_ros.markers.cdr import MarkerArrayEncoder

    encoder = MarkerArrayEncoder("engine")
    c = params.clearance_m
    for k in range(300):
        scene = PistonScene.for_model(params, model, magnification=float(rng.choice([0.0, 50.0, 1234.5])))
        stamp = T0_NS + int(rng.integers(0, 5_000_000_000))
        state = PistonState(stamp, float(rng.uniform(-50, 50)), *(float(v) for v in rng.uniform(-1.2 * c, 1.2 * c, 3)))
        for arrays in (True, False):
            markers = scene.markers(state, arrays=arrays)
            fast = encoder.encode(markers, stamp)
            assert fast == encode_marker_array(markers, stamp, "engine"), (k, arrays)
        if k == 0:  # and what rclpy reads of them
            msg = deserialize_message(fast, MarkerArray)
            assert len(msg.markers) == len(markers) and msg.markers[-1].text == markers[-1].text
