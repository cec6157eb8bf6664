"""The Lu 2018 engine against the reference results of docs/secondary.md section 9; energy (case d); jfo.

Reference (prototype, reynolds, fully flooded, 17 x 25 nodes per pad): an implementation should land within
20 % of each value and 5 deg of each crank angle.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_secondary_common import lu_periodic

from piston_vib_core.models.secondary.film import DirectFilm
from piston_vib_core.models.secondary.periodic import periodic_steady_state_secondary
from piston_vib_core.models.secondary.presets import (
    LU2018_RPM,
    lu2018_params,
    lu2018_pressure_pa,
    moto_127cc_params,
    moto_127cc_pressure_model,
)

C = 50e-6
BAND = 0.2
DEG = 5.0


def _at(s: dict[str, np.ndarray], deg: float, key: str) -> float:
    return float(s[key][int(np.argmin(np.abs(s["crank_angle_deg"] - deg)))])


def _crossings(s: dict[str, np.ndarray], key: str, lo: float, hi: float, up: bool) -> list[float]:
    x, d = s[key], s["crank_angle_deg"]
    i = np.flatnonzero((np.sign(x[1:]) != np.sign(x[:-1])) & ((x[1:] > 0) == up))
    return [float(d[k + 1]) for k in i if lo <= d[k + 1] <= hi]


@pytest.mark.slow
def test_lu2018_secondary_motion_within_the_reference_bands() -> None:
    res = lu_periodic("direct", slap_metric="traverse_peak")
    s = res.samples
    assert res.converged and res.cycles_used <= 4
    # late compression on the anti-thrust side; the crown end crosses to thrust just after firing TDC
    assert _at(s, 0.0, "e_top_m") / C == pytest.approx(-0.36, rel=BAND)
    (top_cross,) = _crossings(s, "e_top_m", -30.0, 60.0, up=True)
    assert top_cross == pytest.approx(10.0, abs=DEG)
    exp = (s["crank_angle_deg"] >= 0.0) & (s["crank_angle_deg"] <= 180.0)
    assert np.all(s["e_bottom_m"][exp] < 0.0)  # the bottom end stays anti-thrust through expansion
    assert _at(s, 180.0, "e_bottom_m") / C == pytest.approx(-1.0, rel=BAND)
    # the crown leads: the tilt changes sign at the crossing
    (tilt_cross,) = _crossings(s, "tilt_rad", -30.0, 60.0, up=True)
    assert tilt_cross == pytest.approx(9.0, abs=DEG) and tilt_cross < top_cross + DEG
    assert _at(s, 0.0, "tilt_rad") == pytest.approx(-0.18e-3, rel=BAND)
    assert _at(s, 30.0, "tilt_rad") == pytest.approx(0.55e-3, rel=BAND)
    i = int(np.argmax(np.abs(s["tilt_rad"])))
    assert abs(s["tilt_rad"][i]) == pytest.approx(1.27e-3, rel=BAND) and s["crank_angle_deg"][i] == pytest.approx(
        180.0, abs=20.0
    )
    # weaker crossings in the exhaust and intake strokes, some 70 deg from the gas-exchange TDC
    assert _crossings(s, "e_bottom_m", 250.0, 330.0, up=True)[0] == pytest.approx(290.0, abs=DEG)
    assert _crossings(s, "e_top_m", -330.0, -250.0, up=True)[-1] == pytest.approx(-287.0, abs=DEG)


@pytest.mark.slow
def test_lu2018_slap_forces_film_and_friction_within_the_reference_bands() -> None:
    res = lu_periodic("direct", slap_metric="traverse_peak")
    s, cy = res.samples, res.cycle
    main = max(cy["slap_events"], key=lambda ev: ev["kinetic_energy_j"])
    assert (main["end"], main["side"]) == ("top", "thrust")
    assert main["crank_deg"] == pytest.approx(11.0, abs=DEG)
    assert main["impact_velocity_m_per_s"] == pytest.approx(0.032, rel=BAND)
    assert main["kinetic_energy_j"] == pytest.approx(0.80e-3, rel=BAND)
    assert cy["transverse_kinetic_energy_j"] == pytest.approx(0.80e-3, rel=BAND)
    for ev in cy["slap_events"]:  # the minor ones sit at the threshold: at most about 0.01 m/s
        assert ev is main or ev["impact_velocity_m_per_s"] < 0.015
    fs, deg = s["F_side_N"], s["crank_angle_deg"]
    assert fs.max() == pytest.approx(12.7e3, rel=BAND) and deg[np.argmax(fs)] == pytest.approx(20.0, abs=DEG)
    comp = (deg > -180.0) & (deg < 0.0)
    assert fs[comp].min() == pytest.approx(-4.35e3, rel=BAND)
    assert cy["min_film_m"] == pytest.approx(14.7e-6, rel=BAND)
    assert cy["min_film_crank_deg"] == pytest.approx(180.0, abs=DEG)
    assert cy["min_film_side"] == "anti-thrust" and cy["min_film_z_m"] == pytest.approx(0.0828)
    assert cy["max_contact_pressure_pa"] == 0.0 and s["h_min_m"].min() > 20 * 0.54e-6  # lambda > 20
    assert cy["friction_loss_j"] == pytest.approx(11.9, rel=BAND)
    assert cy["fmep_pa"] == pytest.approx(8.7e3, rel=BAND)


def _works(s: dict[str, np.ndarray]) -> dict[str, float]:
    t, ve, vb = s["t_s"], s["e_pin_rate_m_per_s"], s["tilt_rate_rad_per_s"]
    powers = {
        "drive": s["F_drive_N"] * ve + s["M_drive_N_m"] * vb,
        "film": s["F_film_N"] * ve + s["M_film_N_m"] * vb,
        "contact": s["F_contact_N"] * ve + s["M_contact_N_m"] * vb,
        "friction": -s["tan_phi"] * s["F_friction_N"] * ve + s["M_friction_N_m"] * vb,
    }
    return {k: float(np.trapezoid(v, t)) for k, v in powers.items()}


@pytest.mark.slow
def test_d_energy_balance_over_a_converged_cycle() -> None:
    w = _works(lu_periodic("direct", slap_metric="traverse_peak").samples)
    total = sum(abs(v) for v in w.values())
    assert abs(sum(w.values())) < 1e-3 * total and w["contact"] == 0.0
    # thin oil: the skirt meets the liner; the asperity force is conservative
    pm = moto_127cc_pressure_model().pressure_pa
    thin = periodic_steady_state_secondary(
        moto_127cc_params(viscosity_pa_s=1.5e-4, grid_circumferential=9, grid_axial=13), 3000.0, pm, 1440
    )
    assert thin.cycle["max_contact_pressure_pa"] > 1e6
    w = _works(thin.samples)
    total = sum(abs(v) for v in w.values())
    assert abs(sum(w.values())) < 1e-3 * total and abs(w["contact"]) < 1e-3 * total
    # without the wedge term the film only dissipates
    dry = periodic_steady_state_secondary(
        moto_127cc_params(film_wedge=False, grid_circumferential=9, grid_axial=13), 3000.0, pm, 1440
    )
    w = _works(dry.samples)
    assert w["film"] < 0.0 and abs(sum(w.values())) < 1e-3 * sum(abs(v) for v in w.values())


@pytest.mark.slow
def test_jfo_flooded_is_the_swift_stieber_film_and_a_thin_inlet_layer_starves_it() -> None:
    base = {"grid_circumferential": 9, "grid_axial": 13}
    state = (0.4 * C, -0.6 * C, 0.004, -0.002, 8.0)
    rey = DirectFilm(lu2018_params(cavitation_model="reynolds", **base)).stage1(*state)
    jf = DirectFilm(lu2018_params(cavitation_model="jfo", **base))
    assert jf.stage1(*state)[:2] == pytest.approx(rey[:2], rel=1e-9)  # theta = 1 everywhere at the start
    starved = DirectFilm(lu2018_params(cavitation_model="jfo", oil_film_inlet_m=2e-6, **base))
    flooded = DirectFilm(lu2018_params(cavitation_model="jfo", **base))
    dt = 2e-5  # 0.1 m of liner travel at 8 m/s, more than the skirt length
    for _ in range(625):
        for f in (starved, flooded):
            f.stage1(*state)
            f.accept(dt, state[0], state[1], state[4])  # the state held: the same geometry at the end
    assert starved.theta is not None and flooded.theta is not None
    assert starved.theta.min() >= 0.0 and starved.theta.max() <= 1.0
    load = [f.stage1(*state) for f in (starved, flooded)]
    assert abs(load[0][0]) < 0.5 * abs(load[1][0])  # the starved film carries far less
    assert starved.details().friction_viscous_n > flooded.details().friction_viscous_n  # less oil, less shear (F < 0)
    assert np.all(np.isfinite(starved.theta)) and math.isfinite(load[0][0])


@pytest.mark.slow
def test_lu2018_impact_metric_the_main_crossing_reaches_the_wall_late_and_slow() -> None:
    """`slap_metric: impact` on the same motion: the main crossing (top end onto thrust after firing TDC) is
    listed with the traverse peak's speed, but its film reaches g_s c only some 40 deg later, at a tenth of
    that speed; TKE is the impacts' energy (docs/secondary.md section 9)."""
    tp = lu_periodic("direct", slap_metric="traverse_peak").cycle
    im = lu_periodic("direct", slap_metric="impact").cycle
    assert im["crossings"] == tp["crossings"] and len(im["crossings"]) >= 3  # the metric does not move the piston
    main_tp = max(tp["slap_events"], key=lambda ev: ev["kinetic_energy_j"])
    (main,) = [x for x in im["crossings"] if (x["end"], x["side"]) == ("top", "thrust") and -30 < x["crank_deg"] < 60]
    assert main["peak_velocity_m_per_s"] == main_tp["impact_velocity_m_per_s"] and main["impact"]
    assert main["peak_kinetic_energy_j"] >= main_tp["kinetic_energy_j"] * 0.5
    assert main["approach_dissipation_j"] > 0.0
    (ev,) = [e for e in im["slap_events"] if e["crossing_crank_deg"] == main["crank_deg"]]
    assert ev["crank_deg"] == main["impact_crank_deg"] and ev["crank_deg"] > main_tp["crank_deg"] + 20.0
    assert 0.0 < ev["impact_velocity_m_per_s"] < 0.2 * main["peak_velocity_m_per_s"]
    assert ev["film_at_arrival_m"] == pytest.approx(0.5 * C, rel=1e-9)
    assert im["transverse_kinetic_energy_j"] == pytest.approx(sum(e["kinetic_energy_j"] for e in im["slap_events"]))
    assert im["transverse_kinetic_energy_j"] < 0.1 * tp["transverse_kinetic_energy_j"]
    assert all(
        x["impact"] == any((e["crossing_crank_deg"], e["end"]) == (x["crank_deg"], x["end"]) for e in im["slap_events"])
        for x in im["crossings"]
    )


