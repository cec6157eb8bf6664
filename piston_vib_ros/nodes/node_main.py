"""`main()` for our executables: the ros2/examples rclpy pattern, made robust to how it stops.

Signals. rclpy's own SIGINT/SIGTERM handlers (C++, installed by rclpy.init) shut the context
down from a signal-handling thread. Seen here with rclpy 7.1: twice in 20 stops, a SIGINT that
came while the process was starting up was never acted on, and neither was any later SIGINT
or SIGTERM (the process, still publishing, had to be SIGKILLed); and a SIGINT that lands while
the executor builds its wait set raises RCLError ("the given context is not valid") out of
spin (seen here too). So the executables install plain Python handlers for SIGINT and SIGTERM
first thing, before importing rclpy (stop_signals.py); rclpy.init is told to install none; the
handlers only record the request, and the loop below, which spins the executor one callback
(or at most SPIN_SLICE_S of waiting) at a time, stops at the next turn, in the main thread,
with the context valid.
The canonical handling stays as a second line: KeyboardInterrupt, ExternalShutdownException
(someone else shut the context down) and that RCLError all end the spin quietly too.

Spinning once per turn also works around EventsExecutor.spin(), which never returns after a
shutdown (rclpy 7.1). A node that finishes by itself (the bench simulator after duration_s) sets `node.done`.
Whatever ends the spin, `node.close()` runs (it finalises a recording), then the node and
executor are destroyed and `rclpy.try_shutdown()` is called: exit code 0 (or the node's
`exit_code`, e.g. 1 when the bench simulator gave up waiting for subscribers), no traceback.
Bad startup parameters or ROS arguments print one line and exit 2.

Stopping promptly, under overload too: a node marks its long computations interruptible
(stop_signals.py), and the executables leave through `exit_now` once `run` has closed
everything (recording finalised, node destroyed, rclpy shut down): the interpreter's own
teardown (Fast DDS's and the solver libraries' finalisers) took another 1-2 s on a loaded
machine, nothing of which is ours to finish.

Executors (parameter `executor`, read at start): "single_threaded" (rclpy's default) or
"events" (rclpy.experimental.EventsExecutor: far less CPU per message; spun only from the
main thread here, as it must be when other Python threads publish).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Sequence
from typing import Any, NoReturn, Protocol

import rclpy
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from piston_vib_core.errors import PistonVibError
from piston_vib_core.params import ParameterError
from piston_vib_ros.nodes.stop_signals import StopRequest
from piston_vib_ros.settings import EXECUTORS

__all__ = ["EXECUTORS", "StartupError", "exit_now", "make_executor", "run"]
SPIN_SLICE_S = 0.25


class StartupError(PistonVibError):
    """A node cannot start with the parameters it was given (one line for the user)."""


class ClosableNode(Protocol):
    done: Future | None

    def close(self) -> None: ...

    def destroy_node(self) -> None: ...

    def get_name(self) -> str: ...


def exit_now(code: int) -> NoReturn:
    """Leave the process with `code` at once, after `run` returned (everything is closed)."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def make_executor(kind: str, context: Any = None) -> Executor:
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    if kind == "single_threaded":
        return SingleThreadedExecutor(context=context)
    raise StartupError(f"executor={kind!r}: one of {', '.join(EXECUTORS)}")


def is_shutdown_error(exc: BaseException, context: Any) -> bool:
    """Whether `exc` is rclpy's error for a context already shut down (a stop signal, not a failure)."""
    return isinstance(exc, _rclpy.RCLError) and ("context is not valid" in str(exc) or not context.ok())


def run(
    make_node: Callable[[], ClosableNode],
    args: Sequence[str] | None = None,
    name: str = "node",
    stop: StopRequest | None = None,
) -> int:
    """Init rclpy, build the node, spin until a stop signal, shutdown or `node.done`; exit code.

    `stop`: the handlers the executable installed first thing (installed here if not given).
    """
    stop = stop or StopRequest().install()
    node: ClosableNode | None = None
    executor: Executor | None = None
    code = 0
    try:
        if stop.requested:  # stopped while starting up
            return 0
        try:
            rclpy.init(args=list(args) if args is not None else None, signal_handler_options=SignalHandlerOptions.NO)
        except _rclpy.RCLError as exc:  # rcl could not parse --ros-args (node_cli caught what it could before)
            text = " ".join(str(exc).split()).split(", at /")[0]  # rcl appends source locations
            print(f"{name}: error: invalid ROS arguments ({text})", file=sys.stderr)
            return 2
        except _rclpy.UnknownROSArgsError as exc:  # not an RCLError: e.g. `--ros-args -x`
            print(
                f"{name}: error: unknown ROS argument(s) {exc} after --ros-args "
                "(-r FROM:=TO, -p NAME:=VALUE, --params-file FILE, --log-level LEVEL, ...)",
                file=sys.stderr,
            )
            return 2
        context = rclpy.get_default_context()
        node = make_node()
        if hasattr(node, "stop_request"):  # a node that computes for long marks it interruptible
            node.stop_request = stop
        if stop.requested:
            return 0
        executor = make_executor(getattr(node, "executor_kind", "single_threaded"))
        executor.add_node(node)  # type: ignore[arg-type]
        done = node.done if node.done is not None else Future()
        # spin_once, not spin_until_future_complete(done): rclpy's SingleThreadedExecutor adds a
        # done-callback to the future on every wait, which piles up (~200 B per callback).
        while not stop.requested and context.ok() and not done.done():
            executor.spin_once(timeout_sec=SPIN_SLICE_S)
        code = int(getattr(node, "exit_code", 0))  # a node that gave up says so (bench simulator)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (StartupError, ParameterError, InvalidParameterValueException, InvalidParameterTypeException) as exc:
        print(f"{name}: error: {exc}", file=sys.stderr)
        code = 2
    except _rclpy.RCLError as exc:
        if not is_shutdown_error(exc, rclpy.get_default_context()):
            raise
    finally:
        try:
            if node is not None:
                node.close()
                node.destroy_node()
            if executor is not None:
                executor.shutdown()
        except KeyboardInterrupt:  # a Ctrl-C from the previous handlers' time: finish quietly
            pass
        rclpy.try_shutdown()
        stop.restore()
    return code
