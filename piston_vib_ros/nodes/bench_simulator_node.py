"""Executable `bench_simulator_node` (also `python -m piston_vib_ros.nodes.bench_simulator_node`).

The node itself is `piston_vib_ros.nodes.bench_simulator.BenchSimulatorNode` (documented there). This
module stays light on purpose: `main()` installs the stop-signal handlers before rclpy and
numpy are imported (stop_signals.py). `BenchSimulatorNode` can still be imported from here.
"""

from __future__ import annotations

from collections.abc import Sequence

from piston_vib_ros.nodes.stop_signals import StopRequest


def main(args: Sequence[str] | None = None) -> int:
    """`args`: the command line without the program name (default sys.argv[1:]). Returns the exit
    code of --help or a usage error; once the node ran, the process ends here (node_main.exit_now)."""
    stop = StopRequest().install()
    from piston_vib_ros.nodes.node_cli import preflight
    from piston_vib_ros.settings import SIMULATOR_NODE as name

    code, ros_args = preflight(
        "bench_simulator_node", name, args
    )  # --help, stray arguments, params files: no rclpy yet
    if code is not None:
        return code
    from piston_vib_ros.nodes.bench_simulator import BenchSimulatorNode
    from piston_vib_ros.nodes.node_main import exit_now, run

    if stop.requested:  # stopped while importing
        return 0
    exit_now(run(BenchSimulatorNode, ["bench_simulator_node", *ros_args], name="bench_simulator_node", stop=stop))


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
