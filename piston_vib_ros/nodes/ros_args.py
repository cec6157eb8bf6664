"""Check the `--ros-args` of a command before rclpy sees them.

rclpy.init raises RCLError (after rcl has logged its own lines) for a params file that is
missing or is not YAML; a command (and each node executable: node_cli.py) checks the files
first so that the user gets one line naming the file and exit code 2 instead.
"""

from __future__ import annotations

from collections.abc import Sequence

from piston_vib_core.errors import PistonVibError


class RosArgsError(PistonVibError, ValueError):
    """Unusable --ros-args (one line for the user)."""


def ros_args_of(argv: Sequence[str]) -> list[str] | None:
    """The `--ros-args ...` tail of a command line (with a program name in front, as rclpy wants)."""
    argv = list(argv)
    if "--ros-args" not in argv:
        return None
    return ["piston-vib", *argv[argv.index("--ros-args") :]]


def check_ros_args(args: Sequence[str] | None) -> None:
    """Raise RosArgsError if a `--params-file` is missing, unreadable, not YAML or not in the
    ROS params-file form (node sections with `ros__parameters`), or a `-p` is not NAME:=VALUE."""
    if not args:
        return
    items = list(args)
    for k, item in enumerate(items):
        if item in ("-p", "--param") and (k + 1 >= len(items) or ":=" not in items[k + 1]):
            raise RosArgsError(f"{item} {items[k + 1] if k + 1 < len(items) else ''}: expected NAME:=VALUE")
        if item != "--params-file":
            continue
        if k + 1 >= len(items):
            raise RosArgsError("--params-file needs a file name")
        problem = params_file_problem(items[k + 1])
        if problem:
            raise RosArgsError(problem)


def params_file_problem(path: str) -> str | None:
    """Why rcl could not use `path` as a params file (one line naming it), or None. Only the
    form is checked; which keys apply to a node is checked once the node exists."""
    from piston_vib_core.params import ParameterError
    from piston_vib_core.params_files import is_ros_form, read_yaml_mapping, ros_param_sections

    try:
        data = read_yaml_mapping(path)
        if data and not is_ros_form(data):
            return f"--params-file {path}: not a ROS params file (NODE_NAME: ros__parameters: {{...}}, e.g. /**)"
        ros_param_sections(data)
    except ParameterError as exc:
        return f"--params-file {path}: {exc.allowed}" if exc.key == "params_file" else f"--params-file {path}: {exc}"
    return None
