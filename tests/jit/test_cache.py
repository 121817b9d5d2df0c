"""The compiled solvers' cache is dropped when any source that compiled code sees changes
(`vlcpose/jit/cache.py`), wherever Numba keeps it, at the first compiled call and never at import."""

import os
import shutil
import subprocess
import sys

import pytest
from numba.core import config

from vlcpose.jit import cache as jit_cache


@pytest.fixture
def in_tree(monkeypatch):
    """Numba's cache beside the sources, whatever NUMBA_CACHE_DIR the tests run under."""
    monkeypatch.setattr(config, "CACHE_DIR", "")


def _package(tmp_path):
    package = tmp_path / "pkg"
    (package / "solvers").mkdir(parents=True)
    (package / "ml.py").write_text("MAX_ITERATIONS = 100\n")
    (package / "solvers" / "lockstep.py").write_text("from numba import njit\n\nfrom .. import ml\n")
    (package / "cli.py").write_text("from .solvers import lockstep\n")
    return package


def _cache_files(package):
    """A cache file in each source folder's cache folder, where Numba would write it."""
    files = [
        jit_cache.cache_folder(package / "ml.py") / "ml.refine-1.py311.nbi",
        jit_cache.cache_folder(package / "solvers" / "lockstep.py") / "lockstep._step-1.py311.nbc",
    ]
    for f in files:
        f.write_bytes(b"compiled")
    return files


def test_without_numba_cache_dir_the_cache_is_beside_the_sources(tmp_path, in_tree):
    package = _package(tmp_path)
    assert jit_cache.cache_folder(package / "ml.py") == package / "__pycache__"
    assert jit_cache.cache_folder(package / "solvers" / "lockstep.py") == package / "solvers" / "__pycache__"


def test_a_cache_without_a_stamp_is_dropped_and_a_matching_one_kept(tmp_path, in_tree):
    package = _package(tmp_path)
    files = _cache_files(package)
    assert jit_cache.drop_stale_cache(package)
    assert not any(f.exists() for f in files)
    files = _cache_files(package)
    assert not jit_cache.drop_stale_cache(package)
    assert all(f.exists() for f in files)


def test_an_edit_to_another_module_drops_the_cache_of_every_module(tmp_path, in_tree):
    package = _package(tmp_path)
    jit_cache.drop_stale_cache(package)
    files = _cache_files(package)
    (package / "ml.py").write_text("MAX_ITERATIONS = 1000\n")
    assert jit_cache.drop_stale_cache(package)
    assert not any(f.exists() for f in files)
    # Other files in the cache folders (Python's own bytecode) are not Numba's.
    pyc = package / "__pycache__" / "ml.cpython-311.pyc"
    pyc.write_bytes(b"bytecode")
    (package / "ml.py").write_text("MAX_ITERATIONS = 30\n")
    jit_cache.drop_stale_cache(package)
    assert pyc.exists()


def test_under_numba_cache_dir_the_cache_there_is_dropped_and_stamped(tmp_path, monkeypatch):
    package = _package(tmp_path)
    elsewhere = tmp_path / "numba-cache"
    monkeypatch.setattr(config, "CACHE_DIR", str(elsewhere))
    files = _cache_files(package)
    assert all(elsewhere in f.parents for f in files)
    # A file beside the sources is not Numba's cache while NUMBA_CACHE_DIR is set.
    beside = package / "__pycache__" / "ml.refine-1.py311.nbi"
    beside.parent.mkdir()
    beside.write_bytes(b"compiled")
    assert jit_cache.drop_stale_cache(package)
    assert not any(f.exists() for f in files)
    assert beside.exists()
    assert (jit_cache.cache_folder(package / "ml.py") / jit_cache.STAMP).read_text() == jit_cache.sources_digest(
        package
    )
    assert not (package / "__pycache__" / jit_cache.STAMP).exists()


def test_the_digest_covers_what_compiled_modules_import_and_no_more(tmp_path):
    package = _package(tmp_path)
    (package / "solvers" / "__init__.py").write_text("")
    (package / "solvers" / "p3p.py").write_text("import numba\nfrom ..vision import detect\n")
    (package / "vision").mkdir()
    (package / "vision" / "detect.py").write_text("from pkg.vision.edges import LIMIT\n")
    (package / "vision" / "edges.py").write_text("LIMIT = 3\n")
    (package / "vision" / "unused.py").write_text("LIMIT = 4\n")
    seen = {path.relative_to(package).as_posix() for path in jit_cache.compiled_sources(package)}
    assert seen == {"ml.py", "solvers/lockstep.py", "solvers/p3p.py", "vision/detect.py", "vision/edges.py"}


