"""Physical parameters as ROS parameters: descriptors, conversions, presets through rcl's parser."""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

import pytest
from rcl_interfaces.msg import ParameterType
from rclpy.parameter import Parameter

from piston_vib_core.params import PARAM_NAMES, PARAM_SPECS, PistonParams
from piston_vib_core.params_files import list_presets, load_preset, preset_path
from piston_vib_ros.nodes import ros_params
from piston_vib_ros.nodes.dynamics import DynamicsNode

REPO = Path(__file__).resolve().parents[3]


def test_every_field_has_a_descriptor_with_unit_range_and_rule() -> None:
    for name in PARAM_NAMES:
        spec = PARAM_SPECS[name]
        d = ros_params.descriptor(name)
        assert d.name == name
        if spec.unit:
            assert f"[{spec.unit}]" in d.description
        assert spec.allowed().split(" [")[0] in d.additional_constraints
        if spec.kind is float:
            assert d.type == ParameterType.PARAMETER_DOUBLE
            (r,) = d.floating_point_range
            assert r.to_value == spec.high
            assert r.from_value == (ros_params.DERIVED if spec.optional else spec.low)
        elif spec.kind is int:
            assert d.type == ParameterType.PARAMETER_INTEGER
            (r,) = d.integer_range
            assert (r.from_value, r.to_value) == (spec.low, spec.high)
        elif spec.kind is bool:
            assert d.type == ParameterType.PARAMETER_BOOL
        elif spec.kind is list:  # a flat double array; [] (null) would type as bytes: typed by the core
            assert d.dynamic_typing and "[] = null" in d.description
        else:
            assert d.type == ParameterType.PARAMETER_STRING
        assert not d.read_only
    assert ros_params.descriptor("crank_radius_m", read_only=True).read_only


def test_the_profile_table_is_a_flat_double_array_and_empty_is_null() -> None:
    assert ros_params.to_ros_value("skirt_profile_table", None) == []
    assert ros_params.to_ros_value("skirt_profile_table", ((0.0, 2e-5), (0.03, 0.0))) == [0.0, 2e-5, 0.03, 0.0]
    assert ros_params.from_ros_value("skirt_profile_table", []) is None
    changed = ros_params.with_changes(PistonParams(), {"skirt_profile_table": [0.0, 2e-5, 0.03, 0.0]})
    assert changed.skirt_profile_table == ((0.0, 2e-5), (0.03, 0.0))
    reason = ros_params.core_reason("skirt_profile_table", [0.0, 2e-5, 0.03])
    assert reason is not None and "even length" in reason and "-1" not in reason


def test_optional_parameters_use_minus_one_for_derived() -> None:
    assert ros_params.to_ros_value("viscosity_pa_s", None) == -1.0
    assert ros_params.from_ros_value("viscosity_pa_s", -1.0) is None
    assert ros_params.from_ros_value("viscosity_pa_s", 0.05) == 0.05
    assert ros_params.with_changes(PistonParams(), {"stiffness_x_n_per_m": 0.0}).stiffness_x_n_per_m == 0.0
    assert ros_params.with_changes(PistonParams(viscosity_pa_s=0.05), {"viscosity_pa_s": -1.0}).viscosity_pa_s is None
    reason = ros_params.core_reason("viscosity_pa_s", -0.5)
    assert reason is not None and "viscosity_pa_s=-0.5" in reason and "-1 selects the derived value" in reason


@pytest.fixture
def node_factory(ros_context: object) -> Iterator[object]:
    nodes: list[DynamicsNode] = []

    def make(**kwargs: object) -> DynamicsNode:
        node = DynamicsNode(context=ros_context, **kwargs)
        nodes.append(node)
        return node

    yield make
    for node in nodes:
        node.destroy_node()


def test_node_declares_every_physical_parameter_with_the_default_values(node_factory) -> None:
    node = node_factory()
    defaults = PistonParams()
    for name in PARAM_NAMES:
        assert node.has_parameter(name)
        assert node.get_parameter(name).value == ros_params.to_ros_value(name, getattr(defaults, name))
        assert node.describe_parameter(name).description == ros_params.descriptor(name).description
    assert node.params == defaults
    assert node.get_parameter("force_layout").value == "Fx_N,Fy_N"
    assert node.describe_parameter("force_layout").read_only


def test_runtime_changes_are_checked_by_the_core_and_rejections_keep_the_old_value(node_factory) -> None:
    node = node_factory()
    (ok,) = node.set_parameters([Parameter("oil_temperature_c", value=80.0)])
    assert ok.successful and node.params.oil_temperature_c == 80.0
    cases = {
        "rod_length_m": (0.02, "invalid parameter rod_length_m=0.02: must exceed crank_radius_m = 0.025 m"),
        "crank_radius_m": (5.0, "invalid parameter crank_radius_m=5.0: a finite number in (0, 1] [m]"),
        "clearance_m": (0.0, "invalid parameter clearance_m=0.0: a finite number in (0, 0.01] [m]"),
        "harmonics": (0, "invalid parameter harmonics=0: an integer in [1, 100000]"),
        "oil_grade": ("SAE99", "invalid parameter oil_grade='SAE99': one of"),
        "model": ("bogus", "invalid parameter model='bogus': one of seed"),
    }
    for name, (value, reason) in cases.items():
        before = node.get_parameter(name).value
        (res,) = node.set_parameters([Parameter(name, value=value)])
        assert not res.successful, name
        assert res.reason.startswith(reason), (name, res.reason)
        assert node.get_parameter(name).value == before
    (ro,) = node.set_parameters([Parameter("qos", value="reliable")])
    assert not ro.successful and "read-only" in ro.reason
    assert node.params.oil_temperature_c == 80.0 and node.params.rod_length_m == 0.15


