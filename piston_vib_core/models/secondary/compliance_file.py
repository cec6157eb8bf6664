"""The skirt's compliance matrix as an FE tool exports it (`skirt_compliance: file`; docs/secondary.md, 4.4).

A CSV file, one row per FE node of the skirt's outer surface:

    vt_rad, z_m, c_1, c_2, ..., c_m

vt_rad the node's angle from the thrust axis (the anti-thrust pad about pi; any turn, read into
[-pi/2, 3pi/2)), z_m its distance from the skirt's top edge, and c_j [m/N] the node's radial deflection
(away from the liner: the film opens) per unit radial force pushing the skirt inwards at node j, i.e. row i
of the flexibility matrix of the unit-load cases. Lines starting with # are comments; a first line that is
not numbers is a header. The matrix must be square, finite, symmetric (Maxwell-Betti) and positive
semi-definite with a positive diagonal (it stores strain energy): anything else is a ParameterError naming
the file and what is wrong.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from ...params import ParameterError

FloatArray = NDArray[np.float64]
KEY = "skirt_compliance_file"
SYMMETRY_TOLERANCE = 1e-6  # of the largest entry: an FE export rounds its numbers, a wrong matrix is far off
DEFINITENESS_TOLERANCE = 1e-9  # of the largest eigenvalue


@dataclass(frozen=True)
class ComplianceFile:
    """The FE nodes (vt [rad] in [-pi/2, 3pi/2), z [m]) and their compliance matrix [m/N]."""

    vt_rad: FloatArray
    z_m: FloatArray
    matrix_m_per_n: FloatArray


def read_compliance_csv(path: str) -> ComplianceFile:
    """The file at `path`, checked (cached while its size and modification time stay the same).

    Raises
    ------
    ParameterError
        `skirt_compliance_file`, naming the file and what is wrong with it.
    """
    try:
        st = os.stat(path)
    except OSError as exc:
        raise ParameterError(KEY, path, f"cannot be read: {exc.strerror}") from None
    return _read(path, st.st_mtime_ns, st.st_size)


@lru_cache(maxsize=8)
def _read(path: str, mtime_ns: int, size: int) -> ComplianceFile:
    def bad(reason: str) -> ParameterError:
        return ParameterError(KEY, path, reason)

    try:
        with open(path, encoding="utf-8") as fh:
            lines = [(k, ln.strip()) for k, ln in enumerate(fh, start=1)]
    except (OSError, UnicodeDecodeError) as exc:
        raise bad(f"cannot be read: {getattr(exc, 'strerror', None) or exc}") from None
    rows: list[list[float]] = []
    header_allowed = True
    for k, line in lines:
        if not line or line.startswith("#"):
            continue
        cells = [c.strip() for c in line.split(",")]
        try:
            rows.append([float(c) for c in cells])
        except ValueError:
            if header_allowed:
                header_allowed = False
                continue
            raise bad(f"line {k} is not numbers: {line[:60]!r}") from None
        header_allowed = False
        if len(rows[-1]) != len(rows[0]):
            raise bad(f"line {k} has {len(rows[-1])} values where the first row has {len(rows[0])}")
    m = len(rows)
    if m < 3:
        raise bad(f"holds {m} node rows: at least 3 are needed (a triangle) to resample it onto the film grid")
    data = np.array(rows)
    if data.shape[1] != m + 2:
        raise bad(f"has {m} node rows of {data.shape[1]} values: each row needs vt_rad, z_m and {m} matrix entries")
    if not np.all(np.isfinite(data)):
        row = int(np.argwhere(~np.isfinite(data))[0][0])
        raise bad(f"node row {row + 1} holds a value that is not finite")
    vt = np.mod(data[:, 0] + 0.5 * math.pi, 2.0 * math.pi) - 0.5 * math.pi
    z = data[:, 1]
    c = data[:, 2:]
    scale = float(np.abs(c).max())
    diag = np.diag(c)
    if np.any(diag <= 0.0):
        k = int(np.argmax(diag <= 0.0))
        raise bad(f"node {k + 1}'s own compliance is {diag[k]:.4g} m/N: every diagonal entry must be positive")
    asym = np.abs(c - c.T)
    if asym.max() > SYMMETRY_TOLERANCE * scale:
        a, b = (int(x) for x in np.unravel_index(int(np.argmax(asym)), asym.shape))
        raise bad(
            f"is not symmetric (Maxwell-Betti): entries ({a + 1}, {b + 1}) and ({b + 1}, {a + 1}) are "
            f"{c[a, b]:.6g} and {c[b, a]:.6g} m/N"
        )
    c = 0.5 * (c + c.T)
    eig = np.linalg.eigvalsh(c)
    if eig[0] < -DEFINITENESS_TOLERANCE * eig[-1]:
        raise bad(
            f"is not positive semi-definite (smallest eigenvalue {eig[0]:.4g} m/N, largest {eig[-1]:.4g}): a "
            "compliance matrix stores strain energy"
        )
    keys = np.round(np.column_stack([vt, z]) * 1e9)
    if np.unique(keys, axis=0).shape[0] != m:
        raise bad("names one node position twice")
    return ComplianceFile(vt, z, c)


def write_compliance_csv(path: str, vt_rad: FloatArray, z_m: FloatArray, matrix_m_per_n: FloatArray) -> None:
    """Write nodes and a matrix in the layout `read_compliance_csv` reads (tests, examples)."""
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("vt_rad,z_m," + ",".join(f"c_{j + 1}" for j in range(len(vt_rad))) + "\n")
        for i in range(len(vt_rad)):
            fh.write(",".join(f"{x:.17g}" for x in (vt_rad[i], z_m[i], *matrix_m_per_n[i])) + "\n")
