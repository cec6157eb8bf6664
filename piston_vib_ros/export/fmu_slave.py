"""The FMU's model: piston_vib's streaming core as an FMI 2.0 co-simulation slave (pythonfmu).

This file runs inside the FMU, on the target: it imports only pythonfmu (carried in the FMU)
and piston_vib_core (its sources are in the FMU's resources folder), so the target needs a
Python 3 with numpy and scipy, not piston_vib. `piston-vib fmu` copies it, with the core and
`piston_vib_fmu.json` (model and parameters), into the FMU.

Variables:
- inputs: theta_rad (crank angle, wrapped or unwrapped), omega_rad_s (crank speed),
  torque_n_m (crank torque), pressure_pa (cylinder pressure);
- outputs: Fx_N, Fy_N (lateral and reciprocating force), x_m, y_m (displacements),
  vx_m_per_s, vy_m_per_s (velocities);
- parameters (fixed: set before initialisation, validated then): `model`, every physical
  parameter under its canonical name with the preset's value as start value (optional ones
  -1 for "derived", as on the ROS graph), `use_omega_input` (false: speed derived from the
  angle) and `use_pressure_input` (true: the pressure input drives the side force). A list-valued
  parameter (the secondary model's skirt_profile_table) has no FMI type: it is fixed at build time.
Time: every doStep(t, h) is one sample of the core at time t + h with the inputs as set for
the step (held over it, the co-simulation convention); the outputs are the core's at t + h.
The state starts from rest at the first step.
"""

from __future__ import annotations

import json
import os
import sys
from typing import Any

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability
from pythonfmu.enums import Fmi2Status
from pythonfmu.variables import Boolean, Integer, Real, String

_HERE = os.path.dirname(os.path.abspath(__file__))
if _HERE not in sys.path:
    sys.path.insert(0, _HERE)  # the core next to this file (the FMU's resources) comes first

from piston_vib_core.params import PARAM_SPECS, from_mapping  # noqa: E402
from piston_vib_core.stream import make_stream  # noqa: E402

CONFIG = "piston_vib_fmu.json"
INPUTS = ("theta_rad", "omega_rad_s", "torque_n_m", "pressure_pa")
OUTPUTS = ("Fx_N", "Fy_N", "x_m", "y_m", "vx_m_per_s", "vy_m_per_s")
DERIVED = -1.0  # an optional parameter's "derived" value


class PistonVib(Fmi2Slave):
    author = "piston_vib"
    description = "Piston lateral and reciprocating dynamics from crank angle, speed, torque and cylinder pressure"

    def __init__(self, **kwargs: Any):
        super().__init__(**kwargs)
        with open(os.path.join(self.resources or _HERE, CONFIG), encoding="utf-8") as f:
            config = json.load(f)
        self.model = str(config["model"])
        self.register_variable(String("model", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self._param_names = []
        self._fixed: dict[str, Any] = {}  # list-valued parameters: no FMI type holds them, fixed at build
        for name, value in config["params"].items():
            spec = PARAM_SPECS[name]
            var: Any
            start: Any
            if spec.kind is list:
                self._fixed[name] = value
                continue
            if spec.choices:
                var, start = String, str(value)
            elif spec.kind is bool:
                var, start = Boolean, bool(value)
            elif spec.kind is int:
                var, start = Integer, int(value)
            else:
                var, start = Real, DERIVED if value is None else float(value)
            setattr(self, name, start)
            desc = f"{spec.description} [{spec.unit}]" if spec.unit else spec.description
            if spec.optional:
                desc += f"; {DERIVED:g} = derived"
            self.register_variable(
                var(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed, description=desc)
            )
            self._param_names.append(name)
        self.use_omega_input = True
        self.use_pressure_input = bool(config.get("use_pressure_input", False))
        for flag in ("use_omega_input", "use_pressure_input"):
            self.register_variable(Boolean(flag, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        for name in INPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.input))
        for name in OUTPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.output))
        self._stream: Any = None

    def exit_initialization_mode(self) -> None:
        values = dict(self._fixed)
        for name in self._param_names:
            value = getattr(self, name)
            values[name] = None if PARAM_SPECS[name].optional and value == DERIVED else value
        try:
            params = from_mapping(values)
            self._stream = make_stream(params, self.model)
        except ValueError as exc:  # ParameterError and an unknown model: one line naming the value
            self.log(str(exc), Fmi2Status.error, "logStatusError")
            raise

    def do_step(self, current_time: float, step_size: float) -> bool:
        t = current_time + step_size
        omega = float(self.omega_rad_s) if self.use_omega_input else None
        pressure = float(self.pressure_pa) if self.use_pressure_input else None
        step = getattr(self._stream, "step", None)
        if step is not None:
            out = step(t, float(self.theta_rad), float(self.torque_n_m), omega, pressure)
        else:
            res = self._stream.process(
                [t],
                [self.theta_rad],
                [self.torque_n_m],
                None if omega is None else [omega],
                None if pressure is None else [pressure],
            )
            out = (res.fx_n[0], res.fy_n[0], res.x_m[0], res.y_m[0], res.vx_m_per_s[0], res.vy_m_per_s[0])
        for name, value in zip(OUTPUTS, out, strict=True):
            setattr(self, name, float(value))
        return True
