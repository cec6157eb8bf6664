"""SIGINT/SIGTERM as a stop request: a flag set by plain Python handlers (standard library only).

The executables install it first thing in `main()`, before importing rclpy, numpy or the node,
so that a signal during the second or so of start-up is not lost (nor turned into a
KeyboardInterrupt traceback): the node then stops at its first chance with exit code 0.
node_main.py says why rclpy's own signal handlers are not used.

A node that may compute for long in one callback (the secondary model on a loaded machine:
seconds per sample) marks that computation `interruptible()`: a stop signal that lands inside
it raises StopInterrupt there, so the node stops within a moment instead of after the
computation (and after the rest of the queue: an events executor hands a whole queue of
messages to one turn). Only a pure computation may be marked: publishing and recording are
never interrupted, so what was recorded stays whole.
"""

from __future__ import annotations

import signal
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType
from typing import Any

from piston_vib_core.errors import PistonVibError


def _compiling() -> bool:
    """Whether numba is compiling one of the core's kernels (never interrupted: an exception raised inside
    the compiler leaves the kernel without compiled code; the stop is honoured when the solve returns)."""
    jit = sys.modules.get("piston_vib_core._jit")  # looked up, not imported: this module loads before numpy
    return bool(jit is not None and jit.compiling())


class StopInterrupt(PistonVibError):
    """A stop signal landed in an `interruptible()` computation: its result is abandoned."""


class StopRequest:
    """Remembers that (and by which signal) a stop was asked for."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.signum: int | None = None
        self._previous: dict[int, Any] = {}
        self._interruptible = False

    def __call__(self, signum: int, frame: FrameType | None) -> None:
        self.signum = signum
        if self._interruptible and not _compiling():
            self._interruptible = False
            raise StopInterrupt(signal.Signals(signum).name)

    @contextmanager
    def interruptible(self) -> Iterator[None]:
        """A computation a stop signal may abandon (StopInterrupt; raised at once if one came)."""
        if self.requested:
            raise StopInterrupt(signal.Signals(self.signum or signal.SIGINT).name)
        self._interruptible = True
        try:
            yield
        finally:
            self._interruptible = False

    def install(self) -> StopRequest:
        for sig in self.SIGNALS:
            self._previous[sig] = signal.signal(sig, self)
        return self

    def restore(self) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()

    @property
    def requested(self) -> bool:
        return self.signum is not None
