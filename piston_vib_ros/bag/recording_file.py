"""RecordingFile: what BagWriter and BulkWriter share, the life of one rosbag2-layout MCAP file.

- Arguments: compression (layout.COMPRESSIONS), `chunk_size` bytes, `chunk_interval_s` of log
  time, the ROS distribution named in the rosbag2 Metadata record.
- Crash-safe naming: the file is written as `<path>.part`; `_publish()` (the writers' `close()`)
  fsyncs it, renames it to `<path>` and fsyncs the folder, so a file under the final name is always
  complete. `abort()` removes the `.part` file; leaving a `with` block by an exception aborts.
- Errors as state: an I/O failure sets `error` to one line (`_record_error`) and never raises from
  writing; later messages are counted in `dropped`. Programming errors raise ValueError.
- Channels: one per topic, one type per topic (`_known_channel`).
- Statistics the Metadata record needs: message count, first and last log time (`_note_time`).

The subclasses say how bytes reach the file (`_release` closes it without raising).
"""

from __future__ import annotations

import contextlib
import os
import threading
from pathlib import Path
from typing import Self

from piston_vib_ros.bag.layout import (
    COMPRESSIONS,
    DEFAULT_CHUNK_INTERVAL_S,
    DEFAULT_CHUNK_SIZE,
    default_distro,
    describe,
    full_type,
    part_path,
)


class RecordingFile:
    """The state and the finishing of one recording; see the module docstring."""

    def __init__(
        self,
        path: str | os.PathLike[str],
        compression: str = "none",
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        *,
        chunk_interval_s: float = DEFAULT_CHUNK_INTERVAL_S,
        ros_distro: str | None = None,
    ):
        if compression not in COMPRESSIONS:
            raise ValueError(f"compression {compression!r}: one of {', '.join(COMPRESSIONS)}")
        if chunk_size < 1:
            raise ValueError("chunk_size must be positive")
        self.path = Path(path)
        self.part_path = part_path(self.path)
        self.compression = compression
        self.chunk_size = int(chunk_size)
        self.chunk_interval_ns = int(chunk_interval_s * 1e9)
        self.ros_distro = default_distro(ros_distro)
        self.error: str | None = None
        self.dropped = 0  # messages not written because of an earlier error
        self.closed = False
        self._lock = threading.RLock()
        self._topics: dict[str, int] = {}  # topic -> channel id
        self._types: dict[int, str] = {}  # channel id -> full type name
        self._message_count = 0
        self._start_time: int | None = None
        self._end_time = 0

    # -- state ------------------------------------------------------------------------------
    @property
    def ok(self) -> bool:
        return self.error is None and not self.closed

    @property
    def message_count(self) -> int:
        return self._message_count

    def _record_error(self, exc: OSError) -> None:
        """Keep the first I/O failure as one line and stop writing."""
        if self.error is None:
            self.error = describe(exc, self.path)
        self._release()

    def _release(self) -> None:
        """Close the output file without raising (the subclass knows its stream)."""
        raise NotImplementedError

    # -- channels and times -----------------------------------------------------------------
    def _known_channel(self, topic: str, type_name: str) -> int | None:
        """The channel id of `topic` if it exists (of the same type, else ValueError), or None."""
        cid = self._topics.get(topic)
        if cid is not None and self._types[cid] != full_type(type_name):
            raise ValueError(f"topic {topic} already has type {self._types[cid]}, not {type_name}")
        return cid

    def _new_channel(self, topic: str, type_name: str) -> int:
        """The next channel id (1, 2, ... as the mcap library numbers them), registered for `topic`."""
        cid = len(self._types) + 1
        self._topics[topic] = cid
        self._types[cid] = full_type(type_name)
        return cid

    def _note_time(self, log_time_ns: int) -> None:
        if self._start_time is None or log_time_ns < self._start_time:
            self._start_time = log_time_ns
        self._end_time = max(self._end_time, log_time_ns)

    # -- finishing --------------------------------------------------------------------------
    def _publish(self, file_descriptor: int) -> bool:
        """fsync the finished `.part` file, close it, rename it to its final name, fsync the folder."""
        try:
            os.fsync(file_descriptor)
            self._release()
            os.replace(self.part_path, self.path)
        except OSError as exc:
            self._record_error(exc)
            return False
        _fsync_dir(self.path.parent)
        return True

    def abort(self) -> None:
        """Stop and remove the `.part` file (for outputs that are worthless unless complete)."""
        with self._lock:
            self.closed = True
            self._release()
            with contextlib.suppress(OSError):
                self.part_path.unlink()

    def close(self) -> bool:
        raise NotImplementedError

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        # An exception means the output is not what was asked for: never leave it looking done.
        if exc_type is None:
            self.close()
        else:
            self.abort()


def _fsync_dir(folder: Path) -> None:
    """Make the rename durable (POSIX: the directory entry lives in the folder)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
