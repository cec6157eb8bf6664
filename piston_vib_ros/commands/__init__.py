"""Subcommands of `piston-vib`: one module each, with HELP, add_arguments(parser), run(args).

A command raises CommandError for anything the user can fix (bad argument, invalid parameter,
broken file); the entry point prints its one line and exits with its code, no traceback.
"""

from __future__ import annotations

import importlib
from types import ModuleType

# name -> module; imported lazily so `piston-vib solve` never loads rclpy.
COMMANDS: dict[str, str] = {
    "solve": "piston_vib_ros.commands.solve",
    "demo": "piston_vib_ros.commands.demo",
    "record": "piston_vib_ros.commands.record",
    "replay": "piston_vib_ros.commands.replay",
    "play": "piston_vib_ros.commands.play",
    "plot": "piston_vib_ros.commands.plot",
    "info": "piston_vib_ros.commands.info",
}


class CommandError(Exception):
    """A user-facing failure: one line of text and an exit code (2: usage or parameters)."""

    def __init__(self, message: str, exit_code: int = 2):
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
