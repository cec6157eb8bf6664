"""piston_vib_core: piston primary and secondary motion with an oil-film damper.

Numpy and scipy only, no ROS. Three lines solve the source's case:

    >>> import piston_vib_core as pv
    >>> sol = pv.solve(pv.load_preset("seed_127cc"), method="exact")
    >>> round(sol.peaks()["x_swing_m"] * 1e6, 2)  # lateral swing [um]
    0.32
"""

# The public names load on first use (`_Package` below), so that `piston_vib_core.errors`, which the
# command line and the nodes' signal handling import before anything else, costs no numpy, scipy or
# numba. The imports under TYPE_CHECKING are for type checkers; `_HOME` is where each name lives.
from __future__ import annotations

import importlib
import sys
import types

from piston_vib_core.errors import PistonVibError, PistonVibWarning

TYPE_CHECKING = False  # not typing.TYPE_CHECKING: the command line imports this package before typing
if TYPE_CHECKING:
    from typing import Any

    from piston_vib_core.core_types import StreamOutput
    from piston_vib_core.cyclic import CycleExcitation, SteadyStateReport, lateral_change_ratio, run_to_steady_state
    from piston_vib_core.linear.fourier import fourier_coefficients, fourier_response
    from piston_vib_core.linear.harmonic_response import HarmonicPiece, PiecewiseHarmonicForce, periodic_response
    from piston_vib_core.linear.linear_sdof import SecondOrderSystem, StreamingSolver, simulate, transition_matrix
    from piston_vib_core.linear.periodic import periodic_steady_state
    from piston_vib_core.models.seed import (
        SeedCoefficients,
        rod_angle_rad,
        seed_coefficients,
        seed_forces,
        step_excitation,
        step_forces,
    )
    from piston_vib_core.params import (
        DEFAULT_PRESET,
        PARAM_NAMES,
        PARAM_SPECS,
        ParameterError,
        PistonParams,
        from_mapping,
    )
    from piston_vib_core.params_files import list_presets, load_params, load_preset
    from piston_vib_core.results.solution import Solution
    from piston_vib_core.solve import METHODS, solve
    from piston_vib_core.stream import MODELS, PistonStream, make_stream
    from piston_vib_core.viscosity import OIL_GRADES, oil_viscosity_pa_s

_HOME = {
    "StreamOutput": "core_types",
    "CycleExcitation": "cyclic",
    "SteadyStateReport": "cyclic",
    "lateral_change_ratio": "cyclic",
    "run_to_steady_state": "cyclic",
    "fourier_coefficients": "linear.fourier",
    "fourier_response": "linear.fourier",
    "HarmonicPiece": "linear.harmonic_response",
    "PiecewiseHarmonicForce": "linear.harmonic_response",
    "periodic_response": "linear.harmonic_response",
    "SecondOrderSystem": "linear.linear_sdof",
    "StreamingSolver": "linear.linear_sdof",
    "simulate": "linear.linear_sdof",
    "transition_matrix": "linear.linear_sdof",
    "SeedCoefficients": "models.seed",
    "rod_angle_rad": "models.seed",
    "seed_coefficients": "models.seed",
    "seed_forces": "models.seed",
    "step_excitation": "models.seed",
    "step_forces": "models.seed",
    "DEFAULT_PRESET": "params",
    "PARAM_NAMES": "params",
    "PARAM_SPECS": "params",
    "ParameterError": "params",
    "PistonParams": "params",
    "from_mapping": "params",
    "list_presets": "params_files",
    "load_params": "params_files",
    "load_preset": "params_files",
    "periodic_steady_state": "linear.periodic",
    "Solution": "results.solution",
    "METHODS": "solve",
    "solve": "solve",
    "MODELS": "stream",
    "PistonStream": "stream",
    "make_stream": "stream",
    "OIL_GRADES": "viscosity",
    "oil_viscosity_pa_s": "viscosity",
}


class _Package(types.ModuleType):
    """This package's module type: the public names load on first use, and importing the submodule
    `solve` leaves the public `solve` the function."""

    def __getattr__(self, name: str) -> Any:
        home = _HOME.get(name)
        if home is None:
            raise AttributeError(f"module {self.__name__!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f"{self.__name__}.{home}"), name)
        self.__dict__[name] = value
        return value

    def __dir__(self) -> list[str]:
        return sorted({*self.__dict__, *_HOME})

    def __setattr__(self, name: str, value: Any) -> None:
        if name in _HOME and isinstance(value, types.ModuleType):
            return  # the import system binding a submodule over the public name of the same spelling
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package

__all__ = [
    "DEFAULT_PRESET",
    "METHODS",
    "MODELS",
    "OIL_GRADES",
    "PARAM_NAMES",
    "PARAM_SPECS",
    "CycleExcitation",
    "HarmonicPiece",
    "ParameterError",
    "PiecewiseHarmonicForce",
    "PistonParams",
    "PistonStream",
    "PistonVibError",
    "PistonVibWarning",
    "SecondOrderSystem",
    "SeedCoefficients",
    "Solution",
    "SteadyStateReport",
    "StreamOutput",
    "StreamingSolver",
    "fourier_coefficients",
    "fourier_response",
    "from_mapping",
    "lateral_change_ratio",
    "list_presets",
    "load_params",
    "load_preset",
    "make_stream",
    "oil_viscosity_pa_s",
    "periodic_response",
    "periodic_steady_state",
    "rod_angle_rad",
    "run_to_steady_state",
    "seed_coefficients",
    "seed_forces",
    "simulate",
    "solve",
    "step_excitation",
    "step_forces",
    "transition_matrix",
]
