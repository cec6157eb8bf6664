"""The secondary model's two topics as tables, MCAP records and back (no rclpy; layouts in topics.py).

- piston/secondary: Float64MultiArray, dims (samples, N, N F) and (SECONDARY_LABEL, F, F), data the N x F
  table of `secondary_table` (t_s, then the model's per-sample outputs). The node publishes one row per
  accepted single sample and N rows per crank/batch message; replay writes the same.
- piston/cycle_summary: Float64MultiArray, dims (cycle, 1, F) and (CYCLE_SUMMARY_LABEL, F, F) for the
  block's row, then (slap_events, E, 5 E) and (SLAP_EVENT_LABEL, 5, 5) for its events, data the row
  followed by the E event rows (`cycle_summary_data`). One message per completed cycle block, logged
  (replay) at the input message whose sample completed it, as the node publishes it on that sample.
`parse_cycle_summary` reads one back (plot, tests). The cycle view's extra columns for this model are
`secondary_columns` (the same outputs as piston/secondary), on every path (node and replay alike).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from piston_vib_core.core_types import StreamOutput
from piston_vib_core.models.secondary.cycle import SIDE_SIGN, summary_values
from piston_vib_ros import topics
from piston_vib_ros.bag import cdr

F64 = NDArray[np.float64]
OUTPUT_NAMES = topics.SECONDARY_FIELDS[1:]  # the model's extra outputs, in order
_ENDS = {"top": 1.0, "bottom": -1.0}


def secondary_columns(out: StreamOutput) -> dict[str, F64]:
    """The piston/secondary outputs of a StreamOutput of the secondary model, by name."""
    return {name: np.asarray(out.extra[name], np.float64) for name in OUTPUT_NAMES}


def secondary_table(t_s: F64, out: StreamOutput) -> F64:
    """N x len(SECONDARY_FIELDS): t_s, then the outputs."""
    return np.column_stack([np.asarray(t_s, np.float64), *(out.extra[name] for name in OUTPUT_NAMES)])


def secondary_layout(rows: int) -> cdr.Layout:
    width = len(topics.SECONDARY_FIELDS)
    dims = [(topics.SAMPLES_LABEL, rows, rows * width), (topics.SECONDARY_LABEL, width, width)]
    return cdr.multi_array_layout(dims, 0, rows * width)


def cycle_summary_row(block: Mapping[str, Any]) -> list[float]:
    """The CYCLE_SUMMARY_FIELDS values of a pipeline cycle block (times on the stamp clock)."""
    values = summary_values(block, block["stamp_ns"] * 1e-9)
    return [values[name] if name in values else float(block[name]) for name in topics.CYCLE_SUMMARY_FIELDS]


def event_rows(block: Mapping[str, Any]) -> list[list[float]]:
    """SLAP_EVENT_FIELDS rows of the block's events (end +1 top / -1 bottom, side +1 thrust / -1 anti)."""
    return [
        [
            float(ev["crank_deg"]),
            _ENDS[ev["end"]],
            SIDE_SIGN[ev["side"]],
            float(ev["impact_velocity_m_per_s"]),
            float(ev["kinetic_energy_j"]),
        ]
        for ev in block["slap_events"]
    ]


def crossing_rows(block: Mapping[str, Any]) -> list[list[float]]:
    """CROSSING_FIELDS rows of the block's crossings (end and side coded as in event_rows, impact 1 or 0)."""
    return [
        [
            float(c["crank_deg"]),
            _ENDS[c["end"]],
            SIDE_SIGN[c["side"]],
            float(c["peak_velocity_m_per_s"]),
            float(c["peak_kinetic_energy_j"]),
            float(c["approach_dissipation_j"]),
            1.0 if c["impact"] else 0.0,
        ]
        for c in block.get("crossings", ())
    ]


def cycle_summary_dims(n_events: int, n_crossings: int) -> list[tuple[str, int, int]]:
    f, e, c = len(topics.CYCLE_SUMMARY_FIELDS), len(topics.SLAP_EVENT_FIELDS), len(topics.CROSSING_FIELDS)
    return [
        (topics.CYCLE_SUMMARY_ROWS_LABEL, 1, f + n_events * e + n_crossings * c),
        (topics.CYCLE_SUMMARY_LABEL, f, f),
        (topics.CYCLE_EVENTS_LABEL, n_events, n_events * e),
        (topics.SLAP_EVENT_LABEL, e, e),
        (topics.CYCLE_CROSSINGS_LABEL, n_crossings, n_crossings * c),
        (topics.CROSSING_LABEL, c, c),
    ]


