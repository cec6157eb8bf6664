"""Solve a case offline (no ROS graph): one period of the steady state, or a time span.

Writes DIR/solution.csv (t_s,theta_rad,Fx_N,Fy_N,x_m,y_m), DIR/solution.png (force and
response against time for x and y, as the source's Fig. 13 and 14) and DIR/summary.json
(resolved parameters, derived coefficients, peaks). All three or none: they are written under
temporary names in DIR and renamed at the end, so a full disk, Ctrl-C or SIGTERM leaves
nothing new under those names. DIR and its parents are created if missing.

An option that does not apply to the chosen method (--harmonics outside fourier, --periods
outside time, --rpm without engine excitation) is an error, not ignored; sizes are bounded
(MAX_SAMPLES_TOTAL). A seed result outside the model's range of validity (beyond the
clearance or the stroke, or under engine excitation) prints one warning saying why.

--model squeeze runs the squeeze model from rest over --periods periods (--method time, the
default) or to its periodic steady state (--method periodic: one period repeated until x
repeats within periodic_tol_ratio of the clearance, at most max_cycles; set them with --set)
under the engine (cylinder pressure and torque at --rpm, 720 deg per period; the default) or
the source's step (--excitation step); its summary.json adds c0_n_s_per_m, viscosity_pa_s and
slap_events (time, crank angle, impact speed, side), and for periodic the convergence report
`periodic` (converged, cycles, change, tolerance, max_cycles, remaining_estimate, changes).
A periodic run that did not converge still writes its files (the last cycle), says so on
stderr and exits 3. The seed model's periodic steady state is --method exact (step or engine).

--model secondary (docs/secondary.md) has the same two methods under the engine excitation: its
periodic state repeats until both skirt ends' lateral motion repeats within periodic_tol_ratio of the
clearance; solution.csv adds its per-sample outputs after the six columns (e_top_m, e_bottom_m,
tilt_rad, h_min_m, F_film_N, M_film_N_m, F_contact_N, F_friction_N, P_friction_W, ...), summary.json
its `cycle` block (slap_events, transverse_kinetic_energy_j, friction_loss_j, fmep_pa, min_film_m,
min_film_crank_deg, max_contact_pressure_pa, max_tilt_rad, cycles_used, ...), solution.png the
skirt ends, tilt, side force and friction over the last cycle with the slaps marked.

An engine of several cylinders (`cylinders` > 1, docs/engine.md; e.g. --preset lu2018_i4) runs under
the engine excitation with any model: it writes DIR/cylinder_K/solution.csv for each cylinder (as a
single-cylinder solve of it writes solution.csv), DIR/engine.csv (t_s, theta_rad, F_shake_x_N,
F_shake_y_N, F_shake_z_N, M_shake_x_N_m, M_shake_y_N_m, M_shake_z_N_m, T_reaction_N_m, F_side_sum_N
over one 720 deg cycle) and DIR/summary.json with its `engine` block (peak and RMS of each, each
cylinder's KPIs, the cylinder that slaps hardest); no figure yet.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import warnings
from collections.abc import Collection
from pathlib import Path

from piston_vib_core.params import DEFAULT_PRESET, DEFAULT_RPM, OPERATING_POINT_SPECS, PistonParams, from_mapping
from piston_vib_core.params_files import operating_point, parse_overrides, preset_path, read_param_file
from piston_vib_core.results.solution import Solution
from piston_vib_core.results.validity import ValidityMonitor
from piston_vib_core.solve import EXCITATIONS, METHODS, MODEL_METHODS, MODELS, solve
from piston_vib_core.time_domain import SteadyStateWarning
from piston_vib_ros.commands import CommandError
from piston_vib_ros.commands.outputs import OutputError, OutputSet

NOT_CONVERGED_EXIT = 3

HELP = "solve a case offline and write CSV, PNG and JSON"


def add_param_arguments(parser: argparse.ArgumentParser) -> None:
    """--preset / --params / --set, shared by every command that takes engine parameters."""
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--preset", default=None, help=f"built-in preset name (default {DEFAULT_PRESET})")
    group.add_argument("--params", type=Path, default=None, help="YAML file of parameters (plain or ROS params file)")
    parser.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE", help="override one parameter"
    )


def params_from_args(args: argparse.Namespace) -> PistonParams:
    """The engine parameters of --preset / --params / --set, validated (ParameterError if not).

    A ROS params file is read as the dynamics node reads it (its `/**` and `piston_dynamics`
    sections); the nodes' own settings in it (model, rpm, ...) are not parameters of the
    engine: a note on stderr says they are not used here. Unknown keys are errors.
    """
    from piston_vib_ros.settings import read_engine_params  # no rclpy in there

    overrides = parse_overrides(args.overrides)
    if args.params is not None:
        values, node_only = read_engine_params(args.params)
        for name in OPERATING_POINT_SPECS:  # the file's operating point: see speed_from_args
            node_only.pop(name, None)
        if node_only:
            print(f"note: {args.params}: {', '.join(sorted(node_only))}: node settings, not used here", file=sys.stderr)
    else:
        values = read_param_file(preset_path(args.preset or DEFAULT_PRESET))
    values.update(overrides)
    return from_mapping(values)


def speed_from_args(args: argparse.Namespace) -> tuple[float, str]:
    """(engine speed [rpm], where it came from): --rpm, else the operating point the preset or
    --params file states, else DEFAULT_RPM (the file states none). ParameterError if the file's is invalid."""
    if getattr(args, "rpm", None) is not None:
        return float(args.rpm), "--rpm"
    if args.params is not None:
        from piston_vib_ros.settings import DYNAMICS_NODE

        stated, where = operating_point(args.params, DYNAMICS_NODE), f"--params {args.params}"
    else:
        name = args.preset or DEFAULT_PRESET
        stated, where = operating_point(preset_path(name)), f"preset {name}"
    if "rpm" in stated:
        return stated["rpm"], where
    return DEFAULT_RPM, f"default: {where} states no speed"


