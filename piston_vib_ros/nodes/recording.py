"""The dynamics node's recording hook: its inputs as received and its outputs, into one MCAP file.

Inputs are recorded as the CDR bytes the subscription took (raw subscriptions), outputs as
`serialize_message` of what was published; log_time is the receive or publish time [ns] on
the node's clock, publish_time the same (the EventsExecutor hands no message info to
callbacks). Topic names are the resolved ones (namespace included), as rosbag2 records them.
The MCAP layout itself (schemas, QoS metadata, chunks, statistics) is `bag.writer`'s job.

The path is checked when the recorder is made: a folder, a path under a file, a folder that
cannot be created or written raise RecorderError at once (the node then refuses to start,
exit code 2, as for any bad parameter). Missing parent folders are created. A write failure
later (disk full, file removed) never stops the node: the writer keeps its `error`; this class
reports it once through `on_error` (the node logs it and counts `record_errors`) and stops
recording; what was written stays in `<path>.part`.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from piston_vib_core.errors import PistonVibError


class RecorderError(PistonVibError):
    """The recording cannot start at this path (one line for the user)."""


class Recorder:
    """Channels by topic; `write(topic, cdr, t_ns)` after `add_channel(topic, type, qos)`."""

    def __init__(self, path: str | Path, compression: str = "none", on_error: Callable[[str], None] | None = None):
        from piston_vib_ros.bag.writer import BagWriter  # only nodes that record need the MCAP writer

        self.path = Path(path)
        self._channels: dict[str, int] = {}
        self._on_error = on_error
        self.error: str | None = None
        self.messages = 0
        self._writer: Any = None
        if self.path.is_dir():
            raise RecorderError(f"cannot record to {self.path}: it is a folder (give a file name, e.g. run.mcap)")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise RecorderError(f"cannot record to {self.path}: {exc.strerror}: {exc.filename}") from None
        writer = BagWriter(str(self.path), compression=compression)
        if writer.error is not None:
            writer.abort()
            raise RecorderError(str(writer.error))
        self._writer = writer

    @property
    def active(self) -> bool:
        return self._writer is not None and self.error is None

    def add_channel(self, topic: str, type_name: str, qos: Any | None = None) -> None:
        """Register `topic`; `qos` is an rclpy QoSProfile (stored as offered_qos_profiles)."""
        if not self.active:
            return
        from piston_vib_ros.bag.qos import profile_from_rclpy

        profiles = [profile_from_rclpy(qos)] if qos is not None else None
        self._channels[topic] = self._writer.add_channel(topic, type_name, profiles)

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """An MCAP metadata record (e.g. the run's parameters, bag/run_params.py)."""
        if self.active:
            self._writer.add_metadata(name, data)

    def write(self, topic: str, cdr: bytes, log_time_ns: int) -> None:
        if not self.active:
            return
        self._writer.write(self._channels[topic], cdr, log_time_ns, log_time_ns)
        self.messages += 1
        if self._writer.error is not None:
            self.error = str(self._writer.error)
            if self._on_error is not None:
                self._on_error(f"recording to {self.path} stopped: {self.error}")

    def flush(self) -> None:
        """Hand buffered messages to the OS (the node calls this about once a second, so a quiet
        recording does not keep its last messages in memory)."""
        if self.active:
            self._writer.flush()

    def close(self) -> None:
        """Finalise the file (summary, statistics); safe to call twice."""
        writer, self._writer = self._writer, None
        if writer is not None:
            writer.close()
            if writer.error is not None and self.error is None:
                self.error = str(writer.error)
                if self._on_error is not None:
                    self._on_error(f"recording to {self.path} failed: {self.error}")
