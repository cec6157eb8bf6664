"""Bench simulator feeding the piston dynamics node, both with a preset from this package.

    ros2 launch piston_vib_ros bench.launch.py                      # seed_127cc, 3000 rpm, 1 kHz
    ros2 launch piston_vib_ros bench.launch.py preset:=seed_127cc rpm:=6000 rate_hz:=2000 mode:=step
    ros2 launch piston_vib_ros bench.launch.py duration_s:=5 record_path:=/tmp/run.mcap
    ros2 launch piston_vib_ros bench.launch.py preset:=lu2018_i4 model:=squeeze rate_hz:=200   # an inline-4

The preset (share/piston_vib_ros/config/<preset>.yaml, a ROS params file) goes to both nodes, so
the simulator's engine and the dynamics node's engine agree; `params_file` goes on top of it. An
engine preset (lu2018_i4, moto_v2_90) starts the engine graph: one crank, every cylinder answered by
the one dynamics node under cylinder_K/, the block's loads on engine/forces (docs/engine.md).
Every argument is checked before any node starts (piston_vib_ros.nodes.launch_args: the nodes'
own rules; an unknown argument or preset is an error naming it): one line, exit code 1. When a
node exits with a nonzero code (or is killed), the whole launch stops with exit code 1; when the
simulator finishes by itself (duration_s > 0), the launch stops cleanly (the dynamics node gets
SIGINT and finalises its recording).

Only constructs of launch 3.4.0 (the first Jazzy release) are used: the arguments are read as
strings in an OpaqueFunction, so no substitution has to be nested.
"""

from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from launch import LaunchContext, LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

from piston_vib_ros.nodes.launch_args import LAUNCH_ARGUMENTS, resolve

PACKAGE = "piston_vib_ros"


class NodeFailed(RuntimeError):
    """A node of the bench exited with a nonzero code: launch reports it and exits 1."""


def _parameter(value: object) -> object:
    # launch_ros reads a plain string as YAML ("" would become null): strings stay strings
    return ParameterValue(value, value_type=str) if isinstance(value, str) else value


def _on_exit(event: object, context: LaunchContext) -> list:
    code = event.returncode  # type: ignore[attr-defined]  # a ProcessExited event
    name = event.action.name  # type: ignore[attr-defined]
    if code != 0:
        raise NodeFailed(f"{name} exited with code {code}: the bench launch stops")
    return [EmitEvent(event=Shutdown(reason=f"{name} finished"))]


def _start(context: LaunchContext) -> list:
    given = {k: v for k, v in context.launch_configurations.items() if not k.startswith("_")}
    # a LaunchArgumentError here: launch prints its one line and exits 1, before any node starts
    plan = resolve(given, Path(get_package_share_directory(PACKAGE)) / "config")

    def own(name: str) -> dict:
        return {key: _parameter(value) for key, value in plan.parameters[name].items()}

    simulator = Node(
        package="piston_vib_ros",
        executable="bench_simulator_node",
        name="bench_simulator",
        namespace=plan.namespace,
        parameters=[*plan.params_files, own("bench_simulator")],
        output="screen",
    )
    dynamics = Node(
        package="piston_vib_ros",
        executable="piston_dynamics_node",
        name="piston_dynamics",
        namespace=plan.namespace,
        parameters=[*plan.params_files, own("piston_dynamics")],
        output="screen",
    )
    watch = [RegisterEventHandler(OnProcessExit(target_action=n, on_exit=_on_exit)) for n in (dynamics, simulator)]
    return [*watch, dynamics, simulator]


def generate_launch_description() -> LaunchDescription:
    arguments = [
        DeclareLaunchArgument(name, default_value=arg.default, description=arg.description)
        for name, arg in LAUNCH_ARGUMENTS.items()
    ]
    return LaunchDescription([*arguments, OpaqueFunction(function=_start)])
