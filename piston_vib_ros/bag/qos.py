"""`offered_qos_profiles` channel metadata: the YAML text rosbag2 (Jazzy, metadata version 9) writes.

rosbag2 serialises a list of QoS profiles with yaml-cpp: enum policies as rmw's short strings
(`keep_last`, `reliable`, ...), durations as {sec, nsec}, no trailing newline. A profile is a
plain dict here (keys as below; missing keys take rosbag2's defaults), so this module does not
need rclpy; `profile_from_rclpy()` converts an rclpy QoSProfile when one is at hand.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import yaml

# rmw's names for the enum values (rmw/qos_string_conversions.c); index = rmw enum value.
HISTORY = ("system_default", "keep_last", "keep_all", "unknown")
RELIABILITY = ("system_default", "reliable", "best_effort", "unknown", "best_available")
DURABILITY = ("system_default", "transient_local", "volatile", "unknown", "best_available")
LIVELINESS = ("system_default", "automatic", "", "manual_by_topic", "unknown", "best_available")

INFINITE_NS = 9223372036854775807  # RMW_DURATION_INFINITE
_POLICIES = {"history": HISTORY, "reliability": RELIABILITY, "durability": DURABILITY, "liveliness": LIVELINESS}
_DURATIONS = ("deadline", "lifespan", "liveliness_lease_duration")
_ORDER = (
    "history",
    "depth",
    "reliability",
    "durability",
    "deadline",
    "lifespan",
    "liveliness",
    "liveliness_lease_duration",
    "avoid_ros_namespace_conventions",
)

# rosbag2's Rosbag2QoS{} (rclcpp::QoS(10)): what it stores when it knows nothing better.
DEFAULT_PROFILE: dict[str, Any] = {
    "history": "keep_last",
    "depth": 10,
    "reliability": "reliable",
    "durability": "volatile",
    "deadline": {"sec": 0, "nsec": 0},
    "lifespan": {"sec": 0, "nsec": 0},
    "liveliness": "system_default",
    "liveliness_lease_duration": {"sec": 0, "nsec": 0},
    "avoid_ros_namespace_conventions": False,
}


def _policy(key: str, value: Any) -> str:
    names = _POLICIES[key]
    if isinstance(value, str):
        value = value.lower()
        if value not in names or not value:
            raise ValueError(f"QoS {key}={value!r}: one of {', '.join(n for n in names if n)}")
        return value
    index = int(value)
    if not 0 <= index < len(names) or not names[index]:
        raise ValueError(f"QoS {key}={value!r}: not an rmw enum value")
    return names[index]


def _duration(key: str, value: Any) -> dict[str, int]:
    if isinstance(value, Mapping):
        return {"sec": int(value.get("sec", 0)), "nsec": int(value.get("nsec", 0))}
    ns = int(value)  # nanoseconds
    if ns < 0:
        raise ValueError(f"QoS {key}={value!r}: must be >= 0 ns")
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def normalize_profile(profile: Mapping[str, Any]) -> dict[str, Any]:
    """A complete profile dict in rosbag2's key order; durations may be given in ns."""
    unknown = sorted(set(profile) - set(_ORDER))
    if unknown:
        raise ValueError(f"unknown QoS key {unknown[0]!r}; known: {', '.join(_ORDER)}")
    out: dict[str, Any] = {}
    for key in _ORDER:
        value = profile.get(key, DEFAULT_PROFILE[key])
        if key in _POLICIES:
            out[key] = _policy(key, value)
        elif key in _DURATIONS:
            out[key] = _duration(key, value)
        elif key == "depth":
            out[key] = int(value)
        else:
            out[key] = bool(value)
    return out


def _scalar(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def profiles_yaml(profiles: Sequence[Mapping[str, Any]] | None) -> str:
    """The `offered_qos_profiles` text, formatted as yaml-cpp's Dump formats it."""
    if profiles is None:
        profiles = [DEFAULT_PROFILE]
    if not profiles:
        return "[]"
    lines: list[str] = []
    for profile in profiles:
        full = normalize_profile(profile)
        first = True
        for key in _ORDER:
            prefix = "- " if first else "  "
            first = False
            value = full[key]
            if isinstance(value, dict):
                lines.append(f"{prefix}{key}:")
                lines.append(f"    sec: {value['sec']}")
                lines.append(f"    nsec: {value['nsec']}")
            else:
                lines.append(f"{prefix}{key}: {_scalar(value)}")
    return "\n".join(lines)


# libyaml's loader where PyYAML has it (the same safe schema): 9 ms -> about 1 ms per channel, paid for
# every channel of every file closed (the bag's metadata record) and read
_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def parse_profiles(text: str) -> list[dict[str, Any]]:
    """Profiles from `offered_qos_profiles` text (rosbag2 version 9 strings or older ints)."""
    if not text.strip():
        return []
    data = yaml.load(text, Loader=_LOADER)
    if not isinstance(data, list):
        raise ValueError("offered_qos_profiles is not a YAML list")
    return [normalize_profile({k: v for k, v in item.items() if k in _ORDER}) for item in data]


def profile_from_rclpy(qos: Any) -> dict[str, Any]:
    """Profile dict of an rclpy QoSProfile (or anything with the same attributes)."""

    def ns(duration: Any) -> int:
        value = getattr(duration, "nanoseconds", duration)
        return min(int(value), INFINITE_NS)

    return normalize_profile(
        {
            "history": int(qos.history),
            "depth": int(qos.depth),
            "reliability": int(qos.reliability),
            "durability": int(qos.durability),
            "deadline": ns(qos.deadline),
            "lifespan": ns(qos.lifespan),
            "liveliness": int(qos.liveliness),
            "liveliness_lease_duration": ns(qos.liveliness_lease_duration),
            "avoid_ros_namespace_conventions": bool(qos.avoid_ros_namespace_conventions),
        }
    )
