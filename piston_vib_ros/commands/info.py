"""Show an MCAP file's topics, types, message counts, rates and time range.

Every chunk is read and checked on the way (CRC, framing, indexes), so a corrupt file is
reported here rather than halfway through a replay. A file without footer (a recording that was
killed, a copy cut short) is refused unless --recover is given: then what its complete chunks
hold is shown, and how much of the file that is.
"""

from __future__ import annotations

import argparse
import datetime as dt
from pathlib import Path

import numpy as np

from piston_vib_ros import topics
from piston_vib_ros.bag import BagError, open_bag
from piston_vib_ros.commands import CommandError

HELP = "topics, types, counts, rates and time range of an MCAP file"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", type=Path, help="MCAP file")
    parser.add_argument(
        "--recover", action="store_true", help="read the complete chunks of a truncated file (no footer)"
    )


def _time(ns: int) -> str:
    sec, nsec = divmod(ns, 1_000_000_000)
    stamp = dt.datetime.fromtimestamp(sec, tz=dt.UTC)
    return f"{stamp:%Y-%m-%d %H:%M:%S}.{nsec:09d} UTC ({sec}.{nsec:09d})"


def _namespaces(names: list[str]) -> str:
    """The namespaces the graph's topics lie under in a file (what replay --namespace and play
    --remap-ns take), from the topics' names (topics.py)."""
    graph = [*topics.INPUT_TOPICS, *topics.OUTPUT_TOPICS, *topics.SECONDARY_MODEL_TOPICS]
    spaces = {t[: -len(s) - 1] or "/" for t in names for s in graph if t == "/" + s or t.endswith("/" + s)}
    return ", ".join(sorted(spaces)) if spaces else "- (no topic of the graph)"


def run(args: argparse.Namespace) -> int:
    try:
        with open_bag(args.file, recover=args.recover) as bag:
            first: dict[int, int] = {}
            last: dict[int, int] = {}
            counts: dict[int, int] = {}
            for table in bag.tables():
                ids, inverse = np.unique(table.channel_id, return_inverse=True)
                lo = np.full(ids.size, np.iinfo(np.int64).max)
                hi = np.full(ids.size, np.iinfo(np.int64).min)
                np.minimum.at(lo, inverse, table.log_time)
                np.maximum.at(hi, inverse, table.log_time)
                n = np.bincount(inverse, minlength=ids.size)
                for cid, a, b, k in zip(ids.tolist(), lo.tolist(), hi.tolist(), n.tolist(), strict=True):
                    first[cid] = min(first.get(cid, a), a)
                    last[cid] = max(last.get(cid, b), b)
                    counts[cid] = counts.get(cid, 0) + k
            total = sum(counts.values())
            print(f"File:      {bag.path} ({bag.size} bytes)")
            print(f"Profile:   {bag.profile or '-'}   library: {bag.library or '-'}")
            if not bag.complete:
                print(
                    f"Status:    INCOMPLETE (no footer): recovered the first {bag.truncated_at} of {bag.size} bytes; "
                    "messages after the last complete chunk are lost"
                )
            compressions = bag.compressions()
            print(f"Chunks:    {bag.chunk_count} ({', '.join(compressions) or 'none'})")
            print(f"Messages:  {total}")
            print(f"Namespace: {_namespaces([c.topic for c in bag.channels.values()])}")
            if total:
                start, end = min(first.values()), max(last.values())
                print(f"Start:     {_time(start)}")
                print(f"End:       {_time(end)}")
                print(f"Duration:  {(end - start) / 1e9:.6f} s")
            rows = []
            for cid, info in sorted(bag.channels.items(), key=lambda kv: kv[1].topic):
                count = counts.get(cid, 0)
                span = (last[cid] - first[cid]) / 1e9 if count > 1 else 0.0
                rate = f"{(count - 1) / span:.1f}" if span > 0 else "-"
                rows.append((info.topic, info.type_name or "?", str(count), rate, info.message_encoding))
            if rows:
                widths = [
                    max(len(r[i]) for r in [*rows, ("Topic", "Type", "Count", "Rate [Hz]", "Encoding")])
                    for i in range(5)
                ]
                head = ("Topic", "Type", "Count", "Rate [Hz]", "Encoding")
                print("  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True)))
                for r in rows:
                    print("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)))
    except BagError as exc:
        raise CommandError(str(exc)) from None
    return 0
