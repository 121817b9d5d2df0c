"""Per-point pixel noise for `solve_points`: the maximum-likelihood pose when each point has its
own standard deviation (`solve_points(..., sigma_px=(K,))`).

The compiled core (`solvers/points.py`, `solvers/refinement.py`) weighs every point alike, at
one sigma. Points whose noise differs (a photo's blobs: `Blob.sigma_px` grows for a small,
saturated or cut blob) have the likelihood's cost sum_i |r_i|^2 / sigma_i^2, whose minimum is
another pose. It is found here in two steps, the core left as it is:

1. The core at sigma_max, the largest of the sigma_i. Its chi-square tests are then no stricter
   than the weighted ones for any point (|r_i|^2 / sigma_max^2 <= |r_i|^2 / sigma_i^2), so a
   scene it calls "inconsistent" is inconsistent at the points' own sigmas too, and a second
   minimum that fits at them fits for the core and comes back as its `alternative`.
2. Levenberg-Marquardt on the weighted cost from the core's pose and from its alternative, on
   the core's own residuals and Jacobian (`refinement.evaluate`: the same cost, the same
   parametrisation of docs/conventions.md); then the core's tests on the weighted minima: the
   chi-square law of 2m - 6 degrees of freedom for m points seen ("inconsistent"; a second
   minimum within it: "ambiguous"), the reprojection RMS against the seen points' image
   diagonal, and "uncertain" by `verdict.MAX_RELATIVE_DEVIATION`. The covariance is
   (J^T W J)^-1, W = diag(1 / sigma_i^2): the Cramer-Rao bound's expression at the estimate.

A map known to `world_sigma_m` (each point's position error, metres) adds to each point's
pixel variance its position's error projected through the pose: J_k Sigma_w J_k^T, J_k the
projection's 2 x 3 Jacobian in world coordinates, its mean over u and v taken (the solve weighs a
point's two coordinates alike). The projection depends on the pose: the core runs at the largest
of the sigmas so combined at its first pose, and each minimum is polished at the sigmas of its
own pose until they settle (`_SIGMA_ROUNDS`).

Batches are solved by the core as one batch, then polished scene by scene in Python (about a
millisecond a scene).
"""

from __future__ import annotations

import math

import numpy as np

from .. import status
from ..solvers.optim.points import EXACT_FIT
from ..solvers.optim.residuals import evaluate, rotate_left
from ..solvers.optim.verdict import MAX_RELATIVE_DEVIATION, chi_square_quantile

# The polish starts at the core's minimum, a few steps from the weighted one: it stops when the
# step's predicted decrease falls below this fraction of the cost, or after MAX_STEPS.
_CONVERGED = 1e-12
MAX_STEPS = 100
# Two polished minima closer than this (rotation, radians; position, a fraction of the distance
# to the points' centre) are one: the alternative fell into the pose's own basin.
_SAME_ROTATION = 1e-4
_SAME_POSITION = 1e-4
# Polishes at the sigmas of the map's error projected through the last pose: the projection
# changes with the pose by the pose's error over its distance, a fraction of a percent.
_SIGMA_ROUNDS = 3


def point_sigmas(sigma_px, count: int) -> np.ndarray | None:
    """sigma_px as (K,) or (K, 2) positive floats, or None for one number (the core's own case).
    Raises ValueError with the reason for anything else (the caller names the argument)."""
    array = np.asarray(sigma_px, dtype=float)
    if array.ndim == 0:
        return None
    if array.shape not in ((count,), (count, 2)):
        raise ValueError(
            f"must be one number, one per point ({count},) or one per point and coordinate"
            f" ({count}, 2), got shape {array.shape}"
        )
    if not (np.isfinite(array).all() and (array > 0).all()):
        raise ValueError(f"must be finite and positive, got {array.tolist()}")
    return array


