"""engine/engine_stream.py: every cylinder of an engine streamed from one crank, and the block's loads.

The expected values come from single-cylinder streams fed by hand (the throws and firing phases of
an inline-4 written out below, not read from the layout) and from the offline engine solve.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import piston_vib_core as pv
from piston_vib_core.engine.engine_stream import EngineStream
from piston_vib_core.engine.excitation import CrankMotion, EngineExcitation
from piston_vib_core.stream import make_stream

RPM = 1680.0
W = 2 * math.pi * RPM / 60
# lu2018_i4: flat crank, throws 0, 180, 180, 0, firing 1-3-4-2 every 180 deg
CRANK_OFFSET_DEG = (0.0, 180.0, 180.0, 0.0)
FIRING_PHASE_DEG = (0.0, 540.0, 180.0, 360.0)


def crank(n: int, step_deg: float = 2.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.arange(n) * math.radians(step_deg) / W
    return t, W * t, np.full(n, W)


def test_one_cylinder_through_the_engine_path_equals_the_single_stream_bit_for_bit() -> None:
    params = pv.load_preset("lu2018")
    t, theta, omega = crank(400)
    for model in ("seed", "squeeze"):
        engine = EngineStream(params, model).process(t, theta, np.zeros_like(t), omega)
        exc = EngineExcitation(params, CrankMotion(rpm=RPM)).at(t)  # what a single cylinder's bench gives
        single = make_stream(params, model).process(t, theta, exc.torque_n_m, omega, exc.pressure_pa)
        got = engine.cylinders[0]
        for name in ("fx_n", "fy_n", "x_m", "y_m", "vx_m_per_s", "vy_m_per_s"):
            np.testing.assert_array_equal(getattr(got, name), getattr(single, name), err_msg=f"{model} {name}")
        np.testing.assert_array_equal(engine.engine["F_side_sum_N"], single.fx_n)


def test_each_cylinder_runs_on_its_own_crank_angle_and_phased_pressure() -> None:
    params = pv.load_preset("lu2018_i4")
    t, theta, omega = crank(720)
    out = EngineStream(params, "squeeze").process(t, theta, np.zeros_like(t), omega)
    single_params = pv.load_preset("lu2018")  # the preset's cylinder, alone
    for c in range(1, 5):
        psi_c = theta - math.radians(FIRING_PHASE_DEG[c - 1])  # its angle from its own firing TDC
        # ... which is its crank angle from its own TDC, modulo one revolution
        theta_c = theta + math.radians(CRANK_OFFSET_DEG[c - 1])
        np.testing.assert_allclose(np.cos(psi_c), np.cos(theta_c), atol=1e-12)
        np.testing.assert_allclose(np.sin(psi_c), np.sin(theta_c), atol=1e-12)
        delay_s = math.radians(FIRING_PHASE_DEG[c - 1]) / W  # fires this long after cylinder 1
        pressure = EngineExcitation(single_params, CrankMotion(rpm=RPM)).at(t - delay_s).pressure_pa
        np.testing.assert_allclose(out.pressure_pa[c - 1], pressure, rtol=1e-12)
        torque = EngineExcitation(single_params, CrankMotion(rpm=RPM)).at(t - delay_s).torque_n_m
        np.testing.assert_allclose(out.torque_n_m[c - 1], torque, rtol=1e-9, atol=1e-9 * np.abs(torque).max())
        ref = make_stream(single_params, "squeeze").process(t, psi_c, torque, omega, pressure)
        np.testing.assert_allclose(out.cylinders[c - 1].x_m, ref.x_m, rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(out.cylinders[c - 1].fx_n, ref.fx_n, rtol=1e-9, atol=1e-6)
    # the cylinders are not copies: each fires at its own time
    peaks = [float(theta[np.argmax(p)]) % (4 * math.pi) for p in out.pressure_pa]
    assert sorted(round(math.degrees(p) / 180) for p in peaks) == [0, 1, 2, 3]


def test_reaction_torque_is_minus_the_sum_of_the_cylinders_crank_torques_at_every_sample() -> None:
    params = pv.load_preset("lu2018_i4")
    t, theta, omega = crank(360)
    out = EngineStream(params, "seed").process(t, theta, np.zeros_like(t), omega)
    excitation = EngineExcitation(pv.load_preset("lu2018"), CrankMotion(rpm=RPM))
    total = np.zeros_like(t)
    for c in range(1, 5):  # each cylinder's torque is its single's, FIRING_PHASE later
        torque = excitation.at(t - math.radians(FIRING_PHASE_DEG[c - 1]) / W).torque_n_m
        np.testing.assert_allclose(out.torque_n_m[c - 1], torque, rtol=1e-9, atol=1e-9 * np.abs(torque).max())
        total += torque
    np.testing.assert_allclose(out.engine["T_reaction_N_m"], -total, rtol=1e-9, atol=1e-9 * np.abs(total).max())
    np.testing.assert_allclose(out.engine["F_side_sum_N"], np.sum([o.fx_n for o in out.cylinders], axis=0))


def test_the_block_loads_equal_the_offline_engine_solve_at_the_same_angles() -> None:
    params = pv.load_preset("lu2018_i4")
    n = 720
    sol = pv.solve(params, model="seed", rpm=RPM, samples_per_period=n, method="exact")
    offline = sol.engine.outputs
    t, theta, omega = crank(n, 720.0 / n)
    live = EngineStream(params, "seed").process(t, theta, np.zeros_like(t), omega).engine
    for name in ("F_shake_y_N", "F_shake_z_N", "M_shake_x_N_m", "M_shake_y_N_m", "T_reaction_N_m"):
        scale = max(1.0, float(np.abs(offline[name]).max()))
        np.testing.assert_allclose(live[name], offline[name], rtol=0, atol=1e-9 * scale, err_msg=name)
    # the seed model is linear and periodic: its side forces do not depend on history either
    np.testing.assert_allclose(live["F_side_sum_N"], offline["F_side_sum_N"], rtol=1e-9, atol=1e-6)


def test_measured_pressures_replace_the_model_and_a_bad_one_names_its_cylinder() -> None:
    params = pv.load_preset("lu2018_i4")
    t, theta, omega = crank(50)
    stream = EngineStream(params, "squeeze")
    flat = np.full(t.size, 2e5)
    out = stream.process(t, theta, np.zeros_like(t), omega, [None, flat, flat, flat])
    np.testing.assert_array_equal(out.pressure_pa[1], flat)
    assert out.pressure_pa[0].max() > 1e7  # modelled: cylinder 1 fires in these 100 deg
    fresh = EngineStream(params, "squeeze")
    bad = flat.copy()
    bad[7] = math.nan
    with pytest.raises(ValueError, match=r"^cylinder 3: pressure_pa holds NaN or Inf at index 7"):
        fresh.process(t, theta, np.zeros_like(t), omega, [flat, flat, bad, flat])
    assert all(s.last_time_s is None for s in fresh.streams)  # none ran ahead of the others
    with pytest.raises(ValueError, match="2 entries for 4 cylinders"):
        fresh.process(t, theta, np.zeros_like(t), omega, [flat, flat])


def test_an_engine_without_the_crank_speed_is_refused() -> None:
    t, theta, _ = crank(10)
    with pytest.raises(ValueError, match="omega_rad_s: an engine needs the crank speed"):
        EngineStream(pv.load_preset("lu2018_i4"), "seed").process(t, theta, np.zeros_like(t), None)  # type: ignore[arg-type]


def test_make_stream_refuses_an_engine_instead_of_running_one_cylinder() -> None:
    with pytest.raises(ValueError, match=r"cylinders=4: a stream runs one cylinder; .*EngineStream"):
        make_stream(pv.load_preset("lu2018_i4"), "squeeze")
