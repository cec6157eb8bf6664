"""The `secondary` model's slap metric (docs/secondary.md section 7): crossings, impacts, approach dissipation.

First the cycle tracker on an analytic motion (a rigid skirt translating as e = E sin(theta) on a straight
skirt, so the end's film on the side it heads for is c - s e and the impact instant has a closed form),
then the streaming model on short moto_127cc windows (coarse film grid: the metric is under test).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pytest
from test_secondary_common import TABLE_DIR, engine_samples

from piston_vib_core.models.secondary.crossing_kernel import first_at_or_below, hermite
from piston_vib_core.models.secondary.cycle import CycleInputs, CycleTracker
from piston_vib_core.models.secondary.geometry import min_film_on_pad
from piston_vib_core.models.secondary.presets import moto_127cc_params, moto_127cc_pressure_model
from piston_vib_core.models.secondary.stream import SecondaryStream

C = 50e-6
GAP = 0.5
M_EQ = (1.6, 0.55)
OMEGA = 3000.0 * math.pi / 30.0  # crank speed [rad/s]
DAMPING = 2.0e5  # N s/m: the synthetic pad's power C v^2 on the side approached
MOTO_P = moto_127cc_pressure_model().pressure_pa
SMALL_GRID = {"grid_circumferential": 9, "grid_axial": 13}


def _synthetic(step_deg: float, amplitude_ratio: float, offset: float = 0.1) -> CycleInputs:
    """Samples of e_t = e_b = E sin(theta) from -360 deg (+ offset x step) to 370 deg at constant speed."""
    th = np.radians(-360.0 + step_deg * (offset + np.arange(round(730.0 / step_deg))))
    t = (th - th[0]) / OMEGA
    e = amplitude_ratio * C * np.sin(th)
    v = amplitude_ratio * C * OMEGA * np.cos(th)
    a = -amplitude_ratio * C * OMEGA**2 * np.sin(th)
    thrust, anti = C - e, C + e
    z = np.zeros_like(t)
    power_thrust = np.where(v > 0.0, DAMPING * v * v, 0.0)  # a damper on each pad, working as it is approached
    power_anti = np.where(v < 0.0, DAMPING * v * v, 0.0)
    return CycleInputs(
        t, th, (e, e), (v, v), ((thrust, anti), (thrust, anti)), z, z, 0.5 * M_EQ[0] * v * v,
        np.minimum(thrust, anti), np.where(e > 0, 1.0, -1.0), z, z, z, e / C, e / C, z,
        (a, a), ((thrust, anti), (thrust, anti)), ((-v, v), (-v, v)), (power_thrust, power_anti), z,
    )  # fmt: skip


def _slice(x: Any, i: int, j: int) -> Any:
    if x is None:
        return None
    if isinstance(x, np.ndarray):
        return x[i:j]
    return tuple(_slice(y, i, j) for y in x)


def _tracker(metric: str = "impact") -> CycleTracker:
    return CycleTracker(C, GAP, M_EQ, 1e-4, metric=metric)


def _run_chunks(c: CycleInputs, chunk: int, metric: str = "impact") -> tuple[list[dict], list[dict]]:
    tr = _tracker(metric)
    n = c.t_s.size
    fields = [f.name for f in dataclasses.fields(CycleInputs)]
    for i in range(0, n, chunk):
        tr.update(CycleInputs(**{k: _slice(getattr(c, k), i, min(n, i + chunk)) for k in fields}))
    return tr.pop_events(), tr.pop_cycle_summaries()


def test_hermite_root_is_the_first_crossing_of_the_level_inside_the_interval() -> None:
    # a cubic that dips below the level and comes back above: both ends above, the dip is found
    y0, y1, m0, m1 = 1.0, 1.0, -3.0, 3.0
    tau = first_at_or_below(y0, y1, m0, m1, 0.5)
    assert 0.0 < tau < 0.5
    assert hermite(y0, y1, m0, m1, tau) == pytest.approx(0.5, abs=1e-12)
    assert all(hermite(y0, y1, m0, m1, x) > 0.5 for x in np.linspace(0.0, tau, 50)[:-1])
    assert math.isnan(first_at_or_below(y0, y1, m0, m1, 0.1))  # its minimum is 0.25: it stays above
    # a straight line: the exact root
    assert first_at_or_below(2.0, 0.0, -2.0, -2.0, 0.5) == pytest.approx(0.75, abs=1e-12)


def test_impact_instant_lies_between_samples_and_converges_to_the_closed_form() -> None:
    amp = 0.8
    exact_deg = math.degrees(math.asin((1.0 - GAP) / amp))  # c - E sin(theta) = g c after each thrust crossing
    v_exact = amp * C * OMEGA * math.cos(math.radians(exact_deg))
    found = {}
    for step in (2.0, 1.0, 0.25):
        events, blocks = _run_chunks(_synthetic(step, amp), 10**6)
        thrust = [ev for ev in events if ev["side"] == "thrust" and 0.0 < ev["crank_deg"] < 90.0]
        assert len(thrust) == 2  # top and bottom end
        ev = thrust[0]
        samples_deg = -360.0 + step * (0.1 + np.arange(round(730.0 / step)))
        assert np.min(np.abs(samples_deg - ev["crank_deg"])) > 0.05 * step  # inside an interval, not at a sample
        assert ev["crank_deg"] == pytest.approx(exact_deg, abs=0.01)
        assert ev["impact_velocity_m_per_s"] == pytest.approx(v_exact, rel=1e-3)
        assert ev["film_at_arrival_m"] == pytest.approx(GAP * C, rel=1e-9)
        assert ev["kinetic_energy_j"] == pytest.approx(
            0.5 * M_EQ[0 if ev["end"] == "top" else 1] * ev["impact_velocity_m_per_s"] ** 2
        )
        found[step] = ev["crank_deg"]
        # the sample-resolved traverse peak sits on the crossing's first sample: it moves with the sampling
        tp, _ = _run_chunks(_synthetic(step, amp), 10**6, metric="traverse_peak")
        tp_thrust = [e for e in tp if e["side"] == "thrust" and -1.0 < e["crank_deg"] < 90.0]
        assert tp_thrust[0]["crank_deg"] == pytest.approx(0.1 * step, abs=1e-9)
    assert abs(found[1.0] - found[0.25]) < 0.01 and abs(found[2.0] - found[0.25]) < 0.01
    # TKE is the sum of the impacts' energies; every crossing is listed with its impact
    _, blocks = _run_chunks(_synthetic(1.0, amp), 10**6)
    (block,) = blocks
    assert block["transverse_kinetic_energy_j"] == pytest.approx(
        sum(e["kinetic_energy_j"] for e in block["slap_events"])
    )
    assert len(block["crossings"]) == 8 and all(x["impact"] for x in block["crossings"])


def test_crossing_without_impact_is_listed_with_its_peaks_and_dissipation() -> None:
    amp = 0.4  # the film stops at 0.6 c, above g_s c
    events, blocks = _run_chunks(_synthetic(1.0, amp), 10**6)
    assert events == []
    (block,) = blocks
    assert block["slap_events"] == [] and block["transverse_kinetic_energy_j"] == 0.0
    crossings = block["crossings"]
    # onto thrust at the first sample, then anti-thrust at -180, thrust at 0, anti-thrust at 180: each end
    assert [(x["end"], x["side"]) for x in crossings[::2]] == [("top", "thrust"), ("top", "anti-thrust")] * 2
    for x in crossings:
        assert x["impact"] is False and x["impact_crank_deg"] is None
        assert {"crank_deg", "end", "side", "peak_velocity_m_per_s", "peak_kinetic_energy_j",
                "approach_dissipation_j", "impact"} <= set(x)  # fmt: skip
    # the crossing at 0 deg: peak speed E omega at its first sample; D = integral of C v^2 over its quarter
    x = next(x for x in crossings if x["side"] == "thrust" and abs(x["crank_deg"]) < 1.0)
    v0 = amp * C * OMEGA
    assert x["peak_velocity_m_per_s"] == pytest.approx(v0 * math.cos(math.radians(0.1)), rel=1e-12)
    assert x["peak_kinetic_energy_j"] == pytest.approx(0.5 * M_EQ[0] * x["peak_velocity_m_per_s"] ** 2, rel=1e-12)
    # D = integral of C v^2 dt from t0 (the first sample, 0.1 deg) to where the end stops (90 deg)
    a = math.radians(0.1)
    d_exact = DAMPING * v0**2 / OMEGA * (math.pi / 4.0 - (a / 2.0 + math.sin(2.0 * a) / 4.0))
    assert x["approach_dissipation_j"] == pytest.approx(d_exact, rel=2e-3) and x["approach_dissipation_j"] > 0.0


@pytest.mark.parametrize("metric", ["impact", "traverse_peak"])
def test_tracker_gives_the_same_blocks_for_any_chunking(metric: str) -> None:
    c = _synthetic(1.0, 0.8)
    whole = _run_chunks(c, 10**6, metric)
    assert whole[0] and whole[1][0]["crossings"]
    for chunk in (1, 7, 100):
        assert _run_chunks(c, chunk, metric) == whole, chunk


# --- the streaming model ------------------------------------------------------------------------------------


def _stream_run(step_deg: float, metric: str, start: float, degrees: float, **changes: Any) -> tuple[Any, list, list]:
    p = moto_127cc_params(**SMALL_GRID, slap_metric=metric, **changes)
    e = engine_samples(3000.0, degrees, step_deg, MOTO_P, start_deg=start)
    s = SecondaryStream(p)
    out = s.process(e["t"], e["theta"], np.zeros(e["t"].size), e["omega"], e["pressure"])
    return out, s.pop_events(), s.pop_cycle_summaries()


@pytest.mark.slow
def test_stream_impact_angle_converges_with_the_sampling_where_the_traverse_peak_moves_by_samples() -> None:
    """moto_127cc from rest at -360 deg: the bottom end crosses onto anti-thrust after firing TDC, its speed
    peaks near 60 deg and its film reaches g_s c near 98 deg. At 2 and 0.25 deg samples the impact angles
    agree within 0.01 deg (measured: 98.3144, 98.3114 deg) and lie between the integrator's points, where the
    traverse peak is a point (virtual points every 0.5 deg between 2 deg samples) and moves with the point
    spacing (59.5, 59.25 deg)."""
    angles, tp_angles = {}, {}
    moto = SecondaryStream(moto_127cc_params(**SMALL_GRID))
    m_bottom = moto.mass.impact_mass_kg(moto.params.skirt_bottom_from_pin_m)
    for step in (2.0, 0.25):
        _, events, _ = _stream_run(step, "impact", -360.0, 560.0)
        (ev,) = [e for e in events if e["end"] == "bottom" and e["side"] == "anti-thrust"]
        samples_deg = -360.0 + step * np.arange(round(560.0 / step))
        assert np.min(np.abs(samples_deg - ev["crank_deg"])) > 1e-3 * step  # not a sample
        assert ev["film_at_arrival_m"] == pytest.approx(GAP * 22e-6, rel=1e-9)
        assert ev["kinetic_energy_j"] == pytest.approx(0.5 * m_bottom * ev["impact_velocity_m_per_s"] ** 2)
        angles[step] = ev["crank_deg"]
        _, tp, _ = _stream_run(step, "traverse_peak", -360.0, 560.0)
        (tev,) = [e for e in tp if e["end"] == "bottom" and e["side"] == "anti-thrust"]
        spacing = min(step, 0.5)  # integrator_max_step_deg: the virtual points between samples
        assert tev["crank_deg"] / spacing == pytest.approx(round(tev["crank_deg"] / spacing), abs=1e-9)  # a point
        tp_angles[step] = tev["crank_deg"]
        assert ev["peak_velocity_m_per_s"] > ev["impact_velocity_m_per_s"] > 0.0  # slower at the wall than its peak
    assert abs(angles[2.0] - angles[0.25]) < 0.01, angles
    assert abs(tp_angles[2.0] - tp_angles[0.25]) >= 0.25 - 1e-9, tp_angles
    assert angles[0.25] > tp_angles[0.25] + 10.0  # the impact comes long after the traverse's peak speed


@pytest.mark.parametrize("ovality_m", [0.0, -3e-5])  # negative: the band's minimum off the pad's centre line
@pytest.mark.slow
def test_stream_blocks_are_chunk_invariant_and_step_gives_process_crossings(ovality_m: float) -> None:
    p = moto_127cc_params(**SMALL_GRID, skirt_ovality_m=ovality_m)
    e = engine_samples(3000.0, 740.0, 4.0, MOTO_P, start_deg=-360.0)
    n = e["t"].size

    def chunked(chunk: int) -> tuple[list, list]:
        s = SecondaryStream(p)
        events = []
        for i in range(0, n, chunk):
            j = min(n, i + chunk)
            s.process(e["t"][i:j], e["theta"][i:j], np.zeros(j - i), e["omega"][i:j], e["pressure"][i:j])
            events += s.pop_events()
        return events, s.pop_cycle_summaries()

    whole_events, whole_blocks = chunked(10**6)
    assert len(whole_blocks) == 1 and whole_blocks[0]["crossings"]
    for chunk in (1, 13):
        events, blocks = chunked(chunk)
        assert events == whole_events
        for key in ("crossings", "slap_events", "transverse_kinetic_energy_j", "max_kinetic_energy_j"):
            assert blocks[0][key] == whole_blocks[0][key], (chunk, key)
    a = SecondaryStream(p)
    for i in range(n):
        a.step(float(e["t"][i]), float(e["theta"][i]), 0.0, float(e["omega"][i]), float(e["pressure"][i]))
    (block,) = a.pop_cycle_summaries()
    assert block["crossings"] == whole_blocks[0]["crossings"]
    assert block["slap_events"] == whole_blocks[0]["slap_events"]


@pytest.mark.slow
def test_stream_approach_dissipation_of_a_squeeze_film_is_positive_and_bounded_by_the_whole_film() -> None:
    """Without the wedge term the film only dissipates, pad by pad (p = 0 on each pad's edges): each
    crossing's D >= 0, and at most the whole film's dissipation over the same interval (from the samples;
    0.5 deg samples: every integrator point is a sample)."""
    out, _, blocks = _stream_run(0.5, "impact", -360.0, 740.0, film_wedge=False)
    (block,) = blocks
    x = out.extra
    t = out.t_s
    film_power = -(x["F_film_N"] * x["e_pin_rate_m_per_s"] + x["M_film_N_m"] * x["tilt_rate_rad_per_s"])
    assert len(block["crossings"]) >= 2
    for cr in block["crossings"]:
        i0 = int(np.flatnonzero(t == cr["t_s"])[0])
        i1 = int(np.flatnonzero(t == cr["end_t_s"])[0])
        whole = float(np.trapezoid(film_power[i0 : i1 + 1], t[i0 : i1 + 1]))
        assert -1e-12 <= cr["approach_dissipation_j"] <= whole * (1 + 1e-9) + 1e-15, cr
    assert max(cr["approach_dissipation_j"] for cr in block["crossings"]) > 0.0


@pytest.mark.slow
def test_traverse_peak_is_the_sample_resolved_rule_on_the_stream_outputs() -> None:
    """`slap_metric: traverse_peak`: re-derived from the samples (sign change, first sample with s v <= 0, the
    film between the pin and the end at that sample, the peak of s v): the same events, to the bit (0.5 deg
    samples: every integrator point is a sample)."""
    p = moto_127cc_params(**SMALL_GRID, slap_metric="traverse_peak", viscosity_pa_s=1.5e-3)
    e = engine_samples(3000.0, 730.0, 0.5, MOTO_P, start_deg=-360.0)
    s = SecondaryStream(p)
    out = s.process(e["t"], e["theta"], np.zeros(e["t"].size), e["omega"], e["pressure"])
    events = s.pop_events()
    x = out.extra
    zt = p.skirt_top_from_pin_m
    zs = np.union1d(np.linspace(0.0, p.skirt_length_m, 4 * (p.grid_axial - 1) + 1), [zt])
    parts = {"top": zs[zs <= zt + 1e-15], "bottom": zs[zs >= zt - 1e-15]}
    m_eq = {"top": s.mass.impact_mass_kg(zt), "bottom": s.mass.impact_mass_kg(p.skirt_bottom_from_pin_m)}
    want = []
    for end in ("top", "bottom"):
        ek, vk = x[f"e_{end}_m"], x[f"e_{end}_rate_m_per_s"]
        prev, i, n = 0.0, 0, ek.size
        while i < n:
            sg = float(np.sign(ek[i]))
            if sg == 0.0 or sg == prev:
                prev = sg if sg != 0.0 else prev
                i += 1
                continue
            prev = sg
            j = i
            while j < n - 1 and sg * vk[j] > 0.0:
                j += 1
            if sg * vk[j] > 0.0:
                break  # still open at the end
            k = i + int(np.argmax(sg * vk[i : j + 1]))
            film = float(min_film_on_pad(s.geom, parts[end], x["e_top_m"][j], x["e_bottom_m"][j], int(sg))[0])
            if film <= GAP * p.clearance_m and sg * vk[k] > 0.0:
                want.append((float(x["crank_angle_deg"][k]), end, "thrust" if sg > 0 else "anti-thrust",
                             float(sg * vk[k]), 0.5 * m_eq[end] * float(sg * vk[k]) ** 2, film))  # fmt: skip
            for q in range(i + 1, j + 1):  # signs seen inside the crossing
                if ek[q] != 0.0:
                    prev = float(np.sign(ek[q]))
            i = j + 1
    got = [(ev["crank_deg"], ev["end"], ev["side"], ev["impact_velocity_m_per_s"], ev["kinetic_energy_j"],
            ev["film_at_arrival_m"]) for ev in events]  # fmt: skip
    assert want and len(got) == len(want)
    for g, w in zip(sorted(got), sorted(want), strict=True):
        assert g[1:3] == w[1:3] and g[3:] == w[3:]  # the same samples' values, to the bit
        assert g[0] == pytest.approx(w[0], abs=1e-9)  # the angle (math.degrees against numpy's)


@pytest.mark.slow
def test_stream_with_the_film_table_counts_both_pads_in_the_approach_dissipation() -> None:
    """The film table holds the whole film's force and moment: its D is the whole film's power over the
    crossing (trapezoid on the same samples; 0.5 deg samples: every integrator point is a sample); crossings
    and impacts are found as with the direct film."""
    p = moto_127cc_params(film_solver="table", **SMALL_GRID)
    e = engine_samples(3000.0, 740.0, 0.5, MOTO_P, start_deg=-360.0)
    s = SecondaryStream(p, cache_dir=TABLE_DIR)
    out = s.process(e["t"], e["theta"], np.zeros(e["t"].size), e["omega"], e["pressure"])
    (block,) = s.pop_cycle_summaries()
    x = out.extra
    film_power = -(x["F_film_N"] * x["e_pin_rate_m_per_s"] + x["M_film_N_m"] * x["tilt_rate_rad_per_s"])
    assert len(block["crossings"]) >= 2
    for cr in block["crossings"]:
        i0 = int(np.flatnonzero(out.t_s == cr["t_s"])[0])
        i1 = int(np.flatnonzero(out.t_s == cr["end_t_s"])[0])
        whole = float(np.trapezoid(film_power[i0 : i1 + 1], out.t_s[i0 : i1 + 1]))
        assert cr["approach_dissipation_j"] == pytest.approx(whole, rel=1e-9, abs=1e-15)
    impacts = sorted((x["crank_deg"], x["end"]) for x in block["crossings"] if x["impact"])
    assert sorted((e["crossing_crank_deg"], e["end"]) for e in block["slap_events"]) == impacts
