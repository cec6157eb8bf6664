"""`EngineStream.step` (one sample in plain floats, an FMU's path) against `EngineStream.process` (the reference).

Two engines fed the same crank samples, one sample per call; measured pressures for some cylinders, the
model for the others; for `secondary` also the per-sample outputs each cylinder's `step` leaves.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import piston_vib_core as pv
from piston_vib_core.engine.engine_stream import EngineStream
from piston_vib_core.engine.shaking import OUTPUT_COLUMNS

SECONDARY_COARSE = {"grid_circumferential": 5, "grid_axial": 7, "film_solver": "direct"}
CASES = [
    ("lu2018_i4", "squeeze", {}),
    ("lu2018_i4", "seed", {}),
    pytest.param("moto_v2_90", "secondary", SECONDARY_COARSE, marks=pytest.mark.slow),  # 9 s
]
NAMES = ("fx_n", "fy_n", "x_m", "y_m", "vx_m_per_s", "vy_m_per_s")


def _crank(n: int, step_deg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    w = 2 * math.pi * 1680.0 / 60
    t = np.arange(n) * math.radians(step_deg) / w
    omega = w * (1 + 0.02 * np.sin(2 * t * w))  # not constant: the speed is read sample by sample
    return t, np.cumsum(omega) * (t[1] - t[0]), omega


@pytest.mark.parametrize(("preset", "model", "changes"), CASES)
def test_step_equals_process_sample_by_sample(preset: str, model: str, changes: dict) -> None:
    params = pv.load_preset(preset, **changes)
    n = 240 if model != "secondary" else 150
    t, theta, omega = _crank(n, 6.0 if model != "secondary" else 10.0)
    reference = EngineStream(params, model)
    measured = [None] * params.cylinders
    probe = EngineStream(params, model).cylinders.model_pressures_pa(theta)
    measured[1] = 1.2 * probe[1]  # cylinder 2 measured at 1.2 x its model, the others modelled
    want = reference.process(t, theta, np.zeros(n), omega, measured)
    engine = EngineStream(params, model)
    got = []
    last = []
    for i in range(n):
        pressures = [None if m is None else float(m[i]) for m in measured]
        got.append(engine.step(float(t[i]), float(theta[i]), float(omega[i]), pressures))
        last.append([s.last_outputs for s in engine.streams] if model == "secondary" else [])
    for c in range(params.cylinders):
        for j, name in enumerate(NAMES):
            ref = getattr(want.cylinders[c], name)
            assert np.abs(ref).max() > 0, name  # a real response
            np.testing.assert_allclose(
                [g.cylinders[c][j] for g in got], ref, rtol=0, atol=1e-12 * np.abs(ref).max(),
                err_msg=f"cylinder {c + 1} {name}",
            )  # fmt: skip
        np.testing.assert_allclose([g.pressure_pa[c] for g in got], want.pressure_pa[c], rtol=1e-15)
        np.testing.assert_allclose([g.torque_n_m[c] for g in got], want.torque_n_m[c], rtol=1e-12, atol=1e-9)
    for j, name in enumerate(OUTPUT_COLUMNS):
        ref = want.engine[name]
        np.testing.assert_allclose([g.engine[j] for g in got], ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max(),
                                   err_msg=name)  # fmt: skip
    assert np.abs(want.engine["T_reaction_N_m"]).max() > 1.0  # loaded: the pressures reached the torques
    if model == "secondary":  # each cylinder's per-sample row, as process has it in its extra outputs
        from piston_vib_core.models.secondary.stream import STEP_OUTPUTS

        compared = [name for name in STEP_OUTPUTS if name in want.cylinders[0].extra]
        assert {"e_top_m", "tilt_rad", "F_film_N"} <= set(compared)
        for c in range(params.cylinders):
            for name in compared:
                ref = want.cylinders[c].extra[name]
                got_c = [row[c][STEP_OUTPUTS.index(name)] for row in last]
                scale = max(float(np.abs(ref).max()), 1e-300)
                np.testing.assert_allclose(got_c, ref, rtol=0, atol=1e-12 * scale, err_msg=f"cylinder {c + 1} {name}")


def test_a_bad_sample_is_refused_before_any_cylinder_runs() -> None:
    params = pv.load_preset("lu2018_i4")
    engine = EngineStream(params, "squeeze")
    w = 176.0
    engine.step(0.001, w * 0.001, w)
    before = [s.last_time_s for s in engine.streams]
    with pytest.raises(ValueError, match=r"cylinder 3: pressure_pa nan is NaN or Inf"):
        engine.step(0.002, w * 0.002, w, [None, None, math.nan, None])
    with pytest.raises(ValueError, match=r"before the previous sample"):
        engine.step(0.0005, w * 0.0005, w)
    with pytest.raises(ValueError, match=r"omega_rad_s"):
        engine.step(0.002, w * 0.002, math.inf)
    with pytest.raises(ValueError, match=r"3 entries for 4 cylinders"):
        engine.step(0.002, w * 0.002, w, [None, None, None])
    assert [s.last_time_s for s in engine.streams] == before  # no cylinder ran ahead
    engine.step(0.002, w * 0.002, w)  # and the stream goes on
    assert [s.last_time_s for s in engine.streams] == [0.002] * 4
