"""An engine of several cylinders, streamed: one crank input in, every cylinder's outputs and the block's out.

The live counterpart of `engine_solve` (docs/engine.md): each cylinder runs the model's own stream on
its own parameters (`PistonParams.cylinder(k)`), fed

- its crank angle as its cycle angle psi_c = theta - phi_c (`cylinder_layout`: from its own firing top
  dead centre, phased by the firing order; psi_c = theta_c, its angle from its own top dead centre,
  modulo 360 deg, so the slider-crank sees the same angle, and the model's 720 deg bookkeeping, the
  secondary's cycles and piston/cycle, starts at its own firing as a single cylinder's does),
- its cylinder pressure: the one given for it (a bench that measures it), else the single-zone model
  of its parameters (`PistonParams.cylinder_params()`, the engine excitation's) at psi_c;
- its crank torque: the one its pressure produces through its crank train at the sample's crank
  speed (`piston_forces.torque_from_pressure`, the engine excitation's; the seed model reads it);
- the crank speed, which an engine needs in its input (its torques and shaking forces follow from it).

A cylinder's stream therefore sees what a single-cylinder stream of it sees under the engine excitation
phased to its firing, at constant speed, and gives the same outputs. The bench's crank torque is the
whole engine's: no cylinder reads it.

The block's outputs (`shaking.OUTPUT_COLUMNS`) come from `EngineCylinders.outputs` at each sample: the
shaking forces and moments of the moving masses at the crank speed, the reaction torque (minus the sum
of the cylinders' crank torques) and the sum of their side forces. Like the offline engine solve, the
block and the cylinders' torques take the crank's angular acceleration as 0: every value is a function
of the sample alone (a cyclic speed variation of a few per cent changes the inertia terms by as much).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from piston_vib_core.core_types import StepResult, StreamInput, StreamOutput, limit_problem
from piston_vib_core.engine.cylinder_layout import CylinderLayout
from piston_vib_core.engine.cylinder_pressure import CylinderPressureModel
from piston_vib_core.engine.piston_forces import CrankTrainModel, torque_from_pressure
from piston_vib_core.engine.shaking import OUTPUT_COLUMNS, engine_outputs, group_cylinders, inertia_loads_one
from piston_vib_core.params import PistonParams

FloatArray = NDArray[np.float64]


def crank_train(params: PistonParams, model: str) -> CrankTrainModel:
    """The crank train a cylinder's model moves (the secondary model's with its pin offset): its masses
    shake the block."""
    crank = CrankTrainModel.from_params(params)
    if model == "secondary" and params.pin_offset_m != 0.0:
        crank = dataclasses.replace(crank, pin_offset_m=params.pin_offset_m)
    return crank


class EngineCylinders:
    """What each cylinder of an engine gets from the one crank, and what the block feels from them.

    Parameters
    ----------
    params : PistonParams
        The engine (its `cylinders`, `layout`, ... and per-cylinder overrides); 1 cylinder is allowed.
    model : {"seed", "squeeze", "secondary"}
        The model the cylinders run (the secondary's pin offset moves its masses).
    """

    def __init__(self, params: PistonParams, model: str):
        self.layout = CylinderLayout.from_params(params)
        self.params: tuple[PistonParams, ...] = tuple(params.cylinder(k) for k in range(1, params.cylinders + 1))
        self.cranks = tuple(crank_train(p, model) for p in self.params)
        self._torque_cranks = tuple(CrankTrainModel.from_params(p) for p in self.params)  # the excitation's
        models: dict[object, CylinderPressureModel] = {}  # equal settings, one model (one vectorised pass)
        for p in self.params:
            if p.cylinder_params() not in models:
                models[p.cylinder_params()] = CylinderPressureModel(p.cylinder_params())
        self._pressure = tuple(models[p.cylinder_params()] for p in self.params)
        self._phase_rad = tuple(math.radians(d) for d in self.layout.firing_phase_deg)

    @property
    def count(self) -> int:
        return len(self.params)

    def cycle_angle_rad(self, c: int, theta_rad: ArrayLike) -> FloatArray:
        """psi_c = theta - phi_c [rad]: cylinder c's (1-based) angle from its own firing TDC, what it runs on."""
        return np.asarray(theta_rad, dtype=float) - self._phase_rad[c - 1]

    def cycle_angle_one(self, c: int, theta_rad: float) -> float:
        """`cycle_angle_rad` of one sample in plain floats (the node's single-sample path)."""
        return theta_rad - self._phase_rad[c - 1]

    def _cycle_angles(self, theta: FloatArray, members: list[int]) -> FloatArray:
        """psi of these cylinders (rows) at every sample of theta (columns)."""
        return theta[None, :] - np.array([self._phase_rad[c - 1] for c in members])[:, None]

    def model_pressures_pa(self, theta_rad: ArrayLike) -> list[FloatArray]:
        """Each cylinder's modelled pressure [Pa] at engine crank angle theta: its single-zone cycle at psi_c
        (cylinders of one pressure model in one vectorised pass)."""
        theta = np.asarray(theta_rad, dtype=float)
        out: list[FloatArray] = [theta] * self.count
        for model, members in group_cylinders(self._pressure):
            for c, p in zip(members, model.pressure_pa(self._cycle_angles(theta, members)), strict=True):
                out[c - 1] = p
        return out

    def torques_n_m(
        self,
        theta_rad: ArrayLike,
        omega_rad_s: ArrayLike,
        pressures_pa: Sequence[ArrayLike],
        alpha_rad_s2: ArrayLike = 0.0,
    ) -> list[FloatArray]:
        """Each cylinder's crank torque [N m] from its pressure at engine crank angle theta, speed omega
        (and acceleration alpha: the bench simulator's engine torque has it; the cylinders' inputs take 0)."""
        theta = np.asarray(theta_rad, dtype=float)
        out: list[FloatArray] = [theta] * self.count
        for crank, members in group_cylinders(self._torque_cranks):
            psi = self._cycle_angles(theta, members)
            p = np.array([np.asarray(pressures_pa[c - 1], dtype=float) for c in members])
            for c, torque in zip(members, torque_from_pressure(crank, psi, omega_rad_s, p, alpha_rad_s2), strict=True):
                out[c - 1] = torque
        return out

    def torques_one(self, theta_rad: float, omega_rad_s: float, pressures_pa: Sequence[float]) -> list[float]:
        """`torques_n_m` of one sample in plain floats (the node's single-sample path; alpha 0)."""
        return [
            float(torque_from_pressure(crank, theta_rad - phase, omega_rad_s, p))
            for crank, phase, p in zip(self._torque_cranks, self._phase_rad, pressures_pa, strict=True)
        ]

    def outputs_one(
        self, theta_rad: float, omega_rad_s: float, torques_n_m: Sequence[float], side_forces_n: Sequence[float]
    ) -> list[float]:
        """`outputs` of one sample in plain floats, in `shaking.OUTPUT_COLUMNS` order (the node's single-sample
        path: `shaking.inertia_loads_one`)."""
        force, moment = inertia_loads_one(self.layout, self.cranks, theta_rad, omega_rad_s)
        return [*force, *moment, -float(sum(torques_n_m)), float(sum(side_forces_n))]

    def outputs(
        self,
        theta_rad: ArrayLike,
        omega_rad_s: ArrayLike,
        torques_n_m: Sequence[ArrayLike],
        side_forces_n: Sequence[ArrayLike],
    ) -> dict[str, FloatArray]:
        """The block's `shaking.OUTPUT_COLUMNS` at each sample (module docstring), from each cylinder's
        crank torque [N m] and side force [N] there."""
        theta = np.asarray(theta_rad, dtype=float)
        out = engine_outputs(self.layout, self.cranks, theta, theta, omega_rad_s, torques_n_m, side_forces_n)
        return {name: out[name] for name in OUTPUT_COLUMNS}


@dataclass
class EngineStep:
    """One sample's outputs (`EngineStream.step`): each cylinder's (fx, fy, x, y, vx, vy), its pressure and
    torque, and the block's `shaking.OUTPUT_COLUMNS` in order, all plain floats."""

    cylinders: list[StepResult]
    pressure_pa: list[float]
    torque_n_m: list[float]
    engine: list[float]


@dataclass
class EngineStreamOutput:
    """One call's outputs: each cylinder's (in cylinder order), its pressure and torque, and the block's."""

    cylinders: list[StreamOutput]
    pressure_pa: list[FloatArray]
    torque_n_m: list[FloatArray]
    engine: dict[str, FloatArray]  # shaking.OUTPUT_COLUMNS

    def __len__(self) -> int:
        return len(self.cylinders[0])


class EngineStream:
    """Every cylinder of an engine as a stream of the model (module docstring).

    Parameters
    ----------
    params : PistonParams
        The engine; `params.cylinder(k)` runs cylinder k.
    model : {"seed", "squeeze", "secondary"}, default "seed"
    **options
        As `stream.make_stream` takes them, for every cylinder.

    Examples
    --------
    >>> import numpy as np, piston_vib_core as pv
    >>> from piston_vib_core.engine.engine_stream import EngineStream
    >>> engine = EngineStream(pv.load_preset("lu2018_i4"), "squeeze")
    >>> t = np.arange(100) * 1e-4
    >>> out = engine.process(t, 176.0 * t, np.zeros(100), np.full(100, 176.0))
    >>> len(out.cylinders), out.engine["T_reaction_N_m"].shape
    (4, (100,))
    """

    def __init__(self, params: PistonParams, model: str = "seed", **options: object):
        from piston_vib_core.stream import make_stream

        self.cylinders = EngineCylinders(params, model)
        self.params = params
        self.model = model
        self.streams = [make_stream(p, model, **options) for p in self.cylinders.params]

    def reset(self) -> None:
        """Every cylinder back at rest; the next sample starts a new run."""
        for stream in self.streams:
            stream.reset()

    @property
    def last_time_s(self) -> float | None:
        return self.streams[0].last_time_s

    def process(
        self,
        t_s: ArrayLike,
        theta_rad: ArrayLike,
        torque_n_m: ArrayLike,
        omega_rad_s: ArrayLike,
        pressures_pa: Sequence[ArrayLike | None] | None = None,
    ) -> EngineStreamOutput:
        """Feed crank samples, get every cylinder's outputs and the block's at the same times.

        Parameters
        ----------
        t_s, theta_rad, torque_n_m, omega_rad_s : array_like, shape (n,)
            Times [s], the engine's crank angle [rad] (0 at the first firing's top dead centre, counting
            the 720 deg cycle: unwrapped, or in [0, 4 pi); one wrapped to a revolution cannot say which
            revolution fires, and the dynamics node unwraps it first), the
            bench's crank torque [N m] (checked as a stream checks it, not read: module docstring) and
            the crank speed [rad/s] (required).
        pressures_pa : sequence of (array_like of shape (n,) or None), one per cylinder, optional
            Measured cylinder pressures [Pa, absolute]; None (or a None entry): the cylinder's model.

        Returns
        -------
        EngineStreamOutput

        Raises
        ------
        ValueError
            No crank speed, inputs of unequal lengths, non-finite or out-of-range values (naming the
            cylinder for a pressure), times going backwards (as a stream raises them), or a pressure list
            whose length is not the number of cylinders. Nothing is solved then: no cylinder runs ahead.
        """
        if omega_rad_s is None:
            raise ValueError("omega_rad_s: an engine needs the crank speed (its torques and shaking forces follow it)")
        inp = StreamInput.from_arrays(t_s, theta_rad, torque_n_m, omega_rad_s)
        omega = inp.omega_rad_s
        assert omega is not None
        n = self.cylinders.count
        given: Sequence[ArrayLike | None] = [None] * n if pressures_pa is None else pressures_pa
        if len(given) != n:
            raise ValueError(f"pressures_pa: {len(given)} entries for {n} cylinders")
        # every cylinder's input checked before any runs: a bad one must not leave the others a sample ahead
        modelled = self.cylinders.model_pressures_pa(inp.theta_rad) if any(p is None for p in given) else []
        inputs = []
        for c, p in enumerate(given, start=1):
            theta_c = self.cylinders.cycle_angle_rad(c, inp.theta_rad)
            try:
                inputs.append(
                    StreamInput.from_arrays(
                        inp.t_s, theta_c, inp.torque_n_m, omega, modelled[c - 1] if p is None else p
                    )
                )
            except ValueError as exc:
                raise ValueError(f"cylinder {c}: {exc}") from None
        pressures = [np.asarray(one.pressure_pa) for one in inputs]
        torques = self.cylinders.torques_n_m(inp.theta_rad, omega, pressures)
        for one, torque in zip(inputs, torques, strict=True):
            one.torque_n_m = torque
        outs = [
            stream.process(one.t_s, one.theta_rad, one.torque_n_m, one.omega_rad_s, one.pressure_pa)
            for stream, one in zip(self.streams, inputs, strict=True)
        ]
        engine = self.cylinders.outputs(inp.theta_rad, omega, torques, [o.fx_n for o in outs])
        return EngineStreamOutput(outs, pressures, torques, engine)

    def step(
        self,
        t_s: float,
        theta_rad: float,
        omega_rad_s: float,
        pressures_pa: Sequence[float | None] | None = None,
    ) -> EngineStep:
        """One sample in plain floats (an FMU's doStep): the same inputs, rules and results as `process`
        of one sample, through each cylinder's `step` and the one-sample block loads
        (`EngineCylinders.torques_one`, `outputs_one`); test/core/engine/test_engine_step.py holds the two
        equal. The bench torque is not an argument: no cylinder reads it (module docstring).

        Raises
        ------
        ValueError
            As `process`: a non-finite or out-of-range value (naming the cylinder for a pressure), a time
            before the previous sample's, or a pressure list whose length is not the number of cylinders.
            Nothing is solved then.
        """
        n = self.cylinders.count
        given: Sequence[float | None] = [None] * n if pressures_pa is None else pressures_pa
        if len(given) != n:
            raise ValueError(f"pressures_pa: {len(given)} entries for {n} cylinders")
        for name, value in (("t_s", t_s), ("theta_rad", theta_rad), ("omega_rad_s", omega_rad_s)):
            if (problem := limit_problem(name, value)) is not None:
                raise ValueError(problem)
        for c, p in enumerate(given, start=1):
            if p is not None and (problem := limit_problem("pressure_pa", p)) is not None:
                raise ValueError(f"cylinder {c}: {problem}")
        last = self.last_time_s
        if last is not None and t_s < last:
            raise ValueError(f"sample time {t_s!r} is before the previous sample {last!r}")
        modelled = self.cylinders.model_pressures_pa(np.array([theta_rad])) if any(p is None for p in given) else []
        pressures = [float(modelled[c][0]) if p is None else float(p) for c, p in enumerate(given)]
        torques = self.cylinders.torques_one(theta_rad, omega_rad_s, pressures)
        outs = [
            stream.step(t_s, self.cylinders.cycle_angle_one(c, theta_rad), torque, omega_rad_s, p)
            for c, (stream, torque, p) in enumerate(zip(self.streams, torques, pressures, strict=True), start=1)
        ]
        engine = self.cylinders.outputs_one(theta_rad, omega_rad_s, torques, [out[0] for out in outs])
        return EngineStep(outs, pressures, torques, engine)
