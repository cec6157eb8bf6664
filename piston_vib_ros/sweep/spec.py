"""A sweep's SPEC.yaml, validated and resolved before any case runs (docs/sweep.md).

    preset: moto_127cc            # or params: FILE (relative to the spec's folder); default seed_127cc
    model: squeeze                # seed (default) | squeeze
    method: time                  # periodic (default) | exact | fourier | time, as the model offers
    excitation: engine            # step | engine; default: the model's (seed step, squeeze engine)
    samples: 2000                 # samples per period (even, >= 4)
    periods: 3                    # method time only: span from rest; KPIs from the last period
    harmonics: 10                 # method fourier only
    set: {oil_temperature_c: 90}  # fixed values of any quantity
    vary:                         # each varied quantity: a list, or a range
      rpm: {from: 1000, to: 6000, count: 6}
      clearance_m: {from: 10e-6, to: 80e-6, count: 4, scale: log}
      oil_grade: [SAE10W40, SAE30]
    sample: {kind: grid}          # grid (default) | lhs | sobol | saltelli, with n and seed

Anything wrong (an unknown key or quantity, a value out of its range, an empty list, an option
that does not apply) raises SpecError, one line naming it. Cross-parameter limits (rod longer
than the crank, clearance below the piston radius, ...) depend on the combination: those cases
run and fail with the core's reason.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from piston_vib_core.errors import PistonVibError
from piston_vib_core.params import (
    CYLINDER_PARAM_NAMES,
    DEFAULT_PRESET,
    DEFAULT_RPM,
    ENGINE_NAMES,
    PARAM_NAMES,
    ParameterError,
    from_mapping,
)
from piston_vib_core.params_files import operating_point, preset_path, read_param_file, yaml_loader
from piston_vib_core.results.kpis import kpi_names, solve_kpi_names
from piston_vib_core.stream import check_model_params
from piston_vib_ros.sweep.cases import DEFAULT_EXCITATION, MODELS, CaseSettings, solve_method_for
from piston_vib_ros.sweep.quantities import (
    HEAT_RELEASE,
    LOAD_QUANTITIES,
    OPERATING_QUANTITIES,
    QUANTITIES,
    check_value,
    cylinder_of,
    is_quantity,
    not_read,
    own_name,
    spec_of,
    switched_off,
)

SPEC_KEYS = (
    "preset",
    "params",
    "model",
    "method",
    "excitation",
    "samples",
    "periods",
    "harmonics",
    "set",
    "vary",
    "sample",
)
RANGE_KEYS = ("from", "to", "count", "scale")
SAMPLE_KINDS = ("grid", "lhs", "sobol", "saltelli")
DEFAULT_SAMPLES = 2000
DEFAULT_PERIODS = 3


class SpecError(PistonVibError, ValueError):
    """A bad spec: one line naming the key and what is wrong."""


@dataclass(frozen=True)
class Axis:
    """One varied quantity: discrete `levels`, or a continuous range [low, high] (lhs, sobol, saltelli)."""

    name: str
    levels: tuple[Any, ...] | None = None
    low: float | None = None
    high: float | None = None
    scale: str = "linear"  # "linear" or "log" (ranges only)
    integer: bool = False

    def to_yaml(self) -> Any:
        if self.levels is not None:
            return list(self.levels)
        return {"from": self.low, "to": self.high, "scale": self.scale}


@dataclass(frozen=True)
class SweepSpec:
    """A validated spec; `resolved()` is what DIR/spec.yaml holds and what a resumed run must match."""

    source: Mapping[str, str]  # {"preset": name} or {"params": path}
    model: str
    method: str
    settings: CaseSettings
    set_values: Mapping[str, Any]
    axes: tuple[Axis, ...]
    sample_kind: str
    sample_n: int | None
    sample_seed: int | None

    @property
    def varied(self) -> tuple[str, ...]:
        return tuple(axis.name for axis in self.axes)

    @property
    def cylinders(self) -> int:
        return int(self.settings.base_params.get("cylinders", 1))

    @property
    def kpi_names(self) -> tuple[str, ...]:
        """The columns of results.csv after the varied quantities: the model's KPIs, or an engine's."""
        return solve_kpi_names(self.model, self.cylinders)

    @property
    def kpi_groups(self) -> dict[str, tuple[str, ...]]:
        """The KPIs by figure, keyed by the figure's file suffix: "" the model's (an engine: the block's
        loads), "_cylinder_K" each cylinder of an engine (its KPIs, as a single cylinder's figure has them)."""
        cylinders = self.cylinders
        if cylinders == 1:
            return {"": self.kpi_names}
        own = kpi_names(self.model)
        groups = {"": tuple(name for name in self.kpi_names if not name.startswith("cylinder_"))}
        groups.update({f"_cylinder_{k}": tuple(f"cylinder_{k}.{n}" for n in own) for k in range(1, cylinders + 1)})
        return groups

    @property
    def has_load(self) -> bool:
        return any(q in LOAD_QUANTITIES for q in (*self.varied, *self.settings.fixed))

    def resolved(self) -> dict[str, Any]:
        s = self.settings
        out: dict[str, Any] = {**self.source, "model": self.model, "method": self.method}
        out["solve_method"] = s.solve_method
        out["excitation"] = s.excitation
        out["samples"] = s.samples_per_period
        if s.solve_method == "time":
            out["periods"] = s.periods
        if s.harmonics is not None:
            out["harmonics"] = s.harmonics
        out["set"] = dict(self.set_values)
        out["vary"] = {axis.name: axis.to_yaml() for axis in self.axes}
        sample: dict[str, Any] = {"kind": self.sample_kind}
        if self.sample_kind != "grid":
            sample.update(n=self.sample_n, seed=self.sample_seed)
        out["sample"] = sample
        out["base_params"] = dict(s.base_params)
        out["operating_point"] = dict(s.fixed)
        return out


def _suggest(name: str, known: tuple[str, ...]) -> str:
    close = difflib.get_close_matches(name, known, n=1)
    return f" (did you mean {close[0]}?)" if close else ""


def _int_option(data: Mapping[str, Any], key: str, default: int, low: int, even: bool = False) -> int:
    value = data.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int) or value < low or (even and value % 2):
        what = f"an even integer >= {low}" if even else f"an integer >= {low}"
        raise SpecError(f"{key}={value!r}: must be {what}")
    return value


