"""Nothing left behind: a SIGKILLed sweep's forkserver, resource tracker and workers end with it; a
second sweep on the same folder is refused; a full or read-only disk leaves no temporary file
(export mf4/mat, a sweep's spec.yaml, an FMU); an unreachable Dask scheduler is one quick line."""

from __future__ import annotations

import errno
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from mcap_util import replayed_recording
from sweep_util import SLOW_SPEC, data_rows, environ, gone, run_sweep, start_sweep, stop, wait_for, write_spec

pytestmark = pytest.mark.slow

EXE = Path(sys.prefix) / "bin" / "piston-vib"
# slower cases than SLOW_SPEC's (200x the samples: about 0.5 s each with the compiled squeeze kernel, so
# 120 cases on 2 workers take about 30 s): the sweep is still running while the test acts on it
LONG_SPEC = {**SLOW_SPEC, "samples": 200_000}


def test_a_sigkilled_sweep_leaves_no_process_and_a_second_one_on_its_folder_is_refused(
    tmp_path: Path, subprocess_env: dict[str, str]
) -> None:
    import psutil

    spec, out = write_spec(tmp_path, LONG_SPEC), tmp_path / "out"
    env = environ(subprocess_env)
    proc = start_sweep(spec, out, "--workers", "2", "--no-plots", "-q", env=env, new_group=True)
    try:
        wait_for(lambda: data_rows(out / "results.csv") >= 2, 120, "the first rows")
        family = [c.pid for c in psutil.Process(proc.pid).children(recursive=True)]
        assert len(family) >= 4, family  # resource tracker, forkserver, 2 workers
        second = run_sweep(spec, out, "--workers", "2", "--no-plots", env=env)
        assert second.returncode == 2, second.stderr
        assert f"another sweep is running on this folder (pid {proc.pid})" in second.stderr
        assert second.stderr.count("\n") == 1 and proc.poll() is None  # refused at once, the first runs on
        proc.kill()
        proc.wait(10)
        wait_for(lambda: gone(family), 20, f"the sweep's processes {family} to end after its SIGKILL")
    finally:
        stop(proc)
    res = run_sweep(spec, out, "--workers", "2", "--no-plots", env=env, timeout_s=600)  # the lock died with it
    assert res.returncode == 0, res.stderr


def test_workers_beyond_the_cores_are_capped_with_a_note(tmp_path: Path, subprocess_env: dict[str, str]) -> None:
    from piston_vib_ros.sweep.engines import default_workers

    spec = write_spec(tmp_path, {**SLOW_SPEC, "vary": {"rpm": [2000, 3000]}})
    res = run_sweep(spec, tmp_path / "out", "--workers", "1000", "--no-plots", env=environ(subprocess_env))
    assert res.returncode == 0, res.stderr
    cores = default_workers()
    assert f"note: --workers 1000 capped to {cores}, the cores this process may use" in res.stderr
    assert f"on {cores} local worker process" in res.stdout


def test_an_unreachable_dask_scheduler_is_one_line_at_once(tmp_path: Path, subprocess_env: dict[str, str]) -> None:
    spec = write_spec(tmp_path, {**SLOW_SPEC, "vary": {"rpm": [2000, 3000]}})
    t0 = time.monotonic()
    res = run_sweep(spec, tmp_path / "out", "--dask", "tcp://127.0.0.1:1", env=environ(subprocess_env))
    assert res.returncode == 1, res.stderr
    assert "cannot reach the Dask scheduler tcp://127.0.0.1:1: Connection refused" in res.stderr, res.stderr
    assert res.stderr.count("\n") == 1
    assert time.monotonic() - t0 < 25  # Dask alone waits its 30 s connect timeout, silently


# ---- a full or read-only place ------------------------------------------------------------------
@pytest.fixture
def tiny_tmpfs(tmp_path: Path) -> Iterator[Path]:
    """A 64 KiB tmpfs (a disk that fills at once); skipped where this process may not mount one."""
    where = tmp_path / "tiny"
    where.mkdir()
    res = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(where)], capture_output=True)
    if res.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({res.stderr.decode().strip()}): the in-process ENOSPC tests cover it")
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], check=False)


def fill(folder: Path) -> None:
    """Leave no free byte in `folder`'s file system."""
    try:
        with open(folder / "filler", "wb", buffering=0) as fh:
            while True:
                fh.write(b"\0" * 4096)
    except OSError as exc:
        assert exc.errno == errno.ENOSPC


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return replayed_recording(tmp_path_factory.mktemp("rec"), 3000)


@pytest.mark.parametrize("fmt", ["mf4", "mat"])
@pytest.mark.parametrize("state", ["full", "read-only"])
def test_export_into_a_full_or_read_only_disk_is_one_line(
    tiny_tmpfs: Path, recording: Path, subprocess_env: dict[str, str], fmt: str, state: str
) -> None:
    if state == "full":
        fill(tiny_tmpfs)
        why = "No space left on device"
    else:
        subprocess.run(["mount", "-o", "remount,ro", str(tiny_tmpfs)], check=True)
        why = "Read-only file system"
    before = sorted(p.name for p in tiny_tmpfs.iterdir())
    out = tiny_tmpfs / f"x.{fmt}"
    res = subprocess.run(
        [str(EXE), "export", str(recording), "-o", str(out), "--quiet"],
        capture_output=True, text=True, env=subprocess_env, timeout=120, check=False,
    )  # fmt: skip
    assert res.returncode == 1, res.stderr
    assert res.stderr.strip() == f"piston-vib export: error: cannot write {out}: {why}"
    assert sorted(p.name for p in tiny_tmpfs.iterdir()) == before  # no temporary folder, no part file


def test_a_sweep_on_a_full_disk_leaves_no_spec_tmp(
    tiny_tmpfs: Path, tmp_path: Path, subprocess_env: dict[str, str]
) -> None:
    spec = write_spec(tmp_path, {**SLOW_SPEC, "vary": {"rpm": [2000, 3000]}})
    (tiny_tmpfs / "out").mkdir()
    fill(tiny_tmpfs)
    res = run_sweep(spec, tiny_tmpfs / "out", "--no-plots", env=environ(subprocess_env))
    assert res.returncode == 1 and "No space left on device" in res.stderr, res.stderr
    assert res.stderr.count("\n") == 1
    assert not any(p.name.endswith(".tmp") for p in (tiny_tmpfs / "out").iterdir())


def test_the_atomic_writers_clean_up_on_enospc(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """In-process, where no tmpfs can be mounted: ENOSPC at the last step of spec.yaml and of an FMU."""
    from piston_vib_ros.sweep import session

    def no_space(*args: object, **kwargs: object) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    with monkeypatch.context() as m:
        m.setattr(session.os, "fsync", no_space)
        with pytest.raises(OSError, match="No space left"):
            session._write_atomic(tmp_path / "spec.yaml", "x: 1\n")
    assert list(tmp_path.iterdir()) == []

    from piston_vib_core.params import PistonParams
    from piston_vib_ros.export import fmu

    real_copy = shutil.copyfile

    def copy_then_fail(src: str, dst: str, **kwargs: object) -> object:
        done = real_copy(src, dst, **kwargs)  # type: ignore[arg-type]
        if str(dst).endswith(".fmu.part"):  # the .part exists, then the disk is full
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return done

    monkeypatch.setattr(fmu.shutil, "copyfile", copy_then_fail)
    with pytest.raises(fmu.FmuError, match=r"cannot write .*x\.fmu: No space left on device"):
        fmu.build_fmu(tmp_path / "x.fmu", PistonParams(), "seed")
    assert list(tmp_path.iterdir()) == []
