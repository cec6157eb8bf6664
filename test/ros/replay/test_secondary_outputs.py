"""piston_vib_ros/replay/secondary_outputs.py: a cycle block as the piston/cycle_summary message, and back."""

from __future__ import annotations

from typing import Any

import pytest

from piston_vib_ros import topics
from piston_vib_ros.replay.secondary_outputs import (
    cycle_summary_data,
    cycle_summary_row,
    parse_cycle_crossings,
    parse_cycle_summary,
)


def block(n_events: int, n_crossings: int) -> dict[str, Any]:
    """A cycle block as the core gives it: every summary field numbered, events and crossings distinct."""
    b: dict[str, Any] = {name: float(k) for k, name in enumerate(topics.CYCLE_SUMMARY_FIELDS)}
    b.update(stamp_ns=7_000_000_000, cycle=3, start_t_s=0.0, end_t_s=0.04, complete=True, min_film_side="thrust")
    b["slap_events"] = [
        {"crank_deg": 10.0 + k, "end": "top", "side": "anti-thrust", "impact_velocity_m_per_s": 0.01 * k,
         "kinetic_energy_j": 1e-4 * k}
        for k in range(n_events)
    ]  # fmt: skip
    b["crossings"] = [
        {"crank_deg": -300.0 + 50 * k, "end": ("top", "bottom")[k % 2], "side": ("thrust", "anti-thrust")[k % 3 == 0],
         "peak_velocity_m_per_s": 0.02 * k, "peak_kinetic_energy_j": 2e-4 * k, "approach_dissipation_j": 3e-5 * k,
         "impact": k % 2 == 0, "t_s": 0.001 * k}
        for k in range(n_crossings)
    ]  # fmt: skip
    return b


@pytest.mark.parametrize(("n_events", "n_crossings"), [(0, 0), (2, 0), (0, 3), (2, 5)])
def test_the_row_events_and_crossings_read_back_by_their_labels(n_events: int, n_crossings: int) -> None:
    b = block(n_events, n_crossings)
    dims, data = cycle_summary_data(b)
    labels, sizes = [d[0] for d in dims], [d[1] for d in dims]
    assert dims[0][2] == data.size  # the outer stride covers the whole message
    summary, events = parse_cycle_summary(labels, sizes, data)
    assert list(summary.values()) == cycle_summary_row(b) and summary["friction_loss_pin_j"] == b["friction_loss_pin_j"]
    assert [e["crank_deg"] for e in events] == [e["crank_deg"] for e in b["slap_events"]]
    crossings = parse_cycle_crossings(labels, sizes, data)
    assert len(crossings) == n_crossings
    for got, want in zip(crossings, b["crossings"], strict=True):
        assert got["crank_deg"] == want["crank_deg"] and got["impact"] == float(want["impact"])
        assert got["end"] == (1.0 if want["end"] == "top" else -1.0)
        assert got["side"] == (1.0 if want["side"] == "thrust" else -1.0)
        assert got["approach_dissipation_j"] == want["approach_dissipation_j"]


def test_a_message_without_crossings_still_reads() -> None:
    """A recording made before crossings were published: its events read, and no crossings."""
    b = block(2, 4)
    dims, data = cycle_summary_data(b)
    old_dims = dims[:4]
    cut = len(topics.CYCLE_SUMMARY_FIELDS) + 2 * len(topics.SLAP_EVENT_FIELDS)
    labels, sizes = [d[0] for d in old_dims], [d[1] for d in old_dims]
    summary, events = parse_cycle_summary(labels, sizes, data[:cut])
    assert summary["slap_count"] == 2.0
    assert len(events) == 2 and parse_cycle_crossings(labels, sizes, data[:cut]) == []
    with pytest.raises(ValueError, match="not a"):
        parse_cycle_summary(["samples", "x"], [1, 1], data)


def test_the_replay_encoder_sizes_each_message_by_its_events_and_crossings() -> None:
    """The same event count with another crossing count is another layout: 7 doubles more per crossing."""
    from piston_vib_ros.replay.secondary_outputs import CycleSummaryEncoder

    enc = CycleSummaryEncoder(channel_id=1)
    sizes = [len(enc.encode(block(1, n), log_time_ns=123)) for n in (2, 5, 2)]
    assert sizes[1] - sizes[0] == 3 * len(topics.CROSSING_FIELDS) * 8 and sizes[2] == sizes[0]
