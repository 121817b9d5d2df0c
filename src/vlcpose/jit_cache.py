"""Numba's on-disk cache of the compiled solvers, kept in step with the package's source.

Numba keys a cached function to the file that defines it, and checks only that file: not the
functions it calls or inlines from other modules, nor the constants it read from them. After an
edit to `solvers/ml.py` alone, the batch solver in `solvers/lockstep.py` would load machine code
compiled from the old `ml`, and a batch would disagree with a single call without a word (seen
here: a changed iteration cap reached the single path only). So the whole package's cache is
dropped when any of its source files changes, by a digest of them all kept beside the cache.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent
STAMP = "vlcpose-sources.sha256"


def sources_digest(package: Path = PACKAGE) -> str:
    """SHA-256 of every .py file under `package`, with its path, in a fixed order."""
    digest = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        digest.update(path.relative_to(package).as_posix().encode())
        digest.update(b"\0")
        digest.update(path.read_bytes())
    return digest.hexdigest()


def drop_stale_cache(package: Path = PACKAGE) -> bool:
    """Delete the Numba cache files (`__pycache__/*.nbi`, `*.nbc`) under `package` unless the
    digest stamped with them matches its sources, then stamp the current digest; returns whether
    it deleted. A package folder this process cannot write is left alone: Numba caches such an
    install elsewhere, and an upgrade replaces every file, which invalidates all of it."""
    if not os.access(package, os.W_OK):
        return False
    cache = package / "__pycache__"
    stamp = cache / STAMP
    digest = sources_digest(package)
    if stamp.is_file() and stamp.read_text() == digest:
        return False
    for path in package.rglob("__pycache__/*.nb[ic]"):
        path.unlink(missing_ok=True)
    cache.mkdir(exist_ok=True)
    stamp.write_text(digest)
    return True
