"""The report in a real browser: headless Chromium (Debian's `chromium`, `make browser` installs it) opens the
page from disk with no network, runs its scripts within a virtual time budget and dumps the DOM it rendered;
the test fails on any console message, counts the figures plotly drew, finds a value of summary.json on the
page and saves a screenshot. Skipped, saying why, where chromium cannot be had."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest
from mcap_util import run_cli

from piston_vib_ros.report.content import fmt
from piston_vib_ros.report.units import engineering

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(
        CHROMIUM is None, reason="chromium is not installed (`make browser` installs Debian's package as root)"
    ),
]
SCREENSHOT = os.environ.get("PISTON_VIB_REPORT_SCREENSHOT")  # where to keep the screenshot (docs/figures)


def chromium(*args: str, profile: Path) -> subprocess.CompletedProcess[str]:
    cmd = [str(CHROMIUM), "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-extensions",
           f"--user-data-dir={profile}", "--enable-logging=stderr", "--v=0", "--virtual-time-budget=20000",
           "--proxy-server=127.0.0.1:9", "--window-size=1280,2200", *args]  # fmt: skip
    return subprocess.run(cmd, capture_output=True, text=True, timeout=180, check=False)


def console_messages(stderr: str) -> list[str]:
    return [ln for ln in stderr.splitlines() if ":CONSOLE" in ln]


def test_report_renders_in_chromium(tmp_path: Path) -> None:
    run = tmp_path / "run"
    proc = run_cli("solve", "--preset", "moto_127cc", "--model", "squeeze", "--method", "periodic",
                   "--samples", "1440", "--out", str(run))  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    page = tmp_path / "report.html"
    assert run_cli("report", str(run), "-o", str(page), "--preset", "moto_127cc").returncode == 0
    url = page.resolve().as_uri()
    dom = chromium("--dump-dom", url, profile=tmp_path / "profile")
    assert dom.returncode == 0, dom.stderr[-2000:]
    assert console_messages(dom.stderr) == [], console_messages(dom.stderr)
    html = dom.stdout
    # plotly adds js-plotly-plot and draws an svg into each figure's div once it has rendered it
    drawn = re.findall(r'<div id="figure-\d+" class="plotly-graph-div js-plotly-plot"', html)
    assert len(drawn) == 4 == html.count('<div class="figure" data-figure='), "not every figure was drawn"
    assert html.count('class="main-svg"') >= 4
    assert ">Forces<" in html and "crank angle [deg CA]" in html  # titles and axes drawn as SVG text
    summary = json.loads((run / "summary.json").read_text())
    unit, factor = engineering("side_force_max_abs_n")
    assert f"<td>{fmt(summary['kpis']['side_force_max_abs_n'] * factor)}</td><td>{unit}</td>" in html
    shot = tmp_path / "report.png"
    res = chromium(f"--screenshot={shot}", url, profile=tmp_path / "profile2")
    assert res.returncode == 0 and shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and shot.stat().st_size > 30_000
    assert console_messages(res.stderr) == [], console_messages(res.stderr)
    if SCREENSHOT:
        shutil.copyfile(shot, SCREENSHOT)


def test_a_saltelli_sweeps_sobol_bars_render_in_chromium(tmp_path: Path, subprocess_env: dict[str, str]) -> None:
    from sweep_util import environ, run_sweep, write_spec

    spec = {"method": "exact", "samples": 400, "sample": {"kind": "saltelli", "n": 8, "seed": 1},
            "vary": {"step_force_n": {"from": 1.0, "to": 10.0}, "clearance_m": {"from": 1e-4, "to": 1e-3}}}  # fmt: skip
    out = tmp_path / "sweep"
    res = run_sweep(write_spec(tmp_path, spec), out, "--workers", "1", "--no-plots", env=environ(subprocess_env))
    assert res.returncode == 0, res.stderr
    page = tmp_path / "sweep.html"
    assert run_cli("report", str(out), "-o", str(page)).returncode == 0
    dom = chromium("--dump-dom", page.resolve().as_uri(), profile=tmp_path / "profile")
    assert dom.returncode == 0, dom.stderr[-2000:]
    assert console_messages(dom.stderr) == [], console_messages(dom.stderr)
    html = dom.stdout
    from piston_vib_ros.sweep.sobol import read_sobol

    varying = {r["kpi"] for r in read_sobol(out / "sobol.csv") if not r["note"]}
    assert len(varying) >= 2  # a bar chart per KPI that varies (the constant ones have a note instead)
    assert html.count('class="trace bars"') == 2 * len(varying)  # S1 and ST drawn in each
