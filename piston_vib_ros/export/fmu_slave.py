"""The FMU's model: piston_vib's streaming core as an FMI 2.0 co-simulation slave (pythonfmu).

This file runs inside the FMU, on the target: it imports only pythonfmu (carried in the FMU),
piston_vib_core (its sources are in the FMU's resources folder) and `fmu_exit` (beside it: the
host's clean exit), so the target needs a Python 3 with numpy and scipy, not piston_vib.
`piston-vib fmu` copies it, with those and `piston_vib_fmu.json` (model, parameters, excitation,
the cycle metrics' names), into the FMU.

Variables (docs/fmu.md lists them per model; test/ros/export/test_fmu.py checks the list against the FMUs):
- inputs (excitation "inputs", the default): theta_rad (crank angle, wrapped or unwrapped),
  omega_rad_s (crank speed), torque_n_m (crank torque), pressure_pa (cylinder pressure); with
  excitation "engine" there are none: the core's engine excitation (`EngineExcitation`: crank
  motion at `rpm` with its speed variation, the single-zone cylinder pressure and the crank
  torque it makes) drives the model, at the time of each step's end;
- outputs: Fx_N, Fy_N (lateral and reciprocating force), x_m, y_m (displacements),
  vx_m_per_s, vy_m_per_s (velocities); the secondary model adds its per-sample quantities
  (`STEP_OUTPUTS`, the live node's piston/secondary row) and the last completed cycle's metrics
  as `last_cycle.<field>` (the piston/cycle_summary row, updated once per cycle, 0 until the
  first cycle is complete);
- parameters (fixed: set before initialisation, validated then): `model`, every physical
  parameter the model reads under the FMU's excitation, under its canonical name with the preset's
  value as start value (optional ones -1 for "derived", as on the ROS graph), `use_omega_input`
  (false: speed derived from the angle) and `use_pressure_input` (true: the pressure input drives the
  side force); with the engine excitation `rpm`, `speed_variation`, `speed_variation_order` and
  `fired` instead of the last two. The build fixes the rest (`piston_vib_fmu.json`'s "fixed": the
  engine description, list and free-text values, the parameters the model does not read).
- an engine (`cylinders` > 1, fixed at build): `EngineStream` runs every cylinder from the one crank;
  the inputs are theta_rad (the engine's angle from cylinder 1's firing TDC, over the 720 deg cycle),
  omega_rad_s (always read: the torques and shaking forces follow it) and `cylinder_K.pressure_pa`,
  read where `cylinder_K.use_pressure_input` (else the cylinder's modelled pressure); every output above
  is cylinder K's as `cylinder_K.<name>`, and the block's loads (`shaking.OUTPUT_COLUMNS`) are outputs
  under their own names; a per-cylinder override is the parameter `cylinder_K.NAME`.
Time: every doStep(t, h) is one sample of the core at time t + h with the inputs as set for
the step (held over it, the co-simulation convention); the outputs are the core's at t + h.
The state starts from rest at the first step.
"""

from __future__ import annotations

import json
import math
import os
import sys
from typing import Any
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability
from pythonfmu.enums import Fmi2Initial, Fmi2Status
from pythonfmu.variables import Boolean, Integer, Real, String

_HERE = os.path.dirname(os.path.abspath(__file__))
if _HERE not in sys.path:
    sys.path.insert(0, _HERE)  # the core next to this file (the FMU's resources) comes first

from fmu_exit import binary_path, error_path_references, release_at_exit  # noqa: E402  (next to this file, as the core)

from piston_vib_core.engine.engine_stream import EngineStream  # noqa: E402
from piston_vib_core.engine.excitation import CrankMotion, EngineExcitation  # noqa: E402
from piston_vib_core.engine.shaking import OUTPUT_COLUMNS, OUTPUT_DESCRIPTIONS  # noqa: E402
from piston_vib_core.models.secondary.cycle import summary_values  # noqa: E402
from piston_vib_core.params import CYLINDER_KEY, PARAM_SPECS, from_mapping  # noqa: E402
from piston_vib_core.stream import make_stream  # noqa: E402

CONFIG = "piston_vib_fmu.json"
EXCITATIONS = ("inputs", "engine")
CYCLE_PREFIX = "last_cycle."
DERIVED = -1.0  # an optional parameter's "derived" value

