"""Publish a recording's messages on the ROS graph at recorded pace, as `ros2 bag play` does.

Messages go out in log-time order, as the CDR bytes stored (no re-serialisation), each at
start + (log_time - first log_time) / rate. Publishers offer the recorded QoS when the
recorded profiles agree (rosbag2's rule). Topic names are the recorded ones; --remap-ns
replaces the recording's namespace of every topic (e.g. /bench1 -> /bench2).
Stops at the end (or after --loop passes / --count messages / --duration seconds) or on
SIGINT/SIGTERM (exit 0, as the nodes). --wait-for-subscribers holds the first message until
every topic has a subscriber; if one is still missing after --wait seconds, nothing is played
(exit 1, naming the topics). --delay adds a pause after that (discovery completes on the
subscriber's side a little after the publisher sees it), so that a node started just before
sees the whole run. The engine is piston_vib_ros/nodes/bag_play.py.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from piston_vib_ros.bag import BagError, open_bag
from piston_vib_ros.commands import CommandError

HELP = "publish an MCAP file's messages on the ROS graph at recorded pace"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", type=Path, help="MCAP file")
    parser.add_argument("--rate", type=float, default=1.0, help="speed factor (default 1: recorded pace)")
    parser.add_argument("--loop", action="store_true", help="start again at the end")
    parser.add_argument("--topics", nargs="+", default=None, metavar="TOPIC", help="only these topics")
    parser.add_argument("--remap-ns", nargs=2, default=None, metavar=("FROM", "TO"), help="replace a namespace")
    parser.add_argument("--count", type=int, default=None, help="stop after this many messages")
    parser.add_argument("--duration", type=float, default=None, help="stop after this many seconds")
    parser.add_argument("--wait-for-subscribers", action="store_true", help="start once every topic has a subscriber")
    parser.add_argument("--wait", type=float, default=None, help="longest wait for subscribers [s] (default 10)")
    parser.add_argument(
        "--delay", type=float, default=0.0, help="pause before the first message [s], after any wait (as ros2 bag play)"
    )
    parser.add_argument("--recover", action="store_true", help="play the complete chunks of a truncated file")
    parser.add_argument("--node-name", default="piston_vib_player", help="name of the player node")


def _warn(text: str) -> None:
    print(f"piston-vib play: warning: {text}", file=sys.stderr)


def _check_remap(remap_ns: list[str], topics: list[str]) -> None:
    """CommandError for a --remap-ns whose names are no ROS namespaces or whose FROM matches no topic."""
    from rclpy.validate_namespace import validate_namespace

    from piston_vib_ros.nodes.bag_play import remap

    for what, ns in zip(("FROM", "TO"), remap_ns, strict=True):
        try:
            validate_namespace("/" + ns.strip("/") if ns.strip("/") else "/")
        except Exception as exc:  # rclpy's InvalidNamespaceException: its text spans lines
            why = str(exc).splitlines()[0].removeprefix("Invalid namespace: ").rstrip(":")
            raise CommandError(f"--remap-ns {what} {ns!r}: not a ROS namespace ({why})") from None
    if not any(remap(t, remap_ns) != t for t in topics) and remap_ns[0].strip("/") != remap_ns[1].strip("/"):
        raise CommandError(
            f"--remap-ns {remap_ns[0]}: no topic to play lies under it (topics: {', '.join(sorted(set(topics)))})"
        )


def run(args: argparse.Namespace) -> int:
    from piston_vib_ros.nodes.stop_signals import StopRequest

    stop = StopRequest().install()  # first, as the nodes do
    try:
        return _run(args, stop)
    finally:
        stop.restore()


def _run(args: argparse.Namespace, stop: object) -> int:
    if not args.rate > 0:
        raise CommandError(f"--rate must be > 0, got {args.rate}")
    if args.count is not None and args.count < 1:
        raise CommandError(f"--count must be >= 1, got {args.count}")
    if args.duration is not None and not args.duration > 0:
        raise CommandError(f"--duration must be > 0, got {args.duration}")
    if args.delay < 0:
        raise CommandError(f"--delay must be >= 0, got {args.delay}")
    if args.wait is not None and not args.wait_for_subscribers:
        raise CommandError("--wait applies to --wait-for-subscribers only")
    wait = 10.0 if args.wait is None else args.wait
    if not wait > 0:
        raise CommandError(f"--wait must be > 0, got {wait}")
    from piston_vib_ros.nodes.bag_play import PlayOptions, play
    from piston_vib_ros.nodes.ros_args import RosArgsError, check_ros_args, ros_args_of

    ros_args = ros_args_of(sys.argv)
    try:
        check_ros_args(ros_args)
    except RosArgsError as exc:
        raise CommandError(str(exc)) from None
    try:
        bag = open_bag(args.file, recover=args.recover)
    except BagError as exc:
        raise CommandError(str(exc)) from None
    with bag:
        wanted = set(args.topics) if args.topics else None
        channels = [c for c in bag.channels.values() if (wanted is None or c.topic in wanted) and c.message_count]
        if wanted is not None and not channels:
            topics = ", ".join(sorted(c.topic for c in bag.channels.values()))
            raise CommandError(f"{args.file}: none of {', '.join(sorted(wanted))} in the file (it has: {topics})")
        if not channels:
            raise CommandError(f"{args.file}: no messages to play", exit_code=1)
        if args.remap_ns:
            _check_remap(args.remap_ns, [c.topic for c in channels])
        options = PlayOptions(
            args.rate, args.loop, args.remap_ns, args.count, args.duration, args.wait_for_subscribers, wait,
            args.delay, args.node_name, ros_args,
        )  # fmt: skip
        try:
            outcome = play(bag, channels, options, stop, _warn)  # type: ignore[arg-type]
        except BagError as exc:
            raise CommandError(str(exc)) from None
    if outcome.gave_up:
        raise CommandError(
            f"no subscriber for {', '.join(outcome.gave_up)} within --wait {wait:g} s: nothing played", exit_code=1
        )
    if not outcome.published and len(outcome.skipped) == len(channels):
        raise CommandError(f"{args.file}: no topic of an installed message type to play", exit_code=1)
    print(f"played {outcome.published} messages")
    return 0
