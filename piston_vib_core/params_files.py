"""Parameter files: YAML presets, plain mappings and ROS 2 params files, and `key=value` overrides.

A preset is a YAML file in `piston_vib_core/presets/` (the repository's `config/` points there): a
plain mapping of canonical names (`params.PARAM_SPECS`), or a ROS 2 params file (`/**:
ros__parameters: {...}` or `<node>: ros__parameters: {...}`), so the same file serves `load_preset()`
and `--ros-args --params-file`. It may state its source's operating point (`params.OPERATING_POINT_SPECS`),
and give per-cylinder overrides (`cylinder_K.NAME: value`,
or nested `cylinder_K: {NAME: value}`).
YAML is read with 1.2 number rules and a key given twice is an error; PyYAML is imported on first use
(the solver itself needs only numpy and scipy).
"""

from __future__ import annotations

import functools
import math
import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from piston_vib_core.docstrings import LU_2018, SOURCE_PAPER, cites
from piston_vib_core.params import (
    CYLINDER_KEY,
    DEFAULT_PRESET,
    OPERATING_POINT_NAMES,
    OPERATING_POINT_SPECS,
    PARAM_NAMES,
    ParameterError,
    PistonParams,
    UnknownParameterError,
    flatten_cylinder_keys,
    from_mapping,
)

PRESET_DIR = Path(__file__).resolve().parent / "presets"


@functools.cache
def _yaml() -> tuple[Any, type]:
    """(yaml, a SafeLoader that reads YAML 1.2 floats such as 2e-5, PyYAML's 1.1 rules make them strings,
    and refuses a key given twice in one mapping).

    Imported on first use: the solver itself needs only numpy and scipy (an FMU carries it so).
    """
    import yaml

    class Loader(yaml.SafeLoader):
        def construct_mapping(self, node: Any, deep: bool = False) -> Any:
            # A key twice in one mapping is an error (PyYAML keeps the last one without a word).
            seen: set[Any] = set()
            for key_node, _ in node.value:
                key = self.construct_object(key_node, deep=True)
                if key != "<<" and isinstance(key, (str, int, float, bool)) and key in seen:
                    raise yaml.constructor.ConstructorError(None, None, f"duplicate key {key!r}", key_node.start_mark)
                seen.add(key)
            return super().construct_mapping(node, deep)

    Loader.add_implicit_resolver(
        "tag:yaml.org,2002:float",
        re.compile(r"^[-+]?(?:\d+\.?\d*|\.\d+)[eE][-+]?\d+$"),
        list("-+0123456789."),
    )
    return yaml, Loader


def yaml_loader() -> type:
    """The YAML loader presets are read with (YAML 1.2 floats: 2e-5 is a number), for other files of ours."""
    return _yaml()[1]


# ---- parameter files -------------------------------------------------------------------------
# A ROS 2 params file maps node names (paths, `/**` or `*` as wildcards) to `ros__parameters`;
# rcl flattens nested mappings below it with dots (`cylinder: {peak: 1}` -> `cylinder.peak`).
_ROS_KEY = "ros__parameters"
_WILDCARDS = ("**", "*")


def _ros_sections(data: Mapping[str, Any], prefix: str = "") -> list[tuple[str, Mapping[str, Any]]]:
    """(node path, ros__parameters) of every section, in file order, nested namespaces joined."""
    out: list[tuple[str, Mapping[str, Any]]] = []
    for key, value in data.items():
        path = f"{prefix}/{str(key).strip('/')}"
        if not isinstance(value, Mapping):
            raise ParameterError("params_file", str(key), "a ROS params file holds node sections (mappings) only")
        if _ROS_KEY in value:
            params = value[_ROS_KEY]
            if params is None:
                params = {}
            if not isinstance(params, Mapping):
                raise ParameterError(f"{path}.{_ROS_KEY}", params, "must be a mapping of parameter names")
            out.append((path, params))
        else:
            out.extend(_ros_sections(value, path))
    return out