def test_an_edit_to_a_module_no_compiled_code_imports_keeps_the_cache(tmp_path, in_tree):
    package = _package(tmp_path)
    jit_cache.drop_stale_cache(package)
    files = _cache_files(package)
    (package / "cli.py").write_text("from .solvers import lockstep\nFLAGS = 1\n")
    assert not jit_cache.drop_stale_cache(package)
    assert all(f.exists() for f in files)


def test_the_digest_covers_file_names_and_contents(tmp_path):
    package = _package(tmp_path)
    before = jit_cache.sources_digest(package)
    lockstep = package / "solvers" / "lockstep.py"
    lockstep.rename(lockstep.with_name("lockstep2.py"))
    renamed = jit_cache.sources_digest(package)
    assert renamed != before
    lockstep.with_name("lockstep2.py").write_text("from numba import njit\n\nfrom .. import ml \n")
    assert jit_cache.sources_digest(package) != renamed


def test_the_installed_package_is_stamped_with_its_sources():
    import numpy as np

    from vlcpose.estimation.occlusion import all_visible

    all_visible(np.zeros((1, 4, 2)))  # a compiled call: the check has run by now
    folder = jit_cache.cache_folder(jit_cache.PACKAGE / "__init__.py")
    assert folder is not None
    assert (folder / jit_cache.STAMP).read_text() == jit_cache.sources_digest()


# A compiled function that inlines a constant of another module, run in a fresh process from the
# package folder given: its value, after `jit_cache.drop_stale_cache` when asked.
_PROGRAM = """
import sys
from pathlib import Path
sys.path.insert(0, sys.argv[1])
if sys.argv[2] == "drop":
    from vlcpose.jit import cache as jit_cache
    jit_cache.drop_stale_cache(Path(sys.argv[1]) / "inlining")
from inlining.user import value
print(value())
"""


