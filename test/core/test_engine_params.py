"""The engine description as parameters (issue 22): its values, the layout it gives, the presets, bad input."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from piston_vib_core.engine.cylinder_layout import CylinderLayout
from piston_vib_core.errors import PistonVibError
from piston_vib_core.params import ENGINE_NAMES, PARAM_SPECS, ParameterError, PistonParams, from_mapping
from piston_vib_core.params_files import load_params, load_preset, parse_overrides, preset_operating_point

EXE = Path(sys.prefix) / "bin" / "piston-vib"


def test_one_cylinder_is_the_default_and_every_engine_setting_is_a_canonical_parameter() -> None:
    p = PistonParams()
    assert (p.cylinders, p.layout, p.bank_angle_deg, p.firing_order, p.crank_throw_deg) == (
        1,
        "inline",
        None,
        None,
        None,
    )
    assert set(ENGINE_NAMES) == {
        "cylinders",
        "layout",
        "bank_angle_deg",
        "firing_order",
        "crank_throw_deg",
        "cylinder_pitch_m",
    }
    assert set(ENGINE_NAMES) <= set(PARAM_SPECS)
    assert p.cylinder(1) is p  # a single is its own first cylinder


def test_firing_order_and_throws_read_as_lists_or_text_the_same() -> None:
    a = from_mapping({"cylinders": 4, "firing_order": [1, 3, 4, 2], "crank_throw_deg": [0, 180, 180, 0]})
    b = from_mapping(parse_overrides(["cylinders=4", "firing_order=1-3-4-2", "crank_throw_deg=0,180,180,0"]))
    assert a == b and a.firing_order == "1-3-4-2" and a.crank_throw_deg == "0,180,180,0"


def test_a_per_cylinder_override_changes_that_cylinder_only_and_round_trips(tmp_path: Path) -> None:
    path = tmp_path / "engine.yaml"
    path.write_text("cylinders: 4\nfiring_order: [1, 3, 4, 2]\ncylinder_3:\n  clearance_m: 0.3e-3\n")
    from_file = load_params(path)
    from_set = from_mapping(parse_overrides(["cylinders=4", "firing_order=1-3-4-2", "cylinder_3.clearance_m=0.3e-3"]))
    assert from_file == from_set
    assert from_file.cylinder(3).clearance_m == 0.3e-3
    assert [from_file.cylinder(k).clearance_m for k in (1, 2, 4)] == [PistonParams().clearance_m] * 3
    assert from_file.cylinder(3).cylinders == 1 and from_file.cylinder(3).cylinder_overrides == ()
    assert from_file.to_dict()["cylinder_3.clearance_m"] == 0.3e-3
    assert from_mapping(from_file.to_dict()) == from_file


def test_a_ros_params_file_nests_the_override_under_cylinder_k(tmp_path: Path) -> None:
    path = tmp_path / "ros.yaml"
    path.write_text("/**:\n  ros__parameters:\n    cylinders: 2\n    cylinder_2:\n      heat_release_j: 200.0\n")
    p = load_params(path)
    assert p.cylinder(2).heat_release_j == 200.0 and p.cylinder(1).heat_release_j == PistonParams().heat_release_j


BAD = [
    ({"cylinders": 4, "firing_order": "1-3-3-2"}, "firing_order", "each of the cylinders 1..4 exactly once"),
    ({"cylinders": 4, "firing_order": "1-3-2"}, "firing_order", "each of the cylinders 1..4 exactly once"),
    ({"cylinders": 2, "firing_order": "0-1"}, "firing_order", "cylinder numbers"),
    ({"cylinders": 4, "bank_angle_deg": 60.0}, "bank_angle_deg", "applies to layout=v only"),
    ({"cylinders": 2, "layout": "boxer", "bank_angle_deg": 180.0}, "bank_angle_deg", "180"),
    ({"cylinders": 2, "layout": "v"}, "bank_angle_deg", "layout=v needs"),
    ({"layout": "v", "bank_angle_deg": 90.0}, "layout", "cylinders >= 2"),
    ({"cylinders": 2, "layout": "w"}, "layout", "one of inline, v, boxer"),
    ({"cylinders": 3, "crank_throw_deg": "0,120"}, "crank_throw_deg", "one angle per cylinder (3)"),
    ({"cylinders": 2, "crank_throw_deg": "0,nan"}, "crank_throw_deg", "finite angle"),
    ({"cylinders": 2, "cylinder_3.clearance_m": 1e-4}, "cylinder_3.clearance_m", "no cylinder 3: cylinders=2"),
    ({"cylinders": 2, "cylinder_2.clearnce_m": 1e-4}, "cylinder_2.clearnce_m", "did you mean cylinder_2.clearance_m"),
    ({"cylinders": 2, "cylinder_2.firing_order": "1-2"}, "cylinder_2.firing_order", "the same for every cylinder"),
    ({"cylinders": 2, "cylinder_2.clearance_m": -1.0}, "cylinder_2.clearance_m", "(0, 0.01]"),
    # A rule between two parameters of the cylinder names the cylinder's key too.
    ({"cylinders": 2, "cylinder_2.clearance_m": 0.5e-6}, "cylinder_2.film_min_thickness_m", "below clearance_m"),
    ({"cylinders": 0}, "cylinders", "an integer in [1, 16]"),
]


@pytest.mark.parametrize(("values", "key", "why"), BAD)
def test_bad_engine_input_is_one_line_naming_it(values: dict, key: str, why: str) -> None:
    with pytest.raises(ParameterError) as info:
        from_mapping(values)
    text = str(info.value)
    assert isinstance(info.value, PistonVibError)
    assert "\n" not in text and f" {key}=" in f" {text.split(' ', 2)[-1]}" and why in text, text


def test_throws_not_firing_within_a_cycle_are_refused_naming_the_firing_order() -> None:
    p = from_mapping({"cylinders": 3, "crank_throw_deg": "0,0,0", "firing_order": "1-2-3"})  # all TDC at once
    with pytest.raises(ParameterError, match=r"^invalid parameter firing_order='1-2-3': .*720 deg"):
        CylinderLayout.from_params(p)


def test_layouts_from_the_description() -> None:
    i4 = CylinderLayout.from_params(from_mapping({"cylinders": 4, "firing_order": "1-3-4-2"}))
    assert i4.throw_deg == (0.0, 180.0, 180.0, 0.0) and i4.firing_phase_deg == (0.0, 540.0, 180.0, 360.0)
    i3 = CylinderLayout.from_params(from_mapping({"cylinders": 3, "firing_order": "1-3-2"}))
    assert i3.throw_deg == (0.0, 240.0, 120.0) and i3.firing_phase_deg == (0.0, 480.0, 240.0)
    assert i3.x_m == pytest.approx((-1.2 * 2 * 0.02845, 0.0, 1.2 * 2 * 0.02845))  # the derived pitch
    twin = CylinderLayout.from_params(
        from_mapping({"cylinders": 2, "layout": "v", "bank_angle_deg": 90.0, "crank_throw_deg": "0,0"})
    )
    assert twin.bank_deg == (45.0, -45.0) and twin.firing_phase_deg == (0.0, 270.0) and twin.x_m == (0.0, 0.0)
    boxer = CylinderLayout.from_params(from_mapping({"cylinders": 2, "layout": "boxer"}))
    assert boxer.throw_deg == (0.0, 180.0) and boxer.firing_phase_deg == (0.0, 360.0)
    # Given throws agree with the derived even-firing ones.
    given = CylinderLayout.from_params(
        from_mapping({"cylinders": 4, "firing_order": "1-3-4-2", "crank_throw_deg": "0,180,180,0"})
    )
    assert given == i4


@pytest.mark.parametrize(("preset", "single"), [("lu2018_i4", "lu2018"), ("moto_v2_90", "moto_127cc")])
def test_engine_presets_are_their_singles_cylinders(preset: str, single: str) -> None:
    engine = load_preset(preset)
    for k in range(1, engine.cylinders + 1):
        assert engine.cylinder(k) == load_preset(single)  # the piston, rod, film and pressure, unchanged
    assert preset_operating_point(preset) == preset_operating_point(single)


def test_lu2018_i4_is_a_flat_crank_inline_4_firing_1_3_4_2_at_1680_rpm() -> None:
    p = load_preset("lu2018_i4")
    layout = CylinderLayout.from_params(p)
    assert (p.cylinders, p.layout, layout.firing_order) == (4, "inline", (1, 3, 4, 2))
    assert layout.throw_deg == (0.0, 180.0, 180.0, 0.0)
    assert preset_operating_point("lu2018_i4") == {"rpm": 1680.0}
    v2 = CylinderLayout.from_params(load_preset("moto_v2_90"))
    assert v2.layout == "v" and v2.bank_deg == (45.0, -45.0) and v2.throw_deg == (0.0, 0.0)


def test_cli_refuses_a_bad_firing_order_in_one_line(tmp_path: Path, subprocess_env: dict[str, str]) -> None:
    out = tmp_path / "out"
    res = subprocess.run(
        [str(EXE), "solve", "--preset", "lu2018_i4", "--set", "firing_order=1-3-4-4", "--out", str(out)],
        capture_output=True,
        text=True,
        env=subprocess_env,
        timeout=300,
    )
    assert res.returncode == 2
    assert res.stderr.strip().splitlines() == [
        "piston-vib solve: error: invalid parameter firing_order='1-3-4-4': must name each of the cylinders 1..4 "
        "exactly once"
    ]
    assert not out.exists()


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        (
            {"preset": "seed_127cc", "excitation": "engine", "vary": {"cylinders": [1, 2]}},
            "vary.cylinders: the results have columns per cylinder, so a sweep is of one engine",
        ),
        (
            {"preset": "lu2018_i4", "model": "squeeze", "vary": {"cylinder_5.clearance_m": [4e-5, 5e-5]}},
            "cylinder_5.clearance_m: no cylinder 5 (cylinders=4)",
        ),
        (
            {"preset": "lu2018_i4", "model": "squeeze", "vary": {"cylinder_3.clearence_m": [4e-5, 5e-5]}},
            "vary.cylinder_3.clearence_m: clearence_m is not a per-cylinder parameter (did you mean "
            "cylinder_3.clearance_m?)",
        ),
        (
            {"preset": "lu2018_i4", "model": "squeeze", "vary": {"cylinder_3.firing_order": ["1-2-3-4"]}},
            "firing_order is not a per-cylinder parameter",
        ),
        (
            {"preset": "lu2018_i4", "excitation": "step", "vary": {"clearance_m": [4e-5, 5e-5]}},
            "excitation=step: an engine of 4 cylinders runs on its pressures",
        ),
        (
            {"preset": "moto_127cc", "model": "squeeze", "vary": {"firing_order": ["1"]}},
            "firing_order: not used: a single cylinder",
        ),
        (
            {"preset": "lu2018_i4", "model": "squeeze", "vary": {"cylinder_2.clearance_m": [1.0]}},
            "vary.cylinder_2.clearance_m[0]=1.0: a finite number in (0, 0.01] [m]",
        ),
    ],
)
def test_a_bad_engine_sweep_is_one_error_naming_it(spec: dict, message: str) -> None:
    from piston_vib_ros.sweep.spec import SpecError, parse_spec

    with pytest.raises(SpecError) as info:
        parse_spec(spec, Path("."))
    assert message in str(info.value) and "\n" not in str(info.value), str(info.value)


def test_inputs_from_outside_read_the_engine_and_an_engines_combustion_settings() -> None:
    """Replay and the live node take the engine description (it makes an engine); a single cylinder's
    pressure comes from the inputs, an engine's cylinders without a pressure topic run on their model."""
    from piston_vib_core.params import COMBUSTION_NAMES
    from piston_vib_ros.sweep.quantities import not_read_from_inputs

    for model in ("seed", "squeeze", "secondary"):
        assert not set(ENGINE_NAMES) & not_read_from_inputs(model, 1)
        assert not set(ENGINE_NAMES) & not_read_from_inputs(model, 4)
        assert set(COMBUSTION_NAMES) <= not_read_from_inputs(model, 1)
        assert not set(COMBUSTION_NAMES) & not_read_from_inputs(model, 4)
