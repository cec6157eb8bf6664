"""The Foxglove and PlotJuggler layouts (views/, installed to share/piston_vib_ros/views) parse
and name only topics and fields of the demo graph.

Allowed: the dynamics node's outputs (topics.OUTPUT_TOPICS), its /diagnostics and the crank
input the demo's bench simulator publishes, under the demo's namespace; every field path is
resolved against the message type itself (rclpy's message classes), every diagnostics key
against what a real node reports, and the cycle script's fields against topics.CYCLE_FIELDS.
"""

from __future__ import annotations

import importlib
import json
import os
import re
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import pytest
from _ros_harness import Harness
from sensor_msgs.msg import JointState

from piston_vib_ros import topics
from piston_vib_ros.demo.graph import DEMO_NAMESPACE
from piston_vib_ros.nodes.dynamics import NODE_NAME

VIEWS = Path(__file__).resolve().parents[2] / "views"
STATUS_NAME = f"{DEMO_NAMESPACE}/{NODE_NAME}: dynamics"
HARDWARE_ID = "piston_vib"
PUBLISHED = {f"{DEMO_NAMESPACE}/{t}": ty for t, ty in topics.OUTPUT_TOPICS.items()}
PUBLISHED[f"{DEMO_NAMESPACE}/{topics.JOINT_STATE_TOPIC}"] = topics.TYPE_JOINT_STATE  # the bench simulator's
PUBLISHED[topics.DIAGNOSTICS_TOPIC] = topics.TYPE_DIAGNOSTIC_ARRAY
# the same graph on the inline-4 preset (`bench.launch.py preset:=lu2018_i4 namespace:=/piston_vib_demo`)
ENGINE_CYLINDERS = 4
ENGINE_MARKERS = [
    f"{DEMO_NAMESPACE}/{topics.cylinder_prefix(k)}{topics.MARKERS_TOPIC}" for k in range(1, ENGINE_CYLINDERS + 1)
]
_INDEX = re.compile(r"^(?P<name>\w+)(?P<index>\[(\d+|:)\])?$")


