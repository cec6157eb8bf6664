"""The executables' command line before rclpy: `--help`, stray arguments, params files (no rclpy).

`preflight(executable, node, argv)` runs first in each executable's `main()`:
- `-h` / `--help` before `--ros-args` (`ros2 run` appends its own `--ros-args` after the
  user's arguments) prints the usage, the topics and every parameter with unit, range and
  default, and exits 0 without initialising rclpy or creating anything on the graph;
- any other argument before `--ros-args` is a usage error (exit 2): rclpy would silently
  ignore it, and `piston_dynamics_node clearance_m:=1e-4` would run on the default;
- every `-p NAME:=VALUE` for this node is checked (name, type, range: one line, exit 2) and an
  integer for a double is passed on as that double (see check_param_overrides for why);
- every `--params-file FILE` after `--ros-args` must exist, be readable and be YAML that maps
  node names to `ros__parameters` (ros_args.check_ros_args, as `record` and `play` check
  theirs); otherwise one line names the file and the problem (exit 2). rcl would only print
  "Failed to parse global arguments". Which keys the file's sections give
  this node is checked once the node exists (ros_params.check_start_overrides).
"""

from __future__ import annotations

import sys
from collections.abc import Iterator, Sequence

from piston_vib_core.params import PARAM_SPECS, ParameterError
from piston_vib_core.params_files import parse_override
from piston_vib_ros import settings, topics
from piston_vib_ros.nodes.ros_args import RosArgsError, check_ros_args

USAGE_EXIT, OK_EXIT = 2, 0


