"""The kernel cache (piston_vib_core/_jit.py): its folder, keyed by the sources' digest; each import stamps it
as used and the first compilation in a process deletes the other versions' caches beyond the most recently
used few and those long unused; the kernels never cache beside their sources."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from importlib import metadata
from pathlib import Path

import pytest

from piston_vib_core import _jit

DAY_S = 86400.0
needs_numba = pytest.mark.skipif(not _jit.COMPILED, reason="numba is not installed: nothing is cached")
# a kernel of the core that compiles in a fraction of a second
CALL_TOWARDS = (
    "import numpy as np\nfrom piston_vib_core.models.secondary.sample_points import towards\n"
    "out = np.empty(3)\ntowards(0.0, 3.0, 3.0, 3, out)\nprint(out.tolist())\n"
)


def _env(**overrides: str) -> dict[str, str]:
    """This process's environment without our NUMBA_CACHE_DIR and PISTON_VIB_NO_JIT, with overrides."""
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", _jit.NO_JIT_ENV)}
    env.update(overrides)
    return env


def _python(code: str, env: dict[str, str], root: Path | None = None) -> subprocess.CompletedProcess[str]:
    """`python -c code` in a fresh process; root: import the core from there (a copy)."""
    if root is not None:
        code = f"import sys\nsys.path.insert(0, {str(root)!r})\n" + code
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True,
                          timeout=300)  # fmt: skip


def _copy_of_the_core(tmp_path: Path) -> Path:
    """The core's sources copied under tmp_path/src (no __pycache__): a run from there caches nothing in the
    checkout, and what it writes beside its sources can be seen."""
    root = tmp_path / "src"
    shutil.copytree(Path(_jit.__file__).parent, root / "piston_vib_core", ignore=shutil.ignore_patterns("__pycache__"))
    return root


def _beside_sources(root: Path) -> list[Path]:
    return list(root.rglob("*.nbi"))


def test_kernel_cache_goes_to_the_user_cache_dir(tmp_path: Path) -> None:
    """numba's cache under $XDG_CACHE_HOME/piston_vib/numba-<version>-<source digest>, not in the (maybe
    read-only) tree."""
    code = "from piston_vib_core import _jit; import os; print(_jit.COMPILED, os.environ.get('NUMBA_CACHE_DIR'))"
    proc = _python(code, _env(XDG_CACHE_HOME=str(tmp_path)))
    compiled, folder = proc.stdout.split()
    if compiled == "True":
        assert Path(folder).parent == tmp_path / "piston_vib"
        assert Path(folder).name.startswith("numba-") and Path(folder).name.endswith(_jit.source_digest())
    assert "compiled" not in proc.stderr  # importing compiles nothing


@needs_numba
def test_a_changed_callee_in_another_file_is_compiled_anew_not_loaded_stale(tmp_path: Path) -> None:
    """numba checks a cached kernel against its own file only: a caller whose callee (in another file)
    changed would load its old machine code, the old callee inside. The cache is keyed by the sources'
    digest, so the caller sees the new callee. A copy of the core with two probe modules, run twice in fresh
    processes on one cache."""
    root = _copy_of_the_core(tmp_path)
    probe_b = root / "piston_vib_core" / "_probe_b.py"
    kernel_of = "from piston_vib_core._jit import kernel\n\n\n@kernel\n"
    probe_b.write_text(kernel_of + "def callee(x):\n    return x + 1.0\n")
    (root / "piston_vib_core" / "_probe_a.py").write_text(
        "from piston_vib_core._probe_b import callee\n" + kernel_of + "def caller(x):\n    return 2.0 * callee(x)\n"
    )
    env = _env(XDG_CACHE_HOME=str(tmp_path / "cache"))

    def run() -> float:
        return float(_python("from piston_vib_core._probe_a import caller; print(caller(1.0))", env, root).stdout)

    assert run() == 4.0
    assert run() == 4.0  # from the cache now
    probe_b.write_text(kernel_of + "def callee(x):\n    return x + 2.0\n")  # the caller's file unchanged
    assert run() == 6.0
    assert len(list((tmp_path / "cache" / "piston_vib").iterdir())) == 2  # the first cache stays beside it


def _cache(home: Path, name: str, used_days_ago: float | None, now_s: float, stamped: bool = True) -> Path:
    """A fake cache folder with one file, last used that many days before now (None: just made)."""
    folder = home / name
    folder.mkdir(parents=True)
    (folder / "kernel.nbi").write_bytes(b"x" * 1000)
    if used_days_ago is not None:
        when = now_s - used_days_ago * DAY_S
        if stamped:
            (folder / _jit.USED_STAMP).touch()
            os.utime(folder / _jit.USED_STAMP, (when, when))
        os.utime(folder, (when, when))
    return folder