def _message_class(type_name: str) -> Any:
    pkg, _, name = type_name.replace("/msg/", "/").partition("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def resolve(type_name: str, fields: list[str]) -> str:
    """The ROS type at the end of `fields` (name or name[i] / name[:]) in `type_name`; raises if absent."""
    current = type_name
    for part in fields:
        m = _INDEX.match(part)
        assert m, f"{part!r} is not a field name"
        cls = _message_class(current)
        known = cls.get_fields_and_field_types()
        assert m["name"] in known, f"{current} has no field {m['name']!r} (fields: {', '.join(known)})"
        current = known[m["name"]]
        if m["index"]:
            seq = re.match(r"^(?:sequence<(.+?)(?:, \d+)?>|(.+)\[\d+\])$", current)
            assert seq, f"{part}: {m['name']} is not an array"
            current = seq[1] or seq[2]
        if "/" in current and not current.startswith("sequence"):
            pkg, name = current.split("/")
            current = f"{pkg}/msg/{name}"
    return current


@pytest.fixture(scope="module")
def diagnostics_keys() -> set[str]:
    """The keys a real dynamics node puts in its diagnostics status after solving a few samples."""
    import rclpy
    from rclpy.context import Context

    ctx = Context()
    rclpy.init(context=ctx)
    h = Harness(ctx, f"/t_views_diag_{os.getpid()}")
    try:
        pub = h.publisher(topics.JOINT_STATE_TOPIC, JointState)
        for k in range(5):
            msg = JointState(name=["crank"], position=[0.1 * k], effort=[1.0], velocity=[])
            msg.header.stamp.sec, msg.header.stamp.nanosec = 1_797_000_000, k * 1_000_000
            pub.publish(msg)
        assert h.diag_at_least({"samples_solved": 5})
        return set(h.diagnostics) - {"_level"}
    finally:
        h.close()
        ctx.try_shutdown()


def test_foxglove_layout_parses_and_names_only_published_topics_and_fields() -> None:
    layout = json.loads((VIEWS / "piston_vib.foxglove.json").read_text())
    panels = layout["configById"]

    def leaves(node: Any) -> list[str]:
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    assert sorted(leaves(layout["layout"])) == sorted(panels)  # every panel placed, none missing
    (script,) = layout["userNodes"].values()
    source = script["sourceCode"]
    inputs = json.loads(re.search(r"export const inputs = (\[.*?\]);", source)[1])
    output = json.loads(re.search(r"export const output = (\".*?\");", source)[1])
    assert inputs == [f"{DEMO_NAMESPACE}/{topics.CYCLE_TOPIC}"]
    assert output.startswith("/studio_script/")
    script_fields = re.findall(r"^\s+(\w+): number\[\];$", source, re.M)
    assert tuple(script_fields) == topics.CYCLE_FIELDS
    plotted = []
    for pid, cfg in panels.items():
        kind = pid.split("!")[0]
        if kind == "Plot":
            paths = [p["value"] for p in cfg["paths"]] + ([cfg["xAxisPath"]["value"]] if "xAxisPath" in cfg else [])
            for path in paths:
                topic, *fields = path.split(".")
                plotted.append(topic)
                if topic == output:
                    assert len(fields) == 1 and _INDEX.match(fields[0])["name"] in topics.CYCLE_FIELDS, path
                    continue
                assert topic in PUBLISHED, f"{path}: {topic} is not a topic of the demo graph"
                assert resolve(PUBLISHED[topic], fields) in ("double", "float"), path  # a number to plot
            if cfg["xAxisVal"] == "currentCustom":
                assert cfg["xAxisPath"]["value"] == f"{output}.crank_deg[:]"  # the cycle against crank angle
        elif kind == "3D":  # the piston drawn by piston/markers, in their frame
            assert cfg["followTf"] == topics.DEFAULT_MARKER_FRAME_ID
            # the one cylinder's piston, or an inline-4's four at their places (whichever graph runs)
            assert set(cfg["topics"]) == {f"{DEMO_NAMESPACE}/{topics.MARKERS_TOPIC}", *ENGINE_MARKERS}
            assert all(layer["frameId"] == topics.DEFAULT_MARKER_FRAME_ID for layer in cfg["layers"].values())
            plotted.append(f"{DEMO_NAMESPACE}/{topics.MARKERS_TOPIC}")
        else:
            assert kind in ("DiagnosticSummary", "DiagnosticStatusPanel"), pid
            assert cfg["topicToRender"] == topics.DIAGNOSTICS_TOPIC
            if kind == "DiagnosticStatusPanel":
                assert cfg["selectedName"] == STATUS_NAME and cfg["selectedHardwareId"] == HARDWARE_ID
    for needed in (topics.WRENCH_TOPIC, topics.DISPLACEMENT_TOPIC, topics.MARKERS_TOPIC):
        assert f"{DEMO_NAMESPACE}/{needed}" in plotted
    assert output in plotted


def _plotjuggler_series(name: str, keys: set[str]) -> None:
    """PlotJuggler's ROS 2 naming: topic/field/field, arrays as field[i], JointState as
    topic/<joint>/position|velocity|effort, DiagnosticArray as topic/<hardware_id>/<status>/<key>."""
    topic = max((t for t in PUBLISHED if name.startswith(t + "/")), key=len, default=None)
    assert topic is not None, f"{name}: not a topic of the demo graph"
    rest = name[len(topic) + 1 :]
    kind = PUBLISHED[topic]
    if kind == topics.TYPE_JOINT_STATE:
        joint, field = rest.split("/")
        assert joint == topics.DEFAULT_JOINT_NAME and field in ("position", "velocity", "effort"), name
    elif kind == topics.TYPE_DIAGNOSTIC_ARRAY:
        assert rest.startswith(f"{HARDWARE_ID}/{STATUS_NAME}/"), name
        key = rest[len(f"{HARDWARE_ID}/{STATUS_NAME}/") :]
        assert key in keys, f"{name}: the node reports no {key!r} (it reports {sorted(keys)})"
        return
    else:
        assert resolve(kind, rest.split("/")) in ("double", "float"), name


@pytest.mark.ros
def test_plotjuggler_layout_parses_and_names_only_published_topics_and_fields(diagnostics_keys: set[str]) -> None:
    root = ET.parse(VIEWS / "piston_vib.plotjuggler.xml").getroot()
    assert root.tag == "root"
    tabs = root.findall("./tabbed_widget/Tab")
    assert [t.get("tab_name") for t in tabs] == ["piston", "crank angle", "diagnostics"]
    names = []
    for plot in root.iter("plot"):
        assert plot.get("mode") in ("TimeSeries", "XYPlot")
        for curve in plot.findall("curve"):
            if plot.get("mode") == "XYPlot":
                x, y = curve.get("curve_x"), curve.get("curve_y")
                assert x == f"{DEMO_NAMESPACE}/{topics.JOINT_STATE_TOPIC}/{topics.DEFAULT_JOINT_NAME}/position"
                names += [x, y]
            else:
                names.append(curve.get("name"))
    for name in names:
        _plotjuggler_series(name, diagnostics_keys)
    assert any(n.endswith("wrench/force/x") for n in names) and any("displacement/vector" in n for n in names)
    assert any(n.startswith(topics.DIAGNOSTICS_TOPIC) for n in names)
    (sub,) = [p for p in root.iter("plugin") if p.get("ID") == "ROS2 Topic Subscriber"]
    for topic in sub.find("selected_topics").get("value").split(";"):
        assert topic in PUBLISHED, topic


@pytest.mark.ros
def test_the_checks_catch_a_wrong_name(diagnostics_keys: set[str]) -> None:
    with pytest.raises(AssertionError, match="has no field 'forse'"):
        resolve(topics.TYPE_WRENCH_STAMPED, ["wrench", "forse", "x"])
    with pytest.raises(AssertionError, match="not a topic of the demo graph"):
        _plotjuggler_series("/piston/wrench/wrench/force/x", diagnostics_keys)  # root namespace: not the demo's
    with pytest.raises(AssertionError, match="reports no 'samples_sloved'"):
        _plotjuggler_series(f"/diagnostics/{HARDWARE_ID}/{STATUS_NAME}/samples_sloved", diagnostics_keys)
    assert resolve(topics.TYPE_FLOAT64_MULTI_ARRAY, ["data[0]"]) == "double"
    # the same checks pass the names spelt right: what they caught above was the wrong name
    _plotjuggler_series(f"{DEMO_NAMESPACE}/{topics.WRENCH_TOPIC}/wrench/force/x", diagnostics_keys)
    _plotjuggler_series(f"/diagnostics/{HARDWARE_ID}/{STATUS_NAME}/samples_solved", diagnostics_keys)


def test_rviz_config_shows_the_markers_in_their_frame() -> None:
    """RViz2's config (YAML): a MarkerArray display of the demo's piston/markers, reliable as the node
    publishes them, and the fixed frame their default frame, so no TF is needed."""
    import yaml

    from piston_vib_ros.settings import DYNAMICS

    config = yaml.safe_load((VIEWS / "piston_vib.rviz").read_text())
    manager = config["Visualization Manager"]
    assert manager["Global Options"]["Fixed Frame"] == DYNAMICS["marker_frame_id"].default
    (display,) = [d for d in manager["Displays"] if d["Class"] == "rviz_default_plugins/MarkerArray"]
    assert display["Enabled"] is True
    assert display["Topic"]["Value"] == f"{DEMO_NAMESPACE}/{topics.MARKERS_TOPIC}"
    assert display["Topic"]["Reliability Policy"] == "Reliable"
    assert manager["Views"]["Current"]["Class"] == "rviz_default_plugins/Orbit"


def test_engine_rviz_config_shows_every_cylinder_of_the_inline_4() -> None:
    """The engine's RViz2 config: one MarkerArray display per cylinder topic of the inline-4 preset's node,
    in the markers' frame."""
    import yaml

    from piston_vib_core.params_files import load_preset
    from piston_vib_ros.settings import DYNAMICS

    assert load_preset("lu2018_i4").cylinders == ENGINE_CYLINDERS
    manager = yaml.safe_load((VIEWS / "piston_vib_engine.rviz").read_text())["Visualization Manager"]
    assert manager["Global Options"]["Fixed Frame"] == DYNAMICS["marker_frame_id"].default
    displays = [d for d in manager["Displays"] if d["Class"] == "rviz_default_plugins/MarkerArray"]
    assert [d["Topic"]["Value"] for d in displays] == ENGINE_MARKERS
    assert all(d["Enabled"] is True and d["Topic"]["Reliability Policy"] == "Reliable" for d in displays)
