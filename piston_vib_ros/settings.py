"""Every ROS parameter of both nodes, with unit, range and default, in one table (no rclpy here).

`DYNAMICS` and `SIMULATOR` list each node's own settings (`Setting`: its default, which also
fixes the ROS type, its rule as a core `ParamSpec`, and whether it may change at runtime);
both nodes also take every physical parameter (`piston_vib_core.params.PARAM_SPECS`). The
nodes declare their parameters from here (ros_params.py), validate start-up overrides and
runtime changes with the same rules, `--help` prints them (node_help.py), and `piston-vib
solve/replay --params FILE` knows from here which keys of a ROS params file are the nodes'.

Unknown keys: a key that is no parameter of either node is an error naming the nearest known
name; a key of the *other* node (a shared `/**` section, or `-p rpm:=...` given to the dynamics
node) is reported in one warning line and not used.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from piston_vib_core.params import (
    COMBUSTION_NAMES,
    CYLINDER_KEY,
    CYLINDER_PARAM_NAMES,
    DEFAULT_RPM,
    OPERATING_POINT_SPECS,
    PARAM_NAMES,
    PARAM_SPECS,
    ParameterError,
    ParamSpec,
)
from piston_vib_core.stream import MODELS
from piston_vib_ros import topics
from piston_vib_ros.nodes.bench_signals import MODES
from piston_vib_ros.replay.pressure_pairing import DEFAULT_PAIRING as _PAIRING
from piston_vib_ros.replay.pressure_pairing import PairingSettings

DYNAMICS_NODE = "piston_dynamics"
SIMULATOR_NODE = "bench_simulator"
EXECUTORS = ("single_threaded", "events")
QOS_CHOICES = ("best_effort", "reliable")
SIMULATOR_OUTPUTS = ("joint_state", "pair", "pressure", "batch")
# Declared by rclpy itself on every node.
ROS_BUILTIN = ("use_sim_time", "start_type_description_service")
# cylinder.* settings that no longer exist, and what replaced them (an override of one is refused): the
# combustion settings became physical parameters of the same names (PistonParams.cylinder_params()).
RETIRED = {
    "cylinder.polytropic_exponent": "the physical parameters compression_exponent and expansion_exponent",
    "cylinder.crankcase_pressure_pa": "the physical parameter crankcase_pressure_pa",
    **{f"cylinder.{name}": f"the physical parameter {name}" for name in COMBUSTION_NAMES},
}


@dataclass(frozen=True)
class Setting:
    """One node parameter: default (its Python type is the ROS type), rule, mutability.

    `fixed`: informative only (e.g. array layouts): shown, but an override is refused.
    `nonempty`: a string or list that must not be empty. A list's `spec.choices` are the
    allowed items.
    """

    default: Any
    spec: ParamSpec
    read_only: bool = True
    fixed: bool = False
    nonempty: bool = False

    @property
    def kind(self) -> type:
        return type(self.default)

    def allowed(self) -> str:
        if self.kind is list:
            return "a non-empty list of " + ", ".join(self.spec.choices)
        if self.kind is str and not self.spec.choices:
            return "a non-empty string" if self.nonempty else "a string"
        return self.spec.allowed()

    def check(self, name: str, value: Any) -> Any:
        """`value` (ints accepted for doubles) if it follows the rule, else ParameterError."""
        if self.fixed:
            if value != self.default:
                raise ParameterError(name, value, f"informative, fixed at {self.default!r}")
            return value
        if self.kind is list:
            ok = isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value)
            if not ok or (self.spec.choices and set(value) - set(self.spec.choices)) or not value:
                raise ParameterError(name, list(value) if isinstance(value, tuple) else value, self.allowed())
            return list(value)
        if self.kind is str and not self.spec.choices:
            if not isinstance(value, str) or (self.nonempty and not value):
                raise ParameterError(name, value, self.allowed())
            return value
        return self.spec.check(name, value)


def _num(
    default: float, unit: str, text: str, low: float | None = None, high: float | None = None, **kw: Any
) -> Setting:
    read_only = kw.pop("read_only", True)
    return Setting(float(default), ParamSpec(unit, text, low=low, high=high, **kw), read_only=read_only)


def _int(default: int, text: str, low: int, high: int) -> Setting:
    return Setting(int(default), ParamSpec("", text, kind=int, low=low, high=high))


def _choice(default: str, text: str, choices: Iterable[str], read_only: bool = True) -> Setting:
    return Setting(default, ParamSpec("", text, kind=str, choices=tuple(choices)), read_only=read_only)


def _text(default: str, text: str, read_only: bool = True, nonempty: bool = False, fixed: bool = False) -> Setting:
    return Setting(default, ParamSpec("", text, kind=str), read_only=read_only, nonempty=nonempty, fixed=fixed)


PAIRING_SETTINGS = ("pressure_max_gap_s", "pressure_tolerance_s", "pressure_wait_s", "pressure_max_waiting")


def pairing_settings(values: Mapping[str, Any]) -> PairingSettings:
    """The pressure pairing's parameters from setting name -> value (the node's or replay's options)."""
    return PairingSettings(**{name.removeprefix("pressure_"): values[name] for name in PAIRING_SETTINGS})