@pytest.mark.slow
def test_lu2018_pin_friction_variant_drags_the_tilt_with_the_rod() -> None:
    """mu_pin 0.01, r_pin 0.02 m (docs/secondary.md section 9): the pin moment peaks near mu_pin |F_pin| r_pin
    at peak pressure, turns the tilt at firing TDC positive, moves the crossing earlier, and its loss adds to
    the friction loss."""
    base = lu_periodic("direct", slap_metric="traverse_peak")
    p = lu2018_params(pin_friction_coefficient=0.01, pin_radius_m=0.02, slap_metric="traverse_peak")
    res = periodic_steady_state_secondary(p, LU2018_RPM, lu2018_pressure_pa, 1440)
    assert res.converged
    s, cy = res.samples, res.cycle
    i = int(np.argmax(np.abs(s["M_pin_N_m"])))
    rod_force = abs(s["F_pin_N"][i] + s["F_friction_N"][i]) * math.sqrt(1.0 + s["tan_phi"][i] ** 2)
    assert abs(s["M_pin_N_m"][i]) == pytest.approx(0.01 * 0.02 * rod_force, rel=1e-3) and rod_force > 1e5
    assert s["crank_angle_deg"][i] == pytest.approx(11.5, abs=DEG)
    assert _at(s, 0.0, "tilt_rad") > 0.0 > _at(base.samples, 0.0, "tilt_rad")
    (cross,) = _crossings(s, "e_top_m", -30.0, 60.0, up=True)
    (cross_base,) = _crossings(base.samples, "e_top_m", -30.0, 60.0, up=True)
    assert cross < cross_base
    assert cy["friction_loss_pin_j"] > 0.3 * cy["friction_loss_j"]
    total = cy["friction_loss_viscous_j"] + cy["friction_loss_boundary_j"] + cy["friction_loss_pin_j"]
    assert cy["friction_loss_j"] == pytest.approx(total) and cy["fmep_pa"] > 1.5 * base.cycle["fmep_pa"]


