"""The dynamics node's outputs of the `secondary` model: piston/secondary, piston/cycle_summary, counters.

With model:=secondary the node also publishes, per accepted single sample, piston/secondary (one row of
topics.SECONDARY_FIELDS: the stamp in seconds, then the stream's `last_outputs`), per crank/batch message
the same with N rows (t_s the batch's t column, as piston/batch), and per completed cycle block
piston/cycle_summary (replay/secondary_outputs.py has both layouts). It counts, for /diagnostics,
`slap_events` and `cycle_summaries`, and `film_failures.<reason>` (film solves that failed or did not
settle: the stream keeps the last good film, so nothing non-finite follows from them), each reason
reported once in the log when it first occurs. A row that is not finite is not published: the caller
counts it as output_non_finite and restarts the solver, as for the common outputs.

Their publishers exist whatever the model (a runtime switch to secondary needs them); a recording gets
their channels when they first publish, so a seed or squeeze recording has none.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from piston_vib_core.stream import StreamOutput
from piston_vib_ros import topics
from piston_vib_ros.nodes.messages import SecondaryRowBytes, multi_array_message, secondary_message
from piston_vib_ros.replay.pipeline import DynamicsPipeline
from piston_vib_ros.replay.secondary_outputs import OUTPUT_NAMES, cycle_summary_data, secondary_columns

F64 = NDArray[np.float64]


class SecondaryTopics:
    """Publishes the secondary model's topics for a DynamicsNode (see the module docstring)."""

    def __init__(
        self,
        pipeline: Callable[[], DynamicsPipeline],
        publish: Callable[[str, Any], None],
        counters: Counter[str],
        log: Callable[[str], None],
        on_slaps: Callable[[list[dict[str, Any]]], None] | None = None,
    ):
        self._pipeline = pipeline
        self._on_slaps = on_slaps  # gets each sample's new slap events (piston/markers)
        self._publish = publish
        self.counters = counters
        self._log = log
        self._reported: set[str] = set()
        self._seen: tuple[int, dict[str, int]] = (0, {})  # (id of the stream, its failures counted so far)
        self._row_bytes = SecondaryRowBytes(len(topics.SECONDARY_FIELDS))  # one sample's piston/secondary

    @property
    def active(self) -> bool:
        return self._pipeline().model == "secondary"

    def restarted(self) -> None:
        """The solver (maybe the model) changed: forget what the old run left; counters from 0 if new."""
        pipeline = self._pipeline()
        pipeline.pop_cycle_blocks()
        pipeline.pop_slap_events()
        if self.active:
            for name in ("slap_events", "cycle_summaries"):
                self.counters[name] += 0  # reported from the start: dashboards plot them

    def row(self) -> tuple[float, ...] | None:
        """The last single sample's outputs (the stream's `last_outputs`), or None if not all finite."""
        values: tuple[float, ...] = self._pipeline().stream.last_outputs  # type: ignore[attr-defined]
        return values if math.isfinite(sum(values)) else None

    def publish_one(self, stamp_ns: int, values: tuple[float, ...]) -> None:
        """piston/secondary of one sample, then what the stream completed (cycle blocks, slaps, failures)."""
        self._publish(topics.SECONDARY_TOPIC, self._row_bytes.encode(stamp_ns * 1e-9, values))
        self._housekeeping(flush=False)  # the samples the stream has not tracked yet come a few samples later

    def flush(self) -> None:
        """Publish what the stream still holds untracked (its last few samples' slaps): at the node's close."""
        if self.active:
            self._housekeeping()

    def columns(self, t_s: F64, out: StreamOutput) -> dict[str, F64] | None:
        """A solved batch's outputs by name, or None if not all finite."""
        columns = secondary_columns(out)
        finite = all(np.isfinite(c).all() for c in columns.values())
        return columns if finite else None

    def publish_batch(self, t_s: F64, columns: dict[str, F64]) -> None:
        """piston/secondary of a batch (t_s: its t column), then what the stream completed."""
        self._publish(topics.SECONDARY_TOPIC, secondary_message(np.column_stack([t_s, *columns.values()])))
        self._housekeeping()

    def _housekeeping(self, flush: bool = True) -> None:
        pipeline = self._pipeline()
        slaps = pipeline.pop_slap_events(flush)
        self.counters["slap_events"] += len(slaps)
        if slaps and self._on_slaps is not None:
            self._on_slaps(slaps)
        for block in pipeline.pop_cycle_blocks(flush):
            dims, data = cycle_summary_data(block)
            self._publish(topics.CYCLE_SUMMARY_TOPIC, multi_array_message(dims, data))
            self.counters["cycle_summaries"] += 1
        stream = pipeline.stream
        if self._seen[0] != id(stream):  # a new stream (parameters changed) counts from 0
            self._seen = (id(stream), {})
        seen = self._seen[1]
        for reason, n in stream.film_failures.items():  # type: ignore[attr-defined]
            new = n - seen.get(reason, 0)
            if new <= 0:
                continue
            seen[reason] = n
            key = f"film_failures.{reason}"
            self.counters[key] += new
            if reason not in self._reported:
                self._reported.add(reason)
                self._log(
                    f"[film_{reason}] a film solve failed ({reason}): the last good film was used; counted "
                    f"in /diagnostics as {key}, not reported again"
                )


__all__ = ["OUTPUT_NAMES", "SecondaryTopics"]
