"""The package as a user installs it (`vlcpose.jit.precompile`, setup.py): its wheel carries the
solvers' machine code, so that in a fresh venv `vlcpose demo` runs without compiling them."""

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from vlcpose import precompile

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """The wheel `make test` built (VLCPOSE_WHEEL), else one built here from the source tree."""
    given = os.environ.get("VLCPOSE_WHEEL")
    if given:
        return Path(given)
    folder = tmp_path_factory.mktemp("wheels")
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--wheel-dir", str(folder), str(ROOT)],
        check=True,
    )
    return next(folder.glob("vlcpose-*.whl"))


@pytest.mark.slow
def test_the_wheel_carries_compiled_solvers_and_runs_the_demo_in_a_fresh_venv_without_compiling(wheel, tmp_path):
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    python = venv / "bin" / "python"
    subprocess.run([str(python), "-m", "pip", "install", "--quiet", str(wheel)], check=True)
    where = subprocess.run(
        [str(python), "-c", "import vlcpose; print(vlcpose.__file__)"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert Path(where.strip()).is_relative_to(venv), where
    # An empty Numba cache of the user's own: the solvers' code must come with the package.
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "empty-cache"))
    demo = subprocess.run(
        [str(venv / "bin" / "vlcpose"), "demo"], cwd=tmp_path, env=env, capture_output=True, text=True
    )
    assert demo.returncode == 0, demo.stderr
    assert "status ok" in demo.stdout, demo.stdout
    assert "vlcpose: compiling" not in demo.stderr, demo.stderr
    assert (tmp_path / "results" / "demo_scene.png").stat().st_size > 0


def test_the_wheel_carries_the_compiled_lanes_and_their_reference_results(wheel):
    # What tests/solvers/optim/test_lockstep.py checks a process that loads the lanes against.
    names = zipfile.ZipFile(wheel).namelist()
    cached = [n for n in names if n.startswith("vlcpose/solvers/optim/__pycache__/lockstep.")]
    assert any(n.endswith(".nbc") for n in cached), cached
    assert f"vlcpose/solvers/optim/__pycache__/{precompile.REFERENCE}" in cached, cached
