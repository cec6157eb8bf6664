"""Where a sweep's batches of cases run: local worker processes, or a Dask cluster.

Both engines run `cases.run_batch` on a batch and hand back its `CaseResult`s; the runner
(`runner.py`) only submits, polls and journals. A worker that dies costs only the batches it
had in flight:
- local (`LocalEngine`): the standard library's ProcessPoolExecutor (forkserver start method,
  the core preloaded once in the server). A dead worker breaks the pool: every batch in flight
  then comes back `lost` (the runner retries its cases) and a fresh pool starts on the next
  submit.
- Dask (`DaskEngine`, dask.distributed, imported only here and only when used): the scheduler
  reruns a dead worker's tasks on the others by itself; a task that killed
  `distributed.scheduler.allowed-failures` workers comes back as KilledWorker, its cases failed.
  `address=None` starts a LocalCluster whose every server listens on 127.0.0.1 only.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import logging
import multiprocessing
import multiprocessing.forkserver
import os
import signal
import socket
import threading
import time
from collections.abc import Sequence
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any

from piston_vib_core.errors import PistonVibError
from piston_vib_ros.sweep.cases import Case, CaseResult, CaseSettings, run_batch

WORKER_MODULE = "piston_vib_ros.sweep.cases"


class EngineError(PistonVibError):
    """The engine cannot go on (no scheduler, workers that cannot import the solver): one line."""


@dataclass
class Finished:
    """A batch that came back: its results, or why not (`lost`: its worker died, retry it)."""

    token: int
    results: list[CaseResult] | None = None
    error: str = ""
    lost: bool = False


def default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


_PR_SET_PDEATHSIG = 1  # linux/prctl.h
_WATCH_PERIOD_S = 0.5


def _die_with(sweep_pid: int) -> None:
    """End this worker when the sweep's process is gone, however it ended (SIGKILL included).

    A worker's parent is the forkserver, which leaves when the sweep does (EOF on its alive pipe):
    PR_SET_PDEATHSIG kills the worker then, even inside a long compiled call. A thread watching the
    sweep's pid covers a forkserver that is still there (and systems without prctl).
    """
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):
        pass

    def watch() -> None:
        while True:
            time.sleep(_WATCH_PERIOD_S)
            try:
                os.kill(sweep_pid, 0)
            except ProcessLookupError:
                os._exit(1)
            except PermissionError:  # the pid was reused by someone else's process: ours is gone
                os._exit(1)

    threading.Thread(target=watch, name="sweep-watchdog", daemon=True).start()


def _init_worker(sweep_pid: int) -> None:
    # Ctrl-C reaches the whole process group: the parent handles it and ends the workers, which
    # must not each print a traceback.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _die_with(sweep_pid)


def _start_forkserver_ignoring_sigint() -> None:
    """Start the forkserver (and resource tracker) with SIGINT ignored.

    The forkserver imports the solver before it ignores SIGINT itself, so a Ctrl-C then would
    print its traceback. An ignored signal stays ignored across exec, so it (and every worker it
    forks) starts ignoring SIGINT. Here SIGINT is blocked meanwhile: Linux keeps a blocked signal
    pending even while it is ignored, so a Ctrl-C in these milliseconds arrives right after.
    """
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        multiprocessing.forkserver.ensure_running()
    finally:
        signal.signal(signal.SIGINT, previous)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


CONNECT_PROBE_S = 5.0  # how long a scheduler address may take to accept a TCP connection


def _probe_scheduler(address: str, timeout_s: float) -> None:
    """EngineError at once if nothing listens at a tcp:// scheduler address (Dask itself retries a
    refused connection silently until distributed.comm.timeouts.connect, 30 s by default)."""
    scheme, _, rest = address.rpartition("://")
    if scheme not in ("", "tcp"):
        return  # tls://, ucx://, ...: left to Dask
    host, _, port = rest.rpartition(":")
    host = host.strip("[]")
    try:
        with socket.create_connection((host, int(port)), timeout=timeout_s):
            pass
    except (OSError, ValueError) as exc:
        why = "timed out" if isinstance(exc, TimeoutError) else (getattr(exc, "strerror", None) or str(exc))
        raise EngineError(
            f"cannot reach the Dask scheduler {address}: {why} (within {timeout_s:g} s); is it running?"
        ) from None


def _ping() -> int:
    return os.getpid()


class LocalEngine:
    """`workers` local processes (ProcessPoolExecutor, forkserver)."""

    def __init__(self, workers: int):
        if workers < 1:
            raise EngineError(f"--workers must be >= 1, got {workers}")
        self.workers = workers
        self.pools_started = 0  # the number of the current pool: 1, then one more after each break
        self._pool: cf.ProcessPoolExecutor | None = None
        self._futures: dict[cf.Future[list[CaseResult]], tuple[int, int]] = {}  # -> (token, pool number)

    @property
    def slots(self) -> int:
        return self.workers

    def describe(self) -> str:
        return f"{self.workers} local worker process{'es' if self.workers != 1 else ''}"

    def _ensure_pool(self) -> cf.ProcessPoolExecutor:
        if self._pool is None:
            ctx = multiprocessing.get_context("forkserver")
            ctx.set_forkserver_preload([WORKER_MODULE])
            _start_forkserver_ignoring_sigint()
            self._pool = cf.ProcessPoolExecutor(
                self.workers, mp_context=ctx, initializer=_init_worker, initargs=(os.getpid(),)
            )
            self.pools_started += 1
        return self._pool

    def start(self) -> None:
        """Start every worker now (so that the first batches do not pay for it)."""
        pool = self._ensure_pool()
        for f in [pool.submit(_ping) for _ in range(self.workers)]:
            f.result()

    def worker_pids(self) -> list[int]:
        procs = getattr(self._pool, "_processes", None) or {}
        return sorted(procs)

    def submit(self, token: int, settings: CaseSettings, cases: Sequence[Case]) -> None:
        try:
            future = self._ensure_pool().submit(run_batch, settings, list(cases))
        except BrokenProcessPool:  # a worker died since the last poll: its batches come back lost there
            self._discard_pool()
            future = self._ensure_pool().submit(run_batch, settings, list(cases))
        self._futures[future] = (token, self.pools_started)

    def poll(self, timeout_s: float) -> list[Finished]:
        if not self._futures:
            return []
        done, _ = cf.wait(list(self._futures), timeout=timeout_s, return_when=cf.FIRST_COMPLETED)
        out: list[Finished] = []
        broken: set[int] = set()
        for future in done:
            token, pool = self._futures.pop(future)
            exc = future.exception()
            if exc is None:
                out.append(Finished(token, results=future.result()))
            elif isinstance(exc, BrokenProcessPool):
                broken.add(pool)
                out.append(Finished(token, error="a worker process died", lost=True))
            else:
                out.append(Finished(token, error=f"{type(exc).__name__}: {exc}"))
        if broken:
            # Every other batch of a broken pool fails the same way: hand them all back now.
            for future, (token, pool) in list(self._futures.items()):
                if pool in broken:
                    del self._futures[future]
                    out.append(Finished(token, error="a worker process died", lost=True))
            if self.pools_started in broken:
                self._discard_pool()
        return out

    def _discard_pool(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

    def abort(self) -> None:
        """End the workers now (an interrupted sweep: their batches are recomputed on resume)."""
        # ProcessPoolExecutor can only wait for running tasks (terminate_workers() is Python
        # 3.14+), so end its processes ourselves; shutdown then finds the pool broken and returns.
        for proc in list((getattr(self._pool, "_processes", None) or {}).values()):
            proc.terminate()
        self._futures.clear()
        self._discard_pool()


def _probe() -> str:
    import piston_vib_core

    return str(piston_vib_core.__file__)


class DaskEngine:
    """Batches as tasks on a dask.distributed cluster: `address` (tcp://host:port) or a LocalCluster."""

    def __init__(self, address: str | None, workers: int, worker_wait_s: float = 60.0):
        self.address = address
        self.workers = workers
        self.worker_wait_s = worker_wait_s  # for the first worker to join the scheduler
        self._client: Any = None
        self._cluster: Any = None
        self._futures: dict[Any, int] = {}
        self._slots = 1

    def describe(self) -> str:
        where = f"Dask scheduler {self.address}" if self.address else "a Dask LocalCluster on 127.0.0.1"
        return f"{where} ({self._slots} worker thread{'s' if self._slots != 1 else ''})"

    @property
    def slots(self) -> int:
        return self._slots

    def start(self) -> None:
        try:
            import dask.config
            from dask.distributed import Client, LocalCluster
            from dask.utils import parse_timedelta
        except ImportError as exc:
            raise EngineError(f"--dask needs dask[distributed] ({exc})") from None
        logging.getLogger("distributed").setLevel(logging.ERROR)
        # dask's own setting (distributed.comm.timeouts.connect, DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT)
        timeout = parse_timedelta(dask.config.get("distributed.comm.timeouts.connect"), default="seconds")
        if self.address is not None:
            _probe_scheduler(self.address, min(timeout, CONNECT_PROBE_S))
        try:
            if self.address is None:
                self._cluster = LocalCluster(
                    n_workers=self.workers,
                    threads_per_worker=1,
                    processes=True,
                    host="127.0.0.1",
                    # its HTTP server (health, metrics) starts even without a dashboard: loopback, any port
                    dashboard_address="127.0.0.1:0",
                    silence_logs=logging.ERROR,
                )
                self._client = Client(self._cluster, timeout=timeout)
            else:
                self._client = Client(self.address, timeout=timeout)
        except (OSError, TimeoutError, ValueError) as exc:
            self.close()
            where = self.address or "LocalCluster"
            raise EngineError(f"cannot use the Dask scheduler {where}: {' '.join(str(exc).split())}") from None
        try:
            self._client.wait_for_workers(1, timeout=self.worker_wait_s)
        except TimeoutError:
            self.close()
            raise EngineError(
                f"no worker joined the Dask scheduler {self.address} within {self.worker_wait_s:g} s"
            ) from None
        try:
            self._client.submit(_probe, pure=False).result(timeout=max(timeout, self.worker_wait_s))
        except Exception as exc:
            self.close()
            raise EngineError(
                f"the Dask workers cannot run the sweep's cases ({type(exc).__name__}: {exc}); "
                "they need this package (piston_vib_ros) installed"
            ) from None
        self._refresh_slots()

    def _refresh_slots(self) -> None:
        with contextlib.suppress(Exception):  # the scheduler briefly unreachable: keep the last count
            self._slots = max(1, sum(self._client.nthreads().values()))

    def submit(self, token: int, settings: CaseSettings, cases: Sequence[Case]) -> None:
        future = self._client.submit(run_batch, settings, list(cases), pure=False)
        self._futures[future] = token

    def poll(self, timeout_s: float) -> list[Finished]:
        from dask.distributed import wait

        if not self._futures:
            return []
        try:
            done, _ = wait(list(self._futures), timeout=timeout_s, return_when="FIRST_COMPLETED")
        except TimeoutError:
            return []
        out: list[Finished] = []
        for future in done:
            token = self._futures.pop(future)
            if future.status == "finished":
                out.append(Finished(token, results=future.result()))
            elif future.status == "cancelled":
                raise EngineError("the Dask scheduler cancelled the sweep's tasks (scheduler restarted or lost?)")
            else:
                exc = future.exception()
                if type(exc).__name__ == "KilledWorker":
                    out.append(Finished(token, error="its Dask worker died on every attempt (KilledWorker)"))
                else:
                    out.append(Finished(token, error=f"{type(exc).__name__}: {' '.join(str(exc).split())}"))
        if out:
            self._refresh_slots()
        return out

    def close(self) -> None:
        if self._client is not None:
            with contextlib.suppress(Exception):  # closing a client whose scheduler is gone
                self._client.close(timeout=10)
            self._client = None
        if self._cluster is not None:
            with contextlib.suppress(Exception):
                self._cluster.close(timeout=10)
            self._cluster = None

    def abort(self) -> None:
        if self._client is not None and self._futures:
            with contextlib.suppress(Exception):
                self._client.cancel(list(self._futures), force=True)
        self._futures.clear()
        self.close()


Engine = LocalEngine | DaskEngine