def cycle_summary_data(block: Mapping[str, Any]) -> tuple[list[tuple[str, int, int]], F64]:
    """(dims, data) of a block's piston/cycle_summary message."""
    rows, crossings = event_rows(block), crossing_rows(block)
    flat = [v for row in rows for v in row] + [v for row in crossings for v in row]
    data = np.asarray(cycle_summary_row(block) + flat, np.float64)
    return cycle_summary_dims(len(rows), len(crossings)), data


def parse_cycle_summary(
    labels: Sequence[str], sizes: Sequence[int], data: Sequence[float] | F64, data_offset: int = 0
) -> tuple[dict[str, float], list[dict[str, float]]]:
    """(summary by field, events by field) of a piston/cycle_summary message (its dims' labels and sizes)."""
    summary, tables = _cycle_tables(labels, sizes, data, data_offset)
    return summary, tables.get(topics.CYCLE_EVENTS_LABEL, [])


def parse_cycle_crossings(
    labels: Sequence[str], sizes: Sequence[int], data: Sequence[float] | F64, data_offset: int = 0
) -> list[dict[str, float]]:
    """The crossings by field of a piston/cycle_summary message ([] from a recording made without them)."""
    return _cycle_tables(labels, sizes, data, data_offset)[1].get(topics.CYCLE_CROSSINGS_LABEL, [])


def _cycle_tables(
    labels: Sequence[str], sizes: Sequence[int], data: Sequence[float] | F64, data_offset: int
) -> tuple[dict[str, float], dict[str, list[dict[str, float]]]]:
    """The row by field, and each table after it (dims: its name and rows, then its column labels)."""
    if len(labels) < 2 or labels[0] != topics.CYCLE_SUMMARY_ROWS_LABEL:
        raise ValueError(f"not a {topics.CYCLE_SUMMARY_TOPIC} layout: dims {list(labels)}")
    values = np.asarray(data, np.float64)[data_offset:]
    fields = labels[1].split(",")
    summary = dict(zip(fields, values[: len(fields)].tolist(), strict=True))
    tables: dict[str, list[dict[str, float]]] = {}
    at = len(fields)
    for k in range(2, len(labels) - 1, 2):
        names, n = labels[k + 1].split(","), int(sizes[k])
        table = values[at : at + n * len(names)].reshape(n, len(names))
        tables[labels[k]] = [dict(zip(names, row.tolist(), strict=True)) for row in table]
        at += n * len(names)
    return summary, tables


class SecondaryEncoder:
    """piston/secondary records: one per single sample (1 row), or one per batch message (N rows)."""

    def __init__(self, channel_id: int):
        self.channel_id = channel_id
        self._cache: dict[int, cdr.Layout] = {}

    def _layout(self, rows: int) -> cdr.Layout:
        if rows not in self._cache:
            self._cache[rows] = secondary_layout(rows)
        return self._cache[rows]

    def singles(
        self, stamp_ns: NDArray[np.int64], log_time_ns: NDArray[np.int64], out: StreamOutput
    ) -> NDArray[np.uint8]:
        """(N, record size) rows: one record of one row per sample, t_s the stamp in seconds."""
        table = secondary_table(np.asarray(np.asarray(stamp_ns, np.int64) * 1e-9, np.float64), out)
        return cdr.encode_records(self._layout(1), self.channel_id, np.asarray(log_time_ns, np.int64), {"data": table})

    def batch(self, t_s: F64, out: StreamOutput, log_time_ns: int) -> bytes:
        table = secondary_table(t_s, out)
        values: dict[str, object] = {"data": table.reshape(1, -1)}
        layout = self._layout(table.shape[0])
        return cdr.encode_records(layout, self.channel_id, np.array([log_time_ns], np.int64), values).tobytes()


class CycleSummaryEncoder:
    """piston/cycle_summary records of pipeline cycle blocks."""

    def __init__(self, channel_id: int):
        self.channel_id = channel_id
        self._cache: dict[tuple[int, int], cdr.Layout] = {}  # by (events, crossings): they size the message

    def encode(self, block: Mapping[str, Any], log_time_ns: int) -> bytes:
        dims, data = cycle_summary_data(block)
        n = (len(block["slap_events"]), len(block.get("crossings", ())))
        if n not in self._cache:
            self._cache[n] = cdr.multi_array_layout(dims, 0, data.size)
        values: dict[str, object] = {"data": data.reshape(1, -1)}
        return cdr.encode_records(self._cache[n], self.channel_id, np.array([log_time_ns], np.int64), values).tobytes()
