"""Figures and numbers of docs/secondary.md: the Lu 2018 cycle, table against direct, starvation, jfo's mesh.

    .venv/bin/python docs/secondary_figures.py [--starvation] [--jfo-mesh] [--no-main]

Writes docs/figures/secondary_lu2018_cycle.png, secondary_table_vs_direct.png and (with --starvation, some
minutes: jfo with contact needs small steps at the impacts) secondary_starvation.png, and prints the numbers
the document quotes; --jfo-mesh adds the mesh study of jfo (section 8: 9 x 13, 17 x 25 and 33 x 49 nodes per
pad, about 5 minutes), --no-main leaves out the first part (the Lu and moto runs and their figures). Film
tables go to a temporary directory.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from piston_vib_core.models.secondary.periodic import PeriodicResult, periodic_steady_state_secondary
from piston_vib_core.models.secondary.presets import (
    LU2018_RPM,
    lu2018_params,
    lu2018_pressure_pa,
    moto_127cc_params,
    moto_127cc_pressure_model,
)

OUT = Path(__file__).resolve().parent / "figures"
# the slap figures of docs/secondary.md sections 8-10 are those of the traverse_peak metric (section 7)
METRIC: dict[str, Any] = {"slap_metric": "traverse_peak"}


def lu(cache: str, **kw: Any) -> PeriodicResult:
    p = lu2018_params(**{**METRIC, **kw})
    return periodic_steady_state_secondary(p, LU2018_RPM, lu2018_pressure_pa, 1440, cache_dir=cache)


def summary(res: PeriodicResult, c: float = 50e-6) -> dict[str, Any]:
    cy, s = res.cycle, res.samples
    main = max(cy["slap_events"], key=lambda ev: ev["kinetic_energy_j"]) if cy["slap_events"] else None
    deg = s["crank_angle_deg"]
    return {
        "cycles_used": res.cycles_used,
        "final_change_ratio": cy["final_change_ratio"],
        "e_top_tdc_c": float(s["e_top_m"][np.argmin(np.abs(deg))] / c),
        "tilt_tdc_mrad": float(s["tilt_rad"][np.argmin(np.abs(deg))] * 1e3),
        "tilt_30_mrad": float(s["tilt_rad"][np.argmin(np.abs(deg - 30))] * 1e3),
        "max_tilt_mrad": float(np.abs(s["tilt_rad"]).max() * 1e3),
        "max_tilt_deg": float(deg[np.argmax(np.abs(s["tilt_rad"]))]),
        "e_bottom_bdc_c": float(s["e_bottom_m"][np.argmin(np.abs(deg - 180))] / c),
        "main_slap": main,
        "events": [
            (round(e["crank_deg"], 1), e["end"], e["side"], round(e["impact_velocity_m_per_s"], 4))
            for e in cy["slap_events"]
        ],
        "tke_mj": cy["transverse_kinetic_energy_j"] * 1e3,
        "max_side_force_kn": float(s["F_side_N"].max() / 1e3),
        "max_side_force_deg": float(deg[np.argmax(s["F_side_N"])]),
        "min_side_force_kn": float(s["F_side_N"].min() / 1e3),
        "min_film_um": cy["min_film_m"] * 1e6,
        "min_film_deg": cy["min_film_crank_deg"],
        "min_film_side": cy["min_film_side"],
        "friction_j": cy["friction_loss_j"],
        "fmep_kpa": cy["fmep_pa"] / 1e3,
        "max_contact_pa": cy["max_contact_pressure_pa"],
        "steps": float(s["integrator_steps"].sum()),
        "film_mass_balance_ratio": cy["film_mass_balance_ratio"],
    }


def crossings(s: dict[str, np.ndarray], key: str) -> list[float]:
    x, d = s[key], s["crank_angle_deg"]
    i = np.flatnonzero(np.sign(x[1:]) != np.sign(x[:-1]))
    return [round(float(d[k + 1]), 1) for k in i]


def cycle_figure(runs: dict[str, PeriodicResult]) -> None:
    fig, ax = plt.subplots(4, 1, figsize=(9, 11), sharex=True)
    for label, res in runs.items():
        s = res.samples
        d = s["crank_angle_deg"]
        o = np.argsort(d)
        ls = "-" if "reynolds" in label else "--"
        ax[0].plot(d[o], s["e_top_m"][o] / 50e-6, ls, label=f"e_t/c {label}")
        ax[0].plot(d[o], s["e_bottom_m"][o] / 50e-6, ls, label=f"e_b/c {label}")
        ax[1].plot(d[o], s["tilt_rad"][o] * 1e3, ls, label=label)
        ax[2].plot(d[o], s["F_side_N"][o] / 1e3, ls, label=label)
        ax[3].plot(d[o], s["h_min_m"][o] * 1e6, ls, label=label)
    ax[0].set_ylabel("eccentricity / c")
    ax[1].set_ylabel("tilt [mrad]")
    ax[2].set_ylabel("side force [kN]")
    ax[3].set_ylabel("min film [um]")
    ax[3].set_xlabel("crank angle [deg after firing TDC]")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    ax[0].set_title("Lu 2018 preset, 1680 rpm, periodic steady state (direct film solver)")
    fig.tight_layout()
    fig.savefig(OUT / "secondary_lu2018_cycle.png", dpi=110)
    plt.close(fig)


def table_figure(runs: dict[str, tuple[PeriodicResult, PeriodicResult]]) -> dict[str, Any]:
    """Per preset: the direct film and the table, at the same (default) tolerances."""
    fig, ax = plt.subplots(len(runs), 1, figsize=(9, 7), sharex=True)
    out: dict[str, Any] = {}
    for a, (label, (d, t)) in zip(ax, runs.items(), strict=True):
        s = d.samples
        c = 50e-6 if label == "lu2018" else 22e-6
        deg = s["crank_angle_deg"]
        o = np.argsort(deg)
        for key, name in (("e_top_m", "e_t"), ("e_bottom_m", "e_b")):
            a.plot(deg[o], s[key][o] / c, "-", label=f"{name}/c direct")
            a.plot(deg[o], t.samples[key][o] / c, "--", label=f"{name}/c table")

        def pk(cy: dict[str, Any]) -> float:
            return max([e["impact_velocity_m_per_s"] for e in cy["slap_events"]] or [0.0])

        out[label] = {}
        for form, r in (("table", t),):
            u = r.samples
            rms = {k: float(np.sqrt(np.mean((s[k] - u[k]) ** 2)) / c) for k in ("e_top_m", "e_bottom_m")}
            out[label][form] = {
                "rms_c": rms,
                "max_c": {k: float(np.abs(s[k] - u[k]).max() / c) for k in ("e_top_m", "e_bottom_m")},
                "v_imp": (pk(d.cycle), pk(r.cycle)),
                "fmep": (d.cycle["fmep_pa"], r.cycle["fmep_pa"]),
                "tke": (d.cycle["transverse_kinetic_energy_j"], r.cycle["transverse_kinetic_energy_j"]),
                "min_film": (d.cycle["min_film_m"], r.cycle["min_film_m"]),
                "cycles": (d.cycles_used, r.cycles_used),
                "steps_per_sample": (float(s["integrator_steps"].mean()), float(u["integrator_steps"].mean())),
            }
        worst = max(out[label]["table"]["rms_c"].values())
        a.set_ylabel("eccentricity / c")
        a.set_title(f"{label}: film table against the direct solver (RMS {worst:.4f} c)")
        a.grid(alpha=0.3)
        a.legend(fontsize=7, ncol=2)
    ax[-1].set_xlabel("crank angle [deg after firing TDC]")
    fig.tight_layout()
    fig.savefig(OUT / "secondary_table_vs_direct.png", dpi=110)
    plt.close(fig)
    return out


def starvation_figure(cache: str) -> dict[str, Any]:
    grid: dict[str, Any] = {"grid_circumferential": 9, "grid_axial": 13, "max_cycles": 8}
    cases: dict[str, dict[str, Any]] = {
        "reynolds, flooded": {"cavitation_model": "reynolds"}, "jfo, flooded": {"cavitation_model": "jfo"},
        "jfo, h_oil 5 um": {"cavitation_model": "jfo", "oil_film_inlet_m": 5e-6},
        "jfo, h_oil 3 um": {"cavitation_model": "jfo", "oil_film_inlet_m": 3e-6},
    }  # fmt: skip
    fig, ax = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
    out: dict[str, Any] = {}
    for label, kw in cases.items():
        res = lu(cache, **grid, **kw)
        s = res.samples
        deg = s["crank_angle_deg"]
        o = np.argsort(deg)
        ax[0].plot(deg[o], s["e_top_rate_m_per_s"][o], label=label)
        ax[1].plot(deg[o], s["h_min_m"][o] * 1e6, label=label)
        ax[2].plot(deg[o], s["p_contact_max_Pa"][o] / 1e6, label=label)
        out[label] = summary(res) | {"converged": res.converged, "history": res.history}
    ax[0].set_ylabel("e_t' [m/s]")
    ax[1].set_ylabel("min film [um]")
    ax[2].set_ylabel("max asperity pressure [MPa]")
    ax[2].set_xlabel("crank angle [deg after firing TDC]")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    ax[0].set_title("Lu 2018 preset, starved inlet (jfo), 9 x 13 nodes per pad")
    fig.tight_layout()
    fig.savefig(OUT / "secondary_starvation.png", dpi=110)
    plt.close(fig)
    return out


def jfo_mesh_study() -> dict[str, Any]:
    """lu2018 with jfo (flooded, mass conserving, the impact metric) on three grids: the cycle's slap and
    friction, and every crossing's peak speed."""
    out = {}
    for nv, nz in ((9, 13), (17, 25), (33, 49)):
        p = lu2018_params(cavitation_model="jfo", grid_circumferential=nv, grid_axial=nz)
        res = periodic_steady_state_secondary(p, LU2018_RPM, lu2018_pressure_pa, 1440)
        cy = res.cycle
        out[f"{nv} x {nz}"] = {
            "cycles_used": res.cycles_used,
            "impacts": [
                (round(e["crank_deg"], 1), e["end"], round(e["impact_velocity_m_per_s"], 4)) for e in cy["slap_events"]
            ],
            "tke_uj": cy["transverse_kinetic_energy_j"] * 1e6,
            "max_ks_mj": cy["max_kinetic_energy_j"] * 1e3,
            "crossings": [
                (round(x["crank_deg"], 1), x["end"], round(x["peak_velocity_m_per_s"], 4)) for x in cy["crossings"]
            ],
            "friction_j": cy["friction_loss_j"],
            "fmep_kpa": cy["fmep_pa"] / 1e3,
            "min_film_um": cy["min_film_m"] * 1e6,
            "min_film_deg": cy["min_film_crank_deg"],
            "max_tilt_mrad": cy["max_tilt_rad"] * 1e3,
            "film_mass_balance_ratio": cy["film_mass_balance_ratio"],
        }
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--starvation", action="store_true", help="also the jfo starvation runs (minutes)")
    ap.add_argument("--jfo-mesh", action="store_true", help="also jfo's mesh study (minutes)")
    ap.add_argument("--no-main", action="store_true", help="without the Lu and moto runs and their figures")
    args = ap.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    cache = tempfile.mkdtemp(prefix="piston_vib_docs_")
    numbers: dict[str, Any] = {}
    if not args.no_main:
        numbers |= main_runs(cache)
    if args.starvation:
        numbers["starvation"] = starvation_figure(cache)
    if args.jfo_mesh:
        numbers["jfo_mesh"] = jfo_mesh_study()
    print(json.dumps(numbers, indent=1, default=lambda o: float(o) if isinstance(o, np.floating) else str(o)))