@pytest.mark.slow
@pytest.mark.parametrize("cache_dir", [None, "numba-cache"])
def test_a_compiled_function_sees_an_edit_to_a_module_it_inlines_from(tmp_path, cache_dir):
    package = tmp_path / "inlining"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "constants.py").write_text("LIMIT = 1\n")
    (package / "user.py").write_text(
        "from numba import njit\n\nfrom .constants import LIMIT\n\n\n"
        "@njit(cache=True)\ndef value():\n    return LIMIT\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    # Same-sized edits within a second would otherwise load Python's stale bytecode.
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = str(tmp_path / cache_dir)

    def value(mode):
        run = subprocess.run(
            [sys.executable, "-c", _PROGRAM, str(tmp_path), mode], env=env, capture_output=True, text=True, check=True
        )
        return run.stdout.strip()

    assert value("drop") == "1"
    (package / "constants.py").write_text("LIMIT = 2\n")
    # Numba alone serves the code compiled with the old constant: why `jit_cache` exists.
    assert value("keep") == "1"
    assert value("drop") == "2"


def test_under_numba_cache_dir_the_package_keeps_its_own_cache_beside_its_sources(tmp_path, monkeypatch):
    # Where the build compiled it (`vlcpose.jit.precompile`); other programs' files go where Numba puts them.
    monkeypatch.setattr(config, "CACHE_DIR", str(tmp_path / "numba-cache"))
    source = jit_cache.PACKAGE / "solvers" / "optim" / "ml.py"
    assert jit_cache.cache_folder(source) == source.parent / "__pycache__"
    assert tmp_path in jit_cache.cache_folder(_package(tmp_path) / "ml.py").parents


# A copy of the package without its cache compiles `occlusion.all_visible` (well under a second)
# with the announcement's threshold given.
_ANNOUNCED = """
import sys
import numpy as np
sys.path.insert(0, sys.argv[1])
from vlcpose.jit import cache as jit_cache
jit_cache.ANNOUNCE_AFTER_SECONDS = float(sys.argv[2])
from vlcpose.estimation.occlusion import all_visible
all_visible(np.zeros((1, 4, 2)))
# A second signature: compiled again, not announced again.
all_visible(np.asfortranarray(np.zeros((2, 4, 2))))
"""


@pytest.mark.slow
@pytest.mark.parametrize("threshold, lines", [(0.0, 1), (60.0, 0)])
def test_a_compile_longer_than_the_threshold_is_announced_once(tmp_path, threshold, lines):
    shutil.copytree(jit_cache.PACKAGE, tmp_path / "vlcpose", ignore=shutil.ignore_patterns("__pycache__"))
    run = subprocess.run(
        [sys.executable, "-c", _ANNOUNCED, str(tmp_path), str(threshold)], capture_output=True, text=True, check=True
    )
    announced = [line for line in run.stderr.splitlines() if line.startswith("vlcpose: compiling")]
    assert len(announced) == lines, run.stderr
    assert all("occlusion.all_visible" in line for line in announced)


# Imports every module of the package that `vlcpose` and the CLI import, then, when asked, makes
# one compiled call.
_IMPORT_THEN_CALL = """
import sys
sys.path.insert(0, sys.argv[1])
import numpy as np
import vlcpose, vlcpose.io, vlcpose.vision, vlcpose.cli, vlcpose.locating.ceiling, vlcpose.locating.photos
assert vlcpose.__file__.startswith(sys.argv[1])
if sys.argv[2] == "call":
    from vlcpose.estimation.occlusion import all_visible
    all_visible(np.zeros((1, 4, 2)))
"""


def test_importing_reads_and_writes_no_cache_file_and_the_first_compiled_call_drops_a_stale_cache(tmp_path):
    package = tmp_path / "vlcpose"
    shutil.copytree(jit_cache.PACKAGE, package)
    stale = jit_cache.cache_folder(package / "solvers" / "optim" / "ml.py")
    # A cache as an older version left it: a file of it, and a stamp of other sources.
    (stale / "ml._solve_one-1.py311.nbi").write_bytes(b"old")
    stamp = jit_cache.cache_folder(package / "__init__.py") / jit_cache.STAMP
    stamp.write_text("an older version's digest")
    before = sorted(
        (p.relative_to(package), p.stat().st_mtime_ns) for p in package.rglob("*") if p.is_file() and p.suffix != ".pyc"
    )

    def run(mode):
        subprocess.run(
            [sys.executable, "-c", _IMPORT_THEN_CALL, str(tmp_path), mode],
            check=True,
            env=dict(os.environ, PYTHONDONTWRITEBYTECODE="1"),
        )

    run("import")
    after = sorted(
        (p.relative_to(package), p.stat().st_mtime_ns) for p in package.rglob("*") if p.is_file() and p.suffix != ".pyc"
    )
    assert after == before
    run("call")
    assert stamp.read_text() == jit_cache.sources_digest(package)
    assert not (stale / "ml._solve_one-1.py311.nbi").exists()


def test_importing_the_package_and_its_stages_writes_and_deletes_nothing(tmp_path):
    """`import vlcpose` (and the stages a user imports by name) in a fresh process, with a fresh
    NUMBA_CACHE_DIR: neither that folder nor the package's tree, its compiled cache included,
    gains, loses or changes a file (the cache is checked at the first compiled call,
    `check_before_first_compile`). A copy of the package, which no other test compiles into."""
    shutil.copytree(jit_cache.PACKAGE, tmp_path / "vlcpose")
    numba_cache = tmp_path / "numba-cache"
    numba_cache.mkdir()

    def tree():
        return sorted(
            (str(p), p.stat().st_mtime_ns, p.stat().st_size) for p in tmp_path.rglob("*") if p.suffix != ".pyc"
        )

    before = tree()
    code = (
        "import sys; sys.path.insert(0, sys.argv[1]); import vlcpose, vlcpose.io, vlcpose.vision, vlcpose.cli;"
        " import vlcpose.solvers, vlcpose.tracking; assert vlcpose.__file__.startswith(sys.argv[1])"
    )
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1", NUMBA_CACHE_DIR=str(numba_cache))
    subprocess.run([sys.executable, "-c", code, str(tmp_path)], check=True, env=env)
    assert tree() == before
