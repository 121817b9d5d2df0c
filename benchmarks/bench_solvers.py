"""Poses per second of each vlcpose solver on batches, beside OpenCV's solvePnP on the same scenes.

Run: .venv/bin/python benchmarks/bench_solvers.py [--batch 100000] [--repeats 5]
Prints medians over repeats; one core (the solvers are single-threaded NumPy).
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import cv2  # noqa: E402
import numpy as np  # noqa: E402

import vlcpose  # noqa: E402
from vlcpose.sim import observe, random_scenes, table2_luminaire  # noqa: E402

try:
    import poselib
except ImportError:  # the bench extra installs it; without it the PoseLib rows are left out
    poselib = None

SIGMA_PX = 2.0 / np.sqrt(20)


def _median_seconds(run, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def _opencv_per_call(pixels, camera, luminaire, flag, calls: int, repeats: int):
    object_points = np.ascontiguousarray(luminaire.vertices_world)
    K, dist = camera.matrix, np.zeros(5)
    image_points = [np.ascontiguousarray(p) for p in pixels[:calls]]

    def run():
        for p in image_points:
            cv2.solvePnP(object_points, p, K, dist, flags=flag)

    seconds = _median_seconds(run, repeats) / calls
    positions = []
    for p in image_points:
        _, rvec, tvec = cv2.solvePnP(object_points, p, K, dist, flags=flag)
        positions.append(vlcpose.Pose.from_opencv(rvec, tvec).position)
    return seconds, np.array(positions)


def _poselib_per_call(pixels, camera, luminaire, calls: int, repeats: int):
    cam = {
        "model": "PINHOLE",
        "width": camera.width,
        "height": camera.height,
        "params": [camera.fx, camera.fy, camera.cx, camera.cy],
    }
    world = np.ascontiguousarray(luminaire.vertices_world)
    image_points = [np.ascontiguousarray(p) for p in pixels[:calls]]
    options = {"max_reproj_error": 1e3, "min_iterations": 4, "max_iterations": 4}

    def run():
        for p in image_points:
            poselib.estimate_absolute_pose(p, world, cam, options)

    seconds = _median_seconds(run, repeats) / calls
    positions = []
    for p in image_points:
        pose, _ = poselib.estimate_absolute_pose(p, world, cam, options)
        positions.append(-np.asarray(pose.R).T @ np.asarray(pose.t))
    return seconds, np.array(positions)


def _single_call(pixels, camera, luminaire, method, options, calls: int, repeats: int) -> float:
    image_points = list(pixels[:calls])

    def run():
        for p in image_points:
            vlcpose.solve(p, camera, luminaire, method=method, **options)

    return _median_seconds(run, repeats) / calls


def _head_to_head(runs: dict, repeats: int) -> dict:
    """Median seconds of each run in `runs` (name -> (callable, poses per call)), per pose, with
    the runs alternated within every repeat, so that a machine whose speed drifts during the
    benchmark (a shared VM) slows all of them alike; and the median over repeats of each run's
    time over the first run's."""
    times = {name: [] for name in runs}
    for _ in range(repeats):
        for name, (run, poses) in runs.items():
            start = time.perf_counter()
            run()
            times[name].append((time.perf_counter() - start) / poses)
    first = np.array(next(iter(times.values())))
    return {name: (float(np.median(t)), float(np.median(np.array(t) / first))) for name, t in times.items()}


