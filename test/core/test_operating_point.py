"""A preset's operating point (its source's speed) reaches solve and a sweep; solve says where its speed came from."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from piston_vib_core.params import DEFAULT_RPM, OPERATING_POINT_NAMES, ParameterError
from piston_vib_core.params_files import list_presets, load_preset, preset_operating_point, preset_path
from piston_vib_ros.sweep.spec import SpecError, parse_spec

EXE = Path(sys.prefix) / "bin" / "piston-vib"
QUICK = ("--model", "squeeze", "--periods", "1", "--samples", "200")


def solve(tmp_path: Path, env: dict[str, str], *args: str) -> tuple[str, dict]:
    out = tmp_path / "out"
    res = subprocess.run(
        [str(EXE), "solve", *args, "--out", str(out)], capture_output=True, text=True, env=env, timeout=300
    )
    assert res.returncode == 0, res.stderr
    return res.stdout, json.loads((out / "summary.json").read_text())


def test_lu2018_states_its_sources_speed_and_the_others_say_they_have_none() -> None:
    assert preset_operating_point("lu2018") == {"rpm": 1680.0}
    for name in list_presets():
        text = preset_path(name).read_text()
        if "rpm" not in preset_operating_point(name):
            assert "states no speed" in text, name  # said in the file, not left to guess
        load_preset(name)  # the operating point is no physical parameter: the preset still loads


def test_solve_runs_a_preset_at_its_speed_and_says_so_first(tmp_path: Path, subprocess_env: dict[str, str]) -> None:
    stdout, summary = solve(tmp_path, subprocess_env, "--preset", "lu2018", *QUICK)
    assert stdout.splitlines()[0] == "speed: 1680 rpm (preset lu2018)"
    assert summary["rpm"] == 1680.0
    stdout, summary = solve(tmp_path, subprocess_env, "--preset", "lu2018", "--rpm", "2000", *QUICK)
    assert stdout.splitlines()[0] == "speed: 2000 rpm (--rpm)" and summary["rpm"] == 2000.0
    stdout, summary = solve(tmp_path, subprocess_env, "--preset", "moto_127cc", *QUICK)
    assert stdout.splitlines()[0] == f"speed: {DEFAULT_RPM:g} rpm (default: preset moto_127cc states no speed)"
    assert summary["rpm"] == DEFAULT_RPM
    stdout, _ = solve(tmp_path, subprocess_env, "--samples", "200")  # the seed's step
    assert stdout.splitlines()[0] == "speed: 600 rpm (step excitation: one revolution per step_period_s)"


def test_a_params_file_states_the_speed_too(tmp_path: Path, subprocess_env: dict[str, str]) -> None:
    path = tmp_path / "p.yaml"
    path.write_text("/**:\n  ros__parameters:\n    rpm: 2500.0\n    oil_temperature_c: 90.0\n")
    stdout, summary = solve(tmp_path, subprocess_env, "--params", str(path), *QUICK)
    assert stdout.splitlines()[0] == f"speed: 2500 rpm (--params {path})" and summary["rpm"] == 2500.0
    path.write_text("/**:\n  ros__parameters:\n    rpm: 0.5\n")
    res = subprocess.run(
        [str(EXE), "solve", "--params", str(path), *QUICK, "--out", str(tmp_path / "bad")],
        capture_output=True,
        text=True,
        env=subprocess_env,
        timeout=120,
    )
    assert res.returncode == 2 and res.stderr.count("\n") == 1, res.stderr
    assert "invalid parameter rpm=0.5" in res.stderr


def test_a_sweep_runs_at_the_presets_speed_unless_it_sets_one(tmp_path: Path) -> None:
    spec = {"preset": "lu2018", "model": "squeeze", "vary": {"oil_temperature_c": [80, 100]}}
    assert parse_spec(spec, tmp_path).settings.fixed["rpm"] == 1680.0
    assert parse_spec({**spec, "set": {"rpm": 2000}}, tmp_path).settings.fixed["rpm"] == 2000.0
    assert parse_spec({**spec, "preset": "moto_127cc"}, tmp_path).settings.fixed["rpm"] == DEFAULT_RPM
    with pytest.raises(SpecError, match="rpm"):
        parse_spec({**spec, "set": {"rpm": 0.5}}, tmp_path)


def test_the_operating_point_is_one_table_shared_by_the_simulator_and_the_sweep() -> None:
    from piston_vib_core.params import OPERATING_POINT_SPECS
    from piston_vib_ros.settings import SIMULATOR
    from piston_vib_ros.sweep.quantities import OPERATING_SPECS

    for name in OPERATING_POINT_NAMES:
        assert SIMULATOR[name].spec is OPERATING_POINT_SPECS[name]
        assert OPERATING_SPECS[name] is OPERATING_POINT_SPECS[name]
    with pytest.raises(ParameterError):
        OPERATING_POINT_SPECS["rpm"].check("rpm", 1e9)