# name: (unit, description); the order is the FMU's
INPUTS = {
    "theta_rad": ("rad", "crank angle, 0 = firing TDC (wrapped or unwrapped)"),
    "omega_rad_s": ("rad/s", "crank speed (read when use_omega_input)"),
    "torque_n_m": ("N m", "crank torque from the gas force (drives the side force without pressure)"),
    "pressure_pa": ("Pa", "cylinder pressure (read when use_pressure_input)"),
}
# an engine's inputs instead (cylinder K's pressure: PRESSURE_INPUT, its switch USE_PRESSURE)
ENGINE_INPUTS = {
    "theta_rad": (
        "rad",
        "engine crank angle, 0 = cylinder 1's firing TDC, over the 720 deg cycle (unwrapped or in [0, 4 pi))",
    ),
    "omega_rad_s": ("rad/s", "crank speed"),
}
PRESSURE_INPUT = "pressure_pa"
USE_PRESSURE = "use_pressure_input"
OUTPUTS = {
    "Fx_N": ("N", "lateral force on the piston, + towards thrust"),
    "Fy_N": ("N", "reciprocating force on the piston"),
    "x_m": ("m", "lateral displacement of the piston, + towards thrust"),
    "y_m": ("m", "reciprocating displacement of the piston"),
    "vx_m_per_s": ("m/s", "lateral velocity"),
    "vy_m_per_s": ("m/s", "reciprocating velocity"),
}
# the engine excitation's settings, start values the core's defaults (CrankMotion, EngineExcitation's `fired`)
_MOTION = CrankMotion()
ENGINE_PARAMETERS = {
    "rpm": ("rpm", "mean crank speed", _MOTION.rpm),
    "speed_variation": (
        "",
        "cyclic speed variation, peak to peak, as a fraction of the mean speed",
        _MOTION.speed_variation,
    ),
    "speed_variation_order": (
        "",
        "orders of the speed variation per revolution (0.5: once per cycle)",
        _MOTION.speed_variation_order,
    ),
    "fired": ("", "true: fired (heat release of the parameters), false: motored", True),
}
# Descriptions of the secondary model's per-sample outputs and cycle metrics; their names and order
# come from the core (STEP_OUTPUTS) and the build (the piston/cycle_summary fields).
SECONDARY_DESCRIPTIONS = {
    "crank_angle_deg": "crank angle in the cycle, [-360, 360)",
    "e_top_m": "lateral displacement of the skirt's top end, + towards thrust",
    "e_bottom_m": "lateral displacement of the skirt's bottom end, + towards thrust",
    "tilt_rad": "piston tilt, + when the crown moves towards thrust",
    "e_top_rate_m_per_s": "rate of e_top_m",
    "e_bottom_rate_m_per_s": "rate of e_bottom_m",
    "tilt_rate_rad_per_s": "rate of tilt_rad",
    "F_side_N": "side force of the crank train on the piston, + towards thrust",
    "F_pin_N": "lateral pin force",
    "F_film_N": "oil-film force on the skirt, + towards thrust",
    "M_film_N_m": "oil-film moment about the pin",
    "F_contact_N": "asperity contact force on the skirt, + towards thrust",
    "M_contact_N_m": "asperity contact moment about the pin",
    "p_contact_max_Pa": "highest asperity contact pressure",
    "F_friction_N": "skirt friction force along the bore, + away from the crank",
    "M_friction_N_m": "skirt friction moment about the pin",
    "P_friction_W": "skirt friction power",
    "h_min_m": "thinnest film, < 0 in asperity contact",
    "K_s_J": "kinetic energy of the secondary motion",
    "t_s": "time of the cycle's end",
    "cycle": "index of the cycle (720 deg from -360 deg, counted from the start)",
    "duration_s": "duration of the cycle",
    "complete": "1 if the run covered the cycle from its start",
    "slap_count": "slap events in the cycle",
    "transverse_kinetic_energy_j": "sum of the cycle's impact energies (slap-noise metric)",
    "impact_velocity_max_m_per_s": "fastest impact of the cycle (0 without slap)",
    "max_kinetic_energy_j": "largest kinetic energy of the secondary motion in the cycle",
    "friction_loss_j": "skirt friction work of the cycle",
    "friction_loss_viscous_j": "viscous part of friction_loss_j",
    "friction_loss_boundary_j": "boundary part of friction_loss_j",
    "fmep_pa": "friction loss / displacement (friction mean effective pressure)",
    "mean_friction_power_w": "mean skirt friction power of the cycle",
    "min_film_m": "thinnest film of the cycle (< 0 in contact)",
    "min_film_crank_deg": "crank angle of min_film_m",
    "min_film_side": "side of min_film_m: +1 thrust, -1 anti-thrust",
    "max_contact_pressure_pa": "highest asperity contact pressure of the cycle",
    "max_contact_pressure_crank_deg": "crank angle of max_contact_pressure_pa",
    "max_abs_eps_top": "largest abs(e_top_m) / clearance of the cycle",
    "max_abs_eps_bottom": "largest abs(e_bottom_m) / clearance of the cycle",
    "max_tilt_rad": "largest abs(tilt) of the cycle",
}

