"""The block's loads and the cylinders' torques of one sample in plain floats against the array path.

`shaking.inertia_loads_one` and `EngineCylinders.torques_one` / `outputs_one` are the live node's
single-sample path; the arrays (`inertia_loads`, `torques_n_m`, `outputs`) are the reference, held to
closed forms in test_engine_shaking.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import piston_vib_core as pv
from piston_vib_core.engine.engine_stream import EngineCylinders
from piston_vib_core.engine.shaking import OUTPUT_COLUMNS, inertia_loads, inertia_loads_one

CASES = [
    ("lu2018_i4", "squeeze", {}),
    ("moto_v2_90", "seed", {}),
    ("lu2018_i4", "secondary", {"pin_offset_m": 0.5e-3}),  # the secondary's pin offset moves the masses
    ("lu2018_i4", "squeeze", {"cylinder_3.rod_mass_kg": 0.9}),  # one cylinder of its own: two crank trains
    ("moto_v2_90", "squeeze", {"layout": "boxer", "bank_angle_deg": None}),
    ("lu2018_i4", "seed", {"cylinders": 3, "firing_order": [1, 2, 3], "crank_throw_deg": None}),  # a rocking moment
]


def engine(preset: str, model: str, changes: dict) -> EngineCylinders:
    params = pv.load_preset(preset)
    if changes:
        params = params.replace(**changes) if not any("." in k for k in changes) else _override(params, changes)
    return EngineCylinders(params, model)


def _override(params: pv.PistonParams, changes: dict) -> pv.PistonParams:
    from piston_vib_core.params import from_mapping

    return from_mapping({**params.to_dict(), **changes})


@pytest.mark.parametrize(("preset", "model", "changes"), CASES)
def test_one_sample_in_floats_equals_the_arrays(preset: str, model: str, changes: dict) -> None:
    e = engine(preset, model, changes)
    rng = np.random.default_rng(7)
    theta = rng.uniform(-4 * math.pi, 8 * math.pi, 40)
    omega = rng.uniform(20.0, 700.0, 40)
    pressures = [rng.uniform(1e4, 9e6, 40) for _ in range(e.count)]
    sides = [rng.uniform(-3e3, 3e3, 40) for _ in range(e.count)]
    force, moment = inertia_loads(e.layout, e.cranks, theta, omega)
    torques = e.torques_n_m(theta, omega, pressures)
    loads = e.outputs(theta, omega, torques, sides)
    scale_f = float(np.abs(force).max())
    scale_m = float(np.abs(moment).max())
    for i in range(theta.size):
        f1, m1 = inertia_loads_one(e.layout, e.cranks, float(theta[i]), float(omega[i]))
        np.testing.assert_allclose(f1, force[i], rtol=1e-12, atol=1e-13 * scale_f)
        np.testing.assert_allclose(m1, moment[i], rtol=1e-12, atol=1e-13 * scale_m)
        t1 = e.torques_one(float(theta[i]), float(omega[i]), [float(p[i]) for p in pressures])
        assert t1 == [float(t[i]) for t in torques]  # the scalar crank train is the arrays' bit for bit
        row = e.outputs_one(float(theta[i]), float(omega[i]), t1, [float(f[i]) for f in sides])
        want = [float(loads[name][i]) for name in OUTPUT_COLUMNS]
        np.testing.assert_allclose(row, want, rtol=1e-12, atol=1e-13 * max(scale_f, scale_m))
    assert scale_f > 10.0  # the loads compared are not all zero (the moments of some layouts are)
    if changes.get("cylinders") == 3 or "cylinder_3.rod_mass_kg" in changes:
        assert scale_m > 10.0
