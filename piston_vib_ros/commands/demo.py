"""The main job on the built-in default engine (seed_127cc), end to end, stopping by itself.

1. the live ROS graph: bench_simulator (the source's step excitation, 600 rpm, 1 kHz) feeds
   piston_dynamics, which records its inputs and outputs to OUT/demo.mcap; prints message
   counts, peak |x| and peak |Fx|;
2. `info` and `plot` of that recording (OUT/plots/*.png);
3. `replay` of the recording through the offline solver (OUT/replayed.mcap), compared with
   what the live node published;
4. the offline steady state of the same engine (OUT/solve/: solution.csv, .png, summary.json).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from piston_vib_ros.commands import CommandError

HELP = "run the demo: bench simulator -> dynamics node, recorded to MCAP, replayed, plotted"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("demo_out"), help="output directory (default demo_out)")
    parser.add_argument("--duration", type=float, default=3.0, help="bench time to simulate [s] (default 3)")
    parser.add_argument("--rate", type=float, default=1000.0, help="bench samples per second (default 1000)")


def _outputs(path: Path) -> dict[str, np.ndarray]:
    """stamp -> (x, y) of piston/displacement in a recording, read with the mcap library."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out: dict[int, tuple[float, float]] = {}
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for _schema, channel, _message, msg in reader.iter_decoded_messages():
            if channel.topic.endswith("/piston/displacement"):
                out[msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec] = (msg.vector.x, msg.vector.y)
    keys = sorted(out)
    return {"stamp_ns": np.array(keys, dtype=np.int64), "xy": np.array([out[k] for k in keys]).reshape(-1, 2)}


def check_options(args: argparse.Namespace) -> None:
    """CommandError (exit 2) for a --rate, --duration or --out the demo cannot run with."""
    import math

    from piston_vib_core.params import ParameterError
    from piston_vib_ros.settings import SIMULATOR

    try:
        SIMULATOR["rate_hz"].spec.check("--rate", args.rate)  # the simulator's own rule
    except ParameterError as exc:
        raise CommandError(str(exc)) from None
    if not (math.isfinite(args.duration) and args.duration > 0):  # the simulator's 0 would run unbounded
        raise CommandError(f"--duration must be a number of seconds > 0, got {args.duration:g}")
    if args.out.exists() and not args.out.is_dir():
        raise CommandError(f"--out {args.out}: is a file; give a folder (created if missing)")


def _step(name: str, argv: list[str], note: str = "") -> None:
    """One command of the demo, shown as the user would type it and run in this process."""
    from piston_vib_core.params import ParameterError
    from piston_vib_ros.commands import run_step

    print(f"\n$ piston-vib {name} {' '.join(argv)}{note}", flush=True)
    try:
        code = run_step(name, argv)
    except (CommandError, ParameterError) as exc:
        raise CommandError(f"{name}, a step of the demo: {exc}", getattr(exc, "exit_code", 2)) from None
    if code != 0:
        raise CommandError(f"{name}, a step of the demo, ended with exit code {code}", exit_code=1)


def run(args: argparse.Namespace) -> int:
    from piston_vib_ros.demo.graph import print_summary, run_demo

    check_options(args)
    out: Path = args.out
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CommandError(f"--out {out}: cannot create the folder ({exc.strerror or exc})", exit_code=1) from None
    bag = out / "demo.mcap"
    bag.unlink(missing_ok=True)
    summary = run_demo(out, args.duration, args.rate, mode="step", model="seed", record_path=bag)
    print_summary(summary)
    if not bag.is_file():
        raise CommandError(f"the dynamics node left no recording at {bag}", exit_code=1)
    _step("info", [str(bag)])
    _step("plot", [str(bag), "-o", str(out / "plots"), "--preset", "seed_127cc"])
    replayed = out / "replayed.mcap"
    _step("replay", [str(bag), "-o", str(replayed), "--quiet"])
    live, again = _outputs(bag), _outputs(replayed)
    same = np.array_equal(live["stamp_ns"], again["stamp_ns"])
    diff = float(np.abs(live["xy"] - again["xy"]).max()) if same and live["xy"].size else float("nan")
    scale = float(np.abs(live["xy"]).max()) if live["xy"].size else 0.0
    print(
        f"replay vs live: {live['stamp_ns'].size} samples, stamps {'identical' if same else 'DIFFER'}, "
        f"max |difference| {diff:.3g} m ({diff / scale if scale else float('nan'):.2g} of the largest value)"
    )
    _step("solve", ["--method", "exact", "--out", str(out / "solve")], "   (the same engine, offline steady state)")
    if any(code != 0 for code in summary["exit_codes"].values()) or not same:
        raise CommandError("the live graph did not run cleanly (see above)", exit_code=1)
    if summary["samples_lost"] or summary["samples_received_by_node"] != summary["samples_published"]:
        raise CommandError(
            f"samples were lost: the node received {summary['samples_received_by_node']} of "
            f"{summary['samples_published']}, {summary['samples_lost']} outputs missing",
            exit_code=1,
        )
    print(f"\ndemo outputs in {out}/")
    return 0
