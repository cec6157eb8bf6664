"""The physical parameters as ROS 2 parameters: one per `PistonParams` field, canonical names.

Each is declared with a ParameterDescriptor built from `PARAM_SPECS`: the description carries
the unit, a FloatingPointRange / IntegerRange its bounds, `additional_constraints` the core's
full rule (exclusive bounds, choices). All physical parameters may change at runtime; a node
validates a change with the core (`PistonParams`), so cross-parameter rules such as
rod_length_m > crank_radius_m hold, and a rejection's reason is the core's ParameterError text.

Optional parameters (null in the core: "derive it"): ROS parameters cannot hold null, and a
statically typed parameter that was once set cannot be unset again, so they are declared as
doubles whose value -1.0 (`DERIVED`) means "derived" (viscosity from oil grade and temperature,
kx and ky from eq 4-6). -1 lies outside every optional parameter's physical range, so it is
never a real value. A preset that wants the derived value simply leaves the key out.

The list-of-pairs parameter (`skirt_profile_table`, [[z_m, drop_m], ...] in the core) is a flat
double array z0, d0, z1, d1, ... as a ROS parameter, the empty array meaning null. rclpy would type
an empty default as a byte array, so it is declared with dynamic typing and checked by the core
like every other value. Booleans, integers and strings with choices are plain ROS parameters.

An engine's per-cylinder overrides (`cylinder_K.NAME`, docs/engine.md) are declared only when given
at start, read-only, with NAME's descriptor (`declare_cylinder_overrides`); `params_from_node` applies
them.

rclpy checks a descriptor's range before any on-set callback; `CoreReasonsNode` replaces the
text of those range rejections with the core's message, so every rejection reads the same.

Presets (config/*.yaml) are ROS params files (`/**: ros__parameters: {...}`); write doubles
with a decimal point (`40.0`, not `40`), since ROS parameters are statically typed.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Iterable, Mapping
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType, SetParametersResult
from rclpy.exceptions import ParameterNotDeclaredException
from rclpy.node import Node
from rclpy.parameter import Parameter

from piston_vib_core.errors import PistonVibError
from piston_vib_core.params import (
    CYLINDER_KEY,
    PARAM_NAMES,
    PARAM_SPECS,
    ParameterError,
    ParamSpec,
    PistonParams,
    from_mapping,
    nearest_name,
)
from piston_vib_ros import settings
from piston_vib_ros.settings import DERIVED, Setting, from_ros_value, to_ros_value

_ROS_TYPES = {
    float: ParameterType.PARAMETER_DOUBLE,
    int: ParameterType.PARAMETER_INTEGER,
    str: ParameterType.PARAMETER_STRING,
    bool: ParameterType.PARAMETER_BOOL,
}
_BIG = sys.float_info.max


def descriptor(name: str, read_only: bool = False) -> ParameterDescriptor:
    """The ParameterDescriptor of physical parameter `name` (unit, range, full rule)."""
    spec = PARAM_SPECS[name]
    unit = f" [{spec.unit}]" if spec.unit else ""
    text = f"{spec.description}{unit}"
    constraints = spec.allowed()
    if spec.kind is list:  # flat double array, [] = null (see the module docstring)
        return ParameterDescriptor(
            name=name,
            description=text + "; [] = null",
            additional_constraints=constraints,
            read_only=read_only,
            dynamic_typing=True,
        )
    if spec.optional and spec.form:  # free text: "" = null
        text += '; "" = derived'
        constraints += ' (ROS: "" selects the derived value)'
    elif spec.optional:
        text += f"; {DERIVED:g} = derived"
        constraints += f" (ROS: {DERIVED:g} selects the derived value)"
    desc = ParameterDescriptor(
        name=name,
        type=_ROS_TYPES[spec.kind],
        description=text,
        additional_constraints=constraints,
        read_only=read_only,
    )
    _add_range(desc, spec)
    return desc


def setting_descriptor(name: str, setting: Setting) -> ParameterDescriptor:
    """The ParameterDescriptor of a node setting (settings.py): unit, rule, range, read-only."""
    unit = f" [{setting.spec.unit}]" if setting.spec.unit else ""
    desc = ParameterDescriptor(
        name=name,
        description=f"{setting.spec.description}{unit}",
        additional_constraints=setting.allowed(),
        read_only=setting.read_only or setting.fixed,
    )
    if setting.kind in (float, int):
        _add_range(desc, setting.spec)
    return desc


def _add_range(desc: ParameterDescriptor, spec: ParamSpec) -> None:
    if spec.kind is float:
        low = -_BIG if spec.low is None else spec.low
        if spec.optional:
            low = min(low, DERIVED)
        high = _BIG if spec.high is None else spec.high
        desc.floating_point_range = [FloatingPointRange(from_value=float(low), to_value=float(high), step=0.0)]
    elif spec.kind is int:
        low_i = -(2**63) if spec.low is None else math.ceil(spec.low)
        high_i = 2**63 - 1 if spec.high is None else math.floor(spec.high)
        desc.integer_range = [IntegerRange(from_value=low_i, to_value=high_i, step=1)]


def declare_settings(node: Node, table: Mapping[str, Setting]) -> None:
    """Declare a node's own settings (settings.DYNAMICS or SIMULATOR) with their descriptors."""
    node.declare_parameters("", [(name, s.default, setting_descriptor(name, s)) for name, s in table.items()])


