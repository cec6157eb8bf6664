"""Executable `piston_dynamics_node` (also `python -m piston_vib_ros.nodes.dynamics_node`).

The node itself is `piston_vib_ros.nodes.dynamics.DynamicsNode` (topics, parameters, diagnostics are
documented there). This module stays light on purpose: `main()` installs the stop-signal
handlers before rclpy and numpy are imported (stop_signals.py). `DynamicsNode` and `NODE_NAME`
can still be imported from here.
"""

from __future__ import annotations

from collections.abc import Sequence

from piston_vib_ros.nodes.stop_signals import StopRequest


def main(args: Sequence[str] | None = None) -> int:
    """`args`: the command line without the program name (default sys.argv[1:]). Returns the exit
    code of --help or a usage error; once the node ran, the process ends here (node_main.exit_now)."""
    stop = StopRequest().install()
    from piston_vib_ros.nodes.node_cli import preflight
    from piston_vib_ros.settings import DYNAMICS_NODE as name

    code, ros_args = preflight(
        "piston_dynamics_node", name, args
    )  # --help, stray arguments, params files: no rclpy yet
    if code is not None:
        return code
    from functools import partial

    from piston_vib_ros.nodes.dynamics import DynamicsNode
    from piston_vib_ros.nodes.node_cli import command_line_names
    from piston_vib_ros.nodes.node_main import exit_now, run

    if stop.requested:  # stopped while importing
        return 0
    make_node = partial(DynamicsNode, command_line=command_line_names(name, ros_args))
    exit_now(run(make_node, ["piston_dynamics_node", *ros_args], name="piston_dynamics_node", stop=stop))


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