@pytest.mark.parametrize("preset", list_presets())
@pytest.mark.ros
def test_every_preset_loads_as_a_ros_params_file_with_rcl_parser(preset: str) -> None:
    """`--ros-args --params-file config/<preset>.yaml`, parsed by rcl itself, gives load_preset()."""
    import rclpy
    from rclpy.context import Context

    from piston_vib_ros.nodes.bench_simulator import BenchSimulatorNode

    path = REPO / "config" / f"{preset}.yaml"
    assert path.resolve() == preset_path(preset).resolve()
    context = Context()
    rclpy.init(args=["--ros-args", "--params-file", str(path)], context=context)
    try:
        for cls in (DynamicsNode, BenchSimulatorNode):
            node = cls(context=context)
            try:
                assert ros_params.params_from_node(node) == load_preset(preset)
            finally:
                node.destroy_node()
    finally:
        context.try_shutdown()


def test_preset_values_reach_the_node_not_just_defaults(ros_context: object, tmp_path: Path) -> None:
    import rclpy
    from rclpy.context import Context

    path = tmp_path / "p.yaml"
    path.write_text("/**:\n  ros__parameters:\n    oil_temperature_c: 100.0\n    viscosity_pa_s: 0.02\n")
    context = Context()
    rclpy.init(args=["--ros-args", "--params-file", str(path)], context=context)
    try:
        node = DynamicsNode(context=context)
        assert node.params.oil_temperature_c == 100.0 and node.params.viscosity_pa_s == 0.02
        assert math.isclose(node.params.viscosity, 0.02)
        node.destroy_node()
    finally:
        context.try_shutdown()


@pytest.mark.parametrize("node_name", ["dynamics", "simulator"])
@pytest.mark.parametrize(
    ("name", "value", "message"),
    [
        ("clearence_m", 1e-4, "unknown parameter clearence_m=0.0001: did you mean clearance_m?"),
        ("clearance_m", "abc", "invalid parameter clearance_m='abc': a finite number in (0, 0.01] [m]"),
        ("clearance_m", 0.5, "invalid parameter clearance_m=0.5: a finite number in (0, 0.01] [m]"),
        ("oil_grade", 30, "invalid parameter oil_grade=30: one of"),
        ("qos_depth", 0, "invalid parameter qos_depth=0: an integer in [1, 1e+06]"),
        ("executor", "fast", "invalid parameter executor='fast': one of single_threaded, events"),
    ],
)
def test_start_overrides_are_checked_the_same_by_both_nodes(
    ros_context: object, node_name: str, name: str, value: object, message: str
) -> None:
    """`-p` and params-file overrides reach a node as parameter overrides: every one is checked
    before anything is declared (rclpy alone leaves unknown ones unused and says nothing)."""
    from piston_vib_core.params import ParameterError
    from piston_vib_ros.nodes.bench_simulator import BenchSimulatorNode

    cls = DynamicsNode if node_name == "dynamics" else BenchSimulatorNode
    with pytest.raises(ParameterError) as info:
        cls(context=ros_context, parameter_overrides=[Parameter(name, value=value)])
    assert str(info.value).startswith(message), str(info.value)


def test_ints_are_taken_for_doubles_and_the_other_nodes_keys_only_warn(ros_context: object) -> None:
    from piston_vib_ros.nodes.bench_simulator import BenchSimulatorNode

    node = DynamicsNode(
        context=ros_context,
        parameter_overrides=[Parameter("max_gap_s", value=2), Parameter("rpm", value=6000.0)],
    )
    try:
        assert node.get_parameter("max_gap_s").value == 2.0
        assert not node.has_parameter("rpm")  # the simulator's: not declared here, not an error
    finally:
        node.destroy_node()
    sim = BenchSimulatorNode(context=ros_context, parameter_overrides=[Parameter("rpm", value=6000)])
    try:
        assert sim.get_parameter("rpm").value == 6000.0
    finally:
        sim.destroy_node()


def test_informative_layouts_refuse_overrides(ros_context: object) -> None:
    from piston_vib_core.params import ParameterError

    with pytest.raises(ParameterError, match="force_layout='Fy_N,Fx_N': informative"):
        DynamicsNode(context=ros_context, parameter_overrides=[Parameter("force_layout", value="Fy_N,Fx_N")])


@pytest.mark.ros
def test_p_after_a_params_file_wins_even_for_an_integer(tmp_path: Path) -> None:
    """rcl keeps a params file's double over a later `-p NAME:=6000` (an integer) or `:=abc` without
    a word; the executables check `-p` themselves and pass integers on as doubles."""
    import rclpy
    from rclpy.context import Context

    from piston_vib_core.params import ParameterError
    from piston_vib_ros.nodes.bench_simulator import BenchSimulatorNode
    from piston_vib_ros.nodes.node_cli import check_param_overrides

    path = tmp_path / "p.yaml"
    path.write_text("/**:\n  ros__parameters:\n    rpm: 3000.0\n")
    args = check_param_overrides("bench_simulator", ["--ros-args", "--params-file", str(path), "-p", "rpm:=6000"])
    assert args[-1] == "rpm:=6000.0"
    context = Context()
    rclpy.init(args=args, context=context)
    try:
        node = BenchSimulatorNode(context=context)
        assert node.get_parameter("rpm").value == 6000.0
        node.destroy_node()
    finally:
        context.try_shutdown()
    with pytest.raises(ParameterError, match="clearance_m='abc'"):
        check_param_overrides("piston_dynamics", ["--ros-args", "--params-file", str(path), "-p", "clearance_m:=abc"])
    # another node's rule is that node's business
    assert check_param_overrides("piston_dynamics", ["-p", "bench_simulator:rpm:=5"]) == [
        "-p",
        "bench_simulator:rpm:=5",
    ]
