"""Test-wide setup: ROS discovery kept on this machine, one ROS_DOMAIN_ID per test run.

Every test that talks over DDS puts its topics under its own namespace (`ros_namespace`), so
tests never hear each other even inside one domain.

The markers (registered in pyproject.toml) are set here from the fixtures a test asks for, so a new
test is marked without anyone thinking of it: a ROS fixture makes it `ros`, a child-process
environment `slow` (each child starts an interpreter and imports numpy, scipy and numba: a second or
more). Other slow tests carry `pytest.mark.slow` in their module; `make quick` runs neither.
"""

from __future__ import annotations

import os
import random
import re
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_STATIC_PEERS", None)
if "ROS_DOMAIN_ID" not in os.environ:
    # Fast DDS maps domains 0..232 to ports; stay in a range that never collides with 0.
    os.environ["ROS_DOMAIN_ID"] = str(random.SystemRandom().randint(1, 100))
# ament_index_python reads AMENT_PREFIX_PATH only; the wheels' share/ lives in sys.prefix.
_prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
if sys.prefix not in _prefixes:
    os.environ["AMENT_PREFIX_PATH"] = os.pathsep.join([sys.prefix, *_prefixes])
os.environ.setdefault("MPLBACKEND", "Agg")

REPO = Path(__file__).resolve().parent.parent
_counter = iter(range(1, 1 << 30))
# A test asking for one of these fixtures is marked with the marker beside it.
_MARKER_OF_FIXTURE = {
    "ros_context": "ros",  # rclpy nodes over DDS (the _ros_harness.Harness takes this context)
    "ros_namespace": "ros",  # topics on the graph, or the node executables started under it
    "subprocess_env": "slow",  # a real child process
    "sweep_reference": "slow",  # a whole local sweep, shared by the resume and Dask tests
}


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        fixtures = set(getattr(item, "fixturenames", ()))
        for marker in sorted({m for f, m in _MARKER_OF_FIXTURE.items() if f in fixtures}):
            item.add_marker(marker)


@pytest.fixture
def ros_namespace(request: pytest.FixtureRequest) -> str:
    """A namespace no other test uses, e.g. /t_test_roundtrip_3."""
    # ROS names forbid "__" and a trailing "_": collapse runs, strip the ends.
    name = re.sub(r"_+", "_", re.sub(r"[^A-Za-z0-9_]", "_", request.node.name))[:60].strip("_")
    return f"/t_{name}_{os.getpid()}_{next(_counter)}"


@pytest.fixture
def ros_context() -> Iterator[object]:
    """An initialised rclpy Context of its own, shut down after the test."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        context.try_shutdown()


@pytest.fixture
def subprocess_env() -> dict[str, str]:
    """Environment for child processes: this run's domain, localhost discovery, Agg plots."""
    env = dict(os.environ)
    env["PYTHONUNBUFFERED"] = "1"
    return env


@pytest.fixture(scope="session")
def sweep_reference(tmp_path_factory: pytest.TempPathFactory) -> tuple[list[str], list[list[str]]]:
    """An uninterrupted local `piston-vib sweep` of sweep_util.SLOW_SPEC (for the resume and Dask tests)."""
    from sweep_util import reference_run

    return reference_run(tmp_path_factory.mktemp("sweep_reference"))
