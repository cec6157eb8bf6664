"""Schema text, type hashes and QoS metadata exactly as rosbag2 (Jazzy) writes them."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
import yaml

from piston_vib_ros import topics
from piston_vib_ros.bag import SchemaError, message_schema
from piston_vib_ros.bag.qos import DEFAULT_PROFILE, parse_profiles, profile_from_rclpy, profiles_yaml

SHARE = Path(sys.prefix) / "share"
SEP = "=" * 80


def msg(pkg: str, name: str) -> str:
    return (SHARE / pkg / "msg" / f"{name}.msg").read_text()


def test_joint_state_text_is_rosbag2s_concatenation() -> None:
    """Root text, then each dependency depth first, once, after "\\n" + 80 '=' + "MSG: pkg/Type"."""
    expected = (
        msg("sensor_msgs", "JointState")
        + f"\n{SEP}\nMSG: std_msgs/Header\n"
        + msg("std_msgs", "Header")
        + f"\n{SEP}\nMSG: builtin_interfaces/Time\n"
        + msg("builtin_interfaces", "Time")
    )
    schema = message_schema(topics.TYPE_JOINT_STATE)
    assert schema.name == "sensor_msgs/msg/JointState"
    assert schema.encoding == "ros2msg"
    assert schema.text == expected


def test_wrench_stamped_dependencies_sorted_and_each_once() -> None:
    """rosbag2 keeps dependencies in a std::set: geometry_msgs/Wrench before std_msgs/Header;
    Vector3 (used twice by Wrench) appears once, nested under Wrench."""
    text = message_schema(topics.TYPE_WRENCH_STAMPED).text
    headers = [ln for ln in text.splitlines() if ln.startswith("MSG: ")]
    assert headers == [
        "MSG: geometry_msgs/Wrench",
        "MSG: geometry_msgs/Vector3",
        "MSG: std_msgs/Header",
        "MSG: builtin_interfaces/Time",
    ]
    lines = text.splitlines()
    for i, line in enumerate(lines):
        if line.startswith("MSG: "):
            assert lines[i - 1] == SEP  # docs/interfaces.md: a line of 80 '=' then `MSG: pkg/Type`


@pytest.mark.parametrize("type_name", sorted(set(topics.INPUT_TOPICS.values()) | set(topics.OUTPUT_TOPICS.values())))
def test_every_graph_type_has_schema_and_hash(type_name: str) -> None:
    schema = message_schema(type_name)
    pkg, _, name = type_name.split("/")
    hashes = json.loads((SHARE / pkg / "msg" / f"{name}.json").read_text())["type_hashes"]
    assert schema.type_hash == next(h["hash_string"] for h in hashes if h["type_name"] == type_name)
    assert schema.type_hash.startswith("RIHS01_") and len(schema.type_hash) == 7 + 64
    assert schema.text.startswith(msg(pkg, name))


@pytest.mark.parametrize(
    "type_name",
    sorted(set(topics.INPUT_TOPICS.values()) | set(topics.OUTPUT_TOPICS.values()) | {topics.TYPE_DIAGNOSTIC_ARRAY}),
)
def test_type_hash_equals_an_independent_computation(type_name: str) -> None:
    """RIHS01 computed by rosbags (its own implementation of REP 2011's type description hash)
    from the schema text we store: the text and the hash describe the same type."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    schema = message_schema(type_name)
    store = get_typestore(Stores.EMPTY)
    parts = schema.text.split("\n" + SEP + "\n")
    types = get_types_from_msg(parts[0], type_name)
    for part in parts[1:]:
        head, _, body = part.partition("\n")
        dep = head.removeprefix("MSG: ")
        types |= get_types_from_msg(body, dep.replace("/", "/msg/", 1) if dep.count("/") == 1 else dep)
    store.register(types)
    assert store.hash_rihs01(type_name) == schema.type_hash
    assert get_typestore(Stores.ROS2_JAZZY).hash_rihs01(type_name) == schema.type_hash


def test_schema_text_parses_in_the_independent_readers() -> None:
    from mcap_ros2._dynamic import generate_dynamic
    from rosbags.typesys import get_types_from_msg

    for type_name in (topics.TYPE_JOINT_STATE, topics.TYPE_FLOAT64_MULTI_ARRAY, topics.TYPE_WRENCH_STAMPED):
        text = message_schema(type_name).text
        assert type_name.replace("/msg/", "/") in {k.replace("/msg/", "/") for k in generate_dynamic(type_name, text)}
        assert type_name in get_types_from_msg(msg(*type_name.split("/")[::2]), type_name)


def test_unknown_type_is_a_clear_error() -> None:
    with pytest.raises(SchemaError, match="no definition of nosuch_msgs/msg/Thing"):
        message_schema("nosuch_msgs/msg/Thing")
    with pytest.raises(SchemaError, match="not of the form"):
        message_schema("JointState")


def test_default_qos_text_is_yaml_cpp_dump_of_rosbag2_default() -> None:
    assert profiles_yaml(None) == (
        "- history: keep_last\n  depth: 10\n  reliability: reliable\n  durability: volatile\n"
        "  deadline:\n    sec: 0\n    nsec: 0\n  lifespan:\n    sec: 0\n    nsec: 0\n"
        "  liveliness: system_default\n  liveliness_lease_duration:\n    sec: 0\n    nsec: 0\n"
        "  avoid_ros_namespace_conventions: false"
    )
    assert profiles_yaml([]) == "[]"
    assert parse_profiles(profiles_yaml(None)) == [DEFAULT_PROFILE]


def test_qos_from_rclpy_profile_round_trips() -> None:
    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    qos = QoSProfile(depth=7, reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    qos.deadline = Duration(seconds=1, nanoseconds=5)
    profile = profile_from_rclpy(qos)
    assert profile["reliability"] == "best_effort" and profile["durability"] == "transient_local"
    assert profile["depth"] == 7 and profile["deadline"] == {"sec": 1, "nsec": 5}
    text = profiles_yaml([profile, DEFAULT_PROFILE])
    assert yaml.safe_load(text)[0]["reliability"] == "best_effort"
    assert parse_profiles(text) == [profile, DEFAULT_PROFILE]
    # rosbag2 before Jazzy wrote enum integers; those still parse
    assert (
        parse_profiles("- history: 1\n  depth: 5\n  reliability: 2\n  durability: 2\n  liveliness: 1")[0]["reliability"]
        == "best_effort"
    )
