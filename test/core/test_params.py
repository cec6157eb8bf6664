"""Parameters: presets, overrides, validation messages, viscosity table."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

import piston_vib_core as pv
from piston_vib_core.params import ParameterError, UnknownParameterError, from_mapping
from piston_vib_core.params_files import load_params, parse_override, read_param_file
from piston_vib_core.viscosity import oil_viscosity_pa_s

REPO = Path(__file__).resolve().parents[2]


def test_preset_equals_documented_defaults() -> None:
    assert pv.load_preset("seed_127cc") == pv.PistonParams()
    assert (REPO / "config" / "seed_127cc.yaml").is_file()


def test_overrides_one_by_one() -> None:
    p = pv.load_preset("seed_127cc", oil_temperature_c=100.0)
    assert p.oil_temperature_c == 100.0 and p.clearance_m == 0.5e-3
    assert p.replace(clearance_m=25e-6).clearance_m == 25e-6
    assert p.replace(viscosity_pa_s=0.01).viscosity == 0.01


@pytest.mark.parametrize(
    ("key", "value", "fragment"),
    [
        ("mass_lateral_kg", -0.1, "(0"),
        ("clearance_m", 0.0, "(0"),
        ("rod_length_m", 0.02, "crank_radius_m"),
        ("harmonics", 2.5, "integer"),
        ("oil_grade", "olive", "one of"),
        ("oil_temperature_c", 250.0, "200"),
        ("crank_radius_m", "big", "number"),
        ("crank_radius_m", True, "number"),
        ("viscosity_pa_s", math.nan, "finite"),
        ("bore_m", 0.05, "unknown parameter"),
    ],
)
def test_invalid_values_name_key_value_and_range(key: str, value: object, fragment: str) -> None:
    with pytest.raises(ParameterError) as info:
        from_mapping({key: value})
    msg = str(info.value)
    assert key in msg and repr(value) in msg and fragment in msg
    assert info.value.key == key


def test_yaml_plain_and_ros_forms(tmp_path: Path) -> None:
    (tmp_path / "plain.yaml").write_text("clearance_m: 25e-6\noil_grade: SAE 10W-40\n")
    (tmp_path / "ros.yaml").write_text(
        "piston_dynamics:\n  ros__parameters:\n    clearance_m: 2.5e-5\n    model: seed\n"
    )
    assert load_params(tmp_path / "plain.yaml").oil_grade == "SAE10W40"
    assert load_params(tmp_path / "plain.yaml").clearance_m == 25e-6
    # keys of whoever else reads the file (the nodes' settings) are named by the caller
    assert read_param_file(tmp_path / "ros.yaml", "piston_dynamics", other_keys={"model"}) == {"clearance_m": 2.5e-5}
    with pytest.raises(UnknownParameterError, match="model='seed'"):  # the core alone knows no `model`
        load_params(tmp_path / "ros.yaml")
    (tmp_path / "bad.yaml").write_text("clearance_m: [1, 2\n")
    with pytest.raises(ParameterError, match="not valid YAML"):
        load_params(tmp_path / "bad.yaml")


def test_parse_override() -> None:
    assert parse_override("clearance_m=2e-5") == ("clearance_m", 2e-5)
    assert parse_override("oil_grade=SAE40") == ("oil_grade", "SAE40")
    with pytest.raises(ParameterError):
        parse_override("clearance_m")


@pytest.mark.parametrize(("temp", "mpa_s"), [(40, 90.3), (80, 14.7), (100, 8.16), (120, 5.13), (150, 2.99)])
def test_sae30_viscosity_table(temp: float, mpa_s: float) -> None:
    assert oil_viscosity_pa_s("SAE30", temp) * 1e3 == pytest.approx(mpa_s, rel=0.01)


def test_other_grades_pass_their_points_and_refuse_out_of_range() -> None:
    for grade, fit in pv.OIL_GRADES.items():
        for temp, mpa_s in fit.points:
            assert oil_viscosity_pa_s(grade, temp) * 1e3 == pytest.approx(mpa_s, rel=0.01)
        assert oil_viscosity_pa_s(grade, 20) > oil_viscosity_pa_s(grade, 100) > oil_viscosity_pa_s(grade, 150)
    with pytest.raises(ValueError, match="range"):
        oil_viscosity_pa_s("SAE30", -40)


def test_misspelled_keys_in_files_name_the_nearest_parameter(tmp_path: Path) -> None:
    plain = tmp_path / "plain.yaml"
    plain.write_text("clearence_m: 2.5e-5\n")
    with pytest.raises(UnknownParameterError, match=r"clearence_m=2.5e-05: did you mean clearance_m\?"):
        load_params(plain)
    ros = tmp_path / "ros.yaml"
    ros.write_text("/**:\n  ros__parameters:\n    clearence_m: 2.5e-5\n")
    with pytest.raises(UnknownParameterError, match="did you mean clearance_m"):
        read_param_file(ros, "piston_dynamics")
    with pytest.raises(UnknownParameterError, match="did you mean clearance_m"):
        from_mapping({"clearence_m": 1e-4})
    with pytest.raises(UnknownParameterError, match="zzzz=1: known: ") as info:  # nothing close: the list
        from_mapping({"zzzz": 1})
    known = str(info.value).split("known: ", 1)[1].split(", ")
    assert known == sorted(known) and {"clearance_m", "clearance_cold_m", "compression_ratio", "skirt_length_m"} <= set(
        known
    )


def test_ros_sections_apply_as_rcl_applies_them(tmp_path: Path) -> None:
    path = tmp_path / "graph.yaml"
    path.write_text(
        "/**:\n  ros__parameters:\n    clearance_m: 1.0e-4\n    oil_temperature_c: 60.0\n"
        "bench_simulator:\n  ros__parameters:\n    rpm: 6000.0\n    bogus_key: 1\n"  # another node's: not ours to judge
        "/ns/piston_dynamics:\n  ros__parameters:\n    oil_temperature_c: 80.0\n"
    )
    assert read_param_file(path, "piston_dynamics") == {"clearance_m": 1e-4, "oil_temperature_c": 80.0}
    only_sim = tmp_path / "sim.yaml"
    only_sim.write_text("bench_simulator:\n  ros__parameters:\n    clearance_m: 1.0e-4\n")
    with pytest.raises(ParameterError, match="has no section for /\\*\\* or piston_dynamics"):
        read_param_file(only_sim, "piston_dynamics")


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("clearance_m: [1, 2\n", "is not valid YAML (expected ',' or ']', but got '<stream end>' at line 2, column 1)"),
        ("- 1\n- 2\n", "must hold a mapping"),
        ("/**:\n  ros__parameters: 5\n", "must be a mapping"),
    ],
)
def test_broken_files_give_one_line(tmp_path: Path, text: str, fragment: str) -> None:
    path = tmp_path / "p.yaml"
    path.write_text(text)
    with pytest.raises(ParameterError) as info:
        load_params(path)
    assert fragment in str(info.value) and "\n" not in str(info.value)
    with pytest.raises(ParameterError, match="cannot be read"):
        load_params(tmp_path / "missing.yaml")
