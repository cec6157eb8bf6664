"""A command's output files, all or none: written under temporary names, renamed at the end.

    with OutputSet(out_dir) as outputs:          # creates out_dir (and its parents) if missing
        write_csv(outputs.path("solution.csv"))  # a hidden temporary name in out_dir
        ...
    # here every file has its final name; after any exception (disk full, Ctrl-C, SIGTERM)
    # the temporary files are gone, nothing was renamed, and OutputError says what failed.

The temporary files live in the output folder itself, so the final renames never cross a
file system and cannot run out of space. The renames run with SIGINT and SIGTERM blocked, so a
signal cannot leave half of the set renamed (it is acted on right after).
"""

from __future__ import annotations

import contextlib
import os
import signal
from pathlib import Path
from types import TracebackType

from piston_vib_core.errors import PistonVibError


class OutputError(PistonVibError):
    """An output folder or file that cannot be made (one line: what, where, why)."""


class OutputSet:
    """Files to appear together in one folder (see the module docstring)."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self._pending: dict[Path, Path] = {}  # temporary -> final
        self._made: list[Path] = []  # subfolders this set created, parents first

    def __enter__(self) -> OutputSet:
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(
                f"cannot write to {self.folder}: cannot create the folder ({exc.strerror or exc})"
            ) from None
        probe = self.folder / f".write-test-{os.getpid()}"
        try:  # the real reason (read-only file system, permissions, ...), before any work is done
            probe.touch()
            probe.unlink()
        except OSError as exc:
            raise OutputError(f"cannot write to {self.folder}: {exc.strerror or exc}") from None
        return self

    def path(self, name: str) -> Path:
        """Where to write the file that will be `folder/name` (`name` may lie in a subfolder, `cylinder_2/x.csv`:
        made here, removed again if the set is discarded and it stays empty)."""
        final = self.folder / name
        for parent in reversed(final.relative_to(self.folder).parents[:-1]):
            made = self.folder / parent
            if not made.is_dir():
                try:
                    made.mkdir()
                except OSError as exc:
                    raise OutputError(
                        f"cannot write to {made}: cannot create the folder ({exc.strerror or exc})"
                    ) from None
                self._made.append(made)
        temp = final.parent / f".{final.name}.partial-{os.getpid()}"
        self._pending[temp] = final
        return temp

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        if kind is not None:
            finals = dict(self._pending)
            self.discard()
            if exc is not None and not isinstance(exc, Exception):  # Ctrl-C, SIGTERM (cli.py): say what it left
                raise type(exc)(f"nothing written to {self.folder}") from None
            if isinstance(exc, OSError):
                where = Path(exc.filename) if isinstance(exc.filename, (str, Path)) else self.folder
                name = finals.get(where, where)
                raise OutputError(f"cannot write {name}: {exc.strerror or exc}; nothing written") from None
            return
        self.commit()

    def commit(self) -> list[Path]:
        """Rename every file to its final name (signals held off meanwhile)."""
        blocked = {signal.SIGINT, signal.SIGTERM}
        previous = signal.pthread_sigmask(signal.SIG_BLOCK, blocked)
        try:
            for temp, final in self._pending.items():
                os.replace(temp, final)
            done = list(self._pending.values())
            self._pending.clear()
        except OSError as exc:
            self.discard()
            raise OutputError(f"cannot write {exc.filename}: {exc.strerror or exc}") from None
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, previous)
        return done

    def discard(self) -> None:
        for temp in self._pending:
            with contextlib.suppress(OSError):
                temp.unlink()
        self._pending.clear()
        for made in reversed(self._made):  # the subfolders it made, if nothing else is in them
            with contextlib.suppress(OSError):
                made.rmdir()
        self._made.clear()
