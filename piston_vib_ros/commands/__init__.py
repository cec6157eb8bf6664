"""Subcommands of `piston-vib`: one module each, with HELP, add_arguments(parser), run(args).

A command raises CommandError for anything the user can fix (bad argument, invalid parameter,
broken file); the entry point prints its one line and exits with its code, no traceback. This
module imports only what the interpreter has loaded at start-up (cli.py's signal window).

Exit codes of every command (README, docs/interfaces.md):
  0   done (record and play also when stopped by SIGINT/SIGTERM: that is how they end)
  1   runtime failure: nothing solved, no data the command needs in the input, the output
      cannot be written (read-only folder, disk full), a --wait that ran out
  2   usage: bad arguments or parameters, an input file that is missing, not MCAP, truncated
      (without --recover) or corrupt, an option that does not apply
  3   `solve --method periodic` found no periodic steady state within max_cycles (the files
      hold the last cycle)
  130 interrupted by SIGINT (Ctrl-C), 143 terminated by SIGTERM: no output left behind
      (`sweep` keeps its journal, DIR/results.csv, so that the same command resumes)
  141 stdout closed early (`piston-vib info FILE | head`): stops quietly
"""

from __future__ import annotations

import importlib
from types import ModuleType

from piston_vib_core.errors import PistonVibError

# name -> module; imported lazily so `piston-vib solve` never loads rclpy.
COMMANDS: dict[str, str] = {
    "solve": "piston_vib_ros.commands.solve",
    "sweep": "piston_vib_ros.commands.sweep",
    "demo": "piston_vib_ros.commands.demo",
    "record": "piston_vib_ros.commands.record",
    "replay": "piston_vib_ros.commands.replay",
    "report": "piston_vib_ros.commands.report",
    "play": "piston_vib_ros.commands.play",
    "plot": "piston_vib_ros.commands.plot",
    "info": "piston_vib_ros.commands.info",
    "export": "piston_vib_ros.commands.export",
    "fmu": "piston_vib_ros.commands.fmu",
}


EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130  # 128 + SIGINT
EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE
EXIT_TERMINATED = 143  # 128 + SIGTERM


class Terminated(BaseException):
    """SIGTERM during a command (cli.py raises it in the main thread; a BaseException, so that
    clean-up code sees it as an abort, like KeyboardInterrupt)."""


class CommandError(PistonVibError):
    """A user-facing failure: one line of text and an exit code (2: usage or parameters)."""

    def __init__(self, message: str, exit_code: int = EXIT_USAGE):
        super().__init__(message)
        self.exit_code = exit_code


def load(name: str) -> ModuleType | None:
    """The command's module, or None if it is not part of this build yet."""
    try:
        return importlib.import_module(COMMANDS[name])
    except ModuleNotFoundError as exc:
        if exc.name == COMMANDS[name]:
            return None
        raise


def run_step(name: str, argv: list[str]) -> int:
    """Run command `name` in this process as a step of another command (`demo`): its own argument
    parser and `run`. Its CommandError, ParameterError and signals reach the caller, whose entry
    point prints the one line; the return value is the step's exit code."""
    import argparse

    module = load(name)
    if module is None:
        raise CommandError(f"the command {name} is not part of this build", exit_code=EXIT_FAILURE)
    parser = argparse.ArgumentParser(prog=f"piston-vib {name}")
    module.add_arguments(parser)
    return int(module.run(parser.parse_args(argv)) or 0)
