"""Compile time of each compiled entry point: cold (nothing cached, as Numba compiles at run time
where the package was not built for this machine) and cached (loaded, as after `pip install`).

Run: .venv/bin/python benchmarks/bench_compile.py [--only NAME ...]
Each entry point runs in a fresh process on a copy of the installed package without its cache,
then again in another process once that call has cached it; the time is its first call's, the
import excluded. The sum of the cold column is more than a build takes: entry points share
callees, and the build compiles them once, two processes at a time (`vlcpose.jit.precompile`).
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import vlcpose
from vlcpose.jit import cache as jit_cache

_SETUP = """
import sys, time
sys.path.insert(0, sys.argv[1])
import numpy as np
import vlcpose
from vlcpose import sim
from vlcpose.solvers.optim import ml
assert vlcpose.__file__.startswith(sys.argv[1])
tilted = sim.random_scenes(8, luminaire=sim.table2_luminaire(0.4, 20.0), seed=0)
level = sim.random_scenes(8, luminaire=sim.table2_luminaire(0.4, 0.0), seed=0)
pixels = sim.observe(tilted.pixels, 1.0, 1, seed=1)
started = time.perf_counter()
"""

ENTRIES = {
    "ml, one scene": "vlcpose.solve(pixels[0], tilted.camera, tilted.luminaire)",
    "ml, batch": "vlcpose.solve(pixels, tilted.camera, tilted.luminaire)",
    "ml from given starts (oracle)": (
        "ml.maximum_likelihood((tilted.poses.rotation[:, None].copy(),"
        " tilted.poses.position[:, None].copy()), pixels, tilted.camera,"
        " tilted.luminaire.vertices_world, 1.0, 1e-6)"
    ),
    "absolute": "vlcpose.solve(pixels, tilted.camera, tilted.luminaire, method='absolute')",
    "vp4l-basic": "vlcpose.solve(level.pixels, level.camera, level.luminaire, method='vp4l-basic')",
    "vp4l-dh, height searched": "vlcpose.solve(pixels, tilted.camera, tilted.luminaire, method='vp4l-dh')",
    "vp4l-dh, height given": (
        "vlcpose.solve(pixels, tilted.camera, tilted.luminaire, method='vp4l-dh',"
        " camera_height=tilted.poses.position[:, 2])"
    ),
    "crlb": "vlcpose.crlb(tilted.camera, tilted.luminaire, tilted.poses, 1.0)",
    "solve_points": "vlcpose.solve_points(pixels, tilted.camera, tilted.luminaire.vertices_world, sigma_px=1.0)",
}


def _first_call_seconds(package_parent: Path, call: str) -> float:
    program = _SETUP + call + "\nprint(time.perf_counter() - started)\n"
    run = subprocess.run(
        [sys.executable, "-c", program, str(package_parent)], capture_output=True, text=True, check=True
    )
    return float(run.stdout.split()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="+", choices=sorted(ENTRIES), help="these entry points only")
    args = parser.parse_args()
    print(f"vlcpose {vlcpose.__version__}, Numba {__import__('numba').__version__}, Python {sys.version.split()[0]}")
    print("| entry point | cold (s) | cached (s) |\n|---|---|---|")
    for name in args.only or ENTRIES:
        with tempfile.TemporaryDirectory() as folder:
            shutil.copytree(jit_cache.PACKAGE, Path(folder) / "vlcpose", ignore=shutil.ignore_patterns("__pycache__"))
            cold = _first_call_seconds(Path(folder), ENTRIES[name])
            cached = _first_call_seconds(Path(folder), ENTRIES[name])
        print(f"| {name} | {cold:.1f} | {cached:.2f} |", flush=True)


if __name__ == "__main__":
    main()