def split_args(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """(user arguments before the first --ros-args, everything from --ros-args on)."""
    args = list(argv)
    if "--ros-args" in args:
        i = args.index("--ros-args")
        return args[:i], args[i:]
    return args, []


def preflight(executable: str, node: str, argv: Sequence[str] | None = None) -> tuple[int | None, list[str]]:
    """Help, usage errors, `-p` values and params files before rclpy (see the module docstring).

    Returns (exit code or None to start the node, the arguments to give rclpy).
    """
    args = list(sys.argv[1:] if argv is None else argv)
    user, ros = split_args(args)
    if "-h" in user or "--help" in user:
        sys.stdout.write(usage(executable, node))
        return OK_EXIT, args
    if user == ["--version"]:
        from piston_vib_ros.cli import package_version

        print(f"{executable} {package_version()}")
        return OK_EXIT, args
    if user:
        print(
            f"{executable}: error: unknown argument(s) {' '.join(user)}: parameters go after --ros-args "
            f"(-p name:=value, --params-file FILE); see {executable} --help",
            file=sys.stderr,
        )
        return USAGE_EXIT, args
    try:
        check_ros_args(ros)
        ros = check_param_overrides(node, ros)
    except (ParameterError, RosArgsError) as exc:
        print(f"{executable}: error: {exc}", file=sys.stderr)
        return USAGE_EXIT, args
    return None, ros


def check_param_overrides(node: str, ros_args: Sequence[str]) -> list[str]:
    """Check every `-p NAME:=VALUE` for `node` (name, type, range) and return the arguments with
    integers written as doubles where the parameter is a double.

    Checked here, not only on the node's overrides, because rcl merges `-p` over a params file
    by type: `-p clearance_m:=abc` or `-p rpm:=6000` after a file that sets the double is dropped
    without a word and the file's value stays (rcl 9, Jazzy). `-p other_node:NAME:=VALUE` is
    left to the node it names.
    """
    out = list(ros_args)
    for i, target, name, raw in _param_rules(node, out):
        value = parse_override(f"{name}={raw}")[1] if raw.strip() else ""  # YAML, as rcl reads it
        report = settings.check_overrides(node, {name: value})
        checked = report.values.get(name, value)
        if isinstance(checked, float) and not isinstance(value, float):
            out[i + 1] = f"{(f'{target}:' if target else '')}{name}:={checked!r}"
    return out


def command_line_names(node: str, ros_args: Sequence[str]) -> set[str]:
    """The parameters of `node` set by `-p NAME:=VALUE` (not by a params file): a node refuses
    those it never reads, where a params file's (a preset carries every model's) only warn."""
    return {name for _, _, name, _ in _param_rules(node, ros_args)}


def _param_rules(node: str, ros_args: Sequence[str]) -> Iterator[tuple[int, str, str, str]]:
    """(index of the -p, node prefix or "", NAME, VALUE text) of every `-p [NODE:]NAME:=VALUE` for `node`."""
    for i, arg in enumerate(ros_args):
        if arg not in ("-p", "--param"):
            continue
        rule = ros_args[i + 1] if i + 1 < len(ros_args) else ""
        name, sep, raw = rule.partition(":=")
        if not sep or not name:
            raise RosArgsError(f"{arg} {rule}: expected NAME:=VALUE")
        target, colon, bare = name.rpartition(":")
        if colon and target.rsplit("/", 1)[-1] not in (node, "*", "**"):
            continue
        yield i, target if colon else "", bare if colon else name, raw


def usage(executable: str, node: str) -> str:
    """The --help text: what the node does, its topics, every parameter with its rule."""
    own = settings.NODE_SETTINGS[node]
    lines = [
        f"usage: {executable} [-h] [--ros-args [-r __ns:=/NAMESPACE] [-p NAME:=VALUE ...] [--params-file FILE ...]]",
        "",
        _ABOUT[node],
        "",
        "Topics (relative: the namespace applies):",
        *(f"  {line}" for line in _TOPICS[node]),
        "",
        "Exit codes: 0 stopped (SIGINT, SIGTERM, or done), 1 runtime failure, 2 bad arguments or parameters.",
        "",
        f"Parameters of {node} (read-only unless marked 'runtime'; ints are accepted for doubles):",
    ]
    for name, s in own.items():
        flag = "runtime" if not (s.read_only or s.fixed) else ("fixed" if s.fixed else "")
        lines.append(_param_line(name, settings.ros_type_name(s.default), repr(s.default), s.allowed(), flag))
    runtime = "read-only" if node == settings.SIMULATOR_NODE else "runtime"
    lines += [
        "",
        f"Physical parameters (both nodes; {runtime}; optional ones take {settings.DERIVED:g} = derived, the text "
        'ones "" and the lists []):',
    ]
    from piston_vib_core.params import PistonParams

    defaults = PistonParams().to_dict()
    for name, spec in PARAM_SPECS.items():
        default = settings.to_ros_value(name, defaults[name])  # what the node declares: "" / [] / -1 = derived
        kind = "double array" if spec.kind is list else settings.ros_type_name(default)
        lines.append(_param_line(name, kind, repr(default), spec.allowed(), ""))
        lines.append(f"      {spec.description}")
    lines += [
        "",
        "Presets (ROS params files for both nodes): config/*.yaml, e.g.",
        f"  {executable} --ros-args --params-file config/seed_127cc.yaml",
        "",
    ]
    return "\n".join(lines)


def _param_line(name: str, kind: str, default: str, rule: str, flag: str) -> str:
    return f"  {name} ({kind}, default {default}{', ' + flag if flag else ''}): {rule}"


_ABOUT = {
    settings.DYNAMICS_NODE: (
        "piston_dynamics: crank data in (angle, speed, torque, cylinder pressure), piston forces and\n"
        "motion out, solved in real time by the core's streaming solver (state carries across messages)."
    ),
    settings.SIMULATOR_NODE: (
        "bench_simulator: a stand-in engine test bench; publishes crank angle, speed, torque (and\n"
        "cylinder pressure) at rate_hz, in real time, once the dynamics node is listening."
    ),
}
_TOPICS = {
    settings.DYNAMICS_NODE: [
        f"in  {topics.JOINT_STATE_TOPIC} ({topics.TYPE_JOINT_STATE}): position theta [rad], velocity omega "
        "[rad/s] (may be empty), effort torque [N m]",
        f"in  {topics.ANGLE_TOPIC}, {topics.TORQUE_TOPIC} ({topics.TYPE_FLOAT64}): [rad], [N m]",
        f"in  {topics.PRESSURE_TOPIC} ({topics.TYPE_FLUID_PRESSURE}): [Pa]",
        f"in  {topics.BATCH_TOPIC} ({topics.TYPE_FLOAT64_MULTI_ARRAY}): rows "
        f"{','.join(topics.BATCH_IN_FIELDS)}[,pressure_pa]",
        f"out {topics.FORCE_TOPIC} ({topics.TYPE_FLOAT64_MULTI_ARRAY}): {topics.FORCE_LAYOUT_LABEL}",
        f"out {topics.WRENCH_TOPIC} ({topics.TYPE_WRENCH_STAMPED}): force.x = Fx, force.y = Fy [N]",
        f"out {topics.DISPLACEMENT_TOPIC}, {topics.VELOCITY_TOPIC} ({topics.TYPE_VECTOR3_STAMPED}): x lateral, "
        "y reciprocating [m], [m/s]",
        f"out {topics.BATCH_OUT_TOPIC} ({topics.TYPE_FLOAT64_MULTI_ARRAY}): rows {','.join(topics.BATCH_OUT_FIELDS)}",
        f"out {topics.DIAGNOSTICS_TOPIC} ({topics.TYPE_DIAGNOSTIC_ARRAY}): counters, drops, solve time",
    ],
    settings.SIMULATOR_NODE: [
        f"out {topics.JOINT_STATE_TOPIC} ({topics.TYPE_JOINT_STATE})   (publish: joint_state)",
        f"out {topics.ANGLE_TOPIC}, {topics.TORQUE_TOPIC} ({topics.TYPE_FLOAT64})   (publish: pair)",
        f"out {topics.PRESSURE_TOPIC} ({topics.TYPE_FLUID_PRESSURE})   (publish: pressure; not in step mode)",
        f"out {topics.BATCH_TOPIC} ({topics.TYPE_FLOAT64_MULTI_ARRAY})   (publish: batch)",
    ],
}