def test_prune_keeps_this_cache_the_most_recent_others_and_no_long_unused_one(tmp_path: Path) -> None:
    now = time.time()
    current = _cache(tmp_path, "numba-0.68.1-000000000000", 400.0, now)  # never deleted, however old
    recent = [_cache(tmp_path, f"numba-0.68.1-00000000000{i}", 1.0 + i, now) for i in range(1, 6)]
    stale = _cache(tmp_path, "numba-0.60.0-aaaaaaaaaaaa", _jit.CACHE_KEEP_DAYS + 1.0, now)
    legacy = _cache(tmp_path, "numba-0.68.1", 2.5, now, stamped=False)  # from before stamps: the folder's time
    table = tmp_path / "secondary_film_0123.npz"
    table.write_bytes(b"table")
    other = tmp_path / "notes"
    other.mkdir()
    deleted = _jit.prune_caches(current, now_s=now)
    kept = {p.name for p in tmp_path.iterdir()}
    # by last use: recent[0] (2 days), legacy (2.5), recent[1] (3), recent[2] (4) kept; recent[3], recent[4]
    # beyond the 4 most recent; stale too old
    assert sorted(p.name for p in deleted) == sorted(p.name for p in (recent[3], recent[4], stale))
    assert kept == {current.name, recent[0].name, legacy.name, recent[1].name, recent[2].name, table.name, "notes"}
    assert _jit.CACHE_KEEP_OTHERS == 4


def test_prune_of_a_cache_home_with_nothing_else_deletes_nothing(tmp_path: Path) -> None:
    current = _cache(tmp_path, "numba-0.68.1-000000000000", None, time.time())
    assert _jit.prune_caches(current) == []
    assert _jit.prune_caches(tmp_path / "missing" / "numba-x") == []  # no cache home yet
    assert current.exists()


@needs_numba
def test_an_import_stamps_its_cache_and_the_first_compilation_prunes_the_others(tmp_path: Path) -> None:
    """Real processes on a cache home seeded with an old cache and a long-unused one: importing the core
    stamps its own cache and deletes nothing; a compilation deletes the long-unused one and says so."""
    home = tmp_path / "piston_vib"
    now = time.time()
    recent = _cache(home, "numba-0.0.1-111111111111", 3.0, now)
    stale = _cache(home, "numba-0.0.1-222222222222", _jit.CACHE_KEEP_DAYS + 5.0, now)
    env = _env(XDG_CACHE_HOME=str(tmp_path))
    importing = _python("from piston_vib_core import _jit; print(_jit.cache_dir())", env)
    mine = Path(importing.stdout.strip())
    assert (mine / _jit.USED_STAMP).stat().st_mtime >= now - 1.0
    assert stale.exists() and "deleted" not in importing.stderr  # an import deletes nothing
    proc = _python(CALL_TOWARDS, env)
    assert proc.stdout.strip() == "[1.0, 2.0, 3.0]"
    assert "compiled the kernel towards" in proc.stderr
    assert f"deleted 1 kernel cache(s) of other versions (0 MB) in {home}" in proc.stderr
    assert not stale.exists() and recent.exists() and mine.exists()


@needs_numba
def test_a_cache_folder_the_caller_chose_is_neither_stamped_nor_pruned(tmp_path: Path) -> None:
    """NUMBA_CACHE_DIR set by the caller wins: its folder is the caller's business, and so are ours."""
    home = tmp_path / "xdg" / "piston_vib"
    stale = _cache(home, "numba-0.0.1-222222222222", _jit.CACHE_KEEP_DAYS + 5.0, time.time())
    proc = _python(CALL_TOWARDS, _env(XDG_CACHE_HOME=str(tmp_path / "xdg"), NUMBA_CACHE_DIR=str(tmp_path / "chosen")))
    assert "compiled the kernel towards" in proc.stderr and "deleted" not in proc.stderr
    assert stale.exists()
    assert not any(p.name == _jit.USED_STAMP for p in (tmp_path / "chosen").rglob("*"))


@needs_numba
def test_with_numba_imported_first_the_kernels_still_cache_in_our_folder(tmp_path: Path) -> None:
    """numba imported before the package has read its environment already: the kernels must not cache beside
    their sources (keyed by their own file alone), but in the digest's folder."""
    root = _copy_of_the_core(tmp_path)
    proc = _python("import numba\n" + CALL_TOWARDS, _env(XDG_CACHE_HOME=str(tmp_path / "xdg")), root)
    assert proc.stdout.strip() == "[1.0, 2.0, 3.0]"
    assert _beside_sources(root) == []
    ours = list((tmp_path / "xdg" / "piston_vib").glob("numba-*/**/*towards*.nbi"))
    assert len(ours) == 1, proc.stderr


@needs_numba
def test_a_cache_home_that_cannot_be_written_caches_nothing_and_says_so(tmp_path: Path) -> None:
    """XDG_CACHE_HOME on a file (no folder can be made there, root or not): one line at import says the kernels
    compile in every process; the compilation says it is not cached; nothing lands beside the sources."""
    root = _copy_of_the_core(tmp_path)
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    env = _env(XDG_CACHE_HOME=str(blocker))
    for child in (False, True):  # the second process compiles again: nothing was cached
        if child:  # as a child process of ours sees it: NUMBA_CACHE_DIR already names our folder
            digest = _jit.source_digest(root / "piston_vib_core")
            env["NUMBA_CACHE_DIR"] = str(blocker / "piston_vib" / f"numba-{metadata.version('numba')}-{digest}")
        proc = _python(CALL_TOWARDS, env, root)
        assert proc.stdout.strip() == "[1.0, 2.0, 3.0]"
        lines = proc.stderr.splitlines()
        assert sum("cannot be written" in line for line in lines) == 1, proc.stderr
        assert any("compiled the kernel towards" in line and "not cached" in line for line in lines), proc.stderr
        assert _beside_sources(root) == []
