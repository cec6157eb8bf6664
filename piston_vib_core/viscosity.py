"""Engine-oil dynamic viscosity against temperature (Vogel equation).

mu(T) = A * exp(B / (T + C)) in Pa s, T in deg C. Each grade's (A, B, C) is fitted through
three points: SAE 30 through the Seireg-Dandage table as given in PHYSICS.md section 4
(40 C 90.3 mPa s, 100 C 8.16, 150 C 2.99); the others through typical catalogue values for the
grade (dynamic viscosity at 40 C and 100 C from the kinematic viscosity and density, and a
low-shear value at 150 C). They describe a representative oil of the grade, not a product.
The fits are trustworthy between about 20 and 150 C; down to -20 C and up to 200 C they are
an extrapolation, and outside that range we refuse.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

TEMPERATURE_MIN_C = -20.0
TEMPERATURE_MAX_C = 200.0


@dataclass(frozen=True)
class VogelFit:
    """mu(T) = a_pa_s * exp(b_c / (T + c_c)); `points` are the (T [C], mu [mPa s]) it passes."""

    a_pa_s: float
    b_c: float
    c_c: float
    points: tuple[tuple[float, float], ...]

    def viscosity_pa_s(self, temperature_c: ArrayLike) -> NDArray[np.float64]:
        t = np.asarray(temperature_c, dtype=float)
        return np.asarray(self.a_pa_s * np.exp(self.b_c / (t + self.c_c)))


OIL_GRADES: dict[str, VogelFit] = {
    "SAE30": VogelFit(9.72e-5, 755.6, 70.56, ((40.0, 90.3), (100.0, 8.16), (150.0, 2.99))),
    "SAE40": VogelFit(5.97890e-5, 1009.560, 91.6422, ((40.0, 128.0), (100.0, 11.6), (150.0, 3.9))),
    "SAE5W30": VogelFit(5.50849e-6, 2298.303, 211.1063, ((40.0, 52.0), (100.0, 8.9), (150.0, 3.2))),
    "SAE10W40": VogelFit(4.69936e-6, 2345.796, 199.0090, ((40.0, 86.0), (100.0, 12.0), (150.0, 3.9))),
    "SAE20W50": VogelFit(2.38491e-5, 1497.510, 131.2097, ((40.0, 150.0), (100.0, 15.5), (150.0, 4.9))),
}


def normalize_grade(grade: str) -> str:
    """'SAE 30', 'sae30', '10w-40' -> the key used in OIL_GRADES (raises KeyError if unknown)."""
    key = grade.upper().replace(" ", "").replace("-", "")
    if not key.startswith("SAE"):
        key = "SAE" + key
    if key not in OIL_GRADES:
        raise KeyError(f"unknown oil grade {grade!r}; known: {', '.join(sorted(OIL_GRADES))}")
    return key


def oil_viscosity_pa_s(grade: str, temperature_c: float) -> float:
    """Dynamic viscosity [Pa s] of `grade` at `temperature_c` [deg C].

    >>> round(oil_viscosity_pa_s("SAE30", 40.0) * 1e3, 1)
    90.3
    """
    t = float(temperature_c)
    if not (TEMPERATURE_MIN_C <= t <= TEMPERATURE_MAX_C) or math.isnan(t):
        raise ValueError(
            f"oil temperature {t} C is outside the viscosity fit's range [{TEMPERATURE_MIN_C}, {TEMPERATURE_MAX_C}] C"
        )
    return float(OIL_GRADES[normalize_grade(grade)].viscosity_pa_s(t))
