"""Build an FMI 2.0 co-simulation FMU of the piston model, for XiL set-ups and system simulation.

    piston-vib fmu -o piston_vib.fmu [--preset NAME | --params FILE] [--set k=v ...]
        [--model seed|squeeze|secondary] [--excitation inputs|engine] [--use-pressure-input]

Inputs theta_rad, omega_rad_s, torque_n_m, pressure_pa (or, with --excitation engine, none: the
core's engine excitation at the parameter rpm); outputs Fx_N, Fy_N, x_m, y_m, vx_m_per_s,
vy_m_per_s, for secondary also its per-sample quantities and the last cycle's metrics; every
physical parameter the model reads a parameter with the preset's value as start value. An engine
(--preset lu2018_i4, cylinders > 1): inputs theta_rad, omega_rad_s and cylinder_K.pressure_pa, every
cylinder's outputs as cylinder_K.<name> and the block's loads (F_shake_x_N, ...). Built with pythonfmu;
the FMU carries the core's sources, so the target needs a Python 3 with numpy and scipy (not
piston_vib). One doStep(t, h) is one sample of the core at t + h.
See docs/fmu.md.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from piston_vib_core.stream import MODELS
from piston_vib_ros.commands import CommandError
from piston_vib_ros.commands.solve import add_param_arguments, check_overrides, params_from_args, speed_from_args

HELP = "FMI 2.0 co-simulation FMU of the model (pythonfmu)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("-o", "--output", type=Path, required=True, metavar="OUT.fmu", help="FMU to write")
    add_param_arguments(parser)
    parser.add_argument("--model", choices=MODELS, default="seed", help="solver model (default seed)")
    parser.add_argument(
        "--excitation",
        choices=("inputs", "engine"),
        default="inputs",
        help="inputs: crank angle, speed, torque and pressure are FMU inputs (default); "
        "engine: the model's engine excitation drives it (parameters rpm, speed_variation, fired)",
    )
    parser.add_argument(
        "--use-pressure-input",
        action="store_true",
        help="start value of use_pressure_input: the pressure input drives the side force (an engine: of every "
        "cylinder's cylinder_K.use_pressure_input)",
    )


def run(args: argparse.Namespace) -> int:
    from piston_vib_ros.export.fmu import FmuError, build_fmu, unread_parameters

    if args.output.suffix.lower() != ".fmu":
        raise CommandError(f"{args.output.name}: an FMU's file name ends in .fmu")
    if args.use_pressure_input and args.excitation == "engine":
        raise CommandError("--use-pressure-input is for --excitation inputs (the engine excitation has its pressure)")
    params = params_from_args(args)
    ignored = unread_parameters(args.model, args.excitation, params.cylinders)
    check_overrides(args.overrides, ignored, f"the {args.model} model's FMU (excitation {args.excitation})", params)
    rpm = speed_from_args(args)[0] if args.excitation == "engine" else None
    try:
        out = build_fmu(
            args.output,
            params,
            args.model,
            use_pressure_input=args.use_pressure_input,
            excitation=args.excitation,
            rpm=rpm,
        )
    except FmuError as exc:
        raise CommandError(str(exc), exit_code=1) from None
    size_kib = out.stat().st_size // 1024
    engine = f"engine of {params.cylinders} cylinders, " if params.cylinders > 1 else ""
    print(
        f"wrote {out} (FMI 2.0 co-simulation, {engine}model {args.model}, excitation {args.excitation}, {size_kib} KiB)"
    )
    return 0
