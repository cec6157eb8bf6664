"""Build an FMI 2.0 co-simulation FMU of the core with pythonfmu (imported here only).

The FMU holds, in its resources folder: the slave (export/fmu_slave.py) and what makes its host
exit cleanly (export/fmu_exit.py), pythonfmu's Python side (its builder puts it there),
piston_vib_core's sources (so the target needs neither
piston_vib nor pythonfmu installed) and `piston_vib_fmu.json` (model, excitation, the parameters
the FMU exposes with their start values, and those fixed at build). pythonfmu's binary for
linux64 and win64 calls into the Python of the process that loads it (a Python host such as
FMPy); on the target: a Python 3 with numpy and scipy.

Which parameters are FMU parameters (`fmu_parameters`): those the model reads under the FMU's
excitation, each settable before initialisation; fixed at build are the engine description
(cylinders, layout, firing order, throws, bank angle, pitch: they decide the FMU's variables and its
phasing), list and free-text values (no FMI type holds them) and the parameters the model does not read
(an FMU parameter that changes nothing would be a silent one).
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import tempfile
from pathlib import Path
from typing import Any

from piston_vib_core.errors import PistonVibError
from piston_vib_core.params import CYLINDER_KEY, ENGINE_NAMES, PARAM_SPECS, PistonParams
from piston_vib_core.stream import MODELS

SLAVE = Path(__file__).with_name("fmu_slave.py")
EXIT = Path(__file__).with_name("fmu_exit.py")  # imported by the slave, beside it in the FMU
EXCITATIONS = ("inputs", "engine")  # fmu_slave.EXCITATIONS (the slave is not importable here: pythonfmu)


class FmuError(PistonVibError):
    """An FMU that cannot be built (one line for the user)."""


def unread_parameters(model: str, excitation: str, cylinders: int) -> set[str]:
    """The parameters an FMU of `model` under `excitation` never reads. Its inputs are the crank's as a
    replay's are (`not_read_from_inputs`: a single cylinder's pressure is an input, an engine's cylinders
    without one run on their model); the engine excitation reads what `solve` under it reads."""
    from piston_vib_ros.sweep.quantities import not_read, not_read_from_inputs

    if excitation == "inputs":
        return not_read_from_inputs(model, cylinders)
    return not_read(model, "engine", "fmu")


def fmu_parameters(params: PistonParams, model: str, excitation: str) -> tuple[dict[str, Any], dict[str, Any]]:
    """(FMU parameters, fixed at build): name -> value of each, split as the module docstring says; a
    per-cylinder override `cylinder_K.NAME` goes where NAME goes."""
    unread = unread_parameters(model, excitation, params.cylinders)
    free: dict[str, Any] = {}
    fixed: dict[str, Any] = {}
    for name, value in params.to_dict().items():
        match = CYLINDER_KEY.match(name)
        own = match.group(2) if match else name
        spec = PARAM_SPECS[own]
        settable = own not in ENGINE_NAMES and own not in unread and spec.kind is not list and not spec.form
        (free if settable else fixed)[name] = value
    return free, fixed


def build_fmu(
    out: str | os.PathLike[str],
    params: PistonParams,
    model: str,
    use_pressure_input: bool = False,
    excitation: str = "inputs",
    rpm: float | None = None,
) -> Path:
    """Write the FMU to `out` (complete, or not at all).

    Parameters
    ----------
    out : path of the FMU to write.
    params : the physical parameters (their values are the FMU parameters' start values).
    model : one of MODELS.
    use_pressure_input : start value of the FMU's use_pressure_input (excitation "inputs"; an engine's:
        of every cylinder's cylinder_K.use_pressure_input).
    excitation : "inputs" (crank angle, speed, torque, pressure are FMU inputs; an engine's: crank angle,
        speed and each cylinder's pressure) or "engine" (the core's engine excitation drives the model;
        no inputs).
    rpm : start value of the engine excitation's `rpm` (the preset's operating point).

    Raises
    ------
    FmuError
        An unknown model or excitation, a path that cannot be written, or pythonfmu's failure; nothing
        is left at `out` then.
    """
    from pythonfmu.builder import FmuBuilder

    import piston_vib_core
    from piston_vib_ros import topics

    if model not in MODELS:
        raise FmuError(f"unknown model {model!r}: one of {', '.join(MODELS)}")
    if excitation not in EXCITATIONS:
        raise FmuError(f"unknown excitation {excitation!r}: one of {', '.join(EXCITATIONS)}")
    out = Path(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)  # as the other commands do
    except OSError as exc:
        raise FmuError(f"cannot write {out}: {exc.strerror or exc}") from None
    core = Path(piston_vib_core.__file__).resolve().parent
    with tempfile.TemporaryDirectory(prefix="piston_vib_fmu_") as tmp:
        work = Path(tmp)
        src = work / "src"
        src.mkdir()
        script = src / SLAVE.name
        shutil.copy2(SLAVE, script)
        shutil.copy2(EXIT, src / EXIT.name)
        config = src / "piston_vib_fmu.json"
        free, fixed = fmu_parameters(params, model, excitation)
        config.write_text(
            json.dumps(
                {
                    "model": model,
                    "params": free,
                    "fixed": fixed,
                    "rpm": rpm,
                    "excitation": excitation,
                    "use_pressure_input": use_pressure_input,
                    # the secondary's cycle outputs: the piston/cycle_summary row's fields
                    "cycle_fields": list(topics.CYCLE_SUMMARY_FIELDS) if model == "secondary" else [],
                }
            )
        )
        # the core without caches: sources and presets only
        shutil.copytree(core, src / core.name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        path_before = list(sys.path)
        try:
            built = FmuBuilder.build_FMU(
                script, dest=work / "PistonVib.fmu", project_files=[src / core.name, src / EXIT.name, config]
            )
        except Exception as exc:  # pythonfmu reports problems as assorted exceptions
            raise FmuError(f"pythonfmu could not build the FMU: {exc}") from None
        finally:
            sys.path[:] = path_before  # the builder puts the script's folder on sys.path
            for name in (script.stem, EXIT.stem):  # imported from the temporary folder
                sys.modules.pop(name, None)
        part = out.with_name(out.name + ".part")
        try:
            shutil.copyfile(built, part)
            os.replace(part, out)
        except OSError as exc:
            raise FmuError(f"cannot write {out}: {exc.strerror or exc}") from None
        finally:
            part.unlink(missing_ok=True)  # a full disk or an interrupt: nothing left beside OUT
    return out