# The hot variant (docs/secondary.md section 9, assumed temperatures): Lu's 50 um as the running clearance where
# the skirt is at 175 C, 195 C at its top edge and 155 C at its bottom, the pin axis 10 K hotter than the thrust axis.
HOT = {"thermal_profile": "linear", "piston_temperature_c": 175.0, "piston_temperature_top_c": 195.0,
       "piston_temperature_bottom_c": 155.0, "skirt_temperature_pin_delta_c": 10.0}  # fmt: skip


@pytest.mark.slow
def test_lu2018_hot_variant_holds_the_top_end_and_rubs_more() -> None:
    """The hot crown narrows the top's gap by R a_p x 20 K = 23 um and the pin axis's growth makes the skirt
    23 um oval (wider across the pin): the top end no longer crosses onto thrust after firing, nothing impacts,
    the tilt and the secondary motion's energy fall, and the narrower film rubs more."""
    base = lu_periodic("direct").cycle
    p = lu2018_params(**HOT)
    assert p.running_ovality_m == pytest.approx(-2 * 0.055 * 21e-6 * 10.0, rel=1e-12)
    res = periodic_steady_state_secondary(p, LU2018_RPM, lu2018_pressure_pa, 1440)
    assert res.converged
    hot = res.cycle
    main = [x for x in base["crossings"] if (x["end"], x["side"]) == ("top", "thrust") and -30 < x["crank_deg"] < 60]
    assert len(main) == 1 and main[0]["impact"]  # cold: the main crossing and its late impact
    assert not [x for x in hot["crossings"] if x["end"] == "top" and -30 < x["crank_deg"] < 60]
    assert hot["transverse_kinetic_energy_j"] == 0.0 < base["transverse_kinetic_energy_j"]
    assert hot["max_kinetic_energy_j"] < 0.3 * base["max_kinetic_energy_j"]
    assert hot["max_tilt_rad"] < 0.85 * base["max_tilt_rad"]
    assert hot["friction_loss_j"] > 1.05 * base["friction_loss_j"]
    assert hot["min_centred_gap_m"] < base["min_centred_gap_m"] == C  # the hot top, below the cold crown's c


