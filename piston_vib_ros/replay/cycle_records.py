"""piston/cycle in replay: the cycles a chunk's accepted samples complete, as MCAP Message records.

Each record is logged at the log time of the input message whose sample completed the cycle
(as the node publishes it on that sample). Layout: nodes/messages.cycle_message's, encoded
with the bag's CDR codec.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from piston_vib_ros import topics
from piston_vib_ros.bag.cdr import Layout, encode_records, multi_array_layout
from piston_vib_ros.replay.cycles import CycleBinner, CycleSettings

F64 = NDArray[np.float64]


class CycleRecords:
    """Feeds a CycleBinner and encodes what it completes for `channel_id`."""

    def __init__(self, channel_id: int, settings: CycleSettings, max_gap_s: float):
        self.channel_id = channel_id
        self.binner = CycleBinner(settings, max_gap_s)
        self.count = 0
        self._layouts: dict[tuple[tuple[str, ...], int], Layout] = {}  # building one costs ~0.3 ms

    def records(
        self,
        stamp_ns: NDArray[np.int64],
        theta_rad: F64,
        outputs: list[F64],
        log_ns: NDArray[np.int64],
        extra: dict[str, F64] | None = None,
    ) -> tuple[list[bytes], list[int]]:
        """(record bytes, log time) of every cycle these samples (in order) complete; `extra`: the
        model's extra columns by name (the secondary's outputs, as the node bins them)."""
        blobs, times = [], []
        for cycle in self.binner.add(stamp_ns, theta_rad, outputs, extra):
            rows, width = cycle.table.shape
            layout = self._layouts.get((cycle.fields, rows))
            if layout is None:
                dims = [(topics.CYCLE_BINS_LABEL, rows, rows * width), (",".join(cycle.fields), width, width)]
                layout = self._layouts[(cycle.fields, rows)] = multi_array_layout(dims, 0, rows * width)
            log = np.array([log_ns[cycle.end_sample]], np.int64)
            blobs.append(encode_records(layout, self.channel_id, log, {"data": cycle.table.reshape(1, -1)}).tobytes())
            times.append(int(log[0]))
        self.count += len(blobs)
        return blobs, times