# Units: the parameters' (PARAM_SPECS) and those in the outputs' names (the project's suffixes),
# each with its SI base units (kg, m, s, K, rad) and factor/offset, for UnitDefinitions.
# _SUFFIX_UNITS: longest suffix first; a name without a known suffix is dimensionless.
_SUFFIX_UNITS = (
    ("_m_per_s2", "m/s^2"),
    ("_rad_per_s2", "rad/s^2"),
    ("_m_per_s", "m/s"),
    ("_rad_per_s", "rad/s"),
    ("_rad_s", "rad/s"),
    ("_N_m", "N m"),
    ("_n_m", "N m"),
    ("_deg", "deg"),
    ("_rad", "rad"),
    ("_Pa", "Pa"),
    ("_pa", "Pa"),
    ("_J", "J"),
    ("_j", "J"),
    ("_W", "W"),
    ("_w", "W"),
    ("_N", "N"),
    ("_m", "m"),
    ("_s", "s"),
)
# unit: ({base unit: exponent}, factor, offset)
_DERIVED_UNITS: dict[str, tuple[dict[str, int], float, float]] = {
    "kg": ({"kg": 1}, 1.0, 0.0),
    "m": ({"m": 1}, 1.0, 0.0),
    "s": ({"s": 1}, 1.0, 0.0),
    "K": ({"K": 1}, 1.0, 0.0),
    "rad": ({"rad": 1}, 1.0, 0.0),
    "N": ({"kg": 1, "m": 1, "s": -2}, 1.0, 0.0),
    "Pa": ({"kg": 1, "m": -1, "s": -2}, 1.0, 0.0),
    "J": ({"kg": 1, "m": 2, "s": -2}, 1.0, 0.0),
    "W": ({"kg": 1, "m": 2, "s": -3}, 1.0, 0.0),
    "deg": ({"rad": 1}, math.pi / 180.0, 0.0),
    "rpm": ({"rad": 1, "s": -1}, math.pi / 30.0, 0.0),
    "deg C": ({"K": 1}, 1.0, 273.15),
}


def unit_of(name: str) -> str:
    """The unit of an input or output from its name's suffix ("" if it has none)."""
    for suffix, unit in _SUFFIX_UNITS:
        if name.endswith(suffix):
            return unit
    return ""


def base_units(unit: str) -> tuple[dict[str, int], float, float]:
    """SI base-unit exponents, factor and offset of a unit written as the project writes them
    ("kg m^2", "N s/m", "1/K", "m/s^2", "deg C"): value in base units = factor * value + offset."""
    if unit in _DERIVED_UNITS:
        return _DERIVED_UNITS[unit]
    exponents: dict[str, int] = {}
    factor = 1.0
    for sign, part in zip((1, -1), unit.split("/", 1), strict=False):
        for token in part.split():
            name, _, power = token.partition("^")
            if name == "1":
                continue
            sub, f, offset = _DERIVED_UNITS[name]  # KeyError: a unit this table does not know
            if offset:
                raise KeyError(unit)
            p = sign * int(power or 1)
            factor *= f**p
            for base, e in sub.items():
                exponents[base] = exponents.get(base, 0) + p * e
    return {k: v for k, v in exponents.items() if v}, factor, 0.0


def _unit_element(unit: str) -> Element:
    exponents, factor, offset = base_units(unit)
    element = Element("Unit", {"name": unit})
    attrs = {k: str(v) for k, v in exponents.items()}
    if factor != 1.0:
        attrs["factor"] = repr(factor)
    if offset:
        attrs["offset"] = repr(offset)
    SubElement(element, "BaseUnit", attrs)
    return element