def _float(text: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise SpecError(f"{text}={value!r}: must be a finite number")
    return float(value)


def _checked(name: str, where: str, value: Any) -> Any:
    try:
        return check_value(name, value)
    except ParameterError as exc:
        raise SpecError(f"{where}={value!r}: {exc.allowed}") from None


def _axis(name: str, raw: Any, kind: str) -> Axis:
    where = f"vary.{name}"
    spec = spec_of(name)
    integer = spec.kind is int and not spec.choices
    if isinstance(raw, list):
        if not raw:
            raise SpecError(f"{where}: empty list")
        if kind == "saltelli":  # Sobol indices are of a quantity spread over a range, not of chosen levels
            raise SpecError(f"{where}: saltelli sampling needs a range {{from: A, to: B}}, not a list of values")
        levels = tuple(_checked(name, f"{where}[{i}]", v) for i, v in enumerate(raw))
        if len(set(levels)) != len(levels):
            raise SpecError(f"{where}: repeated values {list(raw)!r}")
        return Axis(name, levels=levels, integer=integer)
    if not isinstance(raw, Mapping):
        raise SpecError(f"{where}: must be a list of values or {{from: A, to: B, count: N}}")
    unknown = sorted(set(raw) - set(RANGE_KEYS))
    if unknown:
        raise SpecError(f"{where}.{unknown[0]}: unknown key (known: {', '.join(RANGE_KEYS)})")
    if spec.choices or spec.kind is bool:
        raise SpecError(f"{where}: {name} takes a list of values, not a range")
    for key in ("from", "to"):
        if key not in raw:
            raise SpecError(f"{where}: a range needs from and to")
    low = _checked(name, f"{where}.from", _float(f"{where}.from", raw["from"]))
    high = _checked(name, f"{where}.to", _float(f"{where}.to", raw["to"]))
    if not low < high:
        raise SpecError(f"{where}: from={low!r} must be below to={high!r}")
    scale = raw.get("scale", "linear")
    if scale not in ("linear", "log"):
        raise SpecError(f"{where}.scale={scale!r}: must be linear or log")
    if scale == "log" and low <= 0:
        raise SpecError(f"{where}: scale log needs from > 0, got {low!r}")
    if kind != "grid":
        if "count" in raw:
            cases = "n (d + 2) cases for d quantities" if kind == "saltelli" else "the number of cases"
            raise SpecError(f"{where}.count: does not apply to {kind} sampling (sample.n sets {cases})")
        return Axis(name, low=low, high=high, scale=scale, integer=integer)
    count = raw.get("count")
    if isinstance(count, bool) or not isinstance(count, int) or count < 2:
        raise SpecError(f"{where}.count={count!r}: a grid range needs an integer count >= 2")
    points = np.geomspace(low, high, count) if scale == "log" else np.linspace(low, high, count)
    points[0], points[-1] = low, high  # exact ends, whatever the rounding of geomspace
    # 12 significant digits: 3e-4, not linspace's 3.0000000000000003e-4, in the results' columns
    levels = tuple(round(float(v)) for v in points) if integer else tuple(float(f"{v:.12g}") for v in points)
    if len(set(levels)) != len(levels):
        raise SpecError(f"{where}: {count} integer values between {low:g} and {high:g} repeat")
    return Axis(name, levels=levels, scale=scale, integer=integer)


def _sample(raw: Any) -> tuple[str, int | None, int | None]:
    if raw is None:
        return "grid", None, None
    if not isinstance(raw, Mapping):
        raise SpecError("sample: must be a mapping {kind: grid | lhs | sobol | saltelli, n: N, seed: S}")
    unknown = sorted(set(raw) - {"kind", "n", "seed"})
    if unknown:
        raise SpecError(f"sample.{unknown[0]}: unknown key (known: kind, n, seed)")
    kind = raw.get("kind", "grid")
    if kind not in SAMPLE_KINDS:
        raise SpecError(f"sample.kind={kind!r}: must be one of {', '.join(SAMPLE_KINDS)}")
    if kind == "grid":
        for key in ("n", "seed"):
            if key in raw:
                raise SpecError(f"sample.{key}: does not apply to grid sampling (the grid is every combination)")
        return kind, None, None
    n, seed = raw.get("n"), raw.get("seed", 0)
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise SpecError(f"sample.n={n!r}: {kind} sampling needs an integer n >= 1")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise SpecError(f"sample.seed={seed!r}: must be an integer >= 0")
    if kind == "saltelli" and (n < 2 or n & (n - 1)):
        lower = max(2, 1 << (n.bit_length() - 1))
        nearest = f"{lower} or {lower * 2}" if lower < n else str(lower)
        raise SpecError(f"sample.n={n}: saltelli sampling needs n a power of 2, at least 2 ({nearest} would do)")
    return kind, n, seed


def _base_params(data: Mapping[str, Any], folder: Path) -> tuple[dict[str, str], dict[str, Any], dict[str, float]]:
    """(where the base came from, its parameters, the operating point it states)."""
    if "preset" in data and "params" in data:
        raise SpecError("preset and params: give one of them")
    try:
        if "params" in data:
            if not isinstance(data["params"], str):
                raise SpecError(f"params={data['params']!r}: must be a file name")
            path = Path(data["params"])
            path = path if path.is_absolute() else folder / path
            from piston_vib_ros.settings import DYNAMICS_NODE, read_engine_params  # as --params reads it

            base = from_mapping(read_engine_params(path)[0]).to_dict()
            return {"params": str(path)}, base, operating_point(path, DYNAMICS_NODE)
        name = data.get("preset", DEFAULT_PRESET)
        if not isinstance(name, str):
            raise SpecError(f"preset={name!r}: must be a preset name")
        path = preset_path(name)
        return {"preset": name}, from_mapping(read_param_file(path)).to_dict(), operating_point(path)
    except ParameterError as exc:
        raise SpecError(f"{'params' if 'params' in data else 'preset'}: {exc}") from None


def parse_spec(data: Any, folder: Path) -> SweepSpec:
    """Validate a spec mapping (as read from YAML); relative `params` files are taken from `folder`."""
    if not isinstance(data, Mapping):
        raise SpecError("the spec must be a YAML mapping (preset, model, method, vary, ...)")
    unknown = sorted(set(data) - set(SPEC_KEYS))
    if unknown:
        raise SpecError(
            f"{unknown[0]}: unknown key{_suggest(str(unknown[0]), SPEC_KEYS)} (known: {', '.join(SPEC_KEYS)})"
        )
    source, base, stated = _base_params(data, folder)
    model = data.get("model", "seed")
    if model not in MODELS:
        raise SpecError(f"model={model!r}: not available in this build (known: {', '.join(MODELS)})")
    excitation = data.get("excitation", DEFAULT_EXCITATION[model])
    if excitation not in ("step", "engine"):
        raise SpecError(f"excitation={excitation!r}: must be step or engine")
    method = data.get("method", "periodic")
    try:
        solve_method = solve_method_for(model, excitation, method)
    except ValueError as exc:
        raise SpecError(str(exc)) from None
    samples = _int_option(data, "samples", DEFAULT_SAMPLES, 4, even=True)
    if "periods" in data and solve_method != "time":
        raise SpecError(f"periods: applies to method time only (this spec solves by {solve_method})")
    periods = _int_option(data, "periods", DEFAULT_PERIODS, 1)
    if "harmonics" in data and solve_method != "fourier":
        raise SpecError(f"harmonics: applies to method fourier only (this spec solves by {solve_method})")
    harmonics = _int_option(data, "harmonics", int(base["harmonics"]), 1) if solve_method == "fourier" else None

    kind, n, seed = _sample(data.get("sample"))
    vary = data.get("vary")
    if not isinstance(vary, Mapping) or not vary:
        raise SpecError("vary: must map at least one quantity to its values")
    raw_set = data.get("set", {}) or {}
    if not isinstance(raw_set, Mapping):
        raise SpecError("set: must be a mapping of quantity: value")
    for section, names in (("vary", vary), ("set", raw_set)):
        for name in names:
            if cylinder_of(str(name)) is not None and not is_quantity(str(name)):
                known = tuple(f"cylinder_{cylinder_of(str(name))}.{n}" for n in CYLINDER_PARAM_NAMES)
                raise SpecError(
                    f"{section}.{name}: {own_name(str(name))} is not a per-cylinder parameter"
                    f"{_suggest(str(name), known)}"
                )
            if not is_quantity(str(name)):
                raise SpecError(
                    f"{section}.{name}: unknown quantity{_suggest(str(name), QUANTITIES)} "
                    "(a canonical parameter, rpm, peak_pressure_pa, imep_pa or an engine's cylinder_K.NAME)"
                )
    both = sorted(set(vary) & set(raw_set))
    if both:
        raise SpecError(f"{both[0]}: both in set and in vary")
    set_values = {name: _checked(name, f"set.{name}", value) for name, value in raw_set.items()}
    axes = tuple(_axis(name, raw, kind) for name, raw in vary.items())
    if kind == "saltelli" and len(axes) < 2:
        raise SpecError("sample.kind=saltelli: Sobol indices need at least two varied quantities")
    named = [*vary, *raw_set]
    loads = [q for q in named if q in LOAD_QUANTITIES or q == HEAT_RELEASE]
    if len(loads) > 1:
        raise SpecError(f"{loads[0]} and {loads[1]}: give the load one way")
    if excitation != "engine":
        op = [q for q in named if q in OPERATING_QUANTITIES]
        if op:
            raise SpecError(f"{op[0]}: applies to the engine excitation only (this spec's is {excitation})")
    ignored = not_read(model, excitation, solve_method)
    for name in named:
        if own_name(name) in ignored:
            raise SpecError(f"{name}: not used by the {model} model under the {excitation} excitation ({solve_method})")

    fixed = {q: v for q, v in set_values.items() if q in OPERATING_QUANTITIES}
    if excitation == "engine" and "rpm" not in vary:
        fixed.setdefault("rpm", stated.get("rpm", DEFAULT_RPM))  # the preset's speed, if it states one
    try:
        given = {k: v for k, v in set_values.items() if k in PARAM_NAMES or cylinder_of(k) is not None}
        base = from_mapping(given, base=from_mapping(base)).to_dict()
    except ParameterError as exc:
        raise SpecError(f"set: {exc}") from None
    _check_engine(from_mapping(base).cylinders, excitation, list(vary), named)
    try:  # the model's own rules (the secondary's skirt geometry), before any case runs
        check_model_params(from_mapping(base), model)
    except ParameterError as exc:
        raise SpecError(f"the {model} model: {exc}") from None
    for name in named:
        why = switched_off(name, base, named)
        if why:
            raise SpecError(f"{name}: not used: {why}")
    settings = CaseSettings(model, solve_method, excitation, samples, periods, harmonics, base, fixed)
    return SweepSpec(source, model, method, settings, set_values, axes, kind, n, seed)


def _check_engine(cylinders: int, excitation: str, varied: list[str], named: list[str]) -> None:
    """An engine's sweep (docs/sweep.md): its columns are per cylinder, so the number of cylinders is the
    base's (set, not varied); it runs on its pressures; a cylinder's quantity names one of its cylinders."""
    if "cylinders" in varied:
        raise SpecError(
            "vary.cylinders: the results have columns per cylinder, so a sweep is of one engine (set cylinders; "
            "vary firing_order, crank_throw_deg, a cylinder's cylinder_K.NAME, ...)"
        )
    if cylinders > 1 and excitation != "engine":
        raise SpecError(f"excitation={excitation}: an engine of {cylinders} cylinders runs on its pressures (engine)")
    for name in named:
        k = cylinder_of(name)
        if k is not None and not 1 <= k <= cylinders:
            raise SpecError(f"{name}: no cylinder {k} (cylinders={cylinders})")
        if cylinders == 1 and name in ENGINE_NAMES and name != "cylinders":
            raise SpecError(f"{name}: not used: a single cylinder (cylinders=1; an engine's preset, e.g. lu2018_i4)")


def load_spec(path: Path) -> SweepSpec:
    """Read and validate SPEC.yaml (SpecError for anything wrong, unreadable file included)."""
    try:
        text = path.read_text()
    except OSError as exc:
        raise SpecError(f"{path}: cannot be read ({exc.strerror})") from None
    try:
        data = yaml.load(text, Loader=yaml_loader())
    except yaml.YAMLError as exc:
        raise SpecError(f"{path}: not valid YAML ({' '.join(str(exc).split())})") from None
    return parse_spec(data, path.resolve().parent)


class _Dumper(yaml.SafeDumper):
    """Mappings as blocks, lists of values on one line."""


_Dumper.add_representer(list, lambda d, data: d.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=True))


def dump_resolved(resolved: Mapping[str, Any]) -> str:
    """YAML text of a resolved spec (floats as repr: a round trip gives the same values)."""
    return yaml.dump(dict(resolved), Dumper=_Dumper, sort_keys=False, default_flow_style=False, width=120)


def read_resolved(text: str) -> Any:
    return yaml.load(text, Loader=yaml_loader())


def spec_changes(old: Any, new: Mapping[str, Any], prefix: str = "") -> list[str]:
    """Dotted names of what differs between a stored resolved spec and a new one."""
    if not isinstance(old, Mapping):
        return [prefix.rstrip(".") or "spec"]
    changes = []
    for key in [*new, *(k for k in old if k not in new)]:
        a, b = old.get(key, "<absent>"), new.get(key, "<absent>")
        if isinstance(a, Mapping) and isinstance(b, Mapping):
            changes.extend(spec_changes(a, b, f"{prefix}{key}."))
        elif a != b:
            changes.append(f"{prefix}{key}")
    return changes
