"""Does the batch scheduler earn its place? `lockstep.solve_batch` (32 scenes' refinements in SIMD
lanes, one core) against the plain loop over the scenes calling the single-scene solver
(`ml._solve_one`), compiled serial and in parallel over the cores (`numba.prange`).

Run: python benchmarks/bench_scheduler.py [--batch 100000] [--repeats 7]
On bench_solvers' scenes (Table II camera, 40 cm luminaire level and tilted 20 degrees, 2 px
over 20 images). Prints poses per second, medians over repeats with the runs alternated within
every repeat (as bench_solvers' head-to-head), and the CPU time a pose takes over all threads
(which other processes on the machine do not inflate, as they do the wall time of a parallel
run); each run's first call (its compile, or its load from the cache), the threading layer, and
whether the parallel loop's results are the single-scene path's to the bit.
"""

from __future__ import annotations

import argparse
import time

import numba
import numpy as np
from numba import njit, prange

import vlcpose
from vlcpose.estimation.solving import DEFAULT_MAX_REPROJECTION
from vlcpose.sim import observe, random_scenes, table2_luminaire
from vlcpose.solvers import TEST_PROBABILITY
from vlcpose.solvers.optim import lockstep, ml, verdict
from vlcpose.solvers.optim.minima import UNBOUNDED
from vlcpose.solvers.optim.options import DEFAULT_KERNEL

SIGMA_PX = 2.0 / np.sqrt(20)


@njit(inline="always")
def _scene(points, camera, luminaire, sigma, limit, max_reprojection, poses, covariance, codes, rms, n):
    """Scene n of points (N, 4, 2) by the single-scene solver into row n of the outputs."""
    codes[n], rms[n] = ml._solve_one(
        points[n : n + 1],
        camera,
        luminaire,
        np.nan,
        verdict.NO_PRIORS,
        sigma,
        limit,
        max_reprojection,
        UNBOUNDED,
        poses[n : n + 1],
        covariance[n : n + 1],
        DEFAULT_KERNEL,
    )


# Two functions, not one decorated twice: Numba's cache keys compiled code by the function, and
# would load one's for the other.
@njit(cache=True)
def _serial(points, camera, luminaire, sigma, limit, max_reprojection, poses, covariance, codes, rms):
    for n in range(points.shape[0]):
        _scene(points, camera, luminaire, sigma, limit, max_reprojection, poses, covariance, codes, rms, n)


@njit(cache=True, parallel=True)
def _parallel(points, camera, luminaire, sigma, limit, max_reprojection, poses, covariance, codes, rms):
    for n in prange(points.shape[0]):
        _scene(points, camera, luminaire, sigma, limit, max_reprojection, poses, covariance, codes, rms, n)


def _plain(loop, points, camera, luminaire):
    """The plain loop `loop` over the batch: (poses (N, 8, 3), covariance, codes, rms)."""
    n = points.shape[0]
    outputs = np.empty((n, 8, 3)), np.empty((n, 6, 6)), np.empty(n, np.int8), np.empty(n)
    limit = verdict.chi_square_quantile(TEST_PROBABILITY, 2) * SIGMA_PX**2
    loop(points, camera.parameters, luminaire.parameters, SIGMA_PX, limit, DEFAULT_MAX_REPROJECTION, *outputs)
    return outputs


def _lockstep(points, camera, luminaire):
    return lockstep.solve_batch(
        points, camera, luminaire, np.empty(0), SIGMA_PX, TEST_PROBABILITY, DEFAULT_MAX_REPROJECTION
    )


def _same_as_single_calls(outputs, points, camera, luminaire, count: int) -> bool:
    """Whether the first `count` scenes' poses, covariances and codes are the single-scene
    path's (`ml.solve_one`, as `solve` calls it) to the bit."""
    poses, covariance, codes, _ = outputs
    for n in range(count):
        one = ml.solve_one(
            points[n : n + 1], camera, luminaire, np.nan, SIGMA_PX, TEST_PROBABILITY, DEFAULT_MAX_REPROJECTION
        )
        if (
            one.status != codes[n]
            or not np.array_equal(one.position, poses[n, 3], equal_nan=True)
            or not np.array_equal(one.rotation, poses[n, 0:3], equal_nan=True)
            or not np.array_equal(one.covariance, covariance[n], equal_nan=True)
        ):
            return False
    return True


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=100_000)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--check", type=int, default=5_000, help="scenes compared with single calls")
    args = parser.parse_args()
    runs = {
        "lockstep (1 thread)": _lockstep,
        "plain loop, serial": lambda *a: _plain(_serial, *a),
        "plain loop, prange": lambda *a: _plain(_parallel, *a),
    }
    for label, tilt in (("level (tilt 0)", 0.0), ("tilted 20 deg", 20.0)):
        luminaire = table2_luminaire(0.4, tilt)
        scenes = random_scenes(args.batch, luminaire=luminaire, seed=1)
        points = np.ascontiguousarray(observe(scenes.pixels, 2.0, 20, seed=2))
        for name, run in runs.items():
            start = time.perf_counter()
            run(points[:64], scenes.camera, luminaire)
            print(f"{label:16s} {name:22s} first call {time.perf_counter() - start:7.2f} s")
        times = {name: [] for name in runs}
        cpu = {name: [] for name in runs}
        for _ in range(args.repeats):
            for name, run in runs.items():
                start, start_cpu = time.perf_counter(), time.process_time()
                run(points, scenes.camera, luminaire)
                times[name].append(time.perf_counter() - start)
                cpu[name].append(time.process_time() - start_cpu)
        for name, seconds in times.items():
            print(
                f"{label:16s} {name:22s} {args.batch / np.median(seconds):12,.0f} poses/s,"
                f" {1e6 * np.median(cpu[name]) / args.batch:6.2f} us of CPU a pose (medians of {args.repeats})"
            )
        exact = _same_as_single_calls(
            _plain(_parallel, points, scenes.camera, luminaire), points, scenes.camera, luminaire, args.check
        )
        print(
            f"{label:16s} plain loop, prange: the single-scene path's results to the bit on the first"
            f" {args.check} scenes: {exact}"
        )
    print(f"threading layer {numba.threading_layer()}, {numba.get_num_threads()} threads; vlcpose {vlcpose.__file__}")


if __name__ == "__main__":
    main()