class PistonVib(Fmi2Slave):
    author = "piston_vib"
    description = "Piston lateral and reciprocating dynamics from crank angle, speed, torque and cylinder pressure"

    def __init__(self, **kwargs: Any):
        super().__init__(**kwargs)
        if self.resources:  # in a host, not in the build: the binary's state released before the host exits
            release_at_exit(binary_path(self.resources, str(self.modelName)))  # modelIdentifier
        with open(os.path.join(self.resources or _HERE, CONFIG), encoding="utf-8") as f:
            config = json.load(f)
        self.model = str(config["model"])
        self.excitation = str(config.get("excitation", "inputs"))
        if self.excitation not in EXCITATIONS:
            raise ValueError(f"excitation {self.excitation!r}: one of {', '.join(EXCITATIONS)}")
        self._units: dict[str, str] = {}  # variable name -> unit (for the model description)
        self._values: dict[str, Any] = {}  # every parameter's value but `model`, by name
        self._register("model", String, Fmi2Causality.parameter, "solver model", "")
        self._fixed: dict[str, Any] = dict(config.get("fixed", {}))  # fixed at build (module docstring)
        self.cylinders = int(self._fixed.get("cylinders", 1))
        self._param_names = []
        for name, value in config["params"].items():
            match = CYLINDER_KEY.match(name)
            spec = PARAM_SPECS[match.group(2) if match else name]
            var: Any
            start: Any
            if spec.choices:
                var, start = String, str(value)
                desc = f"{spec.description} (one of {', '.join(map(str, spec.choices))})"
            else:
                var = {bool: Boolean, int: Integer}.get(spec.kind, Real)
                start = spec.kind(value) if var is not Real else (DERIVED if value is None else float(value))
                desc = spec.description + (f"; {DERIVED:g} = derived" if spec.optional else "")
            desc = f"cylinder {match.group(1)}: {desc}" if match else desc
            self._parameter(name, var, start, desc, spec.unit if var is Real else "")
            self._param_names.append(name)
        self._inputs: dict[str, float] = {}
        use_pressure = bool(config.get("use_pressure_input", False))
        if self.excitation == "inputs" and self.cylinders > 1:
            for name, (unit, desc) in ENGINE_INPUTS.items():
                self._input(name, unit, desc)
            for k in range(1, self.cylinders + 1):
                desc = f"true: cylinder_{k}.{PRESSURE_INPUT} is cylinder {k}'s pressure; false: its model's"
                self._parameter(f"cylinder_{k}.{USE_PRESSURE}", Boolean, use_pressure, desc)
            for k in range(1, self.cylinders + 1):
                self._input(
                    f"cylinder_{k}.{PRESSURE_INPUT}",
                    "Pa",
                    f"cylinder {k}'s pressure (read when cylinder_{k}.{USE_PRESSURE})",
                )
        elif self.excitation == "inputs":
            self._parameter("use_omega_input", Boolean, True, "false: speed derived from the angle")
            self._parameter(USE_PRESSURE, Boolean, use_pressure, "true: the pressure input drives the side force")
            for name, (unit, desc) in INPUTS.items():
                self._input(name, unit, desc)
        else:
            for name, (unit, desc, default) in ENGINE_PARAMETERS.items():
                if name == "rpm" and config.get("rpm") is not None:
                    default = float(config["rpm"])  # the preset's operating point
                self._parameter(name, Boolean if isinstance(default, bool) else Real, default, desc, unit)
        self._outputs: dict[str, float] = {}
        self._step_outputs: tuple[str, ...] = ()
        self._cycle_fields: tuple[str, ...] = tuple(config.get("cycle_fields", ()))
        if self.model == "secondary":
            from piston_vib_core.models.secondary.stream import STEP_OUTPUTS

            self._step_outputs = STEP_OUTPUTS
        # each cylinder's outputs, under cylinder_K. on an engine
        self._prefixes = [""] if self.cylinders == 1 else [f"cylinder_{k}." for k in range(1, self.cylinders + 1)]
        for prefix in self._prefixes:
            which = f"cylinder {prefix[9:-1]}: " if prefix else ""
            for name, (unit, desc) in OUTPUTS.items():
                self._register_output(prefix + name, which + desc, unit)
            for name in self._step_outputs:
                self._register_output(prefix + name, which + SECONDARY_DESCRIPTIONS.get(name, name), unit_of(name))
            for name in self._cycle_fields:
                desc = f"{which}last complete cycle: " + SECONDARY_DESCRIPTIONS.get(name, name)
                self._register_output(prefix + CYCLE_PREFIX + name, desc, unit_of(name), discrete=True)
        if self.cylinders > 1:
            for name in OUTPUT_COLUMNS:
                self._register_output(name, OUTPUT_DESCRIPTIONS[name], unit_of(name))
        self._stream: Any = None  # a single cylinder's
        self._engine: Any = None  # a single cylinder's engine excitation
        self._engine_stream: EngineStream | None = None
        self._motion: CrankMotion | None = None  # an engine's crank under the engine excitation

    # --- variables ---------------------------------------------------------------------------------
    def _register(
        self, name: str, var: Any, causality: Any, description: str, unit: str = "", store: dict | None = None
    ) -> None:
        kwargs: dict[str, Any] = {"causality": causality, "description": description}
        if causality == Fmi2Causality.parameter:
            kwargs["variability"] = Fmi2Variability.fixed
        if store is not None:
            kwargs["getter"] = lambda: store[name]
            kwargs["setter"] = lambda v: store.__setitem__(name, v)
        self.register_variable(var(name, **kwargs), nested=False)
        if unit:
            self._units[name] = unit

    def _parameter(self, name: str, var: Any, start: Any, description: str, unit: str = "") -> None:
        self._values[name] = start
        self._register(name, var, Fmi2Causality.parameter, description, unit, store=self._values)

    def _input(self, name: str, unit: str, description: str) -> None:
        self._inputs[name] = 0.0
        self._register(name, Real, Fmi2Causality.input, description, unit, store=self._inputs)

    def _register_output(self, name: str, description: str, unit: str, discrete: bool = False) -> None:
        self._outputs[name] = 0.0
        self.register_variable(
            Real(
                name,
                causality=Fmi2Causality.output,
                variability=Fmi2Variability.discrete if discrete else Fmi2Variability.continuous,
                initial=Fmi2Initial.calculated,
                description=description,
                getter=lambda: self._outputs[name],
            ),
            nested=False,
        )
        if unit:
            self._units[name] = unit

    def to_xml(self, model_options: dict[str, str] | None = None) -> Element:
        """pythonfmu's model description, completed where its builder has no way to say it:
        UnitDefinitions and each Real's unit, Real start values written to round-trip (repr, not
        16 digits), and the ModelStructure's dependencies. Outputs and initial unknowns depend on
        no variable (dependencies=""): before the first step the outputs are those of the state at
        rest (0), and after a step they change only by the next doStep, never by setting an input
        at a communication point (no direct feedthrough)."""
        root = super().to_xml(model_options or {})
        index = 1 + [child.tag for child in root].index("CoSimulation")
        units = sorted(set(self._units.values()))
        if units:
            defs = Element("UnitDefinitions")
            defs.extend(_unit_element(unit) for unit in units)
            root.insert(index, defs)
        by_name = {v.name: v for v in self.vars.values()}
        outputs = []
        for i, element in enumerate(root.find("ModelVariables") or [], start=1):
            name = element.get("name", "")
            real = element.find("Real")
            if real is None:
                continue
            if name in self._units:
                real.set("unit", self._units[name])
            if "start" in real.attrib:
                real.set("start", repr(float(by_name[name].getter())))
            if element.get("causality") == "output":
                outputs.append(str(i))
        structure = root.find("ModelStructure")
        assert structure is not None
        for tag in ("Outputs", "InitialUnknowns"):
            node = structure.find(tag)
            if node is None:
                node = SubElement(structure, tag)
            node.clear()
            for ref in outputs:
                SubElement(node, "Unknown", {"index": ref, "dependencies": ""})
        return root

    # --- simulation --------------------------------------------------------------------------------
    def exit_initialization_mode(self) -> None:
        with error_path_references(self):
            self._build_model()

    def _build_model(self) -> None:
        values = dict(self._fixed)
        for name in self._param_names:
            value = self._values[name]
            match = CYLINDER_KEY.match(name)
            optional = PARAM_SPECS[match.group(2) if match else name].optional
            values[name] = None if optional and value == DERIVED else value
        v = self._values
        try:
            if self.excitation == "engine":
                motion = CrankMotion(float(v["rpm"]), float(v["speed_variation"]), float(v["speed_variation_order"]))
            if self.cylinders > 1:
                if self.excitation == "engine" and not v["fired"]:  # motored: every cylinder's heat release 0
                    values |= {k: 0.0 for k in values if k.split(".")[-1] == "heat_release_j"}
                self._engine_stream = EngineStream(from_mapping(values), self.model)
                self._motion = motion if self.excitation == "engine" else None
                return
            params = from_mapping(values)
            self._stream = make_stream(params, self.model)
            if self.excitation == "engine":
                self._engine = EngineExcitation(params, motion, fired=bool(v["fired"]))
        except ValueError as exc:  # ParameterError, an unknown model, a bad speed: one line naming the value
            self.log(str(exc), Fmi2Status.error, "logStatusError")
            raise

    def _sample(self, t: float) -> tuple[float, float, float | None, float | None]:
        """(theta, torque, omega, pressure) of a single cylinder's sample at t: the inputs held over the
        step, or the engine excitation at t."""
        if self._engine is not None:
            e = self._engine.at([t])
            return float(e.theta_rad[0]), float(e.torque_n_m[0]), float(e.omega_rad_s[0]), float(e.pressure_pa[0])
        i, v = self._inputs, self._values
        omega = float(i["omega_rad_s"]) if v["use_omega_input"] else None
        pressure = float(i[PRESSURE_INPUT]) if v[USE_PRESSURE] else None
        return float(i["theta_rad"]), float(i["torque_n_m"]), omega, pressure

    def do_step(self, current_time: float, step_size: float) -> bool:
        with error_path_references(self):
            if self._engine_stream is not None:
                self._step_engine(self._engine_stream, current_time + step_size)
            else:
                self._step(current_time + step_size)
        return True

    def _step(self, t: float) -> None:
        theta, torque, omega, pressure = self._sample(t)
        self._cylinder_outputs("", self._stream.step(t, theta, torque, omega, pressure), self._stream)

    def _step_engine(self, engine: EngineStream, t: float) -> None:
        """Every cylinder and the block at t: the engine excitation's crank (its cylinders' modelled
        pressures), or the inputs held over the step."""
        if self._motion is not None:
            theta, omega, _ = (float(x) for x in self._motion.at(t))
            pressures: list[float | None] | None = None
        else:
            i = self._inputs
            theta, omega = float(i["theta_rad"]), float(i["omega_rad_s"])
            pressures = [
                float(i[f"{prefix}{PRESSURE_INPUT}"]) if self._values[prefix + USE_PRESSURE] else None
                for prefix in self._prefixes
            ]
        result = engine.step(t, theta, omega, pressures)
        for prefix, out, stream in zip(self._prefixes, result.cylinders, engine.streams, strict=True):
            self._cylinder_outputs(prefix, out, stream)
        for name, value in zip(OUTPUT_COLUMNS, result.engine, strict=True):
            self._outputs[name] = value

    def _cylinder_outputs(self, prefix: str, out: tuple[float, ...], stream: Any) -> None:
        """One cylinder's outputs after its step (`prefix`: "cylinder_K." on an engine)."""
        outputs = self._outputs
        for name, value in zip(OUTPUTS, out, strict=True):
            outputs[prefix + name] = float(value)
        if self._step_outputs:
            for name, value in zip(self._step_outputs, stream.last_outputs, strict=True):
                outputs[prefix + name] = float(value)
            blocks = stream.pop_cycle_summaries()
            stream.pop_events()  # in the blocks too; not kept twice
            if blocks:
                row = cycle_row(blocks[-1])
                for name in self._cycle_fields:
                    outputs[prefix + CYCLE_PREFIX + name] = row[name]


def cycle_row(block: dict[str, Any]) -> dict[str, float]:
    """The piston/cycle_summary values of a core cycle block as floats, times on the FMU's clock
    (t_s: the cycle's end), as the ROS side writes them (the core's cycle.summary_values)."""
    values = {k: float(v) for k, v in block.items() if isinstance(v, (int, float))}
    values.update(summary_values(block, float(block["end_t_s"])))
    return values
