"""Numba's on-disk cache of the compiled solvers, kept in step with the package's source.

Numba keys a cached function to the file that defines it, and checks only that file: not the
functions it calls or inlines from other modules, nor the constants it read from them. After an
edit to `solvers/ml.py` alone, the batch solver in `solvers/lockstep.py` would load machine code
compiled from the old `ml`, and a batch would disagree with a single call without a word (seen
here: a changed iteration cap reached the single path only). An upgrade that changes some files
and not others leaves the same trap. So the whole package's cache is dropped when any of its
source files changes, by a digest of them all kept beside the cache.

The cache is wherever Numba keeps it: under `NUMBA_CACHE_DIR` when that is set, else in each
source folder's `__pycache__`, else (a package folder this process cannot write, as a system-wide
install) in the user's cache folder. Numba's own locators say which, in Numba's own order.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from numba.core.caching import InTreeCacheLocator, UserProvidedCacheLocator, UserWideCacheLocator

PACKAGE = Path(__file__).resolve().parent
STAMP = "vlcpose-sources.sha256"
# The locators Numba tries for a function in a source file, in the order it tries them.
_LOCATORS = (UserProvidedCacheLocator, InTreeCacheLocator, UserWideCacheLocator)


def sources_digest(package: Path = PACKAGE) -> str:
    """SHA-256 of every .py file under `package`, with its path, in a fixed order."""
    digest = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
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
    """Delete the Numba cache files (`*.nbi`, `*.nbc`) of every source folder under `package`
    unless the digest stamped with them matches its sources, then stamp the current digest;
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
            for path in cache.glob("*.nb[ic]"):
                path.unlink(missing_ok=True)
    stamp.write_text(digest)
    return True
