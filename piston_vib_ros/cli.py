"""`piston-vib`: the project's command line (also `python -m piston_vib_ros`).

    piston-vib solve [--preset NAME | --params FILE] [--set key=value ...] [--method ...] --out DIR
    piston-vib demo | record | replay | play | plot | info   (see `piston-vib CMD --help`)

Errors the user can fix print one line on stderr and exit non-zero, never a traceback; the
exit codes are listed in piston_vib_ros/commands/__init__.py (and the README).

Signals: this module imports nothing but what the interpreter has loaded at start-up anyway
(and signal), and `main()` installs its SIGINT/SIGTERM handler before anything else is imported
(numpy, scipy and the core take about 0.7 s), so a Ctrl-C or SIGTERM at any moment ends in one
line and exit 130 or 143, never a traceback. The first SIGINT becomes a KeyboardInterrupt in the
main thread, the first SIGTERM a `Terminated` (both BaseExceptions: commands clean up in
`finally`/`except` blocks, no partial output under a final name); later ones are ignored so
that the clean-up runs to its end. `record` and `play` install the nodes' stop handling on top
once they run (a signal is how they end, exit 0).
"""

from __future__ import annotations

# Only modules the interpreter has loaded at start-up anyway (and signal): importing this module
# must not open a window in which a Ctrl-C becomes a traceback.
import contextlib
import os
import signal
import sys
from collections.abc import Sequence
from types import FrameType

from piston_vib_ros.commands import (  # standard library only in there
    EXIT_BROKEN_PIPE,
    EXIT_INTERRUPTED,
    EXIT_TERMINATED,
    EXIT_USAGE,
    Terminated,
)

TYPE_CHECKING = False  # not typing.TYPE_CHECKING: importing typing alone takes 2 ms
if TYPE_CHECKING:
    import argparse


class _Interrupts:
    """The first SIGINT -> KeyboardInterrupt, the first SIGTERM -> Terminated; later ones ignored."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self._previous: dict[int, object] = {}

    def __call__(self, signum: int, frame: FrameType | None) -> None:
        if self.signum is not None:
            return  # clean-up of the first one is running: let it finish
        self.signum = signum
        raise Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()

    def install(self) -> _Interrupts:
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._previous[sig] = signal.signal(sig, self)
        return self

    def restore(self) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)  # type: ignore[arg-type]
        self._previous.clear()


def package_version() -> str:
    """The installed piston_vib_ros distribution's version (package.xml's, through setup.py)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("piston_vib_ros")
    except PackageNotFoundError:  # run from a source tree that was never installed
        return "unknown (not installed)"


def build_parser() -> argparse.ArgumentParser:
    import argparse
    from typing import NoReturn

    from piston_vib_ros.commands import COMMANDS, load

    class _Parser(argparse.ArgumentParser):
        def error(self, message: str) -> NoReturn:  # one line, exit 2, as argparse does but shorter
            self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")

    parser = _Parser(
        prog="piston-vib",
        description="Piston primary/secondary motion: solve, record, replay, plot.",
        epilog="exit codes: 0 ok, 1 runtime failure or nothing solved, 2 bad arguments/parameters/input, "
        "3 no periodic steady state (solve), 130 interrupted (Ctrl-C), 141 stdout closed, 143 terminated (SIGTERM)",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {package_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name in COMMANDS:
        module = load(name)
        if module is None:
            continue
        cmd = sub.add_parser(name, help=module.HELP, description=module.__doc__)
        module.add_arguments(cmd)
        cmd.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    interrupts = _Interrupts().install()
    try:
        return _main(argv, interrupts)
    finally:
        interrupts.restore()


def _main(argv: Sequence[str] | None, interrupts: _Interrupts) -> int:
    command = "piston-vib"
    try:
        args_list = list(sys.argv[1:] if argv is None else argv)
        # ros2 run appends --ros-args ...; our commands that start nodes read them from sys.argv.
        if "--ros-args" in args_list:
            args_list = args_list[: args_list.index("--ros-args")]
        from piston_vib_core.params import ParameterError
        from piston_vib_ros.commands import CommandError

        args = build_parser().parse_args(args_list)
        command = f"piston-vib {args.command}"
        try:
            code = int(args._run(args) or 0)
            sys.stdout.flush()  # here, where a closed pipe is handled, not at interpreter exit
            return code
        except ParameterError as exc:
            print(f"{command}: error: {exc}", file=sys.stderr)
            return EXIT_USAGE
        except CommandError as exc:
            print(f"{command}: error: {exc}", file=sys.stderr)
            return exc.exit_code
    except (KeyboardInterrupt, Terminated) as exc:
        return _stopped(command, isinstance(exc, Terminated), str(exc))
    except BrokenPipeError:
        # The reader of stdout went away (`info | head`): stop quietly, as shell tools do; point
        # stdout at /dev/null so that the interpreter's final flush does not fail again.
        _silence_stdout()
        return EXIT_BROKEN_PIPE
    except Exception:  # after BrokenPipeError, which is one
        if interrupts.signum is None:
            raise
        # The signal's exception, turned into another by the code it interrupted (numpy's C-extension
        # import re-raises it as an ImportError): the stop all the same, not a failure to report.
        return _stopped(command, interrupts.signum == signal.SIGTERM, "")


def _stopped(command: str, term: bool, detail: str) -> int:
    what = "terminated (SIGTERM)" if term else "interrupted (SIGINT)"
    _quiet_print(f"{command}: {what}" + (f": {detail}" if detail else ""))
    return EXIT_TERMINATED if term else EXIT_INTERRUPTED


def _quiet_print(text: str) -> None:
    with contextlib.suppress(OSError):
        print(text, file=sys.stderr)


def _silence_stdout() -> None:
    with contextlib.suppress(OSError, ValueError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
