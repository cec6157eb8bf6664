"""rclpy helpers shared by `piston-vib record` and `play`: message classes by name, QoS choices.

QoS rules follow rosbag2: a recorder requests reliable only when every publisher offers it
(else best effort, which matches both) and transient_local only when every publisher offers
it; a player offers the recorded profile when all recorded profiles agree on the policies that
matter for compatibility, with keep_last history, else rclpy's defaults.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping, Sequence
from typing import Any

from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy

from piston_vib_core.errors import PistonVibError
from piston_vib_ros.bag.qos import INFINITE_NS, normalize_profile
from piston_vib_ros.bag.schemas import split_type_name


class UnknownType(PistonVibError, LookupError):
    """A message type whose Python module is not installed."""


def message_class(type_name: str) -> type:
    """The rclpy message class of 'pkg/msg/Type'."""
    pkg, namespace, name = split_type_name(type_name)
    try:
        cls: type = getattr(importlib.import_module(f"{pkg}.{namespace}"), name)
        return cls
    except (ImportError, AttributeError):
        raise UnknownType(f"message type {type_name} is not installed") from None


def request_qos(endpoints: Sequence[Any], depth: int = 100) -> QoSProfile:
    """The subscription QoS that matches every publisher in `endpoints` (TopicEndpointInfo)."""
    profiles = [e.qos_profile for e in endpoints]
    reliable = bool(profiles) and all(p.reliability == ReliabilityPolicy.RELIABLE for p in profiles)
    latched = bool(profiles) and all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in profiles)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


_KEYS = ("reliability", "durability", "deadline", "liveliness", "liveliness_lease_duration")


def offer_qos(profiles: Sequence[Mapping[str, Any]], depth: int = 1000) -> QoSProfile:
    """A publisher QoS for playing back a topic recorded with `profiles` (offered_qos_profiles).

    History is KEEP_LAST `depth` (1 s at 1 kHz, as the dynamics node's inputs): a reliable
    writer drops its oldest unacknowledged samples once that fills, which a subscriber stalled
    on a loaded machine would otherwise cost.
    """
    full = [normalize_profile(p) for p in profiles]
    if not full or any({k: p[k] for k in _KEYS} != {k: full[0][k] for k in _KEYS} for p in full):
        return QoSProfile(depth=depth)
    p = full[0]
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth)
    qos.reliability = _enum(ReliabilityPolicy, p["reliability"], ReliabilityPolicy.RELIABLE)
    qos.durability = _enum(DurabilityPolicy, p["durability"], DurabilityPolicy.VOLATILE)
    qos.liveliness = _enum(LivelinessPolicy, p["liveliness"], LivelinessPolicy.SYSTEM_DEFAULT)
    for key in ("deadline", "lifespan", "liveliness_lease_duration"):
        ns = p[key]["sec"] * 1_000_000_000 + p[key]["nsec"]
        if 0 < ns < INFINITE_NS:
            setattr(qos, key, Duration(nanoseconds=ns))
    return qos


def _enum(kind: Any, name: str, default: Any) -> Any:
    if name in ("unknown", "system_default", "best_available"):
        return default
    return kind[name.upper()]
