"""launch/bench.launch.py: `launch` is not installable here, so: it parses, and what it names exists."""

from __future__ import annotations

import ast
from pathlib import Path

from piston_vib_core.params import DEFAULT_PRESET, preset_path

REPO = Path(__file__).resolve().parent.parent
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
    tree = ast.parse(LAUNCH.read_text())
    defaults = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "DeclareLaunchArgument":
            kw = {k.arg: k.value for k in node.keywords}
            defaults[ast.literal_eval(node.args[0])] = ast.literal_eval(kw["default_value"])
    assert defaults["preset"] == DEFAULT_PRESET
    assert preset_path(defaults["preset"]).is_file()
    assert (REPO / "config" / f"{defaults['preset']}.yaml").is_file()  # setup.py installs config/*.yaml
    setup_text = (REPO / "setup.py").read_text()
    assert '"/launch", glob("launch/*.launch.py")' in setup_text