def _flatten(values: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in values.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(_flatten(value, name + "."))
        else:
            out[name] = value
    return out


def _applies(section: str, node_name: str | None) -> bool:
    last = section.rstrip("/").rsplit("/", 1)[-1]
    return node_name is None or last in _WILDCARDS or last == node_name


def is_ros_form(data: Mapping[str, Any]) -> bool:
    """Whether a parsed YAML mapping is a ROS params file (node sections with ros__parameters)."""

    def has_section(value: Any) -> bool:
        return isinstance(value, Mapping) and (_ROS_KEY in value or any(has_section(v) for v in value.values()))

    return any(has_section(v) for v in data.values())


def _yaml_problem(exc: Exception) -> str:
    """One line for a YAML error (PyYAML's own text spans several)."""
    yaml, _ = _yaml()
    if isinstance(exc, yaml.MarkedYAMLError) and exc.problem_mark is not None:
        mark = exc.problem_mark
        return f"{exc.problem or exc.context} at line {mark.line + 1}, column {mark.column + 1}"
    return " ".join(str(exc).split())


def read_yaml_mapping(path: str | Path) -> Mapping[str, Any]:
    """The mapping a parameter file holds ({} if empty); ParameterError (one line) if it cannot be
    read, is not YAML or holds something else."""
    where = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise ParameterError("params_file", where, f"cannot be read ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise ParameterError("params_file", where, "is not UTF-8 text") from None
    yaml, loader = _yaml()
    try:
        data = yaml.load(text, Loader=loader)
    except yaml.YAMLError as exc:
        raise ParameterError("params_file", where, f"is not valid YAML ({_yaml_problem(exc)})") from None
    if data is None:
        return {}
    if not isinstance(data, Mapping):
        raise ParameterError("params_file", where, "must hold a mapping of parameter names")
    return data


def ros_param_sections(data: Mapping[str, Any]) -> list[tuple[str, dict[str, Any]]]:
    """(node path, flattened parameters) of each section of a ROS params file, in file order."""
    return [(name, _flatten(params)) for name, params in _ros_sections(data)]


def read_param_file(path: str | Path, node_name: str | None = None, other_keys: Iterable[str] = ()) -> dict[str, Any]:
    """The physical parameters in a YAML file (plain or ROS params-file form), types unchecked.

    A ROS params file contributes the sections that apply to `node_name` (`/**`, `*` and the
    node's own name; None: every section), merged in file order as rcl does; a file with
    sections of which none applies is an error. Every key must be a physical parameter or one
    of `other_keys` (settings of whoever else reads the file, such as the ROS nodes: left out of
    the result, see `split_param_file`); anything else raises UnknownParameterError with the
    nearest known name.
    """
    return split_param_file(path, node_name, other_keys)[0]


def split_param_file(
    path: str | Path, node_name: str | None = None, other_keys: Iterable[str] = ()
) -> tuple[dict[str, Any], dict[str, Any]]:
    """(physical parameters, values of `other_keys`) in a parameter file; see read_param_file."""
    data = read_yaml_mapping(path)
    if is_ros_form(data):
        sections = ros_param_sections(data)
        used = [params for name, params in sections if _applies(name, node_name)]
        if not used:
            raise ParameterError(
                "params_file",
                str(path),
                f"has no section for /** or {node_name} (it has {', '.join(name for name, _ in sections)})",
            )
        values: dict[str, Any] = {}
        for params in used:
            values.update(params)
    else:
        values = flatten_cylinder_keys(data)
    others = set(other_keys) | set(OPERATING_POINT_NAMES)
    known = set(PARAM_NAMES) | others
    for key, value in values.items():
        if str(key) not in known and not CYLINDER_KEY.match(str(key)):
            raise UnknownParameterError(str(key), value, known)
    physical = {k: v for k, v in values.items() if k in PARAM_NAMES or CYLINDER_KEY.match(str(k))}
    return physical, {k: v for k, v in values.items() if k not in physical}


def preset_path(name: str) -> Path:
    """Path of the preset called `name` (without .yaml)."""
    path = PRESET_DIR / f"{name}.yaml"
    if not path.is_file():
        raise ParameterError("preset", name, "unknown preset; known: " + ", ".join(list_presets()))
    return path


def operating_point(path: str | Path, node_name: str | None = None) -> dict[str, float]:
    """The operating point a parameter file states (OPERATING_POINT_SPECS keys it holds), validated."""
    values = split_param_file(path, node_name)[1]
    return {k: OPERATING_POINT_SPECS[k].check(k, values[k]) for k in OPERATING_POINT_NAMES if k in values}


def preset_operating_point(name: str = DEFAULT_PRESET) -> dict[str, float]:
    """The operating point preset `name` states, e.g. {"rpm": 1680.0} for lu2018 ({} if none)."""
    return operating_point(preset_path(name))


def list_presets() -> list[str]:
    return sorted(p.stem for p in PRESET_DIR.glob("*.yaml"))


def load_params(path: str | Path, **overrides: Any) -> PistonParams:
    """PistonParams from a YAML file, with keyword overrides applied on top."""
    values = read_param_file(path)
    values.update(overrides)
    return from_mapping(values)


@cites(SOURCE_PAPER, LU_2018)
def load_preset(name: str = DEFAULT_PRESET, **overrides: Any) -> PistonParams:
    """PistonParams of a named preset (piston_vib_core/presets/NAME.yaml).

    Parameters
    ----------
    name : str, default DEFAULT_PRESET
        The preset's name without .yaml, one of `list_presets()`: seed_127cc (the source paper's
        case), moto_127cc (the same engine with a realistic clearance and oil), lu2018 (the
        secondary model's validation case), ...
    **overrides
        Parameters applied on top of the preset's, by their canonical names (SI units), e.g.
        ``oil_temperature_c=80``.

    Returns
    -------
    PistonParams
        The validated parameters.

    Raises
    ------
    ParameterError
        An unknown preset; an unknown key (`UnknownParameterError`, naming the nearest known one);
        a value outside its range, naming the key.

    Examples
    --------
    >>> p = load_preset("seed_127cc", oil_temperature_c=80)
    >>> p.oil_temperature_c, p.clearance_m
    (80.0, 0.0005)
    """
    return load_params(preset_path(name), **overrides)


_DECIMAL = re.compile(r"^[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?$")


def parse_override(text: str) -> tuple[str, Any]:
    """'key=value' (value parsed as YAML scalar) -> (key, value).

    A number must be written in decimal (YAML 1.1 would read 0x10 as 16, 0o10 as 8, 1:30 as 90 and
    1_000 as 1000), and the value must not be empty (`null` leaves an optional parameter unset).
    """
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ParameterError("--set", text, "expected key=value")
    if not raw.strip():
        raise ParameterError(key, raw, "an empty value: give one (null leaves an optional parameter unset)")
    yaml, loader = _yaml()
    try:
        value = yaml.load(raw, Loader=loader)
    except yaml.YAMLError:
        value = raw
    if (
        isinstance(value, (int, float))
        and not isinstance(value, bool)
        and math.isfinite(value)
        and not _DECIMAL.match(raw.strip())
    ):
        raise ParameterError(key, raw.strip(), "a number in decimal notation (e.g. 16 or 1.6e1)")
    return key, value


def parse_overrides(texts: Iterable[str]) -> dict[str, Any]:
    """Several 'key=value' -> {key: value}; a key given twice is an error (not the last one winning)."""
    out: dict[str, Any] = {}
    for text in texts:
        key, value = parse_override(text)
        if key in out:
            raise ParameterError(key, value, f"given twice (--set {key}={out[key]!r} and --set {text.strip()})")
        out[key] = value
    return out