def _targets(pixels, camera, luminaire, calls: int, repeats: int):
    """Issue 4's speed targets, PoseLib's Python loop against ml's batch and single calls,
    alternated (`_head_to_head`)."""
    cam = {
        "model": "PINHOLE",
        "width": camera.width,
        "height": camera.height,
        "params": [camera.fx, camera.fy, camera.cx, camera.cy],
    }
    world = np.ascontiguousarray(luminaire.vertices_world)
    image_points = [np.ascontiguousarray(p) for p in pixels[:calls]]
    options = {"max_reproj_error": 1e3, "min_iterations": 4, "max_iterations": 4}
    batch = np.ascontiguousarray(pixels[: 4 * calls])

    def poselib_loop():
        for p in image_points:
            poselib.estimate_absolute_pose(p, world, cam, options)

    def ml_single():
        for p in image_points:
            vlcpose.solve(p, camera, luminaire, sigma_px=SIGMA_PX)

    def ml_batch():
        vlcpose.solve(batch, camera, luminaire, sigma_px=SIGMA_PX)

    return _head_to_head(
        {"PoseLib loop": (poselib_loop, calls), "ml single": (ml_single, calls), "ml batch": (ml_batch, len(batch))},
        repeats,
    )


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=100_000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--opencv-calls", type=int, default=5_000)
    parser.add_argument("--target-repeats", type=int, default=11)
    args = parser.parse_args()
    cv2.setNumThreads(1)

    cases = [("level (tilt 0)", table2_luminaire(0.4, 0.0)), ("tilted 20 deg", table2_luminaire(0.4, 20.0))]
    runs = [
        ("ml", {"sigma_px": SIGMA_PX}, None),
        ("absolute", {}, None),
        ("vp4l-basic", {}, 0),
        ("vp4l-dh", {"camera_height": None}, 1),
        ("vp4l-dh", {}, 1),
        ("vp4l", {}, None),
    ]
    print(f"batch {args.batch} scenes, median of {args.repeats} runs, Table II camera, 2 px noise over 20 images")
    print(f"{'case':16s} {'method':28s} {'poses/s':>12s} {'us/pose':>9s} {'mean E_P cm':>12s}")
    for label, luminaire in cases:
        scenes = random_scenes(args.batch, luminaire=luminaire, seed=1)
        pixels = observe(scenes.pixels, 2.0, 20, seed=2)
        truth = scenes.poses.position
        ours_per_pose = {}
        for method, options, case_index in runs:
            if case_index is not None and cases[case_index][0] != label:
                continue
            if "camera_height" in options:
                options = {"camera_height": truth[:, 2]}
                name = method + " (height known)"
            else:
                name = method + (" (3D search)" if method == "vp4l-dh" else "")
            result = vlcpose.solve(pixels, scenes.camera, luminaire, method=method, **options)
            seconds = _median_seconds(
                lambda pixels=pixels, scenes=scenes, luminaire=luminaire, method=method, options=options: vlcpose.solve(
                    pixels, scenes.camera, luminaire, method=method, **options
                ),
                args.repeats,
            )
            error = 100 * np.nanmean(np.linalg.norm(result.pose.position - truth, axis=1))
            ours_per_pose[name] = seconds / args.batch
            print(
                f"{label:16s} {name:28s} {args.batch / seconds:12,.0f} {1e6 * seconds / args.batch:9.3f} {error:12.2f}"
            )
        peers = [
            (
                "OpenCV " + name,
                _opencv_per_call(pixels, scenes.camera, luminaire, flag, args.opencv_calls, args.repeats),
            )
            for name, flag in (("SOLVEPNP_IPPE", cv2.SOLVEPNP_IPPE), ("SOLVEPNP_SQPNP", cv2.SOLVEPNP_SQPNP))
        ]
        if poselib is not None:
            peers.append(
                ("PoseLib 2.0.5", _poselib_per_call(pixels, scenes.camera, luminaire, args.opencv_calls, args.repeats))
            )
        for peer, (per_call, positions) in peers:
            error = 100 * np.nanmean(np.linalg.norm(positions - truth[: len(positions)], axis=1))
            print(
                f"{label:16s} {peer:28s} {1 / per_call:12,.0f} {1e6 * per_call:9.3f} {error:12.2f}"
                f"   (per call, {args.opencv_calls} calls)"
            )
            for name, ours in ours_per_pose.items():
                print(f"{'':16s}   speed-up of {name} over {peer}: {per_call / ours:8.1f}x")
        singles = {}
        for method, options in (("ml", {"sigma_px": SIGMA_PX}), ("vp4l", {})):
            singles[method] = _single_call(
                pixels, scenes.camera, luminaire, method, options, args.opencv_calls, args.repeats
            )
            print(
                f"{label:16s} {method + ' single (4, 2) calls':28s} {1 / singles[method]:12,.0f}"
                f" {1e6 * singles[method]:9.3f}"
            )
        if poselib is not None:
            head = _targets(pixels, scenes.camera, luminaire, args.opencv_calls, args.target_repeats)
            poselib_call, _ = head["PoseLib loop"]
            (single, single_ratio), (batch, batch_ratio) = head["ml single"], head["ml batch"]
            print(
                f"{'':16s}   issue 4 targets, alternated {args.target_repeats} times"
                f" (PoseLib {1e6 * poselib_call:.2f} us"
                f" per call, ml single {1e6 * single:.2f} us, ml batch of {4 * args.opencv_calls}"
                f" {1 / batch:,.0f} poses/s): ml batch 1,000,000 poses/s asked, and 10 x the PoseLib loop,"
                f" here {10 / poselib_call:,.0f}/s; ml batch is {1 / batch_ratio:.1f} x the PoseLib loop."
                f" ml single call / PoseLib call = {single_ratio:.2f} (at most 1 asked)"
            )
    print(
        "E_P: mean position error against the truth on the same noisy points (OpenCV gets the"
        " correspondences, as V-P4L gets them from VLC). IPPE fails on the level luminaire: its"
        " object points share z = 3 m with the plane's normal facing -z in the camera, a case"
        " IPPE mishandles in the world frame; timing is still per call."
    )


if __name__ == "__main__":
    main()