def main_runs(cache: str) -> dict[str, Any]:
    """The Lu and moto runs: the cycle figure, table against direct, moto at 6000 rpm, Lu's grid doubling."""
    rey, gum = lu(cache), lu(cache, cavitation_model="gumbel")
    cycle_figure({"reynolds": rey, "gumbel": gum})
    numbers: dict[str, Any] = {"lu2018_reynolds": summary(rey), "lu2018_gumbel": summary(gum)}
    numbers["lu2018_crossings"] = {k: crossings(rey.samples, k) for k in ("e_top_m", "e_bottom_m", "tilt_rad")}
    rey_t = lu(cache, film_solver="table")
    pm = moto_127cc_pressure_model().pressure_pa
    moto = [periodic_steady_state_secondary(moto_127cc_params(**METRIC, **kw), 3000.0, pm, 1440, cache_dir=cache)
            for kw in ({}, {"film_solver": "table"})]  # fmt: skip
    numbers["moto_127cc"] = summary(moto[0], 22e-6)
    numbers["table_vs_direct"] = table_figure({"lu2018": (rey, rey_t), "moto_127cc": (moto[0], moto[1])})
    m6 = {cav: periodic_steady_state_secondary(moto_127cc_params(**METRIC, cavitation_model=cav), 6000.0, pm, 1440)
          for cav in ("gumbel", "reynolds")}  # fmt: skip
    numbers["moto_6000rpm"] = {
        cav: {"max_abs_side_force_n": float(np.abs(r.samples["F_side_N"]).max()),
              "peak_end_speed_m_s": float(max(np.abs(r.samples["e_top_rate_m_per_s"]).max(),
                                              np.abs(r.samples["e_bottom_rate_m_per_s"]).max())),
              "min_film_um": r.cycle["min_film_m"] * 1e6, "min_film_deg": r.cycle["min_film_crank_deg"],
              "fmep_kpa": r.cycle["fmep_pa"] / 1e3, "max_contact_pa": r.cycle["max_contact_pressure_pa"]}
        for cav, r in m6.items()
    }  # fmt: skip
    fine = lu(cache, grid_circumferential=33, grid_axial=49)
    numbers["lu2018_grid_doubled"] = summary(fine)
    s, f = rey.samples, fine.samples
    numbers["grid_doubling_share_of_cycle_max"] = {
        k: float(np.abs(s[k] - f[k]).max() / np.abs(s[k]).max())
        for k in ("F_film_N", "M_film_N_m", "F_friction_N", "e_top_m", "e_bottom_m", "tilt_rad")
    }
    return numbers


if __name__ == "__main__":
    main()