def solve_weighted(
    batch: np.ndarray,
    camera,
    world: np.ndarray,
    sigmas: np.ndarray,
    core,
    probability: float,
    max_reprojection: float,
    world_sigmas: np.ndarray | None = None,
):
    """The weighted maximum-likelihood pose of each scene of `batch` (N, K, 2) pixels, world
    (K, 3) m, sigmas (K,) px, world_sigmas (K,) m or None; `core(batch, sigma)` is the core's
    solve at one sigma (the tuple `solvers.points.solve_points` returns). Returns the same tuple,
    status codes included; the sigmas of each scene are those at its pose."""
    result = core(batch, float(np.max(sigmas)))
    if world_sigmas is not None:
        largest = max(float(np.max(sigmas)), _largest_combined(result, batch, camera, world, sigmas, world_sigmas))
        if largest > np.max(sigmas):
            result = core(batch, largest)
    rotation, position, alt_rotation, alt_position, covariance, codes, rms = result
    for n in range(batch.shape[0]):
        if codes[n] not in (status.OK, status.AMBIGUOUS, status.INCONSISTENT, status.UNCERTAIN):
            continue
        seen = ~np.isnan(batch[n, :, 0])
        minima = [_settled(rotation[n], position[n], world, batch[n], camera, sigmas, world_sigmas)]
        if codes[n] == status.AMBIGUOUS:
            minima.append(_settled(alt_rotation[n], alt_position[n], world, batch[n], camera, sigmas, world_sigmas))
        centre = world[seen].mean(axis=0)
        minima = _distinct(sorted(minima, key=lambda m: m[2]), centre)
        best = minima[0]
        rotation[n], position[n], covariance[n], rms[n] = best[0], best[1], best[3], best[4]
        alt_rotation[n], alt_position[n] = np.nan, np.nan
        count = int(seen.sum())
        limit = max(chi_square_quantile(probability, 2 * count - 6), EXACT_FIT)
        if codes[n] == status.INCONSISTENT or not best[2] <= limit:
            codes[n] = status.INCONSISTENT
        elif len(minima) > 1 and minima[1][2] <= limit:
            codes[n] = status.AMBIGUOUS
            alt_rotation[n], alt_position[n] = minima[1][0], minima[1][1]
        else:
            codes[n] = _assessed(best, batch[n, seen], centre, max_reprojection)
    return rotation, position, alt_rotation, alt_position, covariance, codes, rms


def combined_sigmas(
    rotation, position, world: np.ndarray, camera, sigmas: np.ndarray, world_sigmas: np.ndarray | None
) -> np.ndarray:
    """Each point's pixel sigma with its position's error projected through the pose (rotation
    world_from_camera, position): sqrt(sigma^2 + J Sigma_w J^T's diagonal), per coordinate for
    sigmas (K, 2), its mean over u and v for sigmas (K,)."""
    if world_sigmas is None:
        return sigmas
    camera_points = (world - position) @ rotation
    z = np.maximum(camera_points[:, 2], 1e-9)
    x, y = camera_points[:, 0] / z, camera_points[:, 1] / z
    # d(u, v) / d(camera point) = (f / z) [[1, 0, -x], [0, 1, -y]]; a rotation keeps an isotropic
    # world error isotropic in the camera's frame.
    fx, fy = camera.parameters[:2]
    projected = world_sigmas[:, None] ** 2 * np.column_stack(((fx / z) ** 2 * (1 + x**2), (fy / z) ** 2 * (1 + y**2)))
    if sigmas.ndim == 1:
        projected = projected.mean(axis=1)
    return np.sqrt(sigmas**2 + projected)


def _weights(sigmas: np.ndarray) -> np.ndarray:
    """(2K,) the residual rows' weights 1 / sigma: u then v of each point."""
    sigmas = sigmas.reshape(sigmas.shape[0], -1)
    return (1.0 / np.broadcast_to(sigmas, (sigmas.shape[0], 2))).ravel()


def _largest_combined(result, batch, camera, world, sigmas, world_sigmas) -> float:
    """The largest combined sigma over the scenes with a first pose."""
    rotation, position, codes = result[0], result[1], result[5]
    largest = 0.0
    for n in range(batch.shape[0]):
        if codes[n] != status.DEGENERATE and np.isfinite(position[n]).all():
            largest = max(
                largest, float(np.max(combined_sigmas(rotation[n], position[n], world, camera, sigmas, world_sigmas)))
            )
    return largest


