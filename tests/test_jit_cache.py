"""The compiled solvers' cache is dropped when any source of the package changes (`jit_cache.py`)."""

import os

from vlcpose import jit_cache


def _package(tmp_path):
    package = tmp_path / "pkg"
    (package / "solvers" / "__pycache__").mkdir(parents=True)
    (package / "__pycache__").mkdir()
    (package / "ml.py").write_text("MAX_ITERATIONS = 100\n")
    (package / "solvers" / "lockstep.py").write_text("from .. import ml\n")
    return package


def _cache_files(package):
    files = [package / "__pycache__" / "ml.refine-1.py311.nbi",
             package / "solvers" / "__pycache__" / "lockstep._step-1.py311.nbc"]
    for f in files:
        f.write_bytes(b"compiled")
    return files


def test_a_cache_without_a_stamp_is_dropped_and_a_matching_one_kept(tmp_path):
    package = _package(tmp_path)
    files = _cache_files(package)
    assert jit_cache.drop_stale_cache(package)
    assert not any(f.exists() for f in files)
    files = _cache_files(package)
    assert not jit_cache.drop_stale_cache(package)
    assert all(f.exists() for f in files)


def test_an_edit_to_another_module_drops_the_cache_of_every_module(tmp_path):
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


def test_the_digest_covers_file_names_and_contents(tmp_path):
    package = _package(tmp_path)
    before = jit_cache.sources_digest(package)
    (package / "ml.py").rename(package / "ml2.py")
    renamed = jit_cache.sources_digest(package)
    assert renamed != before
    (package / "ml2.py").write_text("MAX_ITERATIONS = 100 \n")
    assert jit_cache.sources_digest(package) != renamed


def test_a_package_folder_that_cannot_be_written_is_left_alone(tmp_path, monkeypatch):
    package = _package(tmp_path)
    files = _cache_files(package)
    # The test runs as root on CI, where a chmod would not stop a write.
    monkeypatch.setattr(jit_cache.os, "access", lambda path, mode: False)
    assert not jit_cache.drop_stale_cache(package)
    assert all(f.exists() for f in files)


def test_the_installed_package_is_stamped_with_its_sources():
    stamp = jit_cache.PACKAGE / "__pycache__" / jit_cache.STAMP
    if os.access(jit_cache.PACKAGE, os.W_OK):
        assert stamp.read_text() == jit_cache.sources_digest()
