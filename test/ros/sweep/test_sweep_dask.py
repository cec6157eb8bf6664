"""`piston-vib sweep --dask ADDRESS` on a real dask.distributed cluster: a scheduler and two workers
started here as separate processes (`dask scheduler`, `dask worker`) on 127.0.0.1, ports chosen
free, every server on loopback; the results equal the local run's row by row, also when a worker
is killed mid-sweep."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import psutil
import pytest
from sweep_util import (
    SLOW_SPEC,
    SLOW_TOTAL,
    comparable,
    data_rows,
    environ,
    free_port,
    run_sweep,
    start_sweep,
    stop,
    wait_for,
    write_spec,
)

pytestmark = pytest.mark.slow

DASK = str(Path(sys.prefix) / "bin" / "dask")
LOOPBACK_ONLY = ("--host", "127.0.0.1", "--no-dashboard", "--dashboard-address", "127.0.0.1:0")
Reference = tuple[list[str], list[list[str]]]


@dataclass
class Cluster:
    address: str
    scheduler: subprocess.Popen[bytes]
    workers: list[subprocess.Popen[bytes]]
    logs: Path
    env: dict[str, str]

    def add_worker(self) -> subprocess.Popen[bytes]:
        """One more worker (1 thread, no nanny: killed, it stays dead), once the scheduler has it."""
        args = ["worker", self.address, "--nthreads", "1", "--no-nanny", "--death-timeout", "30", *LOOPBACK_ONLY]
        worker = _dask(args, self.logs / f"worker{len(self.workers)}.log", self.env)
        self.workers.append(worker)
        self.wait_for_workers(sum(w.poll() is None for w in self.workers))
        return worker

    def wait_for_workers(self, n: int) -> None:
        from dask.distributed import Client

        with Client(self.address, timeout=30) as client:
            client.wait_for_workers(n, timeout=60)


def _dask(args: list[str], log_path: Path, env: dict[str, str]) -> subprocess.Popen[bytes]:
    with open(log_path, "wb") as log:
        return subprocess.Popen([DASK, *args], stdout=log, stderr=subprocess.STDOUT, env=env)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Cluster]:
    """A scheduler and two workers for the module's tests (a test that kills one adds its own)."""
    port = free_port()
    logs = tmp_path_factory.mktemp("dask_logs")
    env = environ(dict(os.environ))
    scheduler = _dask(["scheduler", "--port", str(port), *LOOPBACK_ONLY], logs / "scheduler.log", env)
    c = Cluster(f"tcp://127.0.0.1:{port}", scheduler, [], logs, env)
    try:
        for _ in range(2):
            c.add_worker()
        yield c
    finally:
        for proc in [*c.workers, scheduler]:
            stop(proc)


def _listening(pid: int) -> list[str]:
    return [c.laddr.ip for c in psutil.Process(pid).net_connections(kind="inet") if c.status == psutil.CONN_LISTEN]


def test_dask_cluster_gives_the_local_rows(
    cluster: Cluster, tmp_path: Path, subprocess_env: dict[str, str], sweep_reference: Reference
) -> None:
    for proc in (cluster.scheduler, *(w for w in cluster.workers if w.poll() is None)):
        addresses = _listening(proc.pid)
        assert addresses and set(addresses) == {"127.0.0.1"}, addresses
    out = tmp_path / "out"
    res = run_sweep(
        write_spec(tmp_path, SLOW_SPEC), out, "--dask", cluster.address, "--no-plots", env=environ(subprocess_env)
    )
    assert res.returncode == 0, res.stderr
    assert f"on Dask scheduler {cluster.address} (2 worker threads)" in res.stdout
    assert comparable(out / "results.csv") == sweep_reference


def test_a_killed_dask_worker_costs_only_its_cases(
    cluster: Cluster, tmp_path: Path, subprocess_env: dict[str, str], sweep_reference: Reference
) -> None:
    out = tmp_path / "out"
    env = environ(subprocess_env)
    victim = cluster.add_worker()  # the one to kill: the module's two stay for the other tests
    proc = start_sweep(
        write_spec(tmp_path, SLOW_SPEC), out, "--dask", cluster.address, "--batch", "1", "--no-plots", env=env
    )
    try:
        wait_for(lambda: data_rows(out / "results.csv") >= 5, 60, "the first rows")
        os.kill(victim.pid, signal.SIGKILL)
        victim.wait(10)
        written_at_kill = data_rows(out / "results.csv")
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        stop(proc)
    assert proc.returncode == 0, stderr
    assert written_at_kill < SLOW_TOTAL, "the sweep ended before the worker was killed"
    assert f"{SLOW_TOTAL} computed ({SLOW_TOTAL} ok, 0 failed)" in stdout
    assert comparable(out / "results.csv") == sweep_reference

    def reruns(dask_scheduler: Any) -> int:  # runs in the scheduler: tasks it had to start again
        from collections import Counter

        starts = Counter(t.key for t in dask_scheduler.transition_log if t.finish == "processing")
        return sum(n - 1 for n in starts.values())

    from dask.distributed import Client

    with Client(cluster.address, timeout=30) as client:
        rerun = client.run_on_scheduler(reruns)
    # One case per task, at most 2 tasks per worker in flight: the dead worker's 1 or 2 are rerun
    # (the count covers the module's earlier sweeps on this scheduler too: they rerun nothing).
    assert 1 <= rerun <= 4, rerun


def test_unreachable_scheduler_is_one_line(tmp_path: Path, subprocess_env: dict[str, str]) -> None:
    spec = write_spec(tmp_path, {**SLOW_SPEC, "vary": {"rpm": [2000, 3000]}})
    address = f"tcp://127.0.0.1:{free_port()}"  # nothing listens there
    env = environ(subprocess_env)
    env["DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT"] = "2s"
    res = subprocess.run(
        [str(Path(sys.prefix) / "bin" / "piston-vib"), "sweep", str(spec), "--out", str(tmp_path / "o"),
         "--dask", address],
        capture_output=True, text=True, env=env, timeout=60, check=False,
    )  # fmt: skip
    assert res.returncode == 1, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and f"cannot reach the Dask scheduler {address}" in lines[0], res.stderr
    assert "0 of 2 cases" in lines[0]


def test_dask_local_cluster_listens_on_loopback_only() -> None:
    from piston_vib_ros.sweep.engines import DaskEngine

    engine = DaskEngine(None, 1)
    engine.start()
    try:
        client = engine._client
        pids = {os.getpid(), *client.run(os.getpid).values()}  # the scheduler is in this process
        nannies = client.run(os.getppid)
        pids.update(nannies.values())
        addresses = {ip for pid in pids for ip in _listening(pid)}
        assert addresses == {"127.0.0.1"}, addresses
        assert engine.describe() == "a Dask LocalCluster on 127.0.0.1 (1 worker thread)"
    finally:
        engine.close()
