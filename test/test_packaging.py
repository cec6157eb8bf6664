"""The ament_python layout: package.xml as catkin_pkg reads it, the index marker, a real colcon build.

colcon (colcon-core + colcon-ros from PyPI) lives in .venv-colcon (`make colcon-venv`, pinned in
requirements/colcon.txt). The build runs on a copy of the source in a temporary directory, so
nothing is written into the repository.
"""

from __future__ import annotations

import ast
import os
import shutil
import subprocess
from pathlib import Path

import pytest
from catkin_pkg.package import parse_package

REPO = Path(__file__).resolve().parent.parent
COLCON = REPO / ".venv-colcon" / "bin" / "colcon"
PACKAGE = "piston_vib_ros"
_NOT_SOURCE = shutil.ignore_patterns(
    ".git", ".venv*", "build", "install", "log", "demo_out", "__pycache__", "*.egg-info", ".*_cache", "*.mcap"
)


def _console_scripts() -> list[str]:
    tree = ast.parse((REPO / "setup.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.keyword) and node.arg == "entry_points":
            return [line.split("=")[0].strip() for line in ast.literal_eval(node.value)["console_scripts"]]
    raise AssertionError("setup.py has no entry_points")


def test_package_xml_is_format_3_ament_python() -> None:
    pkg = parse_package(str(REPO / "package.xml"))  # validates, as colcon-ros does
    assert pkg.name == PACKAGE
    assert pkg.package_format == 3
    assert pkg.get_build_type() == "ament_python"
    assert pkg.maintainers and pkg.maintainers[0].email  # without one catkin_pkg refuses the package
    exec_deps = {d.name for d in pkg.exec_depends}
    assert {"rclpy", "std_msgs", "sensor_msgs", "geometry_msgs", "diagnostic_msgs"} <= exec_deps


def test_resource_marker_and_script_dirs() -> None:
    marker = REPO / "resource" / PACKAGE
    assert marker.is_file()
    setup_cfg = (REPO / "setup.cfg").read_text()
    assert f"script_dir=$base/lib/{PACKAGE}" in setup_cfg
    assert f"install_scripts=$base/lib/{PACKAGE}" in setup_cfg
    assert {"piston_dynamics_node", "bench_simulator_node"} <= set(_console_scripts())


@pytest.fixture(scope="module")
def colcon_install(tmp_path_factory: pytest.TempPathFactory) -> Path:
    if not COLCON.exists():
        pytest.fail(f"{COLCON} missing: run `make colcon-venv` (part of `make unit`)")
    ws = tmp_path_factory.mktemp("colcon_ws")
    shutil.copytree(REPO, ws / "src" / PACKAGE, ignore=_NOT_SOURCE)  # config/ symlink copied as files
    env = {k: v for k, v in os.environ.items() if not k.startswith(("AMENT_", "COLCON_", "PYTHON"))}
    build = subprocess.run(
        [
            str(COLCON), "--log-base", str(ws / "log"), "build", "--base-paths", str(ws / "src"),
            "--build-base", str(ws / "build"), "--install-base", str(ws / "install"),
            "--event-handlers", "console_direct-",
        ],
        cwd=ws, env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert build.returncode == 0, build.stdout + build.stderr
    # colcon-ros, not plain colcon-python-setup-py, took it: as a ROS ament_python package.
    log = "".join(p.read_text() for p in (ws / "log").glob("build_*/logger_all.log"))
    assert f"Package 'src/{PACKAGE}' with type 'ros.ament_python'" in log.replace(str(ws) + "/", ""), log[-2000:]
    assert "with build type 'ament_python'" in log
    return ws / "install" / PACKAGE


@pytest.mark.slow
def test_colcon_build_installs_the_executables_where_ros2_run_looks(colcon_install: Path) -> None:
    for name in _console_scripts():
        exe = colcon_install / "lib" / PACKAGE / name
        assert exe.is_file() and os.access(exe, os.X_OK), exe
        text = exe.read_text()
        assert text.startswith("#!")  # a script ros2 run can execute
        assert name in text  # the entry point it loads


@pytest.mark.slow
def test_colcon_build_installs_the_ament_index_marker_and_share_files(colcon_install: Path) -> None:
    assert (colcon_install / "share" / "ament_index" / "resource_index" / "packages" / PACKAGE).is_file()
    share = colcon_install / "share" / PACKAGE
    assert (share / "hook" / "ament_prefix_path.dsv").is_file()  # sourcing puts it on AMENT_PREFIX_PATH
    assert parse_package(str(share / "package.xml")).name == PACKAGE
    assert (share / "launch" / "bench.launch.py").is_file()
    views = sorted(p.name for p in (REPO / "views").iterdir())
    assert views and sorted(p.name for p in (share / "views").iterdir()) == views  # Foxglove, PlotJuggler
    presets = sorted(p.name for p in (REPO / "config").glob("*.yaml"))
    assert presets and sorted(p.name for p in (share / "config").glob("*.yaml")) == presets
    (site,) = (colcon_install / "lib").glob("python3*/site-packages")
    installed = {p.name for p in site.iterdir()}
    assert {"piston_vib_core", "piston_vib_ros"} <= installed, installed
    assert (site / "piston_vib_core" / "presets" / "seed_127cc.yaml").is_file()  # package_data


# import name -> rosdep key (the ROS packages' import names are their keys)
_ROSDEP = {
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "yaml": "python3-yaml",
    "matplotlib": "python3-matplotlib",
    "mcap": "python3-mcap",
    "mcap_ros2": "python3-mcap-ros2-support",
    "zstandard": "python3-zstandard",
    "lz4": "python3-lz4",
    "rosbags": "python3-rosbags",
    "pytest": "python3-pytest",
    "psutil": "python3-psutil",
    "catkin_pkg": "python3-catkin-pkg",
    "asammdf": "python3-asammdf",
    "pythonfmu": "python3-pythonfmu",
    "lxml": "python3-lxml",
    "tqdm": "python3-tqdm",
    "dask": "python3-dask",
    "distributed": "python3-distributed",
    "plotly": "python3-plotly",
    "SALib": "python3-salib",
    "numba": "python3-numba",
    "threadpoolctl": "python3-threadpoolctl",
}


def _third_party_imports(*folders: str) -> set[str]:
    import sys

    names: set[str] = set()
    for folder in folders:
        for path in (REPO / folder).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.Import):
                    names.update(a.name.split(".")[0] for a in node.names)
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    names.add(node.module.split(".")[0])
    local = {
        "piston_vib_core",
        "piston_vib_ros",
        "mcap_util",
        "sweep_util",
        "_ros_harness",
        "test_secondary_common",
        "test_graph_processes",
        "_bench_source",
        "_echo_node",
        "test_plots",  # helpers of the figure tests, shared with test_figure_resolution
        "fmu_exit",  # export/fmu_exit.py, imported by the FMU's slave beside it in the FMU's resources
    }
    return {n for n in names if n not in sys.stdlib_module_names and n not in local}


def test_package_xml_declares_every_runtime_and_test_import() -> None:
    pkg = parse_package(str(REPO / "package.xml"))
    exec_deps = {d.name for d in pkg.exec_depends}
    test_deps = {d.name for d in pkg.test_depends} | exec_deps
    runtime = _third_party_imports("piston_vib_core", "piston_vib_ros", "launch")
    missing = sorted(n for n in runtime if _ROSDEP.get(n, n) not in exec_deps)
    assert not missing, f"runtime imports without an exec_depend: {missing}"
    tests = _third_party_imports("test") - runtime
    missing = sorted(n for n in tests if _ROSDEP.get(n, n) not in test_deps)
    assert not missing, f"test imports without a test_depend: {missing}"
