"""Maximum-likelihood pose: Levenberg-Marquardt on the reprojection error over the 6-DoF pose.

The pose is parametrised as in docs/conventions.md ("Uncertainty"): a rotation perturbation
omega in the world frame, R = exp([omega]x) R0, and the camera position t in the world. Each
scene is refined from several starts; every accepted step keeps all four vertices in front of
the camera (cheirality), so a refinement cannot slide to the mirror pose behind the camera,
which reprojects identically.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .. import status
from ..camera import distort, distort_jacobian

MAX_ITERATIONS = 30
# Floating-point contraction and reassociation only: NaN and infinity keep their meaning.
_FAST = {"contract", "reassoc", "arcp", "nsz"}
# Two poses closer than this (radians, and metres relative to their distance) are one minimum.
_SAME_ROTATION = 1e-5
_SAME_POSITION = 1e-5
# A refinement this much closer (times the above) to a known minimum is taken to be joining it.
_JOIN = 100.0
# Stop when the step's predicted decrease is below this fraction of the cost (far below the
# noise: the pose moves by about 1e-5 of its standard deviation), or the cost is exact.
_CONVERGED = 1e-10
_EXACT_COST = 1e-24


def chi_square_2dof(probability: float) -> float:
    """The quantile of the chi-square law with 2 degrees of freedom (8 residuals - 6 parameters):
    P(X > q) = `probability` gives q = -2 ln(probability)."""
    return -2.0 * math.log(probability)


@njit(cache=True, fastmath=_FAST)
def evaluate(rotation, position, vertices_world, points, fx, fy, cx, cy, d, distorted, jacobian, residual):
    """Residuals (8,) pixels, projected minus observed, u then v per vertex, and their Jacobian
    (8, 6) with respect to (omega, t); `distorted` is False for an ideal pinhole, which skips the
    lens model. Returns (sum of squares, all vertices in front)."""
    cost = 0.0
    for i in range(4):
        o0 = vertices_world[i, 0] - position[0]
        o1 = vertices_world[i, 1] - position[1]
        o2 = vertices_world[i, 2] - position[2]
        # Pc = R^T (Pw - t); dPc/domega = R^T [Pw - t]x, dPc/dt = -R^T.
        p0 = rotation[0, 0] * o0 + rotation[1, 0] * o1 + rotation[2, 0] * o2
        p1 = rotation[0, 1] * o0 + rotation[1, 1] * o1 + rotation[2, 1] * o2
        p2 = rotation[0, 2] * o0 + rotation[1, 2] * o1 + rotation[2, 2] * o2
        if not p2 > 0.0:
            return np.inf, False
        iz = 1.0 / p2
        x, y = p0 * iz, p1 * iz
        if distorted:
            xd, yd = distort(x, y, d)
            jxx, jxy, jyx, jyy = distort_jacobian(x, y, d)
        else:
            xd, yd, jxx, jxy, jyx, jyy = x, y, 1.0, 0.0, 0.0, 1.0
        ru = fx * xd + cx - points[i, 0]
        rv = fy * yd + cy - points[i, 1]
        residual[2 * i], residual[2 * i + 1] = ru, rv
        cost += ru * ru + rv * rv
        # A = d(u, v)/dPc = diag(fx, fy) J_dist [[1/z, 0, -x/z], [0, 1/z, -y/z]].
        a00, a01 = fx * jxx * iz, fx * jxy * iz
        a02 = -(a00 * x + a01 * y)
        a10, a11 = fy * jyx * iz, fy * jyy * iz
        a12 = -(a10 * x + a11 * y)
        _jacobian_row(jacobian, 2 * i, a00, a01, a02, rotation, o0, o1, o2)
        _jacobian_row(jacobian, 2 * i + 1, a10, a11, a12, rotation, o0, o1, o2)
    return cost, True


@njit(cache=True, inline="always", fastmath=_FAST)
def _jacobian_row(jacobian, k, c0, c1, c2, rotation, o0, o1, o2):
    """Row k from one row (c0, c1, c2) of A: b = A R^T; rotation columns b x (Pw - t), position -b."""
    b0 = c0 * rotation[0, 0] + c1 * rotation[0, 1] + c2 * rotation[0, 2]
    b1 = c0 * rotation[1, 0] + c1 * rotation[1, 1] + c2 * rotation[1, 2]
    b2 = c0 * rotation[2, 0] + c1 * rotation[2, 1] + c2 * rotation[2, 2]
    jacobian[k, 0] = b1 * o2 - b2 * o1
    jacobian[k, 1] = b2 * o0 - b0 * o2
    jacobian[k, 2] = b0 * o1 - b1 * o0
    jacobian[k, 3], jacobian[k, 4], jacobian[k, 5] = -b0, -b1, -b2


@njit(cache=True, fastmath=_FAST)
def normal_matrix(jacobian, residual, hessian, gradient):
    """J^T J (6, 6) and J^T r (6,)."""
    for a in range(6):
        g = 0.0
        for k in range(8):
            g += jacobian[k, a] * residual[k]
        gradient[a] = g
        for b in range(a, 6):
            h = 0.0
            for k in range(8):
                h += jacobian[k, a] * jacobian[k, b]
            hessian[a, b] = h
            hessian[b, a] = h


@njit(cache=True, fastmath=_FAST)
def cholesky(matrix, lower) -> bool:
    """lower (6, 6) with lower lower^T = matrix; False if not positive definite."""
    for i in range(6):
        for j in range(i + 1):
            s = matrix[i, j]
            for k in range(j):
                s -= lower[i, k] * lower[j, k]
            if i == j:
                if not s > 0.0:
                    return False
                lower[i, i] = math.sqrt(s)
            else:
                lower[i, j] = s / lower[j, j]
    return True


@njit(cache=True, fastmath=_FAST)
def cholesky_solve(lower, rhs, out):
    for i in range(6):
        s = rhs[i]
        for k in range(i):
            s -= lower[i, k] * out[k]
        out[i] = s / lower[i, i]
    for i in range(5, -1, -1):
        s = out[i]
        for k in range(i + 1, 6):
            s -= lower[k, i] * out[k]
        out[i] = s / lower[i, i]


@njit(cache=True)
def rotate_left(omega0, omega1, omega2, rotation, out):
    """out = exp([omega]x) @ rotation (Rodrigues)."""
    angle2 = omega0 * omega0 + omega1 * omega1 + omega2 * omega2
    angle = math.sqrt(angle2)
    if angle < 1e-8:
        a, b = 1.0 - angle2 / 6.0, 0.5 - angle2 / 24.0
    else:
        a, b = math.sin(angle) / angle, (1.0 - math.cos(angle)) / angle2
    e00 = 1.0 - b * (omega1 * omega1 + omega2 * omega2)
    e11 = 1.0 - b * (omega0 * omega0 + omega2 * omega2)
    e22 = 1.0 - b * (omega0 * omega0 + omega1 * omega1)
    e01, e10 = -a * omega2 + b * omega0 * omega1, a * omega2 + b * omega0 * omega1
    e02, e20 = a * omega1 + b * omega0 * omega2, -a * omega1 + b * omega0 * omega2
    e12, e21 = -a * omega0 + b * omega1 * omega2, a * omega0 + b * omega1 * omega2
    for j in range(3):
        r0, r1, r2 = rotation[0, j], rotation[1, j], rotation[2, j]
        out[0, j] = e00 * r0 + e01 * r1 + e02 * r2
        out[1, j] = e10 * r0 + e11 * r1 + e12 * r2
        out[2, j] = e20 * r0 + e21 * r1 + e22 * r2


@njit(cache=True, fastmath=_FAST)
def refine(rotation, position, vertices_world, points, fx, fy, cx, cy, d, distorted, max_iterations,
           jacobian, residual, trial_rotation, trial_position, trial_jacobian, trial_residual,
           hessian, gradient, damped, lower, step, known_rotation, known_position, known_count, scale):
    """Levenberg-Marquardt from (rotation, position), in place. Returns the final sum of squared
    residuals, +inf if the start has a vertex behind the camera or is not finite, -1 - k when
    the refinement joined minimum k of the `known_count` already found (known_rotation (K, 3, 3),
    known_position (K, 3)): it stops there rather than converge again to a known minimum."""
    cost, front = evaluate(rotation, position, vertices_world, points, fx, fy, cx, cy, d, distorted, jacobian, residual)
    if not front or not math.isfinite(cost):
        return np.inf
    damping = 1e-9
    for _ in range(max_iterations):
        if cost < _EXACT_COST:
            break
        normal_matrix(jacobian, residual, hessian, gradient)
        accepted = converged = False
        for _attempt in range(12):
            for a in range(6):
                for b in range(6):
                    damped[a, b] = hessian[a, b]
                damped[a, a] = hessian[a, a] * (1.0 + damping) + 1e-300
            damping = max(damping * 10.0, 1e-6)
            if not cholesky(damped, lower):
                continue
            cholesky_solve(lower, gradient, step)
            # The model's decrease, g^T (H + D)^-1 g: when it is below rounding, this is a minimum.
            predicted = 0.0
            for a in range(6):
                predicted += gradient[a] * step[a]
                step[a] = -step[a]
            if predicted <= _CONVERGED * cost:
                converged = True
                break
            rotate_left(step[0], step[1], step[2], rotation, trial_rotation)
            for k in range(3):
                trial_position[k] = position[k] + step[3 + k]
            trial_cost, trial_front = evaluate(trial_rotation, trial_position, vertices_world, points,
                                               fx, fy, cx, cy, d, distorted, trial_jacobian, trial_residual)
            if trial_front and trial_cost < cost:
                accepted = True
                break
        if converged or not accepted:
            break
        rotation[:, :] = trial_rotation
        position[:] = trial_position
        jacobian[:, :] = trial_jacobian
        residual[:] = trial_residual
        cost = trial_cost
        damping = 1e-9
        for k in range(known_count):
            if not _distinct(rotation, position, known_rotation[k], known_position[k],
                             _JOIN * _SAME_ROTATION, _JOIN * _SAME_POSITION * scale):
                return -1.0 - k
    return cost


@njit(cache=True)
def _distinct(rotation_a, position_a, rotation_b, position_b, rotation_tolerance, position_tolerance):
    """Whether two poses differ by more than the tolerances (radians, metres)."""
    trace = 0.0
    for i in range(3):
        for j in range(3):
            trace += rotation_a[i, j] * rotation_b[i, j]
    angle = math.acos(min(1.0, max(-1.0, 0.5 * (trace - 1.0))))
    gap = math.sqrt((position_a[0] - position_b[0]) ** 2 + (position_a[1] - position_b[1]) ** 2
                    + (position_a[2] - position_b[2]) ** 2)
    return angle > rotation_tolerance or gap > position_tolerance


@njit(cache=True, inline="always")
def _finite_pose(rotation, position) -> bool:
    for i in range(3):
        if not math.isfinite(position[i]):
            return False
        for j in range(3):
            if not math.isfinite(rotation[i, j]):
                return False
    return True


@njit(cache=True)
def _covariance(jacobian, sigma2, hessian, gradient, lower, column, out) -> bool:
    """out = sigma^2 (J^T J)^-1; False when J^T J is singular."""
    normal_matrix(jacobian, np.zeros(8), hessian, gradient)
    if not cholesky(hessian, lower):
        return False
    for c in range(6):
        for a in range(6):
            gradient[a] = 1.0 if a == c else 0.0
        cholesky_solve(lower, gradient, column)
        for a in range(6):
            out[a, c] = sigma2 * column[a]
    return True


@njit(cache=True)
def _ml_batch(start_rotation, start_position, vertices_world, points, fx, fy, cx, cy, d, distorted, max_iterations,
              sigma, quantile, rotation, position, alternative_rotation, alternative_position, covariance, codes):
    starts = start_rotation.shape[1]
    jacobian, trial_jacobian = np.empty((8, 6)), np.empty((8, 6))
    residual, trial_residual = np.empty(8), np.empty(8)
    trial_rotation, trial_position = np.empty((3, 3)), np.empty(3)
    hessian, damped, lower = np.empty((6, 6)), np.empty((6, 6)), np.empty((6, 6))
    gradient, step = np.empty(6), np.empty(6)
    # The distinct minima found so far in a scene, with their costs and Jacobians.
    found_rotation, found_position = np.empty((starts, 3, 3)), np.empty((starts, 3))
    found_cost, found_jacobian = np.empty(starts), np.empty((starts, 8, 6))
    current_rotation, current_position = np.empty((3, 3)), np.empty(3)
    centre = np.zeros(3)
    for i in range(4):
        for k in range(3):
            centre[k] += 0.25 * vertices_world[i, k]
    limit = quantile * sigma * sigma
    for n in range(start_rotation.shape[0]):
        rotation[n], position[n] = np.nan, np.nan
        alternative_rotation[n], alternative_position[n] = np.nan, np.nan
        covariance[n] = np.nan
        count = 0
        for s in range(starts):
            if not _finite_pose(start_rotation[n, s], start_position[n, s]):
                continue
            current_rotation[:, :] = start_rotation[n, s]
            current_position[:] = start_position[n, s]
            scale = math.sqrt((current_position[0] - centre[0]) ** 2 + (current_position[1] - centre[1]) ** 2
                              + (current_position[2] - centre[2]) ** 2)
            cost = refine(current_rotation, current_position, vertices_world, points[n], fx, fy, cx, cy, d, distorted,
                          max_iterations, jacobian, residual, trial_rotation, trial_position, trial_jacobian,
                          trial_residual, hessian, gradient, damped, lower, step, found_rotation, found_position,
                          count, scale)
            if not cost < np.inf or cost < 0.0:
                continue
            duplicate = -1
            for k in range(count):
                if not _distinct(current_rotation, current_position, found_rotation[k], found_position[k],
                                 _SAME_ROTATION, _SAME_POSITION * scale):
                    duplicate = k
            if duplicate >= 0:
                if cost < found_cost[duplicate]:
                    found_cost[duplicate] = cost
                continue
            found_rotation[count] = current_rotation
            found_position[count] = current_position
            found_cost[count] = cost
            found_jacobian[count] = jacobian
            count += 1
        if count == 0:
            codes[n] = status.DEGENERATE
            continue
        best, alternative = 0, -1
        for k in range(1, count):
            if found_cost[k] < found_cost[best]:
                best = k
        for k in range(count):
            if k != best and (alternative < 0 or found_cost[k] < found_cost[alternative]):
                alternative = k
        rotation[n] = found_rotation[best]
        position[n] = found_position[best]
        if alternative >= 0:
            alternative_rotation[n] = found_rotation[alternative]
            alternative_position[n] = found_position[alternative]
        if not _covariance(found_jacobian[best], sigma * sigma, hessian, gradient, lower, step, covariance[n]):
            codes[n] = status.DEGENERATE
        elif alternative >= 0 and found_cost[alternative] <= limit:
            codes[n] = status.AMBIGUOUS
        elif found_cost[best] > limit:
            codes[n] = status.INCONSISTENT
        else:
            codes[n] = status.OK


def maximum_likelihood(starts, points, camera, vertices_world, sigma_px: float, probability: float):
    """Refine every scene from each start and keep the best pose in front of the camera.

    starts: (rotations (N, K, 3, 3), positions (N, K, 3)), NaN for a start a scene lacks.
    points: (N, 4, 2) pixels. A second, distinct minimum whose sum of squares is within the
    chi-square quantile (2 degrees of freedom, upper tail `probability`) at `sigma_px` makes the
    scene "ambiguous"; a best minimum beyond it makes it "inconsistent".
    Returns rotation, position, alternative rotation, alternative position, covariance
    (N, 6, 6), status codes (N,).
    """
    start_rotation, start_position = starts
    n = points.shape[0]
    rotation, position = np.empty((n, 3, 3)), np.empty((n, 3))
    alternative_rotation, alternative_position = np.empty((n, 3, 3)), np.empty((n, 3))
    covariance = np.empty((n, 6, 6))
    codes = np.empty(n, dtype=np.int8)
    _ml_batch(
        np.ascontiguousarray(start_rotation), np.ascontiguousarray(start_position), vertices_world,
        np.ascontiguousarray(points), camera.fx, camera.fy, camera.cx, camera.cy, camera.coefficients,
        camera.dist is not None, MAX_ITERATIONS, float(sigma_px), chi_square_2dof(probability), rotation, position,
        alternative_rotation, alternative_position, covariance, codes,
    )
    return rotation, position, alternative_rotation, alternative_position, covariance, codes
