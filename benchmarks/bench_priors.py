"""What a gravity prior and the room's bounds do to "ml": accuracy against the Cramer-Rao bound
with the prior, beside PoseLib (which has neither), not-ok shares, the worst ok pose, and the
cost of the prior on the batch solver.

Run: .venv/bin/python benchmarks/bench_priors.py [--scenes 1500] [--seed 0] [--timing-scenes 20000]
Two conditions (issue 27): the hardest of bench_accuracy's scenes for the planar ambiguity,
Table II's camera and a 20 cm luminaire tilted 40 degrees about Y, and Table II's level scene
(40 cm); the pixel noise is the paper's per image averaged over 20 images, and the gravity an
IMU would give, the true camera-frame down turned by 1 degree per axis
(`vlcpose.sim.gravity_readings`), with gravity_sigma 1 degree. Per row: position RMS over the
RMS bound without the prior and over the bound with it, rotation RMS over the bound with it,
among the scenes the row counts (every scene unless it says "ok"); the not-ok share and its
statuses; among ok poses, those more than 5 times the scene's bound with the prior and 5 cm off
("gross") and the worst ok pose (its error over its scene's bound, and in cm); microseconds per
pose. "oracle" rows are the same refinement started at the true pose. The cost line times the
whole batch `solve` with and without the prior, best of three, on `--timing-scenes` scenes.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import vlcpose  # noqa: E402
from vlcpose.estimation.bounds import position_rms, rotation_rms  # noqa: E402
from vlcpose.estimation.priors import gravity_priors  # noqa: E402
from vlcpose.model import rotation as rot  # noqa: E402
from vlcpose.sim import gravity_readings, observe, random_scenes, table2_camera, table2_luminaire  # noqa: E402
from vlcpose.solvers import TEST_PROBABILITY
from vlcpose.solvers.optim import ml  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_accuracy import _poselib, poselib  # noqa: E402

GRAVITY_SIGMA = np.radians(1.0)
# The room of Table II, which the camera is in (sim.scenes.ROOM).
ROOM = ((0.0, 0.0, 0.0), (5.0, 5.0, 3.0))


def conditions():
    """(label, camera, luminaire, sigma_px after averaging 20 images)."""
    return [
        (
            "Table II, 20 cm tilted 40 deg about Y, 4 px over 20 images",
            table2_camera(),
            table2_luminaire(0.2, 40.0),
            4.0 / np.sqrt(20),
        ),
        ("Table II level, 40 cm, 2 px over 20 images", table2_camera(), table2_luminaire(0.4, 0.0), 2.0 / np.sqrt(20)),
    ]


def _timed(call):
    call()  # compiled (or loaded from the cache) before the clock starts
    best = np.inf
    for _ in range(3):
        start = time.perf_counter()
        out = call()
        best = min(best, time.perf_counter() - start)
    return out, best


class _Table:
    def __init__(self, scenes, bound, bound_prior):
        self.scenes = scenes
        self.scene_bound = position_rms(bound_prior)
        self.position_bound = np.sqrt(np.nanmean(position_rms(bound) ** 2))
        self.position_bound_prior = np.sqrt(np.nanmean(self.scene_bound**2))
        self.rotation_bound_prior = np.sqrt(np.nanmean(rotation_rms(bound_prior) ** 2))
        print(
            f"    {'':34s} {'pos/CRLB':>8s} {'pos/+g':>7s} {'rot/+g':>7s} {'not ok':>7s} {'amb':>4s} {'inc':>4s}"
            f" {'unc':>4s} {'oob':>4s} {'gross':>5s} {'worst/+g':>8s} {'worst cm':>8s} {'us/pose':>8s}"
        )

    def row(self, name, rotations, positions, seconds, status=None, only_ok=False):
        truth = self.scenes.poses
        error = np.linalg.norm(positions - truth.position, axis=1)
        angle = rot.angle_between(rotations, truth.rotation)
        error = np.where(np.isfinite(error), error, 1e3)
        angle = np.where(np.isfinite(angle), angle, np.pi)
        ok = np.ones(len(error), bool) if status is None else status == "ok"
        kept = ok if only_ok else np.ones(len(error), bool)
        rms_position = np.sqrt(np.mean(error[kept] ** 2))
        rms_rotation = np.sqrt(np.mean(angle[kept] ** 2))
        relative = error / self.scene_bound
        gross = ok & (relative > 5) & (error > 0.05)
        worst = int(np.argmax(np.where(ok, relative, -np.inf)))
        counts = "".join(
            f" {int(np.sum(status == s)) if status is not None else 0:4d}"
            for s in ("ambiguous", "inconsistent", "uncertain", "out-of-bounds")
        )
        flagged = f"{np.mean(~ok):7.2%}" if status is not None else f"{'':7s}"
        print(
            f"    {name:34s} {rms_position / self.position_bound:8.3f}"
            f" {rms_position / self.position_bound_prior:7.3f}"
            f" {rms_rotation / self.rotation_bound_prior:7.3f} {flagged}"
            f" {counts if status is not None else ' ' * 20}"
            f" {int(gross.sum()):5d} {relative[worst]:8.2f} {100 * error[worst]:8.2f} {1e6 * seconds:8.2f}"
        )


def _oracle(points, scenes, sigma, priors):
    truth = (scenes.poses.rotation[:, None].copy(), scenes.poses.position[:, None].copy())
    vertices = scenes.luminaire.vertices_world

    def call():
        return ml.maximum_likelihood(truth, points, scenes.camera, vertices, sigma, TEST_PROBABILITY, priors)

    (rotation, position, *_), seconds = _timed(call)
    return rotation, position, seconds / len(points)


def _solve(points, scenes, sigma, **options):
    def call():
        return vlcpose.solve(points, scenes.camera, scenes.luminaire, sigma_px=sigma, **options)

    result, seconds = _timed(call)
    return result, seconds / len(points)


def _condition(label, camera, luminaire, sigma, n, seed):
    scenes = random_scenes(n, camera, luminaire, seed=seed)
    points = observe(scenes.pixels, sigma, 1, seed=seed + 1)
    gravity = gravity_readings(scenes.poses, GRAVITY_SIGMA, seed=seed + 2)
    prior = dict(gravity=gravity, gravity_sigma=GRAVITY_SIGMA)
    bound = vlcpose.crlb(camera, luminaire, scenes.poses, sigma)
    bound_prior = vlcpose.crlb(camera, luminaire, scenes.poses, sigma, gravity_sigma=GRAVITY_SIGMA)
    print(
        f"\n{label}: {n} scenes, seed {seed}; CRLB RMS {100 * np.sqrt(np.mean(position_rms(bound) ** 2)):.2f} cm,"
        f" with the 1-degree prior {100 * np.sqrt(np.mean(position_rms(bound_prior) ** 2)):.2f} cm"
    )
    table = _Table(scenes, bound, bound_prior)
    table.row("oracle (truth start)", *_oracle(points, scenes, sigma, None))
    table.row(
        "MAP oracle (truth start, gravity)",
        *_oracle(points, scenes, sigma, gravity_priors(gravity, GRAVITY_SIGMA, n, sigma)),
    )
    plain, seconds = _solve(points, scenes, sigma)
    table.row("ml, every scene", plain.pose.rotation, plain.pose.position, seconds, plain.status)
    table.row("ml, ok only", plain.pose.rotation, plain.pose.position, seconds, plain.status, only_ok=True)
    with_prior, seconds = _solve(points, scenes, sigma, **prior)
    table.row(
        "ml + gravity, every scene", with_prior.pose.rotation, with_prior.pose.position, seconds, with_prior.status
    )
    bounded, seconds = _solve(points, scenes, sigma, **prior, bounds=ROOM)
    table.row("ml + gravity + room, every scene", bounded.pose.rotation, bounded.pose.position, seconds, bounded.status)
    room_only, seconds = _solve(points, scenes, sigma, bounds=ROOM)
    table.row("ml + room, every scene", room_only.pose.rotation, room_only.pose.position, seconds, room_only.status)
    if poselib is not None:
        table.row("PoseLib 2.0.5 (no prior)", *_poselib(points, camera, luminaire))
    above = plain.pose.position[:, 2] > ROOM[1][2]
    print(
        f"    without the prior {int(np.sum(plain.status == 'ambiguous'))} scenes are ambiguous, {int(above.sum())}"
        f" of them with the first pose above the ceiling; with it, of those ambiguous scenes"
        f" {int(np.sum(with_prior.ok[plain.status == 'ambiguous']))} are ok, and the ok pose is the one nearer the"
        f" truth of the pair in {_true_branch(plain, with_prior, scenes)}"
    )


def _true_branch(plain, with_prior, scenes):
    """How many of the ambiguous scenes the prior made ok took the pose of the pair nearer the truth."""
    ambiguous = (plain.status == "ambiguous") & with_prior.ok
    truth = scenes.poses.position
    first = np.linalg.norm(plain.pose.position - truth, axis=1)
    second = np.linalg.norm(plain.alternative.position - truth, axis=1)
    nearer = np.where((first <= second)[:, None], plain.pose.position, plain.alternative.position)
    farther = np.where((first <= second)[:, None], plain.alternative.position, plain.pose.position)
    picked = np.linalg.norm(with_prior.pose.position - nearer, axis=1) < np.linalg.norm(
        with_prior.pose.position - farther, axis=1
    )
    return f"{int(np.sum(picked & ambiguous))} of {int(ambiguous.sum())}"


def _cost(conditions_, n, seed):
    print(f"\nCost: the batch solve of {n} scenes, best of three, microseconds per pose")
    for index, (label, camera, luminaire, sigma) in enumerate(conditions_):
        scenes = random_scenes(n, camera, luminaire, seed=seed + 500 + index)
        points = observe(scenes.pixels, sigma, 1, seed=seed + 501 + index)
        gravity = gravity_readings(scenes.poses, GRAVITY_SIGMA, seed=seed + 502 + index)
        _, without = _solve(points, scenes, sigma)
        _, with_prior = _solve(points, scenes, sigma, gravity=gravity, gravity_sigma=GRAVITY_SIGMA)
        print(
            f"    {label}: {1e6 * without:.2f} without the prior, {1e6 * with_prior:.2f} with it:"
            f" {with_prior / without:.2f} x"
        )


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=1500)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--timing-scenes", type=int, default=20_000)
    args = parser.parse_args()
    print("gravity_sigma 1 degree; errors over the RMS Cramer-Rao bound without (CRLB) and with (+g) the prior")
    for index, (label, camera, luminaire, sigma) in enumerate(conditions()):
        _condition(label, camera, luminaire, sigma, args.scenes, args.seed + 1000 * index)
    _cost(conditions(), args.timing_scenes, args.seed)


if __name__ == "__main__":
    main()