# Sizes: a solved sample holds about 450 bytes at the peak of a solve (measured: 1 M samples of
# the seed's Fourier path peak at 550 MB RSS, of which ~100 MB is the interpreter and libraries),
# so 2 M samples stay under 1 GB; the Fourier sum costs harmonics x samples complex exponentials.
MAX_SAMPLES_TOTAL = 2_000_000
MAX_FOURIER_TERMS = 1_000_000_000
DEFAULT_PERIODS = 3


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_param_arguments(parser)
    parser.add_argument(
        "--model", choices=MODELS, default="seed", help="seed (the source's, default), squeeze or secondary"
    )
    parser.add_argument(
        "--method",
        choices=METHODS,
        default=None,
        help="seed: fourier (eq 35, default), exact (periodic), time; squeeze and secondary: time (default), periodic",
    )
    parser.add_argument(
        "--excitation",
        choices=EXCITATIONS,
        default=None,
        help="step (seed default) or engine (the others' default; secondary: engine only)",
    )
    parser.add_argument(
        "--rpm",
        type=float,
        default=None,
        help=f"engine speed of --excitation engine (default: the preset's, else {DEFAULT_RPM:g})",
    )
    parser.add_argument("--harmonics", type=int, default=None, help="n for --method fourier (default: parameter)")
    parser.add_argument(
        "--periods",
        type=int,
        default=None,
        help=f"span of --method time, in periods of the excitation (default {DEFAULT_PERIODS})",
    )
    parser.add_argument(
        "--samples", type=int, default=2000, help=f"samples per period (even; samples x periods <= {MAX_SAMPLES_TOTAL})"
    )
    parser.add_argument("--out", type=Path, required=True, help="output directory (created if missing)")


