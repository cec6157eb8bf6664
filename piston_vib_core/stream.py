"""Model-agnostic streaming interface: `make_stream(params, model)` gives a model's stream.

Every stream follows `core_types.PistonStream`: crank samples in (one at a time or in arrays
of any size), piston forces and motion out, state kept between calls.
"""

from __future__ import annotations

from typing import Any, Protocol

from numpy.typing import ArrayLike

from piston_vib_core.core_types import StepResult, StreamInput, StreamOutput
from piston_vib_core.models.seed import SeedStream
from piston_vib_core.models.squeeze import SqueezeStream
from piston_vib_core.params import PistonParams

MODELS = ("seed", "squeeze", "secondary")
__all__ = [
    "MODELS",
    "PistonStream",
    "StepResult",
    "SteppablePistonStream",
    "StreamInput",
    "StreamOutput",
    "check_model_params",
    "make_stream",
]


class PistonStream(Protocol):
    """What every model's stream offers (the ROS node and replay use only this)."""

    params: Any  # the parameters it runs on: PistonParams, or the model's validated view of them
    model: str

    def process(
        self,
        t_s: ArrayLike,
        theta_rad: ArrayLike,
        torque_n_m: ArrayLike,
        omega_rad_s: ArrayLike | None = None,
        pressure_pa: ArrayLike | None = None,
    ) -> StreamOutput: ...

    def reset(self) -> None: ...

    @property
    def last_time_s(self) -> float | None: ...


class SteppablePistonStream(PistonStream, Protocol):
    """A stream with a plain-float single-sample path (same results as `process` of one)."""

    def step(
        self,
        t_s: float,
        theta_rad: float,
        torque_n_m: float,
        omega_rad_s: float | None = None,
        pressure_pa: float | None = None,
    ) -> StepResult: ...


def check_model_params(params: PistonParams, model: str) -> None:
    """Raise ParameterError (naming the key) if `params` cannot make a `model` stream.

    PistonParams checks every value and the rules every model shares; a model may have more
    (the secondary's skirt geometry against the piston's, its options against each other), which
    only bind when that model runs: this checks them without building the stream.
    """
    if model == "secondary":
        from piston_vib_core.models.secondary.params import SecondaryParams

        SecondaryParams.from_piston_params(params)
    elif model not in MODELS:
        raise ValueError(f"unknown model {model!r}; known: {', '.join(MODELS)}")


def make_stream(params: PistonParams, model: str = "seed", **options: object) -> PistonStream:
    """A streaming solver of `model` ("seed", "squeeze" or "secondary") for `params`.

    Options: seed: SeedStream's; secondary: `cache_dir` (where its film table is cached) and
    `tolerance_scale` (of the integrator's tolerances); squeeze: none. A parameter set that the
    model cannot run raises ParameterError naming the key (`check_model_params`).
    """
    if model == "seed":
        return SeedStream(params, **options)  # type: ignore[arg-type]
    if model == "squeeze":
        if options:
            raise ValueError(f"the squeeze model takes no options, got {', '.join(sorted(options))}")
        return SqueezeStream(params)
    if model == "secondary":
        from piston_vib_core.models.secondary.params import SecondaryParams
        from piston_vib_core.models.secondary.stream import SecondaryStream

        unknown = sorted(set(options) - {"cache_dir", "tolerance_scale"})
        if unknown:
            raise ValueError(f"the secondary model takes cache_dir and tolerance_scale, got {', '.join(unknown)}")
        return SecondaryStream(SecondaryParams.from_piston_params(params), **options)  # type: ignore[arg-type]
    raise ValueError(f"unknown model {model!r}; known: {', '.join(MODELS)}")
