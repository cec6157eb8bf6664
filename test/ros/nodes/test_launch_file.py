"""launch/bench.launch.py: `launch` is not installable here, so: it parses, and what it names exists."""

from __future__ import annotations

import ast
from pathlib import Path
from typing import Any

import pytest

from piston_vib_core.params import DEFAULT_PRESET
from piston_vib_core.params_files import preset_path

REPO = Path(__file__).resolve().parents[3]
LAUNCH = REPO / "launch" / "bench.launch.py"


def _console_scripts() -> set[str]:
    """Executable names from setup.py's entry_points, read without running setup()."""
    tree = ast.parse((REPO / "setup.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.keyword) and node.arg == "entry_points":
            entry_points = ast.literal_eval(node.value)
            return {line.split("=")[0].strip() for line in entry_points["console_scripts"]}
    raise AssertionError("setup.py has no entry_points")


def _node_calls(tree: ast.AST) -> list[dict[str, ast.expr]]:
    calls = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "Node":
            calls.append({kw.arg: kw.value for kw in node.keywords if kw.arg})
    return calls


def test_launch_file_parses_and_defines_the_entry_point() -> None:
    tree = ast.parse(LAUNCH.read_text(), filename=str(LAUNCH))
    functions = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
    assert "generate_launch_description" in functions
    imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert {"launch", "launch_ros.actions"} <= imported


def test_launch_file_starts_both_executables_of_this_package() -> None:
    calls = _node_calls(ast.parse(LAUNCH.read_text()))
    executables = {ast.literal_eval(c["executable"]) for c in calls}
    assert executables == {"piston_dynamics_node", "bench_simulator_node"}
    assert executables <= _console_scripts()
    assert {ast.literal_eval(c["package"]) for c in calls} == {"piston_vib_ros"}
    assert {ast.literal_eval(c["name"]) for c in calls} == {"piston_dynamics", "bench_simulator"}
    for call in calls:
        assert "parameters" in call  # both get the preset


def test_default_preset_of_the_launch_file_exists_and_is_installed() -> None:
    from piston_vib_ros.nodes.launch_args import LAUNCH_ARGUMENTS

    defaults = {name: arg.default for name, arg in LAUNCH_ARGUMENTS.items()}  # what the file declares
    tree = ast.parse(LAUNCH.read_text())
    imported = {alias.name for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) for alias in n.names}
    assert {"LAUNCH_ARGUMENTS", "DeclareLaunchArgument", "OpaqueFunction", "OnProcessExit"} <= imported
    assert defaults["preset"] == DEFAULT_PRESET
    assert preset_path(defaults["preset"]).is_file()
    assert (REPO / "config" / f"{defaults['preset']}.yaml").is_file()  # setup.py installs config/*.yaml
    setup_text = (REPO / "setup.py").read_text()
    assert '"/launch", glob("launch/*.launch.py")' in setup_text


def test_launch_file_nests_no_substitution_newer_than_jazzys_first_launch() -> None:
    """launch 3.4.0 normalises no list nested in a substitution list ([preset, ".yaml"] inside
    PathJoinSubstitution failed before anything started, --show-args included)."""
    tree = ast.parse(LAUNCH.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, "id", "").endswith("Substitution"):
            for arg in node.args:
                if isinstance(arg, ast.List):
                    assert not any(isinstance(item, ast.List) for item in arg.elts), ast.unparse(node)


# ---- the arguments' checks, as the launch file runs them (launch_args.resolve) ------------------

CONFIG = REPO / "config"


def test_defaults_resolve_to_both_nodes_parameters() -> None:
    from piston_vib_ros.nodes.launch_args import resolve

    plan = resolve({}, CONFIG)
    assert plan.params_files == [str(CONFIG / f"{DEFAULT_PRESET}.yaml")]
    sim, dyn = plan.parameters["bench_simulator"], plan.parameters["piston_dynamics"]
    assert sim == {
        "mode": "pressure",
        "rpm": 3000.0,
        "rate_hz": 1000.0,
        "duration_s": 0.0,
        "executor": "events",
        "qos": "reliable",
    }
    assert dyn == {"model": "seed", "executor": "events", "qos": "reliable", "record_path": ""}
    assert plan.namespace == "" and plan.duration_s == 0.0


def test_given_arguments_are_typed_and_a_params_file_goes_over_the_preset(tmp_path: Path) -> None:
    from piston_vib_ros.nodes.launch_args import resolve

    extra = tmp_path / "extra.yaml"
    extra.write_text("/**:\n  ros__parameters:\n    clearance_m: 4.0e-5\n")
    given = {
        "preset": "moto_127cc",
        "params_file": str(extra),
        "rpm": "6000",
        "rate_hz": "2000",
        "duration_s": "2.5",
        "mode": "step",
        "model": "squeeze",
        "executor": "single_threaded",
        "qos": "best_effort",
        "namespace": "/bench",
        "record_path": "/tmp/run.mcap",
    }
    plan = resolve(given, CONFIG)
    assert plan.params_files == [str(CONFIG / "moto_127cc.yaml"), str(extra.resolve())]
    sim, dyn = plan.parameters["bench_simulator"], plan.parameters["piston_dynamics"]
    assert (sim["rpm"], sim["rate_hz"], sim["duration_s"], sim["mode"]) == (6000.0, 2000.0, 2.5, "step")
    assert isinstance(sim["rpm"], float) and sim["executor"] == dyn["executor"] == "single_threaded"
    assert sim["qos"] == dyn["qos"] == "best_effort"
    assert (dyn["model"], dyn["record_path"]) == ("squeeze", "/tmp/run.mcap")
    assert plan.namespace == "/bench" and plan.duration_s == 2.5


@pytest.mark.parametrize(
    ("given", "text"),
    [
        ({"preset": "nope"}, "launch argument preset:='nope': no such preset in"),
        ({"rpm": "abc"}, "launch argument rpm:='abc': a finite number in [1, 30000] [rpm]"),
        ({"rpm": "-5"}, "launch argument rpm:='-5': a finite number in [1, 30000] [rpm]"),
        ({"rate_hz": "-5"}, "launch argument rate_hz:='-5': a finite number in (0, 1e+07]"),
        ({"duration_s": "nan"}, "launch argument duration_s:='nan'"),
        ({"model": "bogus"}, "launch argument model:='bogus': one of seed, squeeze, secondary"),
        ({"mode": "bogus"}, "launch argument mode:='bogus': one of"),
        ({"executor": "fast"}, "launch argument executor:='fast': one of single_threaded, events"),
        ({"qos": "sometimes"}, "launch argument qos:='sometimes': one of best_effort, reliable"),
        ({"foo": "1"}, "unknown launch argument foo:='1': known: preset, params_file"),
        ({"rmp": "3000"}, "unknown launch argument rmp:='3000': did you mean rpm?"),
        ({"params_file": "/no/such.yaml"}, "launch argument params_file: /no/such.yaml: cannot be read"),
    ],
)
def test_a_bad_argument_is_one_line_naming_it(given: dict[str, str], text: str) -> None:
    from piston_vib_ros.nodes.launch_args import LaunchArgumentError, resolve

    with pytest.raises(LaunchArgumentError) as info:
        resolve(given, CONFIG)
    message = str(info.value)
    assert message.startswith(text) and "\n" not in message, message
    if "preset" in given:
        assert "known: lu2018, moto_127cc, seed_127cc" in message


def test_the_nodes_refuse_what_the_launch_arguments_refuse(subprocess_env: dict[str, str], ros_namespace: str) -> None:
    """The same rules through our executables (where `launch` is not installed): a value the
    launch file refuses is one the node refuses, with exit code 2."""
    from test_graph_processes import finish, start

    for name, param in (
        ("piston_dynamics_node", "model:=bogus"),
        ("bench_simulator_node", "mode:=bogus"),
        ("bench_simulator_node", "rate_hz:=-5.0"),
        ("piston_dynamics_node", "executor:=fast"),
    ):
        rc, err = finish(start(name, ros_namespace, subprocess_env, param))
        key, _, value = param.partition(":=")
        assert rc == 2 and f"invalid parameter {key}=" in err and value in err, err


# ---- the launch file under launch's own API (only where launch and launch_ros are installed) ----


def _launch_api() -> Any:
    try:  # `import launch` alone may find this repository's launch/ folder (a namespace package)
        import launch
        from launch import LaunchService  # noqa: F401
        from launch_ros.actions import Node  # noqa: F401
    except ImportError as exc:
        pytest.skip(f"launch / launch_ros not installed here ({exc}): the checks above cover launch_args.resolve")
    return launch


def test_launch_refuses_a_bad_argument_before_starting_any_node() -> None:
    launch = _launch_api()
    from launch.launch_description_sources import PythonLaunchDescriptionSource

    for arguments in ([("preset", "nope")], [("rpm", "abc")], [("foo", "1")]):
        service = launch.LaunchService()
        include = launch.actions.IncludeLaunchDescription(
            PythonLaunchDescriptionSource(str(LAUNCH)), launch_arguments=arguments
        )
        service.include_launch_description(launch.LaunchDescription([include]))
        assert service.run() != 0, arguments


def test_launch_ends_with_the_simulator_after_duration_s(tmp_path: Path) -> None:
    launch = _launch_api()
    from launch.launch_description_sources import PythonLaunchDescriptionSource

    record = tmp_path / "launch.mcap"
    service = launch.LaunchService()
    include = launch.actions.IncludeLaunchDescription(
        PythonLaunchDescriptionSource(str(LAUNCH)),
        launch_arguments=[("duration_s", "1.0"), ("record_path", str(record))],
    )
    service.include_launch_description(launch.LaunchDescription([include]))
    assert service.run() == 0
    assert record.is_file()