@pytest.mark.slow
def test_lu2018_elastic_skirt_yields_damps_less_and_slaps_harder() -> None:
    """The winkler skirt (docs/secondary.md sections 4.4 and 9; 3 mm of aluminium, 14.4 um per MPa): the film
    opens where it is loaded, so it damps the main crossing less (faster, with a harder and earlier impact);
    the deformed film is never thinner than the rigid gap, and the friction falls a little."""
    base = lu_periodic("direct").cycle
    res = periodic_steady_state_secondary(lu2018_params(skirt_compliance="winkler"), LU2018_RPM,
                                          lu2018_pressure_pa, 1440)  # fmt: skip
    assert res.converged
    el, s = res.cycle, res.samples
    assert s["skirt_deflection_max_m"].max() > 0.5 * C  # tens of um: far from a rigid skirt
    assert np.all(s["h_min_deformed_m"] >= s["h_min_m"] - 1e-15)  # p >= 0 opens the film, never closes it
    main, main_base = _main_crossing(el), _main_crossing(base)
    assert (main["end"], main["side"]) == (main_base["end"], main_base["side"]) == ("top", "thrust")
    assert main["peak_velocity_m_per_s"] > 1.5 * main_base["peak_velocity_m_per_s"]
    assert el["transverse_kinetic_energy_j"] > 5 * base["transverse_kinetic_energy_j"] > 0.0
    (ev,) = el["slap_events"]
    assert ev["crank_deg"] < base["slap_events"][0]["crank_deg"] - 10.0
    assert 0.9 * base["friction_loss_j"] < el["friction_loss_j"] < base["friction_loss_j"]


