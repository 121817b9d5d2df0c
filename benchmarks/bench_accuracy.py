"""Accuracy against the Cramer-Rao bound, beside OpenCV and PoseLib, on the same seeded scenes.

Run: .venv/bin/python benchmarks/bench_accuracy.py [--scenes 10000] [--seed 0]
For each condition it prints, per method: RMS position and rotation error over the RMS of the
per-scene CRLB, median and 95th percentile position error, gross failures (position error
above 5 times the scene's CRLB RMS and above 5 cm; for vlcpose, among poses whose .ok is true),
the share vlcpose flags not ok, and microseconds per pose. "oracle" is the same ML refinement
started at the true pose. The "ml" row covers the poses it calls ok; "ml (every scene)" covers
every scene, flagged ones too, as the rows of the other methods do: the like-for-like comparison.
Under PoseLib's row, a line says in how many scenes ml's pose fits the points worse than
PoseLib's (a sum of squared residuals higher by over a millionth of it), and in how many ml alone
is grossly off, with a sum of squares no higher there: the maximum-likelihood pose is the better
fit, not the truth.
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
from vlcpose import status  # noqa: E402
from vlcpose.estimation.assessment import assess  # noqa: E402
from vlcpose.estimation.bounds import position_rms, rotation_rms  # noqa: E402
from vlcpose.model import rotation as rot
from vlcpose.sim import observe, random_scenes, table2_camera, table2_luminaire, table3_camera  # noqa: E402
from vlcpose.solvers.optim import ml  # noqa: E402

try:
    import poselib
except ImportError:  # the bench extra installs it; without it the PoseLib column is left out
    poselib = None


def conditions():
    """(label, camera, luminaire, sigma_px after averaging, scene keywords)."""
    table2 = table2_camera()
    out = [
        (f"tilt {t:2d} Y, 40 cm, 0.45 px", table2, table2_luminaire(0.4, t), 2 / np.sqrt(20), {})
        for t in (0, 10, 20, 30, 40)
    ]
    out += [
        ("tilt 20 X, 40 cm, 0.45 px", table2, table2_luminaire(0.4, 20, (1, 0, 0)), 2 / np.sqrt(20), {}),
        ("tilt 40 XY, 40 cm, 0.45 px", table2, table2_luminaire(0.4, 40, (1, 1, 0)), 2 / np.sqrt(20), {}),
        ("tilt 20 Y, 20 cm, 0.45 px", table2, table2_luminaire(0.2, 20), 2 / np.sqrt(20), {}),
        ("tilt 20 Y, 100 cm, 0.45 px", table2, table2_luminaire(1.0, 20), 2 / np.sqrt(20), {}),
    ]
    out += [(f"tilt 20 Y, 40 cm, {s:.1f} px", table2, table2_luminaire(0.4, 20), s, {}) for s in (0.5, 1.0, 2.0, 4.0)]
    out.append(("hardest: 40 Y, 20 cm, 4 px", table2, table2_luminaire(0.2, 40), 4.0, {}))
    array = vlcpose.Luminaire(np.array([[0, 0, 175], [0, 40, 175], [40, 40, 175], [40, 0, 175]]) / 100)
    out.append(
        (
            "Table III camera, 40 cm array, 0.5 px",
            table3_camera(),
            array,
            0.5,
            dict(room=(0.5, 0.5, 1.75), height_range=(0.2, 0.35), aim_offset_deg=20.0),
        )
    )
    stretched = vlcpose.Camera(800, 880, 322, 236, 640, 480)
    out.append(("fx != fy camera, tilt 20, 1 px", stretched, table2_luminaire(0.4, 20), 1.0, {}))
    return out


def _luminaire_frame(luminaire):
    """world_from_luminaire (R, origin) with the luminaire in its own z = 0 plane."""
    v = luminaire.vertices_world
    x = (v[3] - v[0]) / np.linalg.norm(v[3] - v[0])
    z = luminaire.order_normal
    y = np.cross(z, x)
    return np.column_stack((x, y, z)), v.mean(axis=0)


def _opencv_call(how, world, local, K, dist):
    """One solvePnP call for `how`; returns (rvec, tvec, solved in the luminaire's frame)."""

    def call(p):
        if how == "IPPE (world)":
            return cv2.solvePnP(world, p, K, dist, flags=cv2.SOLVEPNP_IPPE)[1:] + (False,)
        if how == "IPPE (luminaire)":
            return cv2.solvePnP(local, p, K, dist, flags=cv2.SOLVEPNP_IPPE)[1:] + (True,)
        if how == "IPPE + RefineLM":
            _, rvec, tvec = cv2.solvePnP(local, p, K, dist, flags=cv2.SOLVEPNP_IPPE)
            return cv2.solvePnPRefineLM(local, p, K, dist, rvec, tvec) + (True,)
        flag = {"SQPNP": cv2.SOLVEPNP_SQPNP, "ITERATIVE": cv2.SOLVEPNP_ITERATIVE}[how]
        return cv2.solvePnP(world, p, K, dist, flags=flag)[1:] + (False,)

    return call


def _opencv(points, camera, luminaire, how):
    K, dist = camera.matrix, np.zeros(5) if camera.dist is None else np.array(camera.dist)
    frame_rotation, origin = _luminaire_frame(luminaire)
    local = np.ascontiguousarray((luminaire.vertices_world - origin) @ frame_rotation)
    world = np.ascontiguousarray(luminaire.vertices_world)
    call = _opencv_call(how, world, local, K, dist)
    inputs = [np.ascontiguousarray(p) for p in points]
    outputs = []
    start = time.perf_counter()
    for p in inputs:
        try:
            outputs.append(call(p))
        except cv2.error:
            outputs.append(None)
    seconds = (time.perf_counter() - start) / len(points)
    positions = np.full((len(points), 3), np.nan)
    rotations = np.full((len(points), 3, 3), np.nan)
    for i, out in enumerate(outputs):
        if out is None:
            continue
        rvec, tvec, object_frame = out
        camera_from_world = rot.from_rotvec(rvec.ravel())
        t = tvec.ravel()
        if object_frame:
            # Pc = R_co R_wl^T (Pw - o) + t, so camera_from_world = R_co R_wl^T.
            camera_from_world = camera_from_world @ frame_rotation.T
            t = t - camera_from_world @ origin
        rotations[i] = camera_from_world.T
        positions[i] = -camera_from_world.T @ t
    return rotations, positions, seconds


def _poselib(points, camera, luminaire):
    cam = {
        "model": "PINHOLE",
        "width": camera.width,
        "height": camera.height,
        "params": [camera.fx, camera.fy, camera.cx, camera.cy],
    }
    world = np.ascontiguousarray(luminaire.vertices_world)
    inputs = [np.ascontiguousarray(p) for p in points]
    # All four points are inliers; a large threshold keeps RANSAC from rejecting any, and four
    # minimal samples cover every triple.
    options = {"max_reproj_error": 1e3, "min_iterations": 4, "max_iterations": 4}
    start = time.perf_counter()
    poses = [poselib.estimate_absolute_pose(p, world, cam, options)[0] for p in inputs]
    seconds = (time.perf_counter() - start) / len(points)
    rotations = np.array([np.asarray(pose.R).T for pose in poses])
    positions = np.array([-np.asarray(pose.R).T @ np.asarray(pose.t) for pose in poses])
    return rotations, positions, seconds


def _ours(points, scenes, method, sigma):
    options = {"sigma_px": sigma} if method == "ml" else {}
    vlcpose.solve(points[:10], scenes.camera, scenes.luminaire, method=method, **options)
    start = time.perf_counter()
    result = vlcpose.solve(points, scenes.camera, scenes.luminaire, method=method, **options)
    seconds = (time.perf_counter() - start) / len(points)
    return result.pose.rotation, result.pose.position, seconds, result.ok


def _oracle(points, scenes, sigma):
    truth = (scenes.poses.rotation[:, None].copy(), scenes.poses.position[:, None].copy())
    # Compiled (or loaded from the cache) before the clock starts, as `_ours` does.
    ml.maximum_likelihood(
        (truth[0][:10], truth[1][:10]), points[:10], scenes.camera, scenes.luminaire.vertices_world, sigma, 1e-6
    )
    start = time.perf_counter()
    rotation, position, *_ = ml.maximum_likelihood(
        truth, points, scenes.camera, scenes.luminaire.vertices_world, sigma, 1e-6
    )
    return rotation, position, (time.perf_counter() - start) / len(points)


def _sum_of_squares(rotations, positions, points, camera, luminaire):
    """Each scene's sum of squared reprojection residuals, pixels^2, by the library's own
    `assessment.assess`; +inf for a pose with a vertex behind the camera, NaN for none."""
    codes = np.full(len(points), status.OK)
    rms = assess(rotations.copy(), positions.copy(), codes, points, camera, luminaire.vertices_world, np.inf)
    return np.where(codes == status.BEHIND_CAMERA, np.inf, 4 * rms**2)


def _gross(positions, scenes, scene_bound):
    """Position error above 5 times the scene's CRLB RMS bound and above 5 cm; no pose is one."""
    error = np.linalg.norm(positions - scenes.poses.position, axis=1)
    error = np.where(np.isfinite(error), error, np.inf)
    return (error > 5 * scene_bound) & (error > 0.05)


def _row(name, rotations, positions, seconds, scenes, scene_bound, bound_position, bound_rotation, ok=None):
    error = np.linalg.norm(positions - scenes.poses.position, axis=1)
    angle = rot.angle_between(rotations, scenes.poses.rotation)
    failed = ~np.isfinite(error)
    error = np.where(failed, np.inf, error)
    angle = np.where(np.isfinite(angle), angle, np.pi)
    kept = np.ones(len(error), bool) if ok is None else ok
    gross = _gross(positions, scenes, scene_bound)
    rms_position = np.sqrt(np.mean(np.minimum(error[kept], 1e3) ** 2))
    rms_rotation = np.sqrt(np.mean(angle[kept] ** 2))
    flagged = "" if ok is None else f"{1 - ok.mean():7.2%}"
    print(
        f"    {name:18s} {rms_position / bound_position:8.3f} {rms_rotation / bound_rotation:8.3f}"
        f" {100 * np.median(error[kept]):8.2f} {100 * np.percentile(error[kept], 95):8.2f}"
        f" {int(np.sum(gross & kept)):6d} {flagged:>8s} {1e6 * seconds:9.2f}"
    )


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=10_000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    cv2.setNumThreads(1)
    print(f"{args.scenes} scenes per condition, seed {args.seed}; errors over the RMS Cramer-Rao bound")
    for index, (label, camera, luminaire, sigma, keywords) in enumerate(conditions()):
        seed = args.seed + 1000 * index
        scenes = random_scenes(args.scenes, camera, luminaire, seed=seed, **keywords)
        # sigma is the noise after the paper's 20-image averaging: one draw of that size.
        points = observe(scenes.pixels, sigma, 1, seed=seed + 1)
        bound = vlcpose.crlb(camera, luminaire, scenes.poses, sigma)
        scene_position_bound = position_rms(bound)
        bound_position = np.sqrt(np.nanmean(scene_position_bound**2))
        bound_rotation = np.sqrt(np.nanmean(rotation_rms(bound) ** 2))
        print(f"\n{label}: CRLB RMS {100 * bound_position:.2f} cm, {np.degrees(bound_rotation):.3f} deg")
        print(
            f"    {'method':18s} {'pos/CRLB':>8s} {'rot/CRLB':>8s} {'med cm':>8s} {'p95 cm':>8s}"
            f" {'gross':>6s} {'flagged':>8s} {'us/pose':>9s}"
        )

        def row(
            name,
            rotations,
            positions,
            seconds,
            ok=None,
            scenes=scenes,
            bounds=(scene_position_bound, bound_position, bound_rotation),
        ):
            _row(name, rotations, positions, seconds, scenes, *bounds, ok)

        row("oracle (truth start)", *_oracle(points, scenes, sigma))
        for method in ("ml", "absolute", "vp4l"):
            rotations, positions, seconds, ok = _ours(points, scenes, method, sigma)
            row(method, rotations, positions, seconds, ok if method == "ml" else None)
            if method == "ml":
                row("ml (every scene)", rotations, positions, seconds)
                ml_pose = rotations, positions
        for how in ("IPPE (world)", "IPPE (luminaire)", "IPPE + RefineLM", "SQPNP", "ITERATIVE"):
            row("OpenCV " + how, *_opencv(points, camera, luminaire, how))
        if poselib is not None:
            peer = _poselib(points, camera, luminaire)
            row("PoseLib 2.0.5", *peer)
            _against_peer(ml_pose, peer[:2], points, scenes, scene_position_bound)


def _against_peer(ml_pose, peer_pose, points, scenes, scene_bound):
    """Whether ml's pose ever fits the points worse than the peer's, and how the scenes where ml
    alone fails grossly compare: maximum likelihood is the pose of least sum of squares."""
    ml_cost = _sum_of_squares(*ml_pose, points, scenes.camera, scenes.luminaire)
    peer_cost = _sum_of_squares(*peer_pose, points, scenes.camera, scenes.luminaire)
    # Beyond the refinements' stopping slack (the same minimum reads up to 4e-8 apart).
    worse = ~(ml_cost <= peer_cost * (1 + 1e-6))
    only_ml = _gross(ml_pose[1], scenes, scene_bound) & ~_gross(peer_pose[1], scenes, scene_bound)
    print(
        f"    ml's pose fits worse than PoseLib's (sum of squares, by over 1e-6 of it) in {int(worse.sum())}"
        f" scenes; grossly off"
        f" where PoseLib is not in {int(only_ml.sum())}, in {int((only_ml & ~worse).sum())} of them with a"
        f" sum of squares no higher"
    )


if __name__ == "__main__":
    main()
