"""Inside the FMU: the host's clean exit, around two defects of pythonfmu 0.7.0's binary.

This file runs on the target, beside the slave, and imports only the standard library.

At exit: the binary (`binaries/linux64/<model>.so`) keeps its interpreter state in a
`static std::shared_ptr<PyState>` and resets that pointer a second time from the library's ELF
destructor (`onLibraryUnload` -> the exported `finalizePythonInterpreter()`). The library is never
unloaded by `dlclose` (its STB_GNU_UNIQUE symbols make it NODELETE), so both run in the host's
`exit()`: first the C++ static destructor of the shared_ptr frees the state's control block, then
`_dl_fini` calls the ELF destructor, which reads the stale pointer and decrements a counter inside
the freed block. That write lands in glibc's free lists (then a later free aborts with "corrupted
double-linked list", SIGABRT) or in whatever reused the block, depending on the allocations around
it: an abort in some runs only, after the simulation's results are complete. `release_at_exit`
registers, once per binary, a Python `atexit` handler that calls `finalizePythonInterpreter()`
itself: Python's exit handlers run in `Py_FinalizeEx`, before `exit()`, so the pointer is emptied
while its storage is alive and both later resets find it empty. By then the host makes no more FMI
calls, and the binary's helper thread has ended (in a Python host it only checks that Python is
initialised), so the reset only joins that ended thread. Not done where the binary started the
interpreter itself (a host without Python of its own: the interpreter then runs on the binary's
helper thread and is finalised from the state's destructor), nor outside Linux (on Windows the
DLL's `DllMain` makes the reset; not tried).

After a failed call: when a slave method raises, the binary's error path drops its references to
the slave's class, the slave and the slave's log list, and `fmi2FreeInstance` (the one call FMI
allows after the fmi2Fatal it returns) drops them again, after reading the log list the garbage
collector may have freed meanwhile (a crash in `clearLogBuffer`). `error_path_references` takes
those three references before the exception leaves the slave, so the binary's second release is
the balanced one (a host that never frees the instance only keeps them).
"""

from __future__ import annotations

import atexit
import contextlib
import ctypes
import os
import sys
import threading
from collections.abc import Iterator
from typing import Any

_registered: set[str] = set()


def binary_path(resources: str, model_identifier: str) -> str:
    """The FMU's Linux binary next to its resources folder (`<fmu>/binaries/linux64/<id>.so`)."""
    root = os.path.dirname(os.path.normpath(resources))
    return os.path.join(root, "binaries", "linux64", model_identifier + ".so")


def release_at_exit(binary: str) -> bool:
    """Reset `binary`'s interpreter state at the host interpreter's exit; False where that is not
    done (not Linux, no such file: the build, which runs the slave outside an FMU)."""
    if not sys.platform.startswith("linux") or not os.path.isfile(binary):
        return False
    if binary not in _registered:
        _registered.add(binary)
        atexit.register(_release, binary)
    return True


def _release(binary: str) -> None:
    if threading.get_native_id() != os.getpid():
        return  # not the process's main thread: the interpreter belongs to the binary's helper thread
    try:
        lib = ctypes.CDLL(binary, mode=os.RTLD_NOLOAD)  # the copy the host loaded, never a second one
    except OSError:
        return  # not loaded (any more): nothing to reset
    reset = getattr(lib, "finalizePythonInterpreter", None)
    if reset is not None:
        reset.restype = None
        reset()


@contextlib.contextmanager
def error_path_references(slave: Any) -> Iterator[None]:
    """Around an FMI call's work on a constructed slave: if it raises, first take one reference each
    to the slave's class, the slave and its log list, the ones the binary's error path releases
    before fmi2FreeInstance releases them again (not around __init__: a failed construction is
    released once)."""
    try:
        yield
    except BaseException:
        for obj in (type(slave), slave, slave.log_queue):
            ctypes.pythonapi.Py_IncRef(ctypes.py_object(obj))
        raise
