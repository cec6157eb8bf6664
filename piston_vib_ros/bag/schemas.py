"""Message definitions for MCAP Schema records, laid out exactly as rosbag2 (Jazzy) writes them.

rosbag2's LocalMessageDefinitionSource reads `share/<pkg>/msg/<Type>.msg`, collects the non-
primitive field types of each text (a type without a package takes the package of the text it
appears in), and appends each dependency once, depth first, in sorted order, as
    "\\n" + "=" * 80 + "\\n" + "MSG: pkg/Type\\n" + text
The type hash (RIHS01_...) comes from `share/<pkg>/msg/<Type>.json`, the file rosidl generates.
Package share directories are searched in AMENT_PREFIX_PATH and then `sys.prefix` (the wheels'
share/ lives there and a sourced colcon workspace replaces AMENT_PREFIX_PATH).
"""

from __future__ import annotations

import json
import os
import re
import sys
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from piston_vib_core.errors import PistonVibError

SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"
SEPARATOR = "=" * 80

_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_PRIMITIVES = frozenset(
    [
        "bool",
        "byte",
        "char",
        "float32",
        "float64",
        "int8",
        "uint8",
        "int16",
        "uint16",
        "int32",
        "uint32",
        "int64",
        "uint64",
        "string",
    ]
)
_NAME = r"[a-zA-Z][a-zA-Z0-9_]*"
_TYPE_NAME = re.compile(rf"^({_NAME})/(?:({_NAME})/)?({_NAME})$")


class SchemaError(PistonVibError, ValueError):
    """A message type whose definition cannot be found or understood."""


@dataclass(frozen=True)
class MessageSchema:
    """What an MCAP Schema record and a rosbag2 channel need for one type."""

    name: str  # pkg/msg/Type
    encoding: str  # ros2msg
    text: str  # full definition text with dependencies
    type_hash: str  # RIHS01_..., "" when the .json is not installed

    @property
    def data(self) -> bytes:
        return self.text.encode()


def split_type_name(type_name: str) -> tuple[str, str, str]:
    """'pkg/msg/Type' or 'pkg/Type' -> ('pkg', 'msg', 'Type')."""
    match = _TYPE_NAME.match(type_name)
    if not match:
        raise SchemaError(f"message type {type_name!r} is not of the form pkg/msg/Type")
    pkg, namespace, name = match.groups()
    return pkg, namespace or "msg", name


def share_prefixes() -> list[Path]:
    """Install prefixes to search, in order: AMENT_PREFIX_PATH, then sys.prefix."""
    prefixes = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    if Path(sys.prefix) not in prefixes:
        prefixes.append(Path(sys.prefix))
    return prefixes


def _find_file(pkg: str, namespace: str, name: str, ext: str, prefixes: tuple[Path, ...]) -> Path | None:
    for prefix in prefixes:
        path = prefix / "share" / pkg / namespace / f"{name}{ext}"
        if path.is_file():
            return path
    return None


def _dependencies(text: str, package: str) -> list[str]:
    deps = set()
    for match in _FIELD_TYPE.finditer(text):
        field_type = match.group(1)
        if field_type in _PRIMITIVES:
            continue
        deps.add(field_type if "/" in field_type else f"{package}/{field_type}")
    return sorted(deps)  # rosbag2 keeps them in a std::set


@lru_cache(maxsize=256)
def _load(type_name: str, prefixes: tuple[Path, ...]) -> tuple[str, list[str]]:
    pkg, namespace, name = split_type_name(type_name)
    path = _find_file(pkg, namespace, name, ".msg", prefixes)
    if path is None:
        where = ", ".join(str(p / "share") for p in prefixes)
        raise SchemaError(f"no definition of {type_name} ({pkg}/{namespace}/{name}.msg not found under {where})")
    text = path.read_text(encoding="utf-8")
    return text, _dependencies(text, pkg)


def definition_text(type_name: str, prefixes: tuple[Path, ...] | None = None) -> str:
    """The full ros2msg text of `type_name`, byte for byte as rosbag2 stores it."""
    prefixes = tuple(share_prefixes()) if prefixes is None else prefixes
    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise SchemaError(f"definition of {type_name} nests too deep")
        text, deps = _load(name, prefixes)
        out = [text]
        for dep in deps:
            if dep not in seen:
                seen.add(dep)
                out.append(f"\n{SEPARATOR}\nMSG: {dep}\n")
                out.append(append(dep, depth - 1))
        return "".join(out)

    return append(type_name, 50)


def type_hash(type_name: str, prefixes: tuple[Path, ...] | None = None) -> str:
    """RIHS01 hash of `type_name` from its rosidl .json, or "" if that file is missing."""
    prefixes = tuple(share_prefixes()) if prefixes is None else prefixes
    pkg, namespace, name = split_type_name(type_name)
    path = _find_file(pkg, namespace, name, ".json", prefixes)
    if path is None:
        return ""
    full = f"{pkg}/{namespace}/{name}"
    try:
        for entry in json.loads(path.read_text(encoding="utf-8")).get("type_hashes", []):
            if entry.get("type_name") == full:
                return str(entry.get("hash_string", ""))
    except (OSError, ValueError):
        return ""
    return ""


def message_schema(type_name: str) -> MessageSchema:
    """Schema of `type_name` ('pkg/msg/Type'); raises SchemaError if it is not installed."""
    pkg, namespace, name = split_type_name(type_name)
    full = f"{pkg}/{namespace}/{name}"
    prefixes = tuple(share_prefixes())
    return MessageSchema(full, SCHEMA_ENCODING, definition_text(full, prefixes), type_hash(full, prefixes))
