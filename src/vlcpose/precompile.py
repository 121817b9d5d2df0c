"""The package's compiled code, built ahead of time, so that a first call loads machine code where
it would compile for a minute: `pip install` runs this when it builds the package (setup.py),
and `python -m vlcpose.precompile` (or `vlcpose.jit.precompile`, as before) does it for a source tree.

Each task calls public entry points on a few seeded scenes, which compiles every function they
reach, with the argument types a user's call gives them, into the cache beside the sources
(`jit_cache`). The tasks run in processes of their own, side by side, in two rounds: the batch
solver's lanes, the truth-started oracle and the point-set solver call the starts, the
refinement and the batch step that the first round compiles, so they come second and load them
from the cache.

The process that compiles the batch solver's lanes also solves a hard seeded batch with them and
keeps the results beside the cache (`REFERENCE`): every later process loads the lanes instead,
and tests/solvers/optim/test_lockstep.py checks that it gets these results to the bit.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from . import sim
from .estimation.bounds import crlb
from .estimation.solving import solve
from .estimation.solving_points import solve_points
from .jit.cache import cache_folder, drop_stale_cache
from .jit.flags import borrowing_array_returns
from .model.camera import Camera
from .solvers import SOLVERS
from .solvers.optim import lockstep, ml

_SCENES = 8
_SIGMA_PX = 1.0


def _scenes(camera=None, tilt_deg=20.0):
    luminaire = sim.table2_luminaire(0.4, tilt_deg)
    scenes = sim.random_scenes(_SCENES, camera=camera, luminaire=luminaire, seed=0)
    return scenes, sim.observe(scenes.pixels, _SIGMA_PX, 1, seed=1)


def _down(scenes):
    """The true camera-frame direction of gravity of each scene, R^T (0, 0, -1)."""
    return -scenes.poses.rotation[:, 2, :]


def _distorted_camera() -> Camera:
    return Camera(800, 790, 330, 235, 640, 480, dist=(-0.2, 0.05, 0.001, -0.001, 0.0))


def _one_scene() -> None:
    """`solve` of one scene by the maximum-likelihood solver (`ml.solve_one`)."""
    for camera in (None, _distorted_camera()):
        scenes, pixels = _scenes(camera)
        solve(pixels[0], scenes.camera, scenes.luminaire, sigma_px=_SIGMA_PX)
        solve(pixels[0], scenes.camera, scenes.luminaire, sigma_px=_SIGMA_PX, camera_height=scenes.poses.position[0, 2])
        # The gravity prior and the bounds are values in the same compiled signature: calls
        # with them must find the code the calls above compiled.
        solve(
            pixels[0],
            scenes.camera,
            scenes.luminaire,
            sigma_px=_SIGMA_PX,
            gravity=_down(scenes)[0],
            gravity_sigma=0.02,
            bounds=((0, 0, 0), (5, 5, 3)),
        )


def _batch_step() -> None:
    """The batch step of the lanes (`lockstep._step`: the longest compile of all, about as long as
    `_one_scene`'s, so the two make the first round)."""
    lockstep._load_step()


def _other_methods() -> None:
    """Every other method on one scene and on a batch, and the bound."""
    scenes, pixels = _scenes()
    level, level_pixels = _scenes(tilt_deg=0.0)
    heights = scenes.poses.position[:, 2]
    for name in SOLVERS:
        if name == "ml":
            continue
        for points in (pixels, pixels[0]):
            solve(points, scenes.camera, scenes.luminaire, method=name)
        solve(level_pixels, level.camera, level.luminaire, method=name)
    solve(pixels, scenes.camera, scenes.luminaire, method="vp4l-dh", camera_height=heights)
    crlb(scenes.camera, scenes.luminaire, scenes.poses, _SIGMA_PX)
    crlb(scenes.camera, scenes.luminaire, scenes.poses, _SIGMA_PX, gravity_sigma=0.02)


# The batch solver's results on `reference_batch` as the process that compiled its lanes got
# them, in the lanes' cache folder (`jit_cache.drop_stale_cache` drops it with them).
REFERENCE = "lockstep.reference.npz"


def reference_batch(n: int = 2000, seed: int = 71):
    """A hard batch for the lanes: noisy scenes of a small tilted luminaire, many ambiguous or
    uncertain, the first degenerate (all four points equal). Returns camera, luminaire, pixels."""
    luminaire = sim.table2_luminaire(0.2, 40.0)
    scenes = sim.random_scenes(n, luminaire=luminaire, seed=seed)
    pixels = sim.observe(scenes.pixels, 4.0, 1, seed=seed + 1)
    pixels[0] = pixels[0, 0]
    return scenes.camera, luminaire, pixels


def solve_reference() -> dict:
    """The batch solver's results on `reference_batch`, with its pixels, as arrays by name."""
    camera, luminaire, pixels = reference_batch()
    result = solve(pixels, camera, luminaire, sigma_px=4.0, check_mirror=False)
    if result.alternative is None:
        raise AssertionError('"ml" gives every result an alternative pose (NaN where there is none)')
    return {
        "pixels": pixels,
        "rotation": result.pose.rotation,
        "position": result.pose.position,
        "alternative": result.alternative.position,
        "covariance": result.covariance,
        "status": np.asarray(result.status).astype(str),
    }


def reference_path() -> Path | None:
    """Where this package's `REFERENCE` is, or None where Numba keeps no cache."""
    folder = cache_folder(Path(lockstep.__file__))
    return None if folder is None else folder / REFERENCE


def _batch() -> None:
    """`solve` of a batch by the maximum-likelihood solver (`lockstep.solve_batch`), and the
    `REFERENCE` of the lanes it compiled."""
    for camera in (None, _distorted_camera()):
        scenes, pixels = _scenes(camera)
        solve(pixels, scenes.camera, scenes.luminaire, sigma_px=_SIGMA_PX)
        solve(pixels, scenes.camera, scenes.luminaire, sigma_px=_SIGMA_PX, camera_height=scenes.poses.position[:, 2])
        solve(
            pixels,
            scenes.camera,
            scenes.luminaire,
            sigma_px=_SIGMA_PX,
            gravity=_down(scenes),
            gravity_sigma=0.02,
            bounds=((0, 0, 0), (5, 5, 3)),
        )
    path = reference_path()
    if path is not None:
        np.savez(path, **solve_reference())


def _oracle() -> None:
    """The refinement from given starts (`ml.maximum_likelihood`: the benchmarks' oracle)."""
    scenes, pixels = _scenes()
    starts = (scenes.poses.rotation[:, None].copy(), scenes.poses.position[:, None].copy())
    ml.maximum_likelihood(starts, pixels, scenes.camera, scenes.luminaire.vertices_world, _SIGMA_PX, 1e-6)


def _points() -> None:
    """`solve_points` of one scene and of a batch (`points._solve_points`, which both run)."""
    for camera in (None, _distorted_camera()):
        scenes, pixels = _scenes(camera)
        solve_points(pixels, scenes.camera, scenes.luminaire.vertices_world, sigma_px=_SIGMA_PX)
        solve_points(pixels[0], scenes.camera, scenes.luminaire.vertices_world, sigma_px=_SIGMA_PX)


TASKS = {
    "one-scene": _one_scene,
    "batch-step": _batch_step,
    "other-methods": _other_methods,
    "batch": _batch,
    "oracle": _oracle,
    "points": _points,
}
# The two longest compiles first, side by side; the rest share what they compiled, or nothing,
# and fill the second round (measured: `docs/performance.md`).
ROUNDS = (("one-scene", "batch-step"), ("batch", "oracle", "points", "other-methods"))


def run_rounds(out=sys.stderr) -> None:
    """Every task, each in a process of its own, the tasks of a round side by side; raises
    `subprocess.CalledProcessError` for a task that failed."""
    for tasks in ROUNDS:
        started = time.perf_counter()
        processes = {
            name: subprocess.Popen([sys.executable, "-m", "vlcpose.precompile", "--task", name]) for name in tasks
        }
        for process in processes.values():
            if process.wait() != 0:
                raise subprocess.CalledProcessError(process.returncode, process.args)
        print(f"vlcpose.precompile: {', '.join(tasks)} in {time.perf_counter() - started:.1f} s", file=out, flush=True)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m vlcpose.precompile", description=__doc__.splitlines()[0])
    parser.add_argument("--task", choices=sorted(TASKS), help="one task in this process (default: all, in rounds)")
    args = parser.parse_args(argv)
    if args.task is None:
        drop_stale_cache()
        run_rounds()
    else:
        TASKS[args.task]()
        # Every helper this task compiled, checked where it was compiled: another process loads
        # its callers from the cache without typing it.
        wrong = borrowing_array_returns()
        if wrong:
            raise TypeError(
                "helpers compiled without reference counting return arrays (give them COUNTING): " + "; ".join(wrong)
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
