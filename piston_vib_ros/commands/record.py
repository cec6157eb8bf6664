"""Record topics from the ROS graph into an MCAP file, as `ros2 bag record` would.

Each topic is subscribed raw with the type its publishers announce (a topic may appear after
the recorder started) and stored as received, with the publishers' QoS; the file has the
rosbag2 layout (docs/interfaces.md). Stops on SIGINT or SIGTERM (exit 0, as the nodes), after
--duration or --count, with a finalised file. OUT.mcap appears only then: until then the data
goes to OUT.mcap.part, and a SIGKILL leaves that file, whose complete chunks (all but the last
--chunk-interval seconds) `info/replay --recover` read. --wait bounds the wait for publishers:
when it runs out, the topics without one are named, and with none at all nothing is written
(exit 1); so does a --duration that ends before any message came. A topic name ROS refuses is
one line (exit 2) before anything is written. The engine is piston_vib_ros/nodes/bag_record.py.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from piston_vib_ros.commands import CommandError

HELP = "record topics from the ROS graph into an MCAP file"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("topics", nargs="+", metavar="TOPIC", help="topics to record")
    parser.add_argument("-o", "--output", type=Path, required=True, metavar="OUT.mcap", help="file to write")
    parser.add_argument("--duration", type=float, default=None, help="stop after this many seconds")
    parser.add_argument("--count", type=int, default=None, help="stop after this many messages (all topics)")
    parser.add_argument("--compression", choices=("none", "zstd"), default="none", help="chunk compression")
    parser.add_argument(
        "--chunk-interval", type=float, default=1.0, help="longest span of a chunk [s]: what a SIGKILL can lose"
    )
    parser.add_argument(
        "--wait", type=float, default=None, help="longest wait for every topic's publisher [s] (default: no limit)"
    )
    parser.add_argument("--node-name", default="piston_vib_recorder", help="name of the recorder node")


def _warn(text: str) -> None:
    print(f"piston-vib record: warning: {text}", file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    from piston_vib_ros.nodes.stop_signals import StopRequest

    stop = StopRequest().install()  # first, as the nodes do: no signal is lost while rclpy loads
    try:
        return _run(args, stop)
    finally:
        stop.restore()


def _run(args: argparse.Namespace, stop: object) -> int:
    if args.duration is not None and not args.duration > 0:
        raise CommandError(f"--duration must be > 0, got {args.duration}")
    if args.count is not None and args.count < 1:
        raise CommandError(f"--count must be >= 1, got {args.count}")
    if not args.chunk_interval > 0:
        raise CommandError(f"--chunk-interval must be > 0, got {args.chunk_interval}")
    if args.wait is not None and not args.wait > 0:
        raise CommandError(f"--wait must be > 0, got {args.wait}")
    if args.output.is_dir():
        raise CommandError(f"{args.output} is a folder: give a file name, e.g. {args.output / 'run.mcap'}")
    from rclpy.validate_topic_name import validate_topic_name

    for topic in args.topics:  # before any file exists
        try:
            validate_topic_name(topic)
        except Exception as exc:  # rclpy's InvalidTopicNameException: its text spans lines
            why = str(exc).splitlines()[0].removeprefix("Invalid topic name: ").rstrip(":")
            raise CommandError(f"topic {topic!r}: not a ROS topic name ({why})") from None
    from piston_vib_ros.bag.writer import BagWriter
    from piston_vib_ros.nodes.bag_record import RecordOptions, record
    from piston_vib_ros.nodes.ros_args import RosArgsError, check_ros_args, ros_args_of

    ros_args = ros_args_of(sys.argv)
    try:
        check_ros_args(ros_args)
    except RosArgsError as exc:
        raise CommandError(str(exc)) from None
    try:
        args.output.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CommandError(f"cannot write {args.output}: {exc.strerror}", exit_code=1) from None
    writer = BagWriter(args.output, compression=args.compression, chunk_interval_s=args.chunk_interval)
    if writer.error is not None:
        writer.abort()
        raise CommandError(writer.error, exit_code=1)
    options = RecordOptions(
        args.topics, args.duration, args.count, args.chunk_interval, args.wait, args.node_name, ros_args
    )
    try:
        outcome = record(writer, options, stop, _warn)  # type: ignore[arg-type]
    except BaseException:
        if writer.ok:
            writer.close()  # whatever was recorded is kept, finalised
        raise
    if outcome.gave_up:
        writer.abort()
        raise CommandError(
            f"no publisher for {', '.join(outcome.missing)} within --wait {args.wait:g} s: nothing recorded",
            exit_code=1,
        )
    if not writer.message_count and not outcome.stopped_by_signal:  # --duration or --wait ran out
        writer.abort()
        raise CommandError(
            f"no message on {', '.join(args.topics)}"
            + (f" within --duration {args.duration:g} s" if args.duration is not None else "")
            + ": nothing recorded",
            exit_code=1,
        )
    if not writer.close():
        raise CommandError(f"recording failed: {writer.error} (what was written is in {writer.part_path})", exit_code=1)
    print(f"recorded {writer.message_count} messages on {len(outcome.subscribed)} topics to {args.output}")
    if outcome.missing:
        _warn(f"no publisher seen for {', '.join(outcome.missing)}")
    return 0
