"""One exception tree: every exception class of both packages derives from PistonVibError, one name each."""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import subprocess
import sys
from types import ModuleType

import pytest

import piston_vib_core
import piston_vib_ros
from piston_vib_core.errors import PistonVibError, PistonVibWarning

# Outside the tree on purpose: SIGTERM as an abort, a BaseException like KeyboardInterrupt (an
# `except Exception` clean-up must not take it for a failure it can handle).
SIGNALS = {"piston_vib_ros.commands.Terminated"}
# Not imported: `python -m piston_vib_ros` runs the command line.
NOT_IMPORTED = {"piston_vib_ros.__main__"}


def _modules() -> list[ModuleType]:
    out = []
    for package in (piston_vib_core, piston_vib_ros):
        out.append(package)
        for info in pkgutil.walk_packages(package.__path__, package.__name__ + "."):
            if info.name not in NOT_IMPORTED:
                out.append(importlib.import_module(info.name))
    return out


def _exception_classes() -> dict[str, type[BaseException]]:
    """qualified name -> class, for every exception (and warning) class the packages define."""
    found: dict[str, type[BaseException]] = {}
    for module in _modules():
        for _, obj in inspect.getmembers(module, inspect.isclass):
            if issubclass(obj, BaseException) and obj.__module__ == module.__name__:
                found[f"{obj.__module__}.{obj.__qualname__}"] = obj
    return found


def test_the_walk_finds_the_known_classes() -> None:
    names = set(_exception_classes())
    # a sample from each package and sub-package: the walk is not silently empty
    for name in (
        "piston_vib_core.params.ParameterError",
        "piston_vib_core.time_domain.SteadyStateWarning",
        "piston_vib_core.models.secondary.periodic.SecondarySteadyStateWarning",
        "piston_vib_ros.bag.reader.BagError",
        "piston_vib_ros.nodes.stop_signals.StopInterrupt",
        "piston_vib_ros.sweep.spec.SpecError",
        "piston_vib_ros.commands.CommandError",
        "piston_vib_ros.commands.Terminated",
    ):
        assert name in names
    assert len(names) >= 30, sorted(names)


def test_every_exception_class_derives_from_the_root() -> None:
    outside = {
        name
        for name, cls in _exception_classes().items()
        if not issubclass(cls, PistonVibError) and name not in SIGNALS
    }
    assert not outside, f"not derived from PistonVibError: {sorted(outside)}"
    for name in SIGNALS:
        cls = _exception_classes()[name]
        assert issubclass(cls, BaseException) and not issubclass(cls, Exception), name


def test_warnings_derive_from_the_warning_root() -> None:
    warnings = {n: c for n, c in _exception_classes().items() if issubclass(c, Warning)}
    assert warnings
    for name, cls in warnings.items():
        assert issubclass(cls, PistonVibWarning), name


def test_one_name_per_class() -> None:
    by_name: dict[str, list[str]] = {}
    for qualified, cls in _exception_classes().items():
        by_name.setdefault(cls.__name__, []).append(qualified)
    repeated = {name: where for name, where in by_name.items() if len(where) > 1}
    assert not repeated, repeated


@pytest.mark.parametrize(
    ("qualified", "builtin"),
    [
        ("piston_vib_core.params.ParameterError", ValueError),
        ("piston_vib_core.params.UnknownParameterError", ValueError),
        ("piston_vib_ros.bag.cdr.CdrError", ValueError),
        ("piston_vib_ros.sweep.spec.SpecError", ValueError),
        ("piston_vib_ros.nodes.graph_io.UnknownType", LookupError),
        ("piston_vib_core.time_domain.SteadyStateWarning", UserWarning),
        ("piston_vib_core.models.secondary.periodic.SecondarySteadyStateWarning", RuntimeWarning),
    ],
)
def test_builtin_bases_kept(qualified: str, builtin: type[BaseException]) -> None:
    assert issubclass(_exception_classes()[qualified], builtin)


def test_a_parameter_error_is_caught_by_the_root_and_as_value_error() -> None:
    for catch in (PistonVibError, ValueError):
        with pytest.raises(catch):
            piston_vib_core.from_mapping({"no_such_parameter": 1.0})


def test_the_root_costs_no_numpy(subprocess_env: dict[str, str]) -> None:
    """The command line and the nodes' signal handling import the root before anything else."""
    code = (
        "import sys; import piston_vib_ros.cli, piston_vib_ros.nodes.stop_signals; "
        "print(sorted(m for m in ('numpy', 'scipy', 'numba') if m in sys.modules))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True, env=subprocess_env
    )
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


def test_public_names_resolve_and_solve_stays_the_function(subprocess_env: dict[str, str]) -> None:
    """The names load on first use; importing the submodule `solve` first leaves `solve` the function."""
    code = (
        "import types, piston_vib_core as pv, piston_vib_core.solve; "
        "assert callable(pv.solve) and not isinstance(pv.solve, types.ModuleType), pv.solve; "
        "from piston_vib_core import solve; assert solve is pv.solve; "
        "assert all(getattr(pv, n) is not None for n in pv.__all__); "
        "assert set(pv.__all__) <= set(dir(pv)); print('OK')"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False, env=subprocess_env
    )
    assert out.returncode == 0 and out.stdout.strip() == "OK", out.stderr
