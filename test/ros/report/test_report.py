"""`piston-vib report`: one self-contained HTML page of a solve folder, a sweep folder or a recording, made by
the real command in a subprocess; bad input is one line, exit 2 (1 when OUT cannot be written), nothing left."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from mcap_util import assert_one_line_error, run_cli
from sweep_util import run_sweep, write_spec

from piston_vib_ros.demo.synthetic import write_joint_state_bag
from piston_vib_ros.report.content import fmt
from piston_vib_ros.report.runs import MAX_POINTS
from piston_vib_ros.report.units import engineering

SWEEP = {
    "preset": "moto_127cc",
    "model": "squeeze",
    "method": "time",
    "samples": 1000,
    "periods": 2,
    "set": {"film_model": "full", "clearance_m": 200e-6, "viscosity_pa_s": 3e-5},
    "vary": {"rpm": [2000, 5000], "crank_radius_m": [0.025, 0.2]},  # 0.2 m: longer than the rod, fails
}


def figures(page: str) -> int:
    return len(re.findall(r'<div class="figure" data-figure="\d+">', page))


def assert_self_contained(page: str) -> None:
    assert page.startswith("<!DOCTYPE html>")
    assert not re.search(r"<script[^>]+src=", page) and not re.search(r"<link[^>]+href=", page)
    assert "plotly" in page and "Plotly.newPlot" in page  # plotly.js inline, the figures drawn by it
    meta = json.loads(re.search(r'<script type="application/json" id="report-meta">(.*?)</script>', page)[1])
    assert meta["figures"] == figures(page)


@pytest.fixture(scope="module")
def solve_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("solve") / "run"
    proc = run_cli("solve", "--preset", "moto_127cc", "--model", "squeeze", "--method", "periodic",
                   "--set", "rod_length_m=0.11", "--samples", "1440", "--out", str(out))  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    return out


def test_solve_folder_report(solve_folder: Path, tmp_path: Path) -> None:
    out = tmp_path / "deep" / "report.html"
    proc = run_cli("report", str(solve_folder), "-o", str(out), "--preset", "moto_127cc")
    assert proc.returncode == 0, proc.stderr
    page = out.read_text()
    assert not Path(str(out) + ".part").exists()
    assert_self_contained(page)
    # inputs (pressure, torque) and the outputs (forces, lateral motion) against crank angle
    assert figures(page) == 4 and page.count("crank angle [deg CA]") >= 4
    summary = json.loads((solve_folder / "summary.json").read_text())
    side = summary["kpis"]["side_force_max_abs_n"]
    unit, factor = engineering("side_force_max_abs_n")
    assert unit == "kN" and f"<td>{fmt(side * factor)}</td><td>kN</td>" in page
    # the one parameter set apart from the preset is highlighted, the others are not
    assert re.search(r'<tr class="differs"><td>rod_length_m</td>', page)
    assert len(re.findall(r'<tr class="differs">', page)) == 1
    assert "Slap events (" in page and "Versions" in page and "numpy" in page
    assert "deg CA per sample" not in page  # 0.5 deg per sample is fine enough


def test_coarse_sampling_is_said_on_the_figures(tmp_path: Path) -> None:
    run = tmp_path / "coarse"
    proc = run_cli("solve", "--preset", "moto_127cc", "--model", "squeeze", "--periods", "1", "--samples", "40",
                   "--out", str(run))  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    out = tmp_path / "r.html"
    assert run_cli("report", str(run), "-o", str(out)).returncode == 0
    page = out.read_text()
    assert "18 deg CA per sample: too coarse to resolve a slap" in page


def test_sweep_folder_report(tmp_path: Path, subprocess_env: dict[str, str]) -> None:
    spec, folder = write_spec(tmp_path, SWEEP), tmp_path / "sweep"
    res = run_sweep(spec, folder, "--workers", "1", env=subprocess_env)
    assert res.returncode == 0, res.stderr
    out = tmp_path / "sweep.html"
    proc = run_cli("report", str(folder), "-o", str(out))
    assert proc.returncode == 0, proc.stderr
    page = out.read_text()
    assert_self_contained(page)
    from piston_vib_core.results.kpis import MODEL_KPIS

    assert figures(page) == len(MODEL_KPIS["squeeze"]) * 2  # each KPI against each varied quantity
    assert "Failed cases (2 of 4)" in page and page.count("crank_radius_m") >= 2


@pytest.mark.slow
def test_recording_report_is_decimated_and_streamed(tmp_path: Path) -> None:
    src, rec = tmp_path / "in.mcap", tmp_path / "rec.mcap"
    n = 3 * MAX_POINTS  # 60 000 samples at 10 kHz
    write_joint_state_bag(src, n, rate_hz=10_000)
    assert run_cli("replay", str(src), "-o", str(rec), "--quiet").returncode == 0
    out = tmp_path / "rec.html"
    proc = run_cli("report", str(rec), "-o", str(out))
    assert proc.returncode == 0, proc.stderr
    page = out.read_text().replace("\\u002f", "/")  # plotly's JSON escapes the slashes of topic names
    assert_self_contained(page)
    assert "decimated for display" in page and "every 3th message" in page
    # inputs and outputs against time, the last piston/cycle's groups against crank angle
    assert "Input: /crank/joint_state" in page and "Output: /piston/displacement" in page
    assert "Last cycle (piston/cycle): Forces" in page
    assert figures(page) == 5
    assert "piston-vib replay (seed)" in page  # who made it: the recording's parameter record


@pytest.mark.parametrize(
    "make, fragment",
    [
        (lambda p: p / "missing", "no such file or folder"),
        (lambda p: (p / "empty").mkdir() or p / "empty", "neither a solve folder"),
        (lambda p: (p / "x.mcap").write_text("not mcap") and p / "x.mcap", "x.mcap: not an MCAP file"),
    ],
)
def test_bad_run_is_one_line_exit_2_nothing_written(tmp_path: Path, make, fragment: str) -> None:
    out = tmp_path / "r.html"
    proc = run_cli("report", str(make(tmp_path)), "-o", str(out))
    assert_one_line_error(proc, fragment)
    assert proc.returncode == 2 and not out.exists() and not Path(str(out) + ".part").exists()


def test_unwritable_output_is_exit_1(solve_folder: Path) -> None:
    proc = run_cli("report", str(solve_folder), "-o", "/sys/fs/report.html")
    assert_one_line_error(proc, "cannot write")
    assert proc.returncode == 1 and not Path("/sys/fs/report.html.part").exists()