def check_options(args: argparse.Namespace) -> tuple[str, str]:
    """(method, excitation) the options select; CommandError for a value out of bounds or an
    option that does not apply to them (it would be ignored otherwise)."""
    # An engine of several cylinders runs on its pressures: the engine excitation for every model.
    excitation = args.excitation or (
        "step" if args.model == "seed" and not getattr(args, "engine", False) else "engine"
    )
    allowed = MODEL_METHODS.get((args.model, excitation))
    if allowed is None:
        raise CommandError(f"--excitation {excitation}: the {args.model} model runs under the engine excitation only")
    method = args.method or allowed[0]
    if method not in allowed:
        hint = " (its periodic steady state is --method exact)" if args.model == "seed" and method == "periodic" else ""
        raise CommandError(
            f"--method {method}: the {args.model} model with the {excitation} excitation has {', '.join(allowed)}{hint}"
        )
    if args.harmonics is not None:
        if method != "fourier":
            raise CommandError(f"--harmonics applies to --method fourier only (this is {method})")
        if args.harmonics < 1:
            raise CommandError(f"--harmonics must be >= 1, got {args.harmonics}")
    if args.periods is not None:
        if method != "time":
            what = "runs to its steady state (max_cycles)" if method == "periodic" else "solves one period"
            raise CommandError(f"--periods applies to --method time only ({method} {what})")
        if args.periods < 1:
            raise CommandError(f"--periods must be >= 1, got {args.periods}")
    if args.rpm is not None:
        if excitation != "engine":
            raise CommandError(
                "--rpm applies to --excitation engine only (the step runs one revolution per step_period_s)"
            )
        if not 1.0 <= args.rpm <= 30000.0:
            raise CommandError(f"--rpm must lie in [1, 30000], got {args.rpm:g}")
    if args.samples < 4 or args.samples % 2:
        raise CommandError(f"--samples must be an even number >= 4, got {args.samples}")
    periods = (args.periods or DEFAULT_PERIODS) if method == "time" else 1
    total = args.samples * periods
    if total > MAX_SAMPLES_TOTAL:
        raise CommandError(
            f"--samples {args.samples} x {periods} period(s) = {total:,} samples: at most {MAX_SAMPLES_TOTAL:,} "
            f"(about 450 bytes each in memory while solving)"
        )
    return method, excitation


def check_overrides(
    overrides: list[str], ignored: Collection[str], where: str, params: PistonParams | None = None
) -> None:
    """A --set of a parameter the run never reads (`ignored`) is an error naming it and `where`
    (it would change nothing); so is one whose feature `params` has off (the thermal clearance's
    temperatures while clearance_cold_m is null, ...: `sweep.quantities.SWITCHED`), naming the switch.
    Presets and --params files keep every parameter of every model: only --set is checked."""
    from piston_vib_ros.sweep.quantities import switched_off

    base = params.to_dict() if params is not None else None
    for text in overrides:
        name = text.partition("=")[0].strip()
        if name in ignored:
            raise CommandError(f"--set {name}: not used by {where}")
        if base is not None and (why := switched_off(name, base, ())) is not None:
            raise CommandError(f"--set {name}: not read: {why}")


def run(args: argparse.Namespace) -> int:
    from piston_vib_core.params import ParameterError
    from piston_vib_ros.sweep.quantities import not_read

    # The parameters first (an engine of several cylinders changes the default excitation), their
    # error raised after the options' as ever.
    params: PistonParams | None = None
    try:
        params = params_from_args(args)
    except ParameterError as exc:
        refused = exc
    args.engine = params is not None and params.cylinders > 1
    method, excitation = check_options(args)
    where = f"the {args.model} model under the {excitation} excitation ({method})"
    check_overrides(args.overrides, not_read(args.model, excitation, method), where, params)
    if params is None:
        raise refused
    if excitation == "engine":
        rpm, where_rpm = speed_from_args(args)
        print(f"speed: {rpm:g} rpm ({where_rpm})")
    else:
        rpm = DEFAULT_RPM  # not read: the step turns once per step_period_s
        print(f"speed: {60.0 / params.step_period_s:g} rpm (step excitation: one revolution per step_period_s)")
    harmonics = args.harmonics if args.harmonics is not None else params.harmonics
    if method == "fourier" and harmonics * args.samples > MAX_FOURIER_TERMS:
        raise CommandError(
            f"{harmonics} harmonics x {args.samples} samples: at most {MAX_FOURIER_TERMS:.0e} Fourier terms"
        )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SteadyStateWarning)  # reported below, in one line
        try:
            sol = solve(
                params,
                method=method,
                harmonics=args.harmonics,
                periods=args.periods or DEFAULT_PERIODS,
                samples_per_period=args.samples,
                model=args.model,
                excitation=excitation,
                rpm=rpm,
            )
        except ValueError as exc:
            if not args.engine or isinstance(exc, ParameterError):
                raise
            raise CommandError(str(exc)) from None  # the engine's own refusals (--excitation step, --samples)
    if sol.engine is not None:
        return _write_engine(sol, args.out)
    warning = ValidityMonitor(params, sol.model).update(sol.x_m, sol.y_m, excitation == "engine")
    from piston_vib_ros.plots.solution import plot_solution

    names = ("solution.csv", "solution.png", "summary.json")
    try:
        with OutputSet(args.out) as outputs:
            csv, png, summary = (outputs.path(name) for name in names)
            sol.write_csv(csv)
            summary.write_text(json.dumps(sol.summary(), indent=2) + "\n")
            plot_solution(sol, png)
    except OutputError as exc:
        raise CommandError(str(exc), exit_code=1) from None
    if sol.model == "squeeze":
        _print_squeeze(sol)
    elif sol.model == "secondary":
        _print_secondary(sol)
    else:
        _print_seed(sol)
    if warning:
        print(f"warning: {warning}", file=sys.stderr)
    print("wrote " + ", ".join(str(args.out / name) for name in names))
    report = sol.info.get("periodic")
    if report is not None and not report["converged"]:
        print(
            f"piston-vib solve: error: no periodic steady state after {report['cycles']} cycles (max_cycles): the "
            f"last change {report['change']:.3g} exceeds periodic_tol_ratio {report['tolerance']:.3g}; the files "
            "hold the last cycle",
            file=sys.stderr,
        )
        return NOT_CONVERGED_EXIT
    return 0


