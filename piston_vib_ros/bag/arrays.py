"""The std_msgs/Float64MultiArray messages of a recording, one (dims, data) pair at a time.

`plot` and the secondary figure read piston/batch, piston/cycle and piston/cycle_summary this way;
replay's bulk input path (replay/bulk_inputs.py) parses batches itself, with its own counters.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from typing import Any

import numpy as np
from numpy.typing import NDArray

from piston_vib_ros import topics
from piston_vib_ros.bag import cdr
from piston_vib_ros.bag.reader import BagReader


def float64_arrays(bag: BagReader, channel_ids: Iterable[int]) -> Iterator[tuple[list[Any], NDArray[np.float64]]]:
    """(layout dims as (label, size, stride) tuples, data as a read-only view) of every message on
    `channel_ids`, in the reader's order. A message that is not a Float64MultiArray is skipped:
    the callers check what they get against the layout they expect."""
    for table in bag.tables(channel_ids):
        for i in range(len(table)):
            data = table.buf[table.data_offset[i] : table.data_offset[i] + table.data_size[i]].data
            try:
                layout = cdr.parse_layout(topics.TYPE_FLOAT64_MULTI_ARRAY, data)
                offset, _, count = layout.values.get("data", (0, "<f8", 0))
                values = np.frombuffer(data, "<f8", count=count, offset=offset)
            except (cdr.CdrError, ValueError):
                continue
            yield list(layout.info.get("dims", [])), values  # type: ignore[call-overload]
