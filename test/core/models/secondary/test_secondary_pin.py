"""Pin friction in the `secondary` model (docs/secondary.md sections 3 and 7): a moment mu_pin |F_pin| r_pin
against the piston's rotation relative to the rod, in the tilt equation and in the friction loss.

Short moto_127cc windows on a coarse film grid (the pin friction is under test, the film has its own tests).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from test_secondary_common import engine_samples

from piston_vib_core.models.secondary.presets import moto_127cc_params, moto_127cc_pressure_model
from piston_vib_core.models.secondary.stream import EXTRA_KEYS, STEP_OUTPUTS, SecondaryStream

MOTO_P = moto_127cc_pressure_model().pressure_pa
SMALL_GRID = {"grid_circumferential": 9, "grid_axial": 13}
MU = 0.05


def _run(chunk: int, degrees: float = 740.0, step: float = 2.0, **changes: Any) -> tuple[dict, list, list]:
    p = moto_127cc_params(**SMALL_GRID, **changes)
    e = engine_samples(3000.0, degrees, step, MOTO_P, start_deg=-360.0)
    s = SecondaryStream(p)
    n = e["t"].size
    outs = []
    events = []
    for i in range(0, n, chunk):
        j = min(n, i + chunk)
        outs.append(s.process(e["t"][i:j], e["theta"][i:j], np.zeros(j - i), e["omega"][i:j], e["pressure"][i:j]))
        events += s.pop_events()
    res = {k: np.concatenate([o.extra[k] for o in outs]) for k in EXTRA_KEYS}
    res["t_s"] = np.concatenate([o.t_s for o in outs])
    return res, events, s.pop_cycle_summaries()


@pytest.mark.slow
def test_no_pin_friction_is_the_frictionless_pin_whatever_the_radius() -> None:
    a, ev_a, _ = _run(10**6, degrees=200.0, pin_radius_m=0.005)
    b, ev_b, _ = _run(10**6, degrees=200.0, pin_radius_m=0.02)
    for k, v in a.items():
        np.testing.assert_array_equal(b[k], v, err_msg=k)
    assert np.all(a["M_pin_N_m"] == 0.0) and np.all(a["P_friction_pin_W"] == 0.0)
    assert ev_a == ev_b


@pytest.mark.slow
def test_pin_friction_opposes_the_relative_rotation_changes_the_tilt_and_is_a_loss() -> None:
    # 0.5 deg samples: every integrator point is a sample, so the tracker's trapezoid is the samples'
    ref, _, (ref_block,) = _run(10**6, step=0.5)
    out, _, (block,) = _run(10**6, step=0.5, pin_friction_coefficient=MU)
    rel = out["tilt_rate_rad_per_s"] - out["rod_angle_rate_rad_per_s"]
    m = out["M_pin_N_m"]
    assert np.all(m * rel <= 0.0) and np.abs(m).max() > 0.5  # against the rotation of the piston on the rod
    np.testing.assert_array_equal(out["P_friction_pin_W"], -m * rel)
    # bounded by mu |F_pin| r_pin with |F_pin| the rod force; the skirt friction's share is left out of it
    rod_force = np.abs(out["F_pin_N"] + out["F_friction_N"]) * np.sqrt(1.0 + out["tan_phi"] ** 2)
    assert np.all(np.abs(m) <= MU * 0.007 * rod_force * (1 + 1e-9) + 1e-9)
    # the cycle's loss: the trapezoid of its samples' power, counted in friction_loss_j and the FMEP
    t = out["t_s"]
    in_cycle = t < block["end_t_s"] - 1e-12  # the block's samples, -360 .. 359.5 deg
    last = int(np.flatnonzero(in_cycle)[-1]) + 1  # the interval from the cycle's last sample counts in it
    w_pin = float(np.trapezoid(out["P_friction_pin_W"][: last + 1], t[: last + 1]))
    assert block["friction_loss_pin_j"] == pytest.approx(w_pin, rel=1e-9) and w_pin > 0.1
    total = block["friction_loss_viscous_j"] + block["friction_loss_boundary_j"] + block["friction_loss_pin_j"]
    assert block["friction_loss_j"] == pytest.approx(total, rel=1e-12)
    assert block["fmep_pa"] == pytest.approx(
        block["friction_loss_j"] / ref_block["friction_loss_j"] * ref_block["fmep_pa"]
    )
    assert ref_block["friction_loss_pin_j"] == 0.0
    # it moves the tilt: the piston is dragged along by the rod near firing TDC
    near_tdc = np.abs(out["crank_angle_deg"] - 10.0) < 1.5
    assert np.max(np.abs(out["tilt_rad"][near_tdc] - ref["tilt_rad"][near_tdc])) > 1e-4


@pytest.mark.slow
def test_pin_friction_is_chunk_invariant_and_step_gives_process() -> None:
    whole, ev, _ = _run(10**6, degrees=300.0, pin_friction_coefficient=MU)
    for chunk in (1, 13):
        part, ev_p, _ = _run(chunk, degrees=300.0, pin_friction_coefficient=MU)
        for k, v in whole.items():
            np.testing.assert_array_equal(part[k], v, err_msg=f"{k} with chunks of {chunk}")
        assert ev_p == ev
    p = moto_127cc_params(**SMALL_GRID, pin_friction_coefficient=MU)
    e = engine_samples(3000.0, 1080.0, 10.0, MOTO_P, start_deg=-360.0)  # 10 deg: virtual points
    a, b = SecondaryStream(p), SecondaryStream(p)
    full = b.process(e["t"], e["theta"], np.zeros(e["t"].size), e["omega"], e["pressure"])
    for i in range(e["t"].size):
        r = a.step(float(e["t"][i]), float(e["theta"][i]), 0.0, float(e["omega"][i]), float(e["pressure"][i]))
        o = (full.fx_n, full.fy_n, full.x_m, full.y_m, full.vx_m_per_s, full.vy_m_per_s)
        assert r == tuple(float(x[i]) for x in o), i
        assert a.last_outputs == tuple(float(full.extra[k][i]) for k in STEP_OUTPUTS), i
    (ba, *_), (bb, *_) = a.pop_cycle_summaries(), b.pop_cycle_summaries()  # the first cycle's blocks
    assert bb["friction_loss_pin_j"] > 0.0
    assert ba["friction_loss_pin_j"] == pytest.approx(bb["friction_loss_pin_j"], rel=1e-12)  # summation order
    assert ba["crossings"] == bb["crossings"] and ba["slap_events"] == bb["slap_events"]
    assert math.isfinite(ba["fmep_pa"])


@pytest.mark.slow
def test_energy_balance_over_a_converged_cycle_with_pin_friction() -> None:
    """Case (d) with the pin moment's work M_pin beta': sum W_i = 0 within 1e-3 sum |W_i| over a periodic
    cycle (the pin moment's work on the tilt has no fixed sign: the rod's rotation drags the piston), so the
    balance checks that the moment integrated is the moment recorded."""
    from piston_vib_core.models.secondary.periodic import periodic_steady_state_secondary

    p = moto_127cc_params(**SMALL_GRID, pin_friction_coefficient=MU)
    res = periodic_steady_state_secondary(p, 3000.0, MOTO_P, 720)
    assert res.converged
    s = res.samples
    t, ve, vb = s["t_s"], s["e_pin_rate_m_per_s"], s["tilt_rate_rad_per_s"]
    powers = {
        "drive": s["F_drive_N"] * ve + s["M_drive_N_m"] * vb,
        "film": s["F_film_N"] * ve + s["M_film_N_m"] * vb,
        "contact": s["F_contact_N"] * ve + s["M_contact_N_m"] * vb,
        "friction": -s["tan_phi"] * s["F_friction_N"] * ve + s["M_friction_N_m"] * vb,
        "pin": s["M_pin_N_m"] * vb,
    }
    w = {k: float(np.trapezoid(v, t)) for k, v in powers.items()}
    total = sum(abs(v) for v in w.values())
    assert abs(w["pin"]) > 1e-2 * total  # a term the balance sees
    assert abs(sum(w.values())) < 1e-3 * total, w