def check_start_overrides(node: Node, node_name: str) -> list[str]:
    """Validate the overrides a node was started with (`-p`, `--params-file`, constructor).

    Call after `Node.__init__` and before declaring anything of ours: unknown names (with the
    nearest known one), wrong types and out-of-range values raise ParameterError naming the
    key, the value and the rule; an integer given for a double (`-p rpm:=3000`) is taken as
    the double. Returns the names that are the other node's parameters (not used here).

    rclpy keeps the merged overrides of this node (global arguments for its name, node
    arguments, `parameter_overrides=`) in `Node._parameter_overrides` and leaves those it is
    never asked for unused without a word; there is no public accessor (rclcpp has
    NodeOptions::parameter_overrides), so this reads and, for int -> double, rewrites it.
    """
    overrides: dict[str, Parameter] = node._parameter_overrides  # private: see above
    values = {name: p.value for name, p in overrides.items()}
    report = settings.check_overrides(node_name, values, declared=node._parameters)
    for name, value in report.values.items():
        if type(value) is not type(values[name]):
            overrides[name] = Parameter(name, value=value)
    return report.foreign


def declare_physical_parameters(node: Node, defaults: PistonParams | None = None, read_only: bool = False) -> None:
    """Declare every PistonParams field on `node` (overrides from --params-file apply)."""
    base = (defaults or PistonParams()).to_dict()
    node.declare_parameters(
        "",
        [(name, to_ros_value(name, base[name]), descriptor(name, read_only)) for name in PARAM_NAMES],
    )


def declare_cylinder_overrides(node: Node) -> list[str]:
    """Declare, read-only, the per-cylinder overrides (`cylinder_K.NAME`, docs/engine.md) the node was
    started with (check_start_overrides has checked them); their names."""
    names = sorted(name for name in node._parameter_overrides if CYLINDER_KEY.match(name))  # private: see above
    for name in names:
        own = CYLINDER_KEY.match(name).group(2)  # type: ignore[union-attr]
        desc = descriptor(own, read_only=True)
        desc.name = name
        desc.description = f"cylinder {name.split('.')[0].removeprefix('cylinder_')} only: " + desc.description
        node.declare_parameter(name, to_ros_value(own, PistonParams().to_dict()[own]), desc)
    return names


def params_from_node(node: Node) -> PistonParams:
    """The node's current physical parameters as validated PistonParams (raises ParameterError), with the
    per-cylinder overrides it declared (`declare_cylinder_overrides`)."""
    values: dict[str, Any] = {name: from_ros_value(name, node.get_parameter(name).value) for name in PARAM_NAMES}
    for name in [n for n in node._parameters if CYLINDER_KEY.match(n)]:
        values[name] = from_ros_value(CYLINDER_KEY.match(name).group(2), node.get_parameter(name).value)  # type: ignore[union-attr]
    if len(values) == len(PARAM_NAMES):
        return PistonParams(**values)
    return from_mapping(values)


