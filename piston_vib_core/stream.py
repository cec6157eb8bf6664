"""Model-agnostic streaming interface: `make_stream(params, model)` gives a model's stream.

Every stream follows `core_types.PistonStream`: crank samples in (one at a time or in arrays
of any size), piston forces and motion out, state kept between calls.
"""

from __future__ import annotations

from typing import Any, Protocol

from numpy.typing import ArrayLike

from piston_vib_core.core_types import StepResult, StreamInput, StreamOutput
from piston_vib_core.docstrings import LU_2018, SOURCE_PAPER, cites, stream_process_doc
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

    process.__doc__ = stream_process_doc(
        "Feed samples, get the model's outputs at the same times (`make_stream` says which model).",
        "the model's own outputs, named with their units (none for seed).",
    )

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


@cites(SOURCE_PAPER, LU_2018)
def make_stream(params: PistonParams, model: str = "seed", **options: object) -> SteppablePistonStream:
    """A streaming solver of `model` for `params`: samples in, the model's outputs out.

    Parameters
    ----------
    params : PistonParams
        The engine, piston and oil (SI units, `PARAM_SPECS`).
    model : {"seed", "squeeze", "secondary"}, default "seed"
        seed: the source paper's linear 2-DOF model; squeeze: the skirt's lateral motion on a
        finite-length squeeze film with wall contact; secondary: lateral motion and tilt on a Reynolds
        film with asperity contact and friction (docs/secondary.md).
    **options
        seed: `hold`, "foh" (force linear between samples, the default) or "zoh" (held); secondary:
        `cache_dir` (str or Path: where the film table is cached) and `tolerance_scale` (float > 0:
        scales the integrator's absolute tolerances); squeeze: none.

    Returns
    -------
    SteppablePistonStream
        Its `process(t_s, theta_rad, torque_n_m, omega_rad_s=None, pressure_pa=None)` returns a
        `StreamOutput`; `reset()` starts again at rest; every model's `step(...)` takes one
        sample in plain floats.

    Raises
    ------
    ParameterError
        A parameter set the model cannot run, naming the key (`check_model_params`).
    ValueError
        An unknown model, an option the model does not take, or an engine of several cylinders
        (`engine.engine_stream.EngineStream` streams those).

    Examples
    --------
    >>> import piston_vib_core as pv
    >>> stream = pv.make_stream(pv.load_preset("moto_127cc"), "squeeze")
    >>> out = stream.process([0.0, 1e-4], [0.0, 0.0314], [0.0, 0.0], pressure_pa=[4e6, 4e6])
    >>> out.x_m.shape
    (2,)
    """
    if params.cylinders > 1:
        raise ValueError(
            f"cylinders={params.cylinders}: a stream runs one cylinder; an engine streams through "
            "piston_vib_core.engine.engine_stream.EngineStream (or give params.cylinder(k))"
        )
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
