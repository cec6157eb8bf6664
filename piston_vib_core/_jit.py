"""The decorator for the core's compiled kernels: `kernel` (with two variants for the hot loop: `inlined_kernel`,
a helper numba inlines into its callers, and `noalloc_kernel`, a loop compiled without numba's runtime).

With numba installed, `kernel(fn)` is `numba.njit(fn, cache=True, nogil=True)`: compiled lazily at its first call
(importing the package or `--help` compiles nothing), the machine code cached under a writable user
directory, `$XDG_CACHE_HOME/piston_vib/numba-<numba version>-<source digest>` (default `~/.cache/...`), so
a read-only install tree (a root-owned `colcon build` prefix) still caches and compilation happens once per
installed version. The digest is of this package's Python sources (`source_digest`): numba checks a cached
kernel against its own file only, not against the files of the kernels it calls, so after a change to a
callee in another file (`reynolds_kernel.film_eval`, called by `integrator.run_points`) it would load the
caller's machine code with the old callee inside; a new digest is a new, empty cache instead. So the caches
of earlier versions would pile up beside it (about 13 MB each with the secondary model): each import stamps
its cache as used, and the first compilation in a process deletes the other caches beyond the
CACHE_KEEP_OTHERS most recently used, and those unused for CACHE_KEEP_DAYS (`prune_caches`; another install
whose cache went compiles again, once). numba takes the folder from NUMBA_CACHE_DIR (a caller's own setting
wins), re-read here in case numba was imported first. A folder that cannot be written would send numba to
its next choice, `__pycache__` beside the sources, keyed by each file alone: then nothing is cached, said
once on stderr at import. A compilation prints one line on stderr with its duration, a deletion one line
with what it freed. Without numba, or with the
environment variable PISTON_VIB_NO_JIT=1, `kernel(fn)` is `fn` itself, interpreted (the same results,
slower): the first interpreted call says so once on stderr, never silently slow. Either way the plain
function stays reachable as `.py_func` (the test suite runs both and compares them).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import sys
import time
from collections.abc import Callable
from importlib import metadata
from pathlib import Path
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])
NO_JIT_ENV = "PISTON_VIB_NO_JIT"
CACHE_KEEP_OTHERS = 4  # other versions' numba caches kept beside this one, the most recently used
CACHE_KEEP_DAYS = 30.0  # and of those only the ones used within this many days
USED_STAMP = "last_used"  # a file in each cache, touched by every import that uses it


def source_digest(root: Path | None = None) -> str:
    """12 hex digits of SHA-256 over the .py files under root (default: this package), their relative paths
    and contents in path order: any change to any source gives another digest (about 2 ms for the core)."""
    root = Path(__file__).resolve().parent if root is None else root
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        digest.update(path.relative_to(root).as_posix().encode() + b"\0")
        digest.update(path.read_bytes())
    return digest.hexdigest()[:12]


def cache_dir() -> Path | None:
    """Where numba's cache goes: $XDG_CACHE_HOME/piston_vib/numba-<version>-<source digest> (None without
    numba). Caches of other versions and sources stay beside it, as far as `prune_caches` keeps them; deleting
    them by hand is safe too."""
    try:
        ver = metadata.version("numba")
    except metadata.PackageNotFoundError:
        return None
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "piston_vib" / f"numba-{ver}-{source_digest()}"


def mark_used(folder: Path) -> str | None:
    """Stamp a cache as used now (its USED_STAMP file's time). Returns None, or why the folder cannot be
    written (then nothing is cached: `_load_numba`)."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        (folder / USED_STAMP).touch()
    except OSError as exc:
        return f"{type(exc).__name__}: {exc.strerror or exc}"
    return None


def last_used_s(folder: Path) -> float:
    """When a cache was last used [s since the epoch]: its stamp's time, else (made before stamps) the
    folder's own."""
    for path in (folder / USED_STAMP, folder):
        try:
            return path.stat().st_mtime
        except OSError:
            continue
    return 0.0


def prune_caches(folder: Path, now_s: float | None = None) -> list[Path]:
    """Delete the numba caches beside `folder` (the `numba-*` folders of other versions and sources; never
    `folder` itself, never the film tables) that are beyond the CACHE_KEEP_OTHERS most recently used or
    unused for CACHE_KEEP_DAYS. Returns the folders deleted."""
    now_s = time.time() if now_s is None else now_s
    try:
        others = [p for p in folder.parent.glob("numba-*") if p.is_dir() and p.name != folder.name]
    except OSError:
        return []
    used = {p: last_used_s(p) for p in others}
    others.sort(key=lambda p: used[p], reverse=True)
    deleted = []
    for rank, path in enumerate(others):
        if rank >= CACHE_KEEP_OTHERS or now_s - used[path] > CACHE_KEEP_DAYS * 86400.0:
            shutil.rmtree(path, ignore_errors=True)
            if not path.exists():
                deleted.append(path)
    return deleted


def _folder_mb(folder: Path) -> float:
    """A folder's files' size [MB]; what another process deletes meanwhile counts nothing."""
    total = 0
    for path in folder.rglob("*"):
        try:
            total += path.stat().st_size if path.is_file() else 0
        except OSError:
            continue
    return total / 1e6


def _prune_after_compiling() -> None:
    """The first compilation's housekeeping: prune the other caches of our cache home (not of a folder the
    caller chose with NUMBA_CACHE_DIR), one line on stderr if any went."""
    folder = cache_dir()
    if folder is None or not _CACHE or os.environ.get("NUMBA_CACHE_DIR") != str(folder):
        return
    try:
        sizes = {p: _folder_mb(p) for p in folder.parent.glob("numba-*") if p.is_dir()}
    except OSError:  # the cache home gone meanwhile: nothing to prune
        return
    deleted = prune_caches(folder)
    if deleted:
        freed = sum(sizes.get(p, 0.0) for p in deleted)
        print(
            f"piston_vib: deleted {len(deleted)} kernel cache(s) of other versions ({freed:.0f} MB) in "
            f"{folder.parent}: unused for {CACHE_KEEP_DAYS:.0f} days or beyond the {CACHE_KEEP_OTHERS} most "
            "recently used",
            file=sys.stderr,
        )


def _load_numba() -> tuple[Any, str | None]:
    """(numba or None, why our cache cannot be written or None)."""
    if os.environ.get(NO_JIT_ENV, "") not in ("", "0"):
        return None, None
    folder = cache_dir()
    if folder is None:
        return None, None
    # numba reads NUMBA_CACHE_DIR when it is imported, and again when it compiles; a caller's own setting wins
    # (ours too when it names our folder: a child process of ours inherits it)
    ours = os.environ.get("NUMBA_CACHE_DIR") in (None, str(folder))
    unwritable = mark_used(folder) if ours else None
    if ours:
        os.environ["NUMBA_CACHE_DIR"] = str(folder)
    try:
        import numba
        from numba.core import config
    except ImportError:
        return None, None
    # numba imported before this package read the environment without our folder, and it picks a kernel's
    # cache folder when the kernel is decorated: without this the kernels would cache beside their sources,
    # keyed by their own file only (the stale callee of `source_digest`)
    config.reload_config()
    return numba, unwritable


_numba, _UNWRITABLE = _load_numba()
COMPILED = _numba is not None
# a cache folder numba cannot write would send it to its next choice, beside the sources: then cache nothing
_CACHE = _UNWRITABLE is None
_said_interpreted = False
if COMPILED and not _CACHE:
    print(
        f"piston_vib: the kernel cache {cache_dir()} cannot be written ({_UNWRITABLE}): the kernels compile anew "
        "in every process (set XDG_CACHE_HOME or NUMBA_CACHE_DIR to a writable folder)",
        file=sys.stderr,
    )


def _say_interpreted() -> None:
    global _said_interpreted
    if not _said_interpreted:
        _said_interpreted = True
        why = f"{NO_JIT_ENV} is set" if os.environ.get(NO_JIT_ENV, "") not in ("", "0") else "numba is not installed"
        print(
            f"piston_vib: {why}: the squeeze and secondary models' kernels run interpreted (same results, slower)",
            file=sys.stderr,
        )


class _CompileReport:
    """One stderr line per compilation (the outermost kernel's), with its duration."""

    def __init__(self) -> None:
        self.depth = 0
        self.start = 0.0
        self.name = ""
        self.pruned = False

    def on_start(self, name: str) -> None:
        if self.depth == 0:
            self.start = time.perf_counter()
            self.name = name
        self.depth += 1

    def on_end(self) -> None:
        self.depth -= 1
        if self.depth == 0:
            took = time.perf_counter() - self.start
            where = (
                f"cached in {os.environ.get('NUMBA_CACHE_DIR')}: once per installed version" if _CACHE else "not cached"
            )
            print(
                f"piston_vib: compiled the kernel {self.name} and its callees in {took:.1f} s ({where})",
                file=sys.stderr,
            )
            if not self.pruned:
                self.pruned = True
                _prune_after_compiling()


_REPORT = _CompileReport()


def compiling() -> bool:
    """Whether a kernel is being compiled right now (a stop signal then waits for the compiler to finish)."""
    return _REPORT.depth > 0


if _numba is not None:
    from numba.core import event as _event

    class _Listener(_event.Listener):
        def on_start(self, event: Any) -> None:
            _REPORT.on_start(str(getattr(event.data.get("dispatcher"), "__qualname__", "?")))

        def on_end(self, event: Any) -> None:
            _REPORT.on_end()

    # numba:compile is triggered only for a real compilation, not for a load from the cache.
    _event.register("numba:compile", _Listener())


def kernel(fn: F) -> F:
    """Compile `fn` with numba (cached, lazily) where numba imports; else `fn`, said once on stderr."""
    if _numba is not None:
        return _numba.njit(cache=_CACHE, nogil=True)(fn)
    return _interpreted(fn)


def noalloc_kernel(fn: F) -> F:
    """`kernel` without numba's runtime (its `_nrt=False` option): for a loop that allocates no array and
    returns none, all its work space passed in. numba counts references to every array a compiled function
    holds, with an atomic increment and decrement each time a variable takes one (a tuple of arrays passed
    on, a view, an inlined helper's argument), and its pruning does not remove them across the branches of a
    long loop. In the integrator's step loop those atomic operations took 40 % of a table-film run (perf,
    the `lock incq` / `lock decq` of NRT_incref and NRT_decref); without them the loop ran 2.8 times faster
    (6.9 against 2.4 us a sample of the bench's table case, timed ad hoc; with the rest of that change
    bench/secondary_throughput.py's table_ksps went from 123 to 304 k/s). numba compiles the kernels such a
    loop calls with its options, so they must not allocate either (the compiled direct film takes its work
    space from its caller for that: `reynolds_kernel.work_sizes`); the arrays it receives only lend it their
    data."""
    if _numba is not None:
        return _numba.njit(cache=_CACHE, nogil=True, _nrt=False)(fn)
    return _interpreted(fn)


def inlined_kernel(fn: F) -> F:
    """`kernel`, inlined by numba into each compiled caller: for a helper called in a hot loop with many array
    arguments, whose call would pass each array's descriptor. The integrator's force assembly alone, in a
    loop of its own: 0.9 us a call inlined against 1.6 us called (inside the step loop the rate did not move
    measurably; the loop compiles faster)."""
    if _numba is not None:
        return _numba.njit(cache=_CACHE, nogil=True, inline="always")(fn)
    return _interpreted(fn)


def _interpreted(fn: F) -> F:
    """`fn` as it is, its first call saying once on stderr that the kernels run interpreted."""

    def interpreted(*args: Any) -> Any:
        _say_interpreted()
        return fn(*args)

    interpreted.py_func = fn  # type: ignore[attr-defined]
    interpreted.__name__ = fn.__name__
    interpreted.__doc__ = fn.__doc__
    return interpreted  # type: ignore[return-value]