def _write_engine(sol: Solution, out: Path) -> int:
    """An engine's files: DIR/engine.csv, DIR/cylinder_K/solution.csv and DIR/summary.json, all or none."""
    engine = sol.engine
    assert engine is not None
    from piston_vib_core.results.engine_solution import SLAP_KPI
    from piston_vib_ros.plots.engine import plot_engine

    cylinders = [f"cylinder_{k}/solution.csv" for k in range(1, len(engine.cylinders) + 1)]
    names = ["engine.csv", *cylinders, "engine.png", "summary.json"]
    kpis = [cylinder.kpis() for cylinder in engine.cylinders]
    slap = [values.get(SLAP_KPI, math.nan) for values in kpis] if sol.model == "secondary" else None
    try:
        with OutputSet(out) as outputs:
            engine.write_csv(outputs.path("engine.csv"))
            for k, cylinder in enumerate(engine.cylinders, start=1):
                cylinder.write_csv(outputs.path(f"cylinder_{k}/solution.csv"))
            phases = engine.layout.firing_phase_deg
            plot_engine(
                f"{sol.model}/{sol.method}", engine.outputs, phases, slap, sol.model, outputs.path("engine.png")
            )
            outputs.path("summary.json").write_text(json.dumps(sol.summary(), indent=2) + "\n")
    except OutputError as exc:
        raise CommandError(str(exc), exit_code=1) from None
    block = engine.summary()
    peak = block["peak"]
    print(
        f"engine: {block['cylinders']} cylinders, {block['layout']}, firing {'-'.join(map(str, block['firing_order']))}"
        f" (throws {', '.join(f'{v:g}' for v in block['crank_throw_deg'])} deg); {sol.model}/{sol.method}"
    )
    print(
        "peak over the cycle: |F_shake| x/y/z "
        + " / ".join(f"{peak[f'F_shake_{a}_N']:.4g}" for a in "xyz")
        + " N, |M_shake| x/y/z "
        + " / ".join(f"{peak[f'M_shake_{a}_N_m']:.4g}" for a in "xyz")
        + f" N m, |T_reaction| {peak['T_reaction_N_m']:.4g} N m, |F_side_sum| {peak['F_side_sum_N']:.4g} N"
    )
    if block["hardest_slap_cylinder"] is not None:
        tied = block["hardest_slap_tied_with"]
        also = f", tied with {', '.join(map(str, tied))}" if tied else ""
        print(f"hardest slap: cylinder {block['hardest_slap_cylinder']} (by {block['hardest_slap_by']}{also})")
    for k, cylinder in enumerate(engine.cylinders, start=1):
        warning = ValidityMonitor(cylinder.params, cylinder.model).update(cylinder.x_m, cylinder.y_m, True)
        if warning:
            print(f"warning: cylinder {k}: {warning}", file=sys.stderr)
    print("wrote " + ", ".join(str(out / name) for name in names))
    stuck = [
        k for k, c in enumerate(engine.cylinders, start=1) if not c.info.get("periodic", {}).get("converged", True)
    ]
    if stuck:
        print(
            f"piston-vib solve: error: no periodic steady state within max_cycles for cylinder(s) "
            f"{', '.join(map(str, stuck))}; the files hold the last cycle",
            file=sys.stderr,
        )
        return NOT_CONVERGED_EXIT
    return 0


