"""Numba's on-disk cache of the compiled solvers, kept in step with the package's source.

Numba keys a cached function to the file that defines it, and checks only that file: not the
functions it calls or inlines from other modules, nor the constants it read from them. After an
edit to `solvers/optim/ml.py` alone, the batch solver in `solvers/optim/lockstep.py` would load machine code
compiled from the old `ml`, and a batch would disagree with a single call without a word (seen
here: a changed iteration cap reached the single path only). An upgrade that changes some files
and not others leaves the same trap. So the whole package's cache is dropped when any source that
compiled code can see changes: every module that imports Numba and every package module those
import, transitively (`compiled_sources`), by a digest of them all kept beside the cache. An edit
to the rest (the CLI, file formats, the tracker) keeps the cache: recompiling the solvers for it
would cost minutes and change nothing.

The package's compiled code is built with it (`precompile`, run by `pip install`) into each
source folder's `__pycache__`, and is loaded from there whenever this process can write that
folder, whatever `NUMBA_CACHE_DIR` says: a cache set for other programs must not hide the one
the package was built with. Where the folder is read-only (a system-wide install), the cache is
wherever Numba keeps it: under `NUMBA_CACHE_DIR` when that is set, else in the user's cache
folder, compiled there on first use. Numba's own locators say which, in Numba's own order.

The check runs once per process, when Numba first takes its compiler lock, which it does before
it loads any compiled function from a cache or compiles one (`check_before_first_compile`), and
at the start of `python -m vlcpose.precompile`: importing the package reads and writes nothing,
and a process that never calls compiled code (`vlcpose --help`) never pays for the digest.

A function compiled at run time (no cache, or one built for another CPU or Numba) can take a
minute: `announce_compiles` says so on stderr.
"""

from __future__ import annotations

import ast
import hashlib
import sys
import threading
from pathlib import Path

from numba.core import event
from numba.core.caching import CacheImpl, InTreeCacheLocator, UserProvidedCacheLocator, UserWideCacheLocator

PACKAGE = Path(__file__).resolve().parent.parent
STAMP = "vlcpose-sources.sha256"
# A compile that lasts longer than this is announced.
ANNOUNCE_AFTER_SECONDS = 2.0
# What the compiles that take long build, and about how long they take cold on a 2-core machine
# (docs/performance.md, `benchmarks/bench_compile.py`); others are named by their function.
_LONG_COMPILES = {
    "vlcpose.solvers.optim.ml._solve_one": ("the maximum-likelihood solver for one scene", 45),
    # A batch's first call compiles the step (four loops over the lanes: lens or not, prior or
    # not), then the rest.
    "vlcpose.solvers.optim.lanes._step": ("the maximum-likelihood solver's batch step", 25),
    "vlcpose.solvers.optim.lockstep._solve_lanes": ("the maximum-likelihood solver for batches", 30),
    "vlcpose.solvers.optim.points._solve_points": ("the maximum-likelihood solver for point sets", 30),
}


class PackageCacheLocator(InTreeCacheLocator):
    """Numba's in-tree locator for the package's own source files only: the cache beside them,
    where `precompile` put it, when this process can write there."""

    @classmethod
    def from_function(cls, py_func, py_file):
        if PACKAGE not in Path(py_file).resolve().parents:
            return None
        return super().from_function(py_func, py_file)


# The locators Numba tries for a function in a source file, in the order it tries them. Numba
# picks a function's locator when the function is decorated: `vlcpose/__init__` imports this
# module before any module that compiles.
_LOCATORS = (PackageCacheLocator, UserProvidedCacheLocator, InTreeCacheLocator, UserWideCacheLocator)
if PackageCacheLocator not in CacheImpl._locator_classes:
    CacheImpl._locator_classes.insert(0, PackageCacheLocator)


