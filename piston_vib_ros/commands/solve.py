"""Solve a case offline (no ROS graph): one period of the steady state, or a time span.

Writes DIR/solution.csv (t_s,theta_rad,Fx_N,Fy_N,x_m,y_m), DIR/solution.png (force and
response against time for x and y, as the source's Fig. 13 and 14) and DIR/summary.json
(resolved parameters, derived coefficients, peaks).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from piston_vib_core.params import DEFAULT_PRESET, load_params, load_preset, parse_override
from piston_vib_core.solve import METHODS, solve

from . import CommandError

HELP = "solve a case offline and write CSV, PNG and JSON"


def add_param_arguments(parser: argparse.ArgumentParser) -> None:
    """--preset / --params / --set, shared by every command that takes engine parameters."""
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--preset", default=None, help=f"built-in preset name (default {DEFAULT_PRESET})")
    group.add_argument("--params", type=Path, default=None, help="YAML file of parameters (plain or ROS params file)")
    parser.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE", help="override one parameter"
    )


def params_from_args(args: argparse.Namespace):  # -> PistonParams
    overrides = dict(parse_override(text) for text in args.overrides)
    if args.params is not None:
        return load_params(args.params, **overrides)
    return load_preset(args.preset or DEFAULT_PRESET, **overrides)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_param_arguments(parser)
    parser.add_argument("--method", choices=METHODS, default="fourier", help="fourier (eq 35), exact periodic, or time")
    parser.add_argument("--harmonics", type=int, default=None, help="n for --method fourier (default: parameter)")
    parser.add_argument("--periods", type=int, default=3, help="span of --method time, in step periods")
    parser.add_argument("--samples", type=int, default=2000, help="samples per period (even)")
    parser.add_argument("--out", type=Path, required=True, help="output directory")


def run(args: argparse.Namespace) -> int:
    params = params_from_args(args)
    if args.harmonics is not None and args.harmonics < 1:
        raise CommandError(f"--harmonics must be >= 1, got {args.harmonics}")
    if args.periods < 1:
        raise CommandError(f"--periods must be >= 1, got {args.periods}")
    if args.samples < 4 or args.samples % 2:
        raise CommandError(f"--samples must be an even number >= 4, got {args.samples}")
    sol = solve(
        params, method=args.method, harmonics=args.harmonics, periods=args.periods, samples_per_period=args.samples
    )
    try:
        args.out.mkdir(parents=True, exist_ok=True)
        sol.write_csv(args.out / "solution.csv")
        (args.out / "summary.json").write_text(json.dumps(sol.summary(), indent=2) + "\n")
    except OSError as exc:
        raise CommandError(f"cannot write to {args.out}: {exc.strerror}", exit_code=1) from None
    from ..plots import plot_solution

    plot_solution(sol, args.out / "solution.png")
    pk = sol.peaks()
    c = sol.coefficients
    print(
        f"{sol.model}/{sol.method}: kx={c['kx_n_per_m']:.3g} N/m cx={c['cx_n_s_per_m']:.3g} N s/m "
        f"(zeta_x={c['damping_ratio_x']:.3g}), ky={c['ky_n_per_m']:.3g} N/m cy={c['cy_n_s_per_m']:.3g} N s/m "
        f"(zeta_y={c['damping_ratio_y']:.3g})"
    )
    print(
        f"x: mean {sol.x_m.mean():.4g} m, swing {pk['x_swing_m']:.4g} m, peak at t={pk['t_x_max_s']:.4g} s; "
        f"y: mean {sol.y_m.mean():.4g} m, swing {pk['y_swing_m']:.4g} m; |Fx|max {pk['fx_max_abs_n']:.3g} N"
    )
    print(f"wrote {args.out / 'solution.csv'}, {args.out / 'solution.png'}, {args.out / 'summary.json'}")
    return 0
