"""The core's public API documents itself (numpydoc): parameters with units and shapes, returns, references."""

from __future__ import annotations

import dataclasses
import inspect
import pydoc
import re
from collections.abc import Callable
from typing import Any

import pytest

import piston_vib_core as pv
from piston_vib_core.docstrings import LU_2018, SOURCE_PAPER
from piston_vib_core.models.secondary.stream import SecondaryStream
from piston_vib_core.models.seed import SeedStream
from piston_vib_core.models.squeeze import SqueezeStream

# The callables issue 21 names: the entry points, every stream's `process`, the parameters, the linear solvers.
FUNCTIONS: dict[str, Callable[..., Any]] = {
    "solve": pv.solve,
    "make_stream": pv.make_stream,
    "load_preset": pv.load_preset,
    "PistonStream.process": pv.PistonStream.process,
    "SeedStream.process": SeedStream.process,
    "SqueezeStream.process": SqueezeStream.process,
    "SecondaryStream.process": SecondaryStream.process,
    "StreamingSolver.process": pv.StreamingSolver.process,
    "simulate": pv.simulate,
    "transition_matrix": pv.transition_matrix,
    "fourier_coefficients": pv.fourier_coefficients,
    "fourier_response": pv.fourier_response,
    "periodic_response": pv.periodic_response,
    "periodic_steady_state": pv.periodic_steady_state,
}
CLASSES: dict[str, type] = {
    "PistonParams": pv.PistonParams,
    "SecondOrderSystem": pv.SecondOrderSystem,
    "StreamingSolver": pv.StreamingSolver,
    "HarmonicPiece": pv.HarmonicPiece,
    "PiecewiseHarmonicForce": pv.PiecewiseHarmonicForce,
}
# These cite the papers in full.
CITING = ("solve", "make_stream", "load_preset", "PistonParams", "SeedStream.process", "SqueezeStream.process")


def _sections(doc: str) -> dict[str, str]:
    """numpydoc section title -> its body (a title line followed by a line of dashes as long)."""
    lines = inspect.cleandoc(doc).splitlines()
    out: dict[str, list[str]] = {}
    current = None
    for i, line in enumerate(lines):
        nxt = lines[i + 1] if i + 1 < len(lines) else ""
        if line.strip() and set(nxt.strip()) == {"-"} and len(nxt.strip()) == len(line.strip()):
            current = line.strip()
            out[current] = []
        elif current is not None and set(line.strip()) != {"-"}:
            out[current].append(line)
    return {k: "\n".join(v) for k, v in out.items()}


def _documented_names(parameters: str) -> list[str]:
    """The names a Parameters section documents ("name : type" lines, "**options" lines)."""
    return [m.group(1) for m in re.finditer(r"^(\*{0,2}\w+)(?: :|$)", parameters, re.M)]


def _signature_names(obj: Callable[..., Any]) -> list[str]:
    out = []
    for p in inspect.signature(obj).parameters.values():
        if p.name == "self":
            continue
        out.append({p.VAR_KEYWORD: "**", p.VAR_POSITIONAL: "*"}.get(p.kind, "") + p.name)
    return out


def _flat(text: str) -> str:
    return " ".join(text.split())


@pytest.mark.parametrize("name", sorted(FUNCTIONS))
def test_function_documents_parameters_and_returns(name: str) -> None:
    obj = FUNCTIONS[name]
    sections = _sections(obj.__doc__ or "")
    assert "Parameters" in sections and "Returns" in sections, (name, sorted(sections))
    assert _documented_names(sections["Parameters"]) == _signature_names(obj), name
    assert sections["Returns"].strip(), name


@pytest.mark.parametrize("name", sorted(CLASSES))
def test_class_documents_its_parameters(name: str) -> None:
    cls = CLASSES[name]
    sections = _sections(cls.__doc__ or "")
    assert "Parameters" in sections, (name, sorted(sections))
    assert _documented_names(sections["Parameters"]) == _signature_names(cls), name


def test_every_parameter_field_has_its_unit_and_default() -> None:
    """PistonParams' Parameters come from PARAM_SPECS: each field with its default and allowed values."""
    body = _sections(pv.PistonParams.__doc__ or "")["Parameters"]
    # The one field that is no parameter of its own (per-cylinder values of the others) is documented too.
    outside = [f.name for f in dataclasses.fields(pv.PistonParams) if f.name not in pv.PARAM_SPECS]
    assert outside == ["cylinder_overrides"]
    assert re.search(r"^cylinder_overrides : [^\n]*, default \(\)\n.*cylinder_K\.NAME", body, re.M)
    for f in dataclasses.fields(pv.PistonParams):
        if f.name not in pv.PARAM_SPECS:
            continue
        spec = pv.PARAM_SPECS[f.name]
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[misc]
        match = re.search(rf"^{f.name} : [^\n]*, default ([^\n]+)\n(.+)$", body, re.M)
        assert match, f.name
        assert match.group(1) == repr(default), f.name
        assert spec.allowed() in match.group(2), f.name
        if spec.unit:
            assert f"[{spec.unit}]" in match.group(2), f.name


@pytest.mark.parametrize("name", CITING)
def test_references_name_the_paper_in_full(name: str) -> None:
    obj = FUNCTIONS.get(name) or CLASSES[name]
    refs = _flat(_sections(obj.__doc__ or "")["References"])
    assert _flat(SOURCE_PAPER) in refs, name


def test_the_secondary_model_cites_its_validation_case() -> None:
    assert _flat(LU_2018) in _flat(_sections(SecondaryStream.process.__doc__ or "")["References"])
    assert _flat(LU_2018) in _flat(_sections(pv.make_stream.__doc__ or "")["References"])


def test_pydoc_reads_as_a_reference() -> None:
    """`python -m pydoc piston_vib_core`: every public name, with the numpydoc sections of the entry points."""
    text = pydoc.render_doc(pv, renderer=pydoc.plaintext)
    for name in pv.__all__:
        assert name in text, name
    assert "__getattr__" not in text  # the lazy loading is not part of the reference
    solve_doc = text[text.index("solve(params") :]
    assert "Parameters" in solve_doc[:4000] and "Returns" in solve_doc[:6000]


def test_each_paper_is_written_once() -> None:
    """The citations are assembled from docstrings.py (`cites`), not copied into each docstring."""
    from pathlib import Path

    root = Path(pv.__file__).parent
    for paper in (SOURCE_PAPER, LU_2018):
        words = " ".join(paper.split()[3:9])  # a run of words from inside the citation
        holders = [p.relative_to(root).as_posix() for p in root.rglob("*.py") if words in _flat(p.read_text())]
        assert holders == ["docstrings.py"], (words, holders)
