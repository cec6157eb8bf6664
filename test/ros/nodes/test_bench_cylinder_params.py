"""The bench simulator's combustion settings and the new physical parameters through rcl's parser."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from piston_vib_core.params import ParameterError

pytestmark = pytest.mark.ros


@pytest.fixture()
def node_from_params_file(tmp_path: Path) -> Iterator:
    import rclpy
    from rclpy.context import Context

    from piston_vib_ros.nodes.bench_simulator import BenchSimulatorNode

    contexts: list[Context] = []
    nodes: list[BenchSimulatorNode] = []

    def make(text: str) -> BenchSimulatorNode:
        path = tmp_path / f"p{len(contexts)}.yaml"
        path.write_text("/**:\n  ros__parameters:\n" + text)
        context = Context()
        contexts.append(context)
        rclpy.init(args=["--ros-args", "--params-file", str(path)], context=context)
        node = BenchSimulatorNode(context=context)
        nodes.append(node)
        return node

    yield make
    for node in nodes:
        node.destroy_node()
    for context in contexts:
        context.try_shutdown()


def test_combustion_settings_and_crankcase_pressure_reach_the_signals(node_from_params_file) -> None:
    node = node_from_params_file(
        "    compression_exponent: 1.35\n"
        "    expansion_exponent: 1.24\n"
        "    intake_close_deg: -140.0\n"
        "    crankcase_pressure_pa: 0.95e5\n"
    )
    cyl = node.signals.cylinder.params
    assert (cyl.compression_exponent, cyl.expansion_exponent, cyl.intake_close_deg) == (1.35, 1.24, -140.0)
    assert cyl.crankcase_pressure_pa == 0.95e5  # from the physical parameter, as the dynamics node uses it
    assert node.signals.engine.crank.crankcase_pressure_pa == 0.95e5


@pytest.mark.parametrize(
    ("name", "hint"),
    [
        ("cylinder.polytropic_exponent", "the physical parameters compression_exponent and expansion_exponent"),
        ("cylinder.heat_release_j", "replaced by the physical parameter heat_release_j"),
        ("cylinder.crankcase_pressure_pa", "the physical parameter crankcase_pressure_pa"),
        ("cylinder.burn_start", "did you mean burn_start_deg?"),  # the nearest parameter
    ],
)
def test_a_retired_or_misspelled_cylinder_setting_is_refused(node_from_params_file, name: str, hint: str) -> None:
    with pytest.raises(ParameterError) as info:  # the start-up override check: one line, exit 2
        node_from_params_file(f"    {name}: 1.3\n")
    assert name in str(info.value) and hint in str(info.value)


def test_thermal_clearance_through_ros_parameters(node_from_params_file) -> None:
    node = node_from_params_file(
        "    clearance_cold_m: 40.0e-6\n"
        "    clearance_m: -1.0\n"
        "    piston_expansion_per_k: 15.0e-6\n"
        "    piston_temperature_c: 120.0\n"
        "    liner_temperature_c: 100.0\n"
    )
    assert node.signals.params.clearance_m == pytest.approx(22.36e-6, rel=1e-3)