DYNAMICS: dict[str, Setting] = {
    "model": _choice("seed", "solver model", MODELS, read_only=False),
    "joint_name": _text(topics.DEFAULT_JOINT_NAME, "JointState joint carrying the crank", False, nonempty=True),
    "frame_id": _text(topics.DEFAULT_FRAME_ID, "header.frame_id of the stamped outputs", read_only=False),
    "max_gap_s": _num(
        0.5,
        "s",
        "gap between samples that restarts the state; also the age limit of the latest angle and pressure",
        0.0,
        1e6,
        low_inclusive=False,
        read_only=False,
    ),
    # cylinder/pressure paired with JointState samples by stamp (replay/pressure_pairing.py)
    "pressure_max_gap_s": _num(
        _PAIRING.max_gap_s,
        "s",
        "a JointState sample between two cylinder/pressure (engine: cylinder_K/pressure) stamps at most this far apart "
        "takes their interpolation",
        0.0,
        1e3,
    ),
    "pressure_tolerance_s": _num(
        _PAIRING.tolerance_s,
        "s",
        "a JointState sample not between two such takes the nearest cylinder/pressure within this of its stamp",
        0.0,
        1e3,
    ),
    "pressure_wait_s": _num(
        _PAIRING.wait_s,
        "s",
        "longest a JointState sample waits for a cylinder/pressure stamped at or after it (none for longer: no stream)",
        0.0,
        1e3,
    ),
    "pressure_max_waiting": _int(
        _PAIRING.max_waiting,
        "JointState samples waiting for their cylinder/pressure at once (beyond: the oldest is decided now)",
        1,
        10_000_000,
    ),
    "qos": _choice("best_effort", "input reliability (best_effort also matches reliable publishers)", QOS_CHOICES),
    "qos_depth": _int(1000, "history depth of inputs and outputs", 1, 1_000_000),
    "record_path": _text("", "MCAP file recording inputs and outputs (empty: off)"),
    "record_compression": _choice("none", "MCAP chunk compression", ("none", "zstd")),
    "executor": _choice("events", "rclpy executor", EXECUTORS),
    "diagnostics_period_s": _num(1.0, "s", "period of /diagnostics", 0.0, 3600.0, low_inclusive=False),
    "warn_period_s": _num(5.0, "s", "throttle of bad-input warnings, per reason", 0.0, 1e6, low_inclusive=False),
    "cycle_deg": _num(
        720.0,
        "deg",
        "engine cycle of piston/cycle: 720 for a 4-stroke, 360 for a 2-stroke",
        0.0,
        3600.0,
        low_inclusive=False,
        read_only=False,
    ),
    "cycle_resolution_deg": _num(
        0.5, "deg", "crank-angle bin of piston/cycle; 0 turns piston/cycle off", 0.0, 3600.0, read_only=False
    ),
    "cycle_offset_deg": _num(
        0.0, "deg", "cycle angle at input angle 0 (0 or 360 for an angle wrapped to one revolution)", read_only=False
    ),
    "marker_rate_hz": _num(
        30.0, "Hz", "piston/markers per second of stamp time, whatever the input rate (0: off)", 0.0, 1000.0
    ),
    "marker_magnification": _num(
        0.0, "", "lateral magnification of piston/markers (0: the clearance drawn as a tenth of the bore)", 0.0, 1e9
    ),
    "marker_frame_id": _text(topics.DEFAULT_MARKER_FRAME_ID, "header.frame_id of piston/markers", nonempty=True),
    "force_layout": _text(topics.FORCE_LAYOUT_LABEL, "order of piston/force data", fixed=True),
    "batch_in_layout": _text(
        ",".join(topics.BATCH_IN_FIELDS) + "[,pressure_pa]", "fields of crank/batch rows", fixed=True
    ),
    "batch_out_layout": _text(",".join(topics.BATCH_OUT_FIELDS), "fields of piston/batch rows", fixed=True),
    "cycle_layout": _text(",".join(topics.CYCLE_FIELDS), "fields of piston/cycle rows (+ extra)", fixed=True),
}


