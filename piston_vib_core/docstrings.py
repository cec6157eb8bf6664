"""The papers the core cites and the docstring every stream's `process` shares (one text in one place).

Imports nothing of the package, so every module can use it.
"""

from __future__ import annotations

import textwrap
from collections.abc import Callable
from typing import TypeVar

_Documented = TypeVar("_Documented")

# The seed model's source (README.md, "The `seed` model"); "the source" in the code and docs is this paper.
SOURCE_PAPER = (
    '"Modeling, design and analysis of automotive engine piston lubrication and damping system": a 127 cc '
    "motorcycle piston as two uncoupled linear oscillators, lateral and along the bore, with squeeze-film "
    "damping from SAE 30 oil and a work-energy stiffness, solved by Fourier series (its eqs 1-35, Tables 1-3, "
    "Figs. 13 and 14)."
)
# The secondary model's validation case (docs/secondary.md, section 9; config/lu2018.yaml).
LU_2018 = (
    'Lu, Y.J., Li, S., Wang, P., Liu, C., Zhang, Y., Mueller, N. (2018), "The analysis of secondary motion '
    'and lubrication performance of piston considering the piston skirt profile", Shock and Vibration 2018, '
    "3240469."
)

_PROCESS = """{summary}

State carries across calls: a stream fed one sample at a time, or arrays of any size, gives the same
outputs. Every input is checked before any state changes.

Parameters
----------
t_s : array_like, shape (n,)
    Sample times [s], non-decreasing, not before the previous call's last sample.
theta_rad : array_like, shape (n,)
    Crank angle [rad], 0 at TDC; wrapped to [0, 2 pi) or unwrapped.
torque_n_m : array_like, shape (n,)
    Crank torque [N m] (the excitation when `pressure_pa` is None).
omega_rad_s : array_like, shape (n,), optional
    Crank speed [rad/s]; None: derived from `theta_rad` and `t_s`.
pressure_pa : array_like, shape (n,), optional
    Cylinder pressure [Pa]; when given, the forces come from it instead of from the torque.

Returns
-------
StreamOutput
    Arrays of shape (n,): `t_s` [s], `fx_n` and `fy_n` [N] (lateral and axial force), `x_m` and `y_m`
    [m], `vx_m_per_s` and `vy_m_per_s` [m/s]; `extra`: {extra}

Raises
------
ValueError
    Inputs of unequal length or not one-dimensional, a NaN or Inf, a value beyond what an engine gives
    (`core_types.INPUT_LIMITS`), or times going backwards.

{references}
"""


def references_section(*papers: str) -> str:
    """A numpydoc References section citing `papers` ([1], [2], ... in that order), unindented."""
    lines = ["References", "----------"]
    for number, paper in enumerate(papers, 1):
        first, *rest = textwrap.wrap(paper, 92)
        lines.append(f".. [{number}] {first}")
        lines.extend("       " + line for line in rest)
    return "\n".join(lines)


def cites(*papers: str) -> Callable[[_Documented], _Documented]:
    """Decorator: adds the References section citing `papers` to the object's docstring (numpydoc's
    place: before Examples, else at the end)."""

    def add(obj: _Documented) -> _Documented:
        doc = (obj.__doc__ or "").rstrip()
        body = [line for line in doc.expandtabs().splitlines()[1:] if line.strip()]
        pad = " " * min((len(line) - len(line.lstrip()) for line in body), default=0)
        section = textwrap.indent(references_section(*papers), pad)
        examples = f"\n{pad}Examples\n{pad}--------\n"
        if examples in doc:
            before, after = doc.split(examples, 1)
            obj.__doc__ = f"{before.rstrip()}\n\n{section}\n{examples}{after}\n{pad}"
        else:
            obj.__doc__ = f"{doc}\n\n{section}\n{pad}"
        return obj

    return add


def stream_process_doc(summary: str, extra: str, papers: tuple[str, ...] = (SOURCE_PAPER,)) -> str:
    """The numpydoc docstring of a stream's `process`: its one-line `summary`, its `extra` outputs."""
    return _PROCESS.format(summary=summary, extra=extra, references=references_section(*papers))
