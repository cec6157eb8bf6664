"""The arguments of launch/bench.launch.py, checked before any node starts (no `launch` import here).

The launch file declares LAUNCH_ARGUMENTS and, in an OpaqueFunction that runs before any node
is created, calls `resolve(given, config_dir)`: an unknown argument (with the nearest known
name), a value outside its rule (each rule is the node setting's in settings.py, so launch
and node agree), a preset that does not exist (naming it and the known ones) or an unusable
params file raises LaunchArgumentError with one line; launch reports it and exits 1 without
starting anything. `resolve` returns what both nodes get: their params files (the preset,
then `params_file` on top) and each node's own parameters, typed.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from piston_vib_core.errors import PistonVibError
from piston_vib_core.params import DEFAULT_PRESET, ParameterError, nearest_name
from piston_vib_ros import settings
from piston_vib_ros.settings import Setting


class LaunchArgumentError(PistonVibError, ValueError):
    """A launch argument that cannot be used (one line naming it)."""


@dataclass(frozen=True)
class LaunchArgument:
    default: str
    description: str
    setting: Setting | None = None  # the node setting whose rule the value follows
    nodes: tuple[str, ...] = ()  # the nodes that get it, as the parameter of the same name (or `parameter`)
    parameter: str = ""


_BOTH = (settings.SIMULATOR_NODE, settings.DYNAMICS_NODE)
_SIM = (settings.SIMULATOR_NODE,)
_DYN = (settings.DYNAMICS_NODE,)


def _from(setting: Setting, description: str, nodes: tuple[str, ...], default: Any = None) -> LaunchArgument:
    value = setting.default if default is None else default
    return LaunchArgument(str(value), f"{description}: {setting.allowed()}", setting, nodes)


LAUNCH_ARGUMENTS: dict[str, LaunchArgument] = {
    "preset": LaunchArgument(DEFAULT_PRESET, "preset of both nodes: share/piston_vib_ros/config/<preset>.yaml"),
    "params_file": LaunchArgument("", "a ROS params file for both nodes, applied over the preset (empty: none)"),
    "namespace": LaunchArgument("", "namespace of both nodes"),
    "mode": _from(settings.SIMULATOR["mode"], "bench signals", _SIM),
    "rpm": _from(settings.SIMULATOR["rpm"], "mean crank speed [rpm]", _SIM),
    "rate_hz": _from(settings.SIMULATOR["rate_hz"], "bench samples per second [Hz]", _SIM),
    "duration_s": _from(
        settings.SIMULATOR["duration_s"], "bench time [s]; the launch ends after it (0: until stopped)", _SIM
    ),
    "model": _from(settings.DYNAMICS["model"], "solver model", _DYN),
    "executor": _from(settings.DYNAMICS["executor"], "rclpy executor of both nodes", _BOTH),
    # reliable both ways by default: a reliable subscription loses none of the simulator's samples
    "qos": _from(settings.DYNAMICS["qos"], "reliability of the bench topics (both nodes)", _BOTH, "reliable"),
    "record_path": _from(settings.DYNAMICS["record_path"], "MCAP file the dynamics node records to", _DYN),
}


@dataclass
class LaunchPlan:
    """What bench.launch.py starts: each node's params files and own parameters."""

    namespace: str
    params_files: list[str]
    parameters: dict[str, dict[str, Any]] = field(default_factory=dict)  # node name -> {parameter: value}
    duration_s: float = 0.0


def _typed(name: str, text: str, setting: Setting) -> Any:
    """The launch argument's string as the setting's type, checked by its rule."""
    kind = setting.kind
    value: Any = text
    try:
        if kind is float:
            value = float(text)
        elif kind is int:
            value = int(text)
    except ValueError:
        pass  # the rule below refuses the text, in its own words
    try:
        return setting.check(name, value)
    except ParameterError as exc:
        raise LaunchArgumentError(f"launch argument {name}:={text!r}: {exc.allowed}") from None


def resolve(given: Mapping[str, str], config_dir: Path) -> LaunchPlan:
    """Check the launch arguments `given` (name -> string, defaults filled in for those missing)
    and say what to start; LaunchArgumentError on the first problem (see the module docstring)."""
    from piston_vib_ros.nodes.ros_args import params_file_problem

    unknown = sorted(set(given) - set(LAUNCH_ARGUMENTS))
    if unknown:
        name = unknown[0]
        near = nearest_name(name, list(LAUNCH_ARGUMENTS))
        hint = f"did you mean {near}?" if near else "known: " + ", ".join(LAUNCH_ARGUMENTS)
        raise LaunchArgumentError(f"unknown launch argument {name}:={given[name]!r}: {hint}")
    values = {name: str(given.get(name, arg.default)) for name, arg in LAUNCH_ARGUMENTS.items()}
    preset = values["preset"]
    preset_file = Path(config_dir) / f"{preset}.yaml"
    if not preset or "/" in preset or not preset_file.is_file():
        known = ", ".join(sorted(p.stem for p in Path(config_dir).glob("*.yaml")))
        raise LaunchArgumentError(f"launch argument preset:={preset!r}: no such preset in {config_dir}; known: {known}")
    files = [str(preset_file)]
    if values["params_file"]:
        problem = params_file_problem(values["params_file"])
        if problem:
            raise LaunchArgumentError(f"launch argument params_file: {problem.removeprefix('--params-file ')}")
        files.append(str(Path(values["params_file"]).resolve()))
    plan = LaunchPlan(values["namespace"], files, {node: {} for node in _BOTH})
    for name, arg in LAUNCH_ARGUMENTS.items():
        if arg.setting is None:
            continue
        value = _typed(name, values[name], arg.setting)
        for node in arg.nodes:
            plan.parameters[node][arg.parameter or name] = value
    plan.duration_s = float(plan.parameters[settings.SIMULATOR_NODE]["duration_s"])
    return plan