def _simulator() -> dict[str, Setting]:
    table: dict[str, Setting] = {
        "mode": _choice("pressure", "signals: fired engine, motored engine, or the source's step excitation", MODES),
        # the core's rule; its value: a preset's /** section states its source's speed (params.py)
        "rpm": Setting(DEFAULT_RPM, OPERATING_POINT_SPECS["rpm"], read_only=True),
        "speed_variation": _num(
            0.0, "", "cyclic speed variation, peak to peak over mean speed", 0.0, 1.0, high_inclusive=False
        ),
        "speed_variation_order": _num(
            0.5,
            "",
            "speed variations per crank revolution (0.5: once per 720 deg cycle)",
            0.0,
            1000.0,
            low_inclusive=False,
        ),
        "rate_hz": _num(1000.0, "Hz", "samples per second", 0.0, 1e7, low_inclusive=False),
        "batch_size": _int(100, "rows per crank/batch message", 1, 10_000_000),
        "publish": Setting(
            ["joint_state", "pressure"], ParamSpec("", "what to publish", kind=str, choices=SIMULATOR_OUTPUTS)
        ),
        "batch_time": _choice(
            "epoch", "crank/batch t column: epoch (stamp in float s) or relative (s since start)", ("epoch", "relative")
        ),
        "duration_s": _num(0.0, "s", "stop after this much simulated time; 0 runs until shut down", 0.0, 1e7),
        "joint_name": _text(topics.DEFAULT_JOINT_NAME, "JointState joint name", nonempty=True),
        "wrap_angle": Setting(True, ParamSpec("", "publish theta wrapped to [0, 2 pi) (false: unwrapped)", kind=bool)),
        "qos": _choice("reliable", "publisher reliability", ("reliable", "best_effort")),
        "qos_depth": _int(1000, "publisher history depth", 1, 1_000_000),
        "executor": _choice("single_threaded", "rclpy executor", EXECUTORS),
        "wait_for_subscribers": _int(
            1, "start only once every publisher has this many subscribers (0: start at once)", 0, 1000
        ),
        "wait_timeout_s": _num(
            30.0, "s", "how long to wait for them before giving up (exit code 1)", 0.0, 1e6, low_inclusive=False
        ),
        "max_in_flight": _int(
            0,
            "back-pressure: at most this many samples published and not yet answered by the dynamics node "
            "(0: real time, no pacing)",
            0,
            1_000_000,
        ),
        "pace_timeout_s": _num(
            5.0,
            "s",
            "with max_in_flight: how long to wait for an answer before releasing the samples in flight",
            0.0,
            1e6,
            low_inclusive=False,
        ),
    }
    return table


SIMULATOR: dict[str, Setting] = _simulator()
NODE_SETTINGS: dict[str, dict[str, Setting]] = {DYNAMICS_NODE: DYNAMICS, SIMULATOR_NODE: SIMULATOR}
# Keys of a ROS params file that belong to the nodes, not to the physics (for solve/replay --params).
ALL_NODE_KEYS: frozenset[str] = frozenset(DYNAMICS) | frozenset(SIMULATOR) | frozenset(ROS_BUILTIN)