def _print_squeeze(sol: Solution) -> None:
    c, info, pk = sol.coefficients, sol.info, sol.peaks()
    where = f"engine {info['rpm']:g} rpm" if info["excitation"] == "engine" else "step excitation"
    if sol.method == "periodic":
        r = info["periodic"]
        span = f"periodic: {r['cycles']} cycles, last change {r['change']:.3g} (tolerance {r['tolerance']:.3g})"
    else:
        span = f"{info['periods']} periods from rest"
    print(
        f"squeeze/{sol.method} ({where}, {span}): C0={c['c0_n_s_per_m']:.4g} N s/m "
        f"(mu={c['viscosity_pa_s']:.4g} Pa s), film time constant M/C0={c['film_time_constant_s']:.3g} s"
    )
    clearance = sol.params.clearance_m
    print(
        f"x: {pk['x_min_m'] * 1e6:.3f} .. {pk['x_max_m'] * 1e6:.3f} um (clearance {clearance * 1e6:.4g} um, "
        f"|e|max {info['eccentricity_max_abs']:.3f}); |FN|max {pk['fx_max_abs_n']:.4g} N; "
        f"slap events: {len(info['slap_events'])}"
    )


def _print_secondary(sol: Solution) -> None:
    c, info, b = sol.coefficients, sol.info, sol.info["cycle"]
    if sol.method == "periodic":
        r = info["periodic"]
        span = f"periodic: {r['cycles']} cycles, last change {r['change']:.3g} of the clearance"
    else:
        span = f"{info['periods']} periods from rest"
    print(
        f"secondary/{sol.method} (engine {info['rpm']:g} rpm, {span}; film {info['film_solver']}): "
        f"C0={c['c0_n_s_per_m']:.4g} N s/m (mu={c['viscosity_pa_s']:.4g} Pa s), impact masses top "
        f"{c['impact_mass_top_kg']:.3g} kg, bottom {c['impact_mass_bottom_kg']:.3g} kg"
    )
    events = b["slap_events"]
    main = max(events, key=lambda ev: ev["kinetic_energy_j"], default=None)
    slap = (
        f"{len(events)} slap event{'' if len(events) == 1 else 's'} "
        f"(largest: {main['end']} end onto {main['side']} at {main['crank_deg']:.1f} deg, "
        f"{main['impact_velocity_m_per_s']:.3g} m/s, {main['kinetic_energy_j'] * 1e3:.3g} mJ)"
        if main
        else "no slap events"
    )
    print(
        f"last cycle: {slap}; TKE {b['transverse_kinetic_energy_j'] * 1e3:.3g} mJ; |F_side|max "
        f"{sol.peaks()['fx_max_abs_n']:.4g} N; friction {b['friction_loss_j']:.3g} J (FMEP {b['fmep_pa'] * 1e-3:.3g} "
        f"kPa); min film {b['min_film_m'] * 1e6:.3g} um at {b['min_film_crank_deg']:.1f} deg; max contact pressure "
        f"{b['max_contact_pressure_pa'] * 1e-6:.3g} MPa; max |tilt| {b['max_tilt_rad'] * 1e3:.3g} mrad"
    )
    failures = {reason: n for reason, n in (info.get("film_failures") or {}).items() if n}
    if failures:
        print("film solves that failed or did not settle (the last good film was kept): " + ", ".join(
            f"{reason} {n}" for reason, n in sorted(failures.items())))  # fmt: skip


def _print_seed(sol: Solution) -> None:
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
