"""The main job on the built-in default engine: offline solve now; the live graph once it exists."""

from __future__ import annotations

import argparse
from pathlib import Path

from . import solve as solve_cmd

HELP = "run the demo: the default engine solved offline (and, with ROS, the bench graph)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("demo_out"), help="output directory")


def run(args: argparse.Namespace) -> int:
    ns = argparse.Namespace(
        preset=None, params=None, overrides=[], method="exact", harmonics=None, periods=3, samples=2000, out=args.out
    )
    return solve_cmd.run(ns)