def _imported_modules(source: Path, package: Path) -> set[Path]:
    """The source files of `package` that `source` imports, relatively or by the package's name."""
    found = set()
    for node in ast.walk(ast.parse(source.read_bytes(), str(source))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == package.name:
                    found.add(package.parent.joinpath(*alias.name.split(".")).with_suffix(".py"))
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                if node.module is None or node.module.split(".")[0] != package.name:
                    continue
                folder = package.parent.joinpath(*node.module.split("."))
            else:
                base = source.parent
                for _ in range(node.level - 1):
                    base = base.parent
                folder = base.joinpath(*(node.module or "").split(".")) if node.module else base
            found.add(folder.with_suffix(".py"))
            # `from .pkg import name`: name is a module of pkg, or something pkg's __init__ defines.
            for alias in node.names:
                module = folder / f"{alias.name}.py"
                found.add(module if module.is_file() else folder / "__init__.py")
    return {path for path in found if path.is_file() and package in path.parents}


def compiled_sources(package: Path = PACKAGE) -> list[Path]:
    """The .py files under `package` that compiled code can see: those that import Numba, and the
    package's modules they import, transitively; sorted."""
    seen = {path for path in package.rglob("*.py") if b"numba" in path.read_bytes()}
    todo = list(seen)
    while todo:
        for module in _imported_modules(todo.pop(), package):
            if module not in seen:
                seen.add(module)
                todo.append(module)
    return sorted(seen)


def sources_digest(package: Path = PACKAGE) -> str:
    """SHA-256 of the files of `compiled_sources`, each with its path, in a fixed order."""
    digest = hashlib.sha256()
    for path in compiled_sources(package):
        digest.update(path.relative_to(package).as_posix().encode())
        digest.update(b"\0")
        digest.update(path.read_bytes())
    return digest.hexdigest()


def cache_folder(source: Path) -> Path | None:
    """The folder Numba caches the compiled functions of the source file `source` in, or None
    when it can write none (then it compiles without a cache)."""
    for locator in _LOCATORS:
        # A locator reads only the line number of the function it is given, to tell apart
        # functions of the same name; the folder depends on the file alone.
        found = locator.from_function(cache_folder, str(source))
        if found is not None:
            return Path(found.get_cache_path())
    return None


def drop_stale_cache(package: Path = PACKAGE) -> bool:
    """Delete the Numba cache files (`*.nbi`, `*.nbc`, and `precompile`'s `*.reference.npz`) of
    every source folder under `package` unless the digest stamped with them matches its sources,
    then stamp the current digest;
    returns whether it deleted. The stamp is kept in the cache folder of the package's top
    folder; where Numba can write no cache, nothing is done."""
    sources = sorted(package.rglob("*.py"))
    # One source per folder: a folder's files share one cache folder.
    folders = {path.parent: path for path in sources}
    top = cache_folder(folders[package])
    if top is None:
        return False
    stamp = top / STAMP
    digest = sources_digest(package)
    if stamp.is_file() and stamp.read_text() == digest:
        return False
    for source in folders.values():
        cache = cache_folder(source)
        if cache is not None:
            # Numba's files, and what `precompile` computed with them (`precompile.REFERENCE`).
            for path in (*cache.glob("*.nb[ic]"), *cache.glob("*.reference.npz")):
                path.unlink(missing_ok=True)
    stamp.write_text(digest)
    return True


class _FirstCompileCheck(event.Listener):
    """Runs `drop_stale_cache` the first time this process enters Numba's compiler lock: before a
    compiled function is loaded from the cache or compiled, never at import."""

    def __init__(self):
        self._lock = threading.Lock()
        self.done = False

    def on_start(self, ev):
        if self.done:
            return
        with self._lock:
            if not self.done:
                drop_stale_cache()
                self.done = True

    def on_end(self, ev):
        pass


_FIRST_COMPILE = _FirstCompileCheck()
_CHECK_REGISTERED = False


def check_before_first_compile() -> None:
    """Have the cache checked against the sources (`drop_stale_cache`) before this process's first
    compiled call, once; registering the check reads and writes nothing."""
    global _CHECK_REGISTERED
    if not _CHECK_REGISTERED:
        event.register("numba:compiler_lock", _FIRST_COMPILE)
        _CHECK_REGISTERED = True


class _CompileAnnouncer(event.Listener):
    """Writes one line on stderr for each of the package's compiles that runs longer than
    ANNOUNCE_AFTER_SECONDS, once per function and process: a compile found in the cache raises
    no event. Only the outermost compile counts: it includes the functions it calls."""

    def __init__(self):
        self._depth = 0
        self._timer = None
        self._announced = set()

    def on_start(self, ev):
        self._depth += 1
        name = _qualified_name(ev.data["dispatcher"].py_func)
        if self._depth == 1 and name.startswith("vlcpose.") and name not in self._announced:
            self._announced.add(name)
            self._timer = threading.Timer(ANNOUNCE_AFTER_SECONDS, _announce, (name,))
            self._timer.daemon = True
            self._timer.start()

    def on_end(self, ev):
        self._depth -= 1
        if self._depth == 0 and self._timer is not None:
            self._timer.cancel()
            self._timer = None


def _qualified_name(py_func) -> str:
    return f"{py_func.__module__}.{py_func.__qualname__}"


def _announce(name: str) -> None:
    what, seconds = _LONG_COMPILES.get(name, (name.removeprefix("vlcpose."), None))
    estimate = f"about {seconds} s" if seconds else "up to a minute"
    print(f"vlcpose: compiling {what} for this machine ({estimate}, once: it is cached)", file=sys.stderr, flush=True)


def announce_compiles() -> None:
    """Have the package's long compiles announced on stderr (`_CompileAnnouncer`)."""
    event.register("numba:compile", _CompileAnnouncer())