def _settled(rotation, position, world, points, camera, sigmas, world_sigmas):
    """`_polish` at the combined sigmas of its own pose, `_SIGMA_ROUNDS` times (once for exact
    points), with those sigmas appended to what it returns."""
    rounds = 1 if world_sigmas is None else _SIGMA_ROUNDS
    for _ in range(rounds):
        combined = combined_sigmas(rotation, position, world, camera, sigmas, world_sigmas)
        minimum = _polish(rotation, position, world, points, camera, combined)
        rotation, position = minimum[0], minimum[1]
    return minimum + (combined,)


def _assessed(minimum, seen_points, centre, max_reprojection) -> int:
    """The core's `verdict.assessed_status` on a weighted minimum that fits."""
    _, t, _, cov, rms, _ = minimum
    diagonal = math.hypot(*np.ptp(seen_points, axis=0))
    if not rms <= max_reprojection * diagonal:
        return status.INCONSISTENT
    if not math.sqrt(np.trace(cov[3:, 3:]) / np.sum((t - centre) ** 2)) <= MAX_RELATIVE_DEVIATION:
        return status.UNCERTAIN
    return status.OK


def _distinct(minima, centre):
    """The minima (best first) less any that is the best one again."""
    if len(minima) < 2:
        return minima
    (r0, t0, *_), (r1, t1, *_) = minima[0], minima[1]
    angle = math.acos(min(1.0, max(-1.0, 0.5 * (np.trace(r0 @ r1.T) - 1.0))))
    if angle <= _SAME_ROTATION and np.linalg.norm(t1 - t0) <= _SAME_POSITION * np.linalg.norm(t0 - centre):
        return minima[:1]
    return minima


def _weighted(rotation, position, world, points, camera, weights, jacobian, residual):
    """(weighted sum of squares, whether all seen points are in front) with the weighted
    residuals and Jacobian in place: rows 2i and 2i + 1 scaled by 1 / sigma_i."""
    fx, fy, cx, cy = camera.parameters[:4]
    d = np.ascontiguousarray(camera.parameters[4:])
    _, front = evaluate(rotation, position, world, points, fx, fy, cx, cy, d, bool(d.any()), jacobian, residual)
    if not front:
        return math.inf, False
    residual *= weights
    jacobian *= weights[:, None]
    return float(residual @ residual), True


def _polish(rotation, position, world, points, camera, sigmas):
    """The weighted minimum from (rotation, position): (rotation, position, weighted sum of
    squares, covariance (J^T W J)^-1, reprojection RMS in pixels of the points seen)."""
    rotation, position = np.array(rotation, dtype=float), np.array(position, dtype=float)
    weights = _weights(sigmas)
    rows = weights.size
    jacobian, residual = np.empty((rows, 6)), np.empty(rows)
    trial_jacobian, trial_residual = np.empty((rows, 6)), np.empty(rows)
    trial_rotation = np.empty((3, 3))
    cost, _ = _weighted(rotation, position, world, points, camera, weights, jacobian, residual)
    damping = 1e-6
    for _ in range(MAX_STEPS):
        normal, gradient = jacobian.T @ jacobian, jacobian.T @ residual
        try:
            step = np.linalg.solve(normal + damping * np.diag(np.diag(normal)), gradient)
        except np.linalg.LinAlgError:
            break
        if gradient @ step <= _CONVERGED * cost:
            break
        rotate_left(-step[0], -step[1], -step[2], rotation, trial_rotation)
        trial_position = position - step[3:]
        trial_cost, front = _weighted(
            trial_rotation, trial_position, world, points, camera, weights, trial_jacobian, trial_residual
        )
        if front and trial_cost < cost:
            rotation, position, cost = trial_rotation.copy(), trial_position, trial_cost
            jacobian, trial_jacobian = trial_jacobian, jacobian
            residual, trial_residual = trial_residual, residual
            damping = max(damping / 3.0, 1e-12)
        else:
            damping *= 10.0
            if damping > 1e8:
                break
    seen = ~np.isnan(points[:, 0])
    pixels = residual / weights
    rms = math.sqrt(float(pixels @ pixels) / max(int(seen.sum()), 1))
    try:
        covariance = np.linalg.inv(jacobian.T @ jacobian)
    except np.linalg.LinAlgError:
        covariance = np.full((6, 6), np.inf)
    return rotation, position, cost, covariance, rms
