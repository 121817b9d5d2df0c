"""The maximum-likelihood cost's model (its terms are stated in `refinement`): each vertex's
projection and reprojection residual with its Jacobian rows, the gravity prior's residual, and the
rotation's update on the left by a rotation vector."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ...jit.flags import INLINED, INLINED_FAST
from ...model.camera import distort, distort_jacobian


@njit(**INLINED_FAST)
def rows9(rotation):
    """A (3, 3) array as the 9-tuple of its rows."""
    return (
        rotation[0, 0],
        rotation[0, 1],
        rotation[0, 2],
        rotation[1, 0],
        rotation[1, 1],
        rotation[1, 2],
        rotation[2, 0],
        rotation[2, 1],
        rotation[2, 2],
    )


@njit(**INLINED_FAST)
def project_vertex(q, t, w0, w1, w2, u, v, fx, fy, cx, cy, d, distorted):
    """One vertex (w0, w1, w2) in the world, observed at pixel (u, v), for the pose with
    world_from_camera `q` (9-tuple, rows) and position `t`: (in front, residual u, residual v,
    x, y, 1/z, Pw - t). Pc = R^T (Pw - t)."""
    o0, o1, o2 = w0 - t[0], w1 - t[1], w2 - t[2]
    p0 = q[0] * o0 + q[3] * o1 + q[6] * o2
    p1 = q[1] * o0 + q[4] * o1 + q[7] * o2
    p2 = q[2] * o0 + q[5] * o1 + q[8] * o2
    front = p2 > 0.0
    iz = 1.0 / p2 if front else 0.0
    x, y = p0 * iz, p1 * iz
    xd, yd = distort(x, y, d) if distorted else (x, y)
    return front, fx * xd + cx - u, fy * yd + cy - v, x, y, iz, o0, o1, o2


@njit(**INLINED_FAST)
def _jacobian_row(c0, c1, c2, q, o0, o1, o2):
    """One Jacobian row from one row (c0, c1, c2) of A: b = A R^T; rotation columns b x (Pw - t),
    position -b."""
    b0 = c0 * q[0] + c1 * q[1] + c2 * q[2]
    b1 = c0 * q[3] + c1 * q[4] + c2 * q[5]
    b2 = c0 * q[6] + c1 * q[7] + c2 * q[8]
    return b1 * o2 - b2 * o1, b2 * o0 - b0 * o2, b0 * o1 - b1 * o0, -b0, -b1, -b2


@njit(**INLINED_FAST)
def vertex_rows(q, x, y, iz, o0, o1, o2, fx, fy, d, distorted):
    """The two Jacobian rows (6-tuples, d(u, v)/d(omega, t)) of `project_vertex`'s vertex:
    dPc/domega = R^T [Pw - t]x, dPc/dt = -R^T."""
    jxx, jxy, jyx, jyy = distort_jacobian(x, y, d) if distorted else (1.0, 0.0, 0.0, 1.0)
    # A = d(u, v)/dPc = diag(fx, fy) J_dist [[1/z, 0, -x/z], [0, 1/z, -y/z]].
    a00, a01 = fx * jxx * iz, fx * jxy * iz
    a02 = -(a00 * x + a01 * y)
    a10, a11 = fy * jyx * iz, fy * jyy * iz
    a12 = -(a10 * x + a11 * y)
    return _jacobian_row(a00, a01, a02, q, o0, o1, o2), _jacobian_row(a10, a11, a12, q, o0, o1, o2)


@njit(**INLINED_FAST)
def evaluate(rotation, position, world, points, fx, fy, cx, cy, d, distorted, jacobian, residual):
    """The points' residuals, projected minus observed, pixels, into rows 2i (u) and 2i + 1 (v)
    of `residual` for point i, and their Jacobian with respect to (omega, t) into the same rows
    of `jacobian` (rows, 6); zero rows for a point not seen. world: (K, 3) metres; points: (K, 2)
    pixels, a NaN row for a point not seen; `distorted` False for an ideal pinhole, which skips
    the lens model. Returns (sum of squares, every point seen in front of the camera)."""
    q = rows9(rotation)
    cost = 0.0
    for i in range(world.shape[0]):
        u, v = points[i, 0], points[i, 1]
        if math.isnan(u) or math.isnan(v):
            for k in range(6):
                jacobian[2 * i, k] = jacobian[2 * i + 1, k] = 0.0
            residual[2 * i] = residual[2 * i + 1] = 0.0
            continue
        front, ru, rv, x, y, iz, o0, o1, o2 = project_vertex(
            q, position, world[i, 0], world[i, 1], world[i, 2], u, v, fx, fy, cx, cy, d, distorted
        )
        if not front:
            return np.inf, False
        residual[2 * i], residual[2 * i + 1] = ru, rv
        cost += ru * ru + rv * rv
        row_u, row_v = vertex_rows(q, x, y, iz, o0, o1, o2, fx, fy, d, distorted)
        for k in range(6):
            jacobian[2 * i, k], jacobian[2 * i + 1, k] = row_u[k], row_v[k]
    return cost, True


# The prior's rows after the points': a direction has two degrees of freedom.
PRIOR_ROWS = 2


# `gravity_residual` of no prior.
NO_PRIOR = (0.0, 0.0, 0.0, 0.0)


# The stereographic map divides by 1 - c, which vanishes only for a pose that turns the measured
# down straight up, where the residual's norm tends to infinity: floored there, the residual stays
# finite and huge, and no step is accepted towards it.
_GRAVITY_FLOOR = 1e-12


@njit(**INLINED_FAST)
def gravity_residual(q, prior):
    """The prior's two residuals k s(R g) for the pose with world_from_camera `q` (9-tuple, rows)
    and their Jacobian rows with respect to omega (3-tuples: the position's columns are zero);
    prior = (g0, g1, g2, k), g the measured down direction in the camera (unit) and k =
    sigma_px / sigma_g; `NO_PRIOR` gives exact zeros. No branch, for the lane engine."""
    g0, g1, g2, k = prior
    # v = R g, the measured down in the world; a rotation omega moves it by omega x v.
    a = q[0] * g0 + q[1] * g1 + q[2] * g2
    b = q[3] * g0 + q[4] * g1 + q[5] * g2
    c = q[6] * g0 + q[7] * g1 + q[8] * g2
    d = max(1.0 - c, _GRAVITY_FLOOR)
    s = 2.0 * k / d
    r0, r1 = s * a, s * b
    # d(r0) = s da + (r0 / d) dc, d(r1) = s db + (r1 / d) dc, with (da, db, dc) = omega x v.
    e0, e1 = r0 / d, r1 / d
    return r0, r1, (e0 * b, s * c - e0 * a, -s * b), (e1 * b - s * c, -e1 * a, s * a)


@njit(**INLINED_FAST)
def prior_cost(q, prior):
    """The prior's share of the sum of squares at the pose with world_from_camera `q` (9-tuple)."""
    r0, r1, _, _ = gravity_residual(q, prior)
    return r0 * r0 + r1 * r1


@njit(**INLINED)
def prior_of(priors, n):
    """Scene n's prior from priors (N, 4) (g0, g1, g2, k per scene), `NO_PRIOR` for (0, 4)."""
    if priors.shape[0] == 0:
        return NO_PRIOR
    return priors[n, 0], priors[n, 1], priors[n, 2], priors[n, 3]


@njit(**INLINED_FAST)
def evaluate_prior(rotation, prior, jacobian, residual, row):
    """`gravity_residual` into rows `row` and `row` + 1 of `residual` and `jacobian`; returns
    their sum of squares."""
    r0, r1, j0, j1 = gravity_residual(rows9(rotation), prior)
    residual[row], residual[row + 1] = r0, r1
    jacobian[row, 0], jacobian[row, 1], jacobian[row, 2] = j0
    jacobian[row + 1, 0], jacobian[row + 1, 1], jacobian[row + 1, 2] = j1
    for k in range(3, 6):
        jacobian[row, k] = jacobian[row + 1, k] = 0.0
    return r0 * r0 + r1 * r1


@njit(**INLINED_FAST)
def left_rotation(omega0, omega1, omega2):
    """C(omega) (9-tuple, rows), the rotation about omega by 2 atan(|omega| / 2), from the unit
    quaternion along (1, omega / 2). It agrees with exp([omega]x) to second order, which is all
    a retraction for the refinement needs (its minima do not depend on it), and takes no
    trigonometric function."""
    h0, h1, h2 = 0.5 * omega0, 0.5 * omega1, 0.5 * omega2
    scale = 2.0 / (1.0 + h0 * h0 + h1 * h1 + h2 * h2)
    e01, e10 = scale * (h0 * h1 - h2), scale * (h0 * h1 + h2)
    e02, e20 = scale * (h0 * h2 + h1), scale * (h0 * h2 - h1)
    e12, e21 = scale * (h1 * h2 - h0), scale * (h1 * h2 + h0)
    return (
        1.0 - scale * (h1 * h1 + h2 * h2),
        e01,
        e02,
        e10,
        1.0 - scale * (h0 * h0 + h2 * h2),
        e12,
        e20,
        e21,
        1.0 - scale * (h0 * h0 + h1 * h1),
    )


@njit(**INLINED_FAST)
def multiply9(e, q):
    """e @ q for two 9-tuples (rows)."""
    return (
        e[0] * q[0] + e[1] * q[3] + e[2] * q[6],
        e[0] * q[1] + e[1] * q[4] + e[2] * q[7],
        e[0] * q[2] + e[1] * q[5] + e[2] * q[8],
        e[3] * q[0] + e[4] * q[3] + e[5] * q[6],
        e[3] * q[1] + e[4] * q[4] + e[5] * q[7],
        e[3] * q[2] + e[4] * q[5] + e[5] * q[8],
        e[6] * q[0] + e[7] * q[3] + e[8] * q[6],
        e[6] * q[1] + e[7] * q[4] + e[8] * q[7],
        e[6] * q[2] + e[7] * q[5] + e[8] * q[8],
    )


@njit(**INLINED_FAST)
def rotate_left(omega0, omega1, omega2, rotation, out):
    """out = C(omega) @ rotation, C from `left_rotation`."""
    product = multiply9(left_rotation(omega0, omega1, omega2), rows9(rotation))
    for i in range(3):
        for j in range(3):
            out[i, j] = product[3 * i + j]