def _lu(rpm: float = LU2018_RPM, **changes: object) -> dict:
    res = periodic_steady_state_secondary(lu2018_params(**changes), rpm, lu2018_pressure_pa, 1440)
    assert res.converged
    return res.cycle


def _main_crossing(cycle: dict) -> dict:
    """The crossing whose end moves fastest (the slap an engineer names first)."""
    return max(cycle["crossings"], key=lambda x: x["peak_velocity_m_per_s"])


@pytest.mark.slow
def test_lu2018_trends_clearance_raises_slap_speed_and_viscosity_raise_friction() -> None:
    """The trends a piston engineer expects (docs/secondary.md section 9, "Effects and trends"), on lu2018:
    a wider clearance slaps harder (TKE, the crossing's speed and the peak lateral kinetic energy) and rubs
    less; friction per cycle rises with speed and with viscosity."""
    base = lu_periodic("direct").cycle
    tight, loose = _lu(clearance_m=30e-6), _lu(clearance_m=70e-6)
    assert (
        tight["transverse_kinetic_energy_j"]
        < base["transverse_kinetic_energy_j"]
        < loose["transverse_kinetic_energy_j"]
    )
    assert tight["max_kinetic_energy_j"] < base["max_kinetic_energy_j"] < loose["max_kinetic_energy_j"]
    speeds = [_main_crossing(c)["peak_velocity_m_per_s"] for c in (tight, base, loose)]
    assert speeds == sorted(speeds) and speeds[2] > 2 * speeds[0]
    assert tight["friction_loss_j"] > base["friction_loss_j"] > loose["friction_loss_j"]
    slow, fast = _lu(1200.0), _lu(2400.0)
    assert slow["friction_loss_j"] < base["friction_loss_j"] < fast["friction_loss_j"]
    thin, thick = _lu(viscosity_pa_s=4e-3), _lu(viscosity_pa_s=8e-3)
    assert thin["friction_loss_j"] < base["friction_loss_j"] < thick["friction_loss_j"]


@pytest.mark.slow
def test_lu2018_pin_offset_towards_thrust_crosses_in_two_stages_and_slower() -> None:
    """A 1 mm pin offset towards thrust: the bottom end crosses onto thrust before firing TDC, where the gas
    force is low, and the top end follows after TDC, slower than the centred pin's crossing (the mechanism
    engineers offset the pin for). What the model does not give (docs/secondary.md section 9): a lower TKE;
    the top end's late impact is faster (5.7 against 3.6 mm/s: TKE 26 against 11 uJ)."""
    base = lu_periodic("direct").cycle
    offset = _lu(pin_offset_m=1e-3)

    def bottom_onto_thrust_before_tdc(cycle: dict) -> list[dict]:
        return [
            x for x in cycle["crossings"] if (x["end"], x["side"]) == ("bottom", "thrust") and -60 < x["crank_deg"] < 0
        ]

    assert not bottom_onto_thrust_before_tdc(base) and bottom_onto_thrust_before_tdc(offset)
    main_base, main = _main_crossing(base), _main_crossing(offset)
    assert (main_base["end"], main_base["side"]) == (main["end"], main["side"]) == ("top", "thrust")
    assert 0.0 < main_base["crank_deg"] < main["crank_deg"] < 60.0  # after TDC, later
    assert main["peak_velocity_m_per_s"] < 0.8 * main_base["peak_velocity_m_per_s"]
    assert offset["transverse_kinetic_energy_j"] > base["transverse_kinetic_energy_j"]  # as documented