def read_engine_params(path: str | Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """(physical parameters, the nodes' own settings) of a parameter file, read as the dynamics
    node reads a ROS params file (its `/**` and `piston_dynamics` sections): what `--params FILE`
    means for solve, replay, plot and sweep. Unknown keys raise UnknownParameterError."""
    from piston_vib_core.params_files import split_param_file

    return split_param_file(path, DYNAMICS_NODE, ALL_NODE_KEYS)


@dataclass
class OverrideReport:
    """What a node makes of the parameter overrides it was started with."""

    values: dict[str, Any]  # name -> value to declare with (ints turned into doubles where due)
    foreign: list[str]  # the other node's parameters: not used, one warning


def check_overrides(node: str, overrides: Mapping[str, Any], declared: Iterable[str] = ()) -> OverrideReport:
    """Validate a node's start-up overrides (`-p`, `--params-file`): names, types, ranges.

    Raises ParameterError (UnknownParameterError with the nearest name) on the first problem;
    cross-parameter rules are the core's (PistonParams) and are checked when the node builds it.
    `declared`: names rclpy itself declared (use_sim_time, ...), accepted as they are.
    """
    from piston_vib_core.params import UnknownParameterError

    own = NODE_SETTINGS[node]
    other = {n: s for name, table in NODE_SETTINGS.items() if name != node for n, s in table.items()}
    builtin = set(ROS_BUILTIN) | set(declared)
    values: dict[str, Any] = {}
    foreign: list[str] = []
    for name, value in overrides.items():
        if name in PARAM_SPECS:
            values[name] = _check_physical(name, value)
        elif (key := CYLINDER_KEY.match(name)) is not None:  # cylinder_K.NAME: one cylinder's (docs/engine.md)
            if key.group(2) not in CYLINDER_PARAM_NAMES:
                raise UnknownParameterError(name, value, [f"cylinder_{key.group(1)}.{p}" for p in CYLINDER_PARAM_NAMES])
            values[name] = _check_physical(key.group(2), value)
        elif name in own:
            values[name] = own[name].check(name, value)
        elif name in builtin:
            values[name] = value
        elif name in other:
            foreign.append(name)
        elif name in RETIRED:
            raise ParameterError(name, value, f"no longer a setting: replaced by {RETIRED[name]}")
        else:
            raise UnknownParameterError(name, value, [*PARAM_NAMES, *own, *builtin, *other])
    return OverrideReport(values, foreign)


DERIVED = -1.0  # ROS value of an optional physical parameter that is derived (None in the core)


def _check_physical(name: str, value: Any) -> Any:
    """A physical parameter's ROS value (ints accepted for doubles; DERIVED for optional ones)."""
    spec = PARAM_SPECS[name]
    if spec.kind is list:  # a flat double array, [] for null (ros_params.py)
        if value is None or (not isinstance(value, str) and hasattr(value, "__len__") and len(value) == 0):
            return []
        return [float(x) for pair in spec.check(name, value) for x in pair]
    if spec.form:  # free text: "" for null (ros_params.py)
        return "" if value in (None, "") else spec.check(name, value)
    if spec.optional and isinstance(value, (int, float)) and not isinstance(value, bool) and value == DERIVED:
        return DERIVED
    checked = spec.check(name, value)
    return float(checked) if spec.kind is float else checked


def ros_type_name(value: Any) -> str:
    """The ROS type name of a default value (for help texts)."""
    names = {bool: "bool", int: "integer", float: "double", str: "string", list: "string array"}
    return names.get(type(value), type(value).__name__)


def to_ros_value(name: str, value: Any) -> Any:
    """Core value -> ROS parameter value (None -> DERIVED for optional parameters)."""
    spec = PARAM_SPECS[name]
    if spec.kind is list:
        return [] if value is None else [float(v) for pair in value for v in pair]
    if spec.form:  # free text (a firing order, throw angles): "" = null
        return "" if value is None else str(value)
    if value is None and spec.optional:
        return DERIVED
    if spec.kind is float:
        return float(value)
    return value


def from_ros_value(name: str, value: Any) -> Any:
    """ROS parameter value -> core value (DERIVED -> None for optional parameters)."""
    spec = PARAM_SPECS[name]
    if spec.kind is list:
        if value is None or (not isinstance(value, str) and hasattr(value, "__len__") and len(value) == 0):
            return None
        return value if isinstance(value, str) else list(value)
    if spec.form:
        return None if value in (None, "") else value
    if spec.optional and (value is None or (isinstance(value, float) and value == DERIVED)):
        return None
    return value
