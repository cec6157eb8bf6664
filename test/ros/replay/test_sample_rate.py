"""The secondary model's slap events and cycle metrics do not depend on the bench's sample rate.

The cycle tracker reads every integrator point (virtual points at most integrator_max_step_deg apart
between the samples), so an impact is located inside the steps, not at the samples
(piston_vib_core/models/secondary/cycle.py). Proof on lu2018 at 1680 rpm through `replay` of two bench
files of the same excitation: one at 18 deg per sample, one at 0.25 deg per sample whose cylinder pressure is
the coarse file's, linear in time between its samples (the input a coarse bench gives is all the model can
know; the integrator interpolates it the same way). Both outputs are read back with mcap-ros2-support.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from mcap_util import read_mcap_ros2, run_cli

from piston_vib_core.models.secondary.presets import LU2018_RPM, lu2018_pressure_pa
from piston_vib_ros import topics
from piston_vib_ros.replay.secondary_outputs import parse_cycle_summary

pytestmark = pytest.mark.slow

CYCLES = 3  # from -360 deg: cycle 1 is complete and settled enough to compare
METRICS = ("transverse_kinetic_energy_j", "max_kinetic_energy_j", "friction_loss_j", "fmep_pa", "min_film_m",
           "max_abs_eps_top", "max_abs_eps_bottom", "max_tilt_rad")  # fmt: skip


def _bench_file(folder: Path, name: str, step_deg: float) -> Path:
    omega = LU2018_RPM * 2.0 * math.pi / 60.0
    coarse_deg = -360.0 + 18.0 * np.arange(round(720.0 * CYCLES / 18.0) + 2)
    deg = -360.0 + step_deg * np.arange(round(720.0 * CYCLES / step_deg) + 2)
    t = np.radians(deg + 360.0) / omega
    pressure = np.interp(deg, coarse_deg, lu2018_pressure_pa(np.radians(coarse_deg)))
    path = folder / f"{name}.csv"
    rows = "".join(
        f"{a!r},{b!r},0.0,{c!r}\n" for a, b, c in zip(t.tolist(), deg.tolist(), pressure.tolist(), strict=True)
    )
    path.write_text("time,angle,torque,pressure\n" + rows)  # the torque is not read where there is pressure
    return path


def _cycle(folder: Path, csv: Path) -> tuple[dict[str, float], list[dict[str, float]]]:
    out = folder / f"{csv.stem}.mcap"
    proc = run_cli("replay", "--input", str(csv), "--map", "theta_rad=angle[deg]", "torque_n_m=torque[N m]",
                   "pressure_pa=pressure[Pa]",
                   "-o", str(out), "--preset", "lu2018", "--model", "secondary", "--set", "film_solver=table",
                   "--quiet")  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    msgs = read_mcap_ros2(out)["/" + topics.CYCLE_SUMMARY_TOPIC]  # the root namespace
    blocks = []
    for _, m in msgs:
        dims = m["layout"]["dim"]
        blocks.append(parse_cycle_summary([d["label"] for d in dims], [d["size"] for d in dims], m["data"]))
    (block,) = [b for b in blocks if b[0]["cycle"] == 1.0]
    return block


def test_the_same_slap_events_and_cycle_metrics_at_18_and_at_0_25_deg_per_sample(tmp_path: Path) -> None:
    (fine, fine_events), (coarse, coarse_events) = (
        _cycle(tmp_path, _bench_file(tmp_path, name, step)) for name, step in (("fine", 0.25), ("coarse", 18.0))
    )
    assert fine["complete"] == coarse["complete"] == 1.0
    assert fine_events, "lu2018 slaps in cycle 1"
    assert len(coarse_events) == len(fine_events)
    for c, f in zip(coarse_events, fine_events, strict=True):
        assert (c["end"], c["side"]) == (f["end"], f["side"])
        assert abs(c["crank_deg"] - f["crank_deg"]) <= 0.1
        assert c["impact_velocity_m_per_s"] == pytest.approx(f["impact_velocity_m_per_s"], rel=0.01)
        assert c["kinetic_energy_j"] == pytest.approx(f["kinetic_energy_j"], rel=0.01)
    for key in METRICS:
        assert coarse[key] == pytest.approx(fine[key], rel=0.01), key
    assert abs(coarse["min_film_crank_deg"] - fine["min_film_crank_deg"]) <= 0.5
    # the summary row's own count agrees with its event table
    assert coarse["slap_count"] == len(coarse_events) and fine["slap_count"] == len(fine_events)