def with_changes(current: PistonParams, changes: Iterable[Parameter] | Mapping[str, Any]) -> PistonParams:
    """`current` with the physical ones among `changes` applied, validated (raises ParameterError).

    Non-physical parameters in `changes` are ignored, so a node can pass the whole list it got.
    """
    items = changes.items() if isinstance(changes, Mapping) else ((p.name, p.value) for p in changes)
    physical = {name: from_ros_value(name, value) for name, value in items if name in PARAM_SPECS}
    if not physical:
        return current
    return from_mapping(physical, base=current)


def core_reason(name: str, value: Any) -> str | None:
    """The core's rejection text for a single value of `name`, or None if the core accepts it."""
    spec: ParamSpec | None = PARAM_SPECS.get(name)
    if spec is None:
        return None
    try:
        spec.check(name, from_ros_value(name, value))
    except ParameterError as exc:
        derived = spec.optional and spec.kind is not list
        return str(exc) + (f" (ROS: {DERIVED:g} selects the derived value)" if derived else "")
    return None


class UnknownRosParameter(ParameterNotDeclaredException, PistonVibError):
    """`ros2 param set` of a name the node does not have: says which name is nearest."""

    def __init__(self, names: list[str], known: Iterable[str]):
        super().__init__(names)
        known = list(known)
        texts = []
        for name in names:
            hint = nearest_name(name, known)
            texts.append(f"unknown parameter {name!r}" + (f": did you mean {hint}?" if hint else ""))
        self.text = "; ".join(texts)

    def __str__(self) -> str:
        return self.text


class CoreReasonsNode(Node):
    """A Node whose parameter rejections read the same on every path, with the nearest name.

    rclpy checks a descriptor (read-only, type, FloatingPointRange/IntegerRange) before any
    on-set callback, with texts of its own; this keeps its checks (and their results) and only
    rewrites the reason to the rule's (`invalid parameter KEY=VALUE: RULE`). An integer set on
    a double parameter (`ros2 param set /node rpm 3000`) is taken as that double; an unknown
    name is rejected naming the nearest known one. `settings_table`: the node's own settings.
    """

    settings_table: Mapping[str, Setting] = {}

    def __init__(self, *args: Any, **kwargs: Any):
        super().__init__(*args, **kwargs)
        self.add_pre_set_parameters_callback(self._ints_as_doubles)

    def _ints_as_doubles(self, params: list[Parameter]) -> list[Parameter]:
        out = []
        for p in params:
            desc = self._descriptors.get(p.name)
            if desc is not None and p.type_ == Parameter.Type.INTEGER and desc.type == ParameterType.PARAMETER_DOUBLE:
                p = Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
            out.append(p)
        return out

    def _check_undeclared_parameters(self, parameter_list: list[Parameter]) -> None:
        unknown = [p.name for p in parameter_list if p.name not in self._parameters]
        if unknown and not self._allow_undeclared_parameters:
            raise UnknownRosParameter(unknown, self._parameters)
        super()._check_undeclared_parameters(parameter_list)

    def _apply_descriptor(
        self, parameter: Parameter, descriptor: ParameterDescriptor | None = None, check_read_only: bool = True
    ) -> SetParametersResult:
        result = super()._apply_descriptor(parameter, descriptor, check_read_only)
        if not result.successful and not result.reason.startswith("Trying to set a read-only"):
            reason = self.rule_reason(parameter.name, parameter.value)
            if reason is not None:
                result.reason = reason
        return result

    def rule_reason(self, name: str, value: Any) -> str | None:
        """Why `value` breaks `name`'s rule (physical or the node's own), or None if it does not."""
        setting = self.settings_table.get(name)
        if setting is None:
            return core_reason(name, value)
        try:
            setting.check(name, value)
        except ParameterError as exc:
            return str(exc)
        return None
