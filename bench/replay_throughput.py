"""Input messages/s of `piston-vib replay`, against what the live node does per message, in the same run.

Input: a generated recording of N crank/joint_state messages (one joint, with velocity, 10 kHz,
uncompressed like rosbag2's default). Both paths read it, solve every sample with the node's
DynamicsPipeline and write the inputs plus the node's four outputs per sample.
- bulk: `replay_file` (chunk-level reading, bulk CDR decode/encode, pipeline per chunk slice,
  BulkWriter);
- baseline: the node's path per message with the mcap library for storage: the mcap library's
  reader (`make_reader(...).iter_messages`), rclpy `deserialize_message`, the node's
  InputAssembler and `DynamicsPipeline.process_one` (plain floats, as the live node calls it),
  messages.SampleMessages refilled and rclpy `serialize_message` per output, and BagWriter
  (`mcap.writer.Writer` in the rosbag2 layout, as the live recorder writes); run on the first
  `--baseline-n` messages (it is slow) and reported as a rate.
Outputs: the bulk path's file for the baseline's input is compared with the baseline's file,
message by message (counts and stamps exactly, values to 1e-9 relative: the core's array path
agrees with its one-sample path to ~1e-13, not bit for bit).

    .venv/bin/python bench/replay_throughput.py [--quick] [--n N] [--baseline-n M]

Ends with: RESULT msgs_per_s=... us_per_msg=... baseline_us_per_msg=... ratio_vs_baseline=...
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from piston_vib_core import load_preset
from piston_vib_ros import topics
from piston_vib_ros.bag import BagWriter, cdr, open_bag
from piston_vib_ros.demo.synthetic import write_joint_state_bag
from piston_vib_ros.replay.cylinder_records import OUTPUT_QOS
from piston_vib_ros.replay.engine import replay_file


def baseline(in_path: Path, out_path: Path, limit: int) -> tuple[int, float]:
    """The node's per-message path with the mcap library's reader and writer: (messages, seconds)."""
    from mcap.reader import make_reader
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState

    from piston_vib_ros.nodes.messages import SampleMessages
    from piston_vib_ros.replay.inputs import InputAssembler
    from piston_vib_ros.replay.pipeline import DynamicsPipeline

    t0 = time.perf_counter()
    builder = SampleMessages(topics.DEFAULT_FRAME_ID)  # one set of messages refilled, as the node does
    pipeline = DynamicsPipeline(load_preset())
    assembler = InputAssembler()
    n = 0
    writer = BagWriter(out_path)
    in_id = writer.add_channel("/" + topics.JOINT_STATE_TOPIC, topics.TYPE_JOINT_STATE)
    out_ids = [writer.add_channel("/" + t, topics.OUTPUT_TOPICS[t], OUTPUT_QOS) for t in topics.SAMPLE_TOPICS]
    with open(in_path, "rb") as fin:
        for _, _, message in make_reader(fin).iter_messages(log_time_order=False):
            if n >= limit:
                break
            n += 1
            log = message.log_time
            writer.write(in_id, message.data, log, message.publish_time)
            s = assembler.joint_state(deserialize_message(message.data, JointState), log)
            out = pipeline.process_one(s.stamp_ns, s.theta_rad, s.torque_n_m, s.omega_rad_s, s.pressure_pa)
            if isinstance(out, str):
                continue
            for cid, msg in zip(out_ids, builder.fill(s.stamp_ns, *out), strict=True):
                writer.write(cid, serialize_message(msg), log, log)
    assert writer.close(), writer.error
    return n, time.perf_counter() - t0


def decoded(path: Path) -> dict[str, dict[str, np.ndarray]]:
    """Per topic: stamps and value columns of every message, via the bulk decoder."""
    out: dict[str, dict[str, list[np.ndarray]]] = {}
    with open_bag(path) as bag:
        for table in bag.tables():
            for cid in np.unique(table.channel_id).tolist():
                info = bag.channels[cid]
                if info.type_name == topics.TYPE_MARKER_ARRAY:
                    continue  # the viewers' drawing, not a model output (replay writes it, the baseline does not)
                sel = np.flatnonzero(table.channel_id == cid)
                res = cdr.decode_many(info.type_name, table.buf, table.data_offset[sel], table.data_size[sel])
                assert res.bad.size == 0, info.topic
                cols = out.setdefault(info.topic, {})
                for group in res.groups:
                    for name, values in group.values.items():
                        cols.setdefault(name, []).append(
                            np.asarray(values)[np.argsort(group.index)].reshape(len(group.index), -1)
                        )
    return {t: {k: np.concatenate(v) for k, v in cols.items()} for t, cols in out.items()}


def compare(a: Path, b: Path) -> float:
    """Max relative difference of output values; raises if counts, stamps or layouts differ."""
    da, db = decoded(a), decoded(b)
    da.pop("/" + topics.CYCLE_TOPIC, None)  # the fast path also writes piston/cycle; the baseline does not
    assert sorted(da) == sorted(db), (sorted(da), sorted(db))
    worst = 0.0
    for topic in da:
        for name in da[topic]:
            x, y = da[topic][name], db[topic][name]
            assert x.shape == y.shape, (topic, name, x.shape, y.shape)
            if name in ("sec", "nanosec"):
                assert np.array_equal(x, y), (topic, name)
                continue
            scale = max(float(np.max(np.abs(y))), 1e-300)
            worst = max(worst, float(np.max(np.abs(x - y))) / scale)
    return worst


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="small sizes (smoke test)")
    ap.add_argument("--n", type=int, default=None, help="messages for the fast path (default 1 000 000)")
    ap.add_argument("--baseline-n", type=int, default=None, help="messages for the baseline (default 20 000)")
    args = ap.parse_args()
    n = args.n or (20_000 if args.quick else 1_000_000)
    nb = min(n, args.baseline_n or (2_000 if args.quick else 20_000))
    params = load_preset()
    with tempfile.TemporaryDirectory(prefix="replay_bench_") as tmp:
        d = Path(tmp)
        write_joint_state_bag(d / "in.mcap", n)
        write_joint_state_bag(d / "in_small.mcap", nb)
        size_mb = os.path.getsize(d / "in.mcap") / 1e6
        print(f"input: {n} JointState messages, {size_mb:.1f} MB; baseline on the first {nb}")

        replay_file(d / "in_small.mcap", d / "warm.mcap", params)  # imports and caches warm
        t0 = time.perf_counter()
        rep = replay_file(d / "in.mcap", d / "fast.mcap", params)
        fast_s = time.perf_counter() - t0
        out_mb = os.path.getsize(d / "fast.mcap") / 1e6
        fast_rate = n / fast_s
        print(
            f"bulk:      {fast_rate:12,.0f} msgs/s  ({fast_s:.2f} s: {1e6 * fast_s / n:.2f} us per message, "
            f"{rep.output_messages} outputs, {out_mb:.0f} MB)"
        )

        nb_done, base_s = baseline(d / "in_small.mcap", d / "base.mcap", nb)
        base_rate = nb_done / base_s
        print(
            f"baseline:  {base_rate:12,.0f} msgs/s  ({base_s:.2f} s for {nb_done}: {1e6 * base_s / nb_done:.1f} us "
            "per message; the node's path with the mcap library)"
        )

        replay_file(d / "in_small.mcap", d / "fast_small.mcap", params)
        worst = compare(d / "fast_small.mcap", d / "base.mcap")
        print(f"outputs: same topics, counts, stamps and layouts as the baseline; values within {worst:.1e} relative")
        if worst > 1e-9:
            print("FAIL: outputs differ from the baseline")
            return 1
    ratio = fast_rate / base_rate
    print(
        f"RESULT msgs_per_s={fast_rate:.0f} us_per_msg={1e6 / fast_rate:.2f} "
        f"baseline_us_per_msg={1e6 / base_rate:.1f} ratio_vs_baseline={ratio:.1f}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
