"""Both branches of the planar two-fold ambiguity, from the luminaire's homography.

Four image points fix the homography H from the luminaire's plane to the normalised image
exactly. Its first-order part at the luminaire's centre (the image point v of the centre and
the 2 x 2 Jacobian J there) is what the image determines best when perspective is weak, and it
fixes the rotation up to one sign (Collins and Bartoli's infinitesimal plane-based pose, IJCV
2014; this is our implementation of that decomposition). The two rotations are the two
branches that an image of a plane cannot tell apart to first order; with the translation that
fits all four points for each, they are the refinement's starts for both branches. Unlike
Section III's vanishing points, which drift to infinity and swing the normal under weak
perspective, v and J stay well conditioned there.

The luminaire's own frame (`Luminaire.world_from_luminaire`, origin at `Luminaire.center`)
holds the model points `Luminaire.vertices_luminaire`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .vec3 import cross, unit


@njit(cache=True, inline="always")
def _det2(a, b, c, d):
    return a * d - b * c


@njit(cache=True)
def square_to_quad(x, y):
    """The homography (3 x 3 as three row tuples) taking the unit square's corners (0, 0),
    (1, 0), (1, 1), (0, 1) to the points (x[k], y[k]), k = 0..3; NaN rows when three of them
    are collinear."""
    sx, sy = x[0] - x[1] + x[2] - x[3], y[0] - y[1] + y[2] - y[3]
    dx1, dx2, dy1, dy2 = x[1] - x[2], x[3] - x[2], y[1] - y[2], y[3] - y[2]
    det = _det2(dx1, dx2, dy1, dy2)
    if det == 0.0:
        nan = (np.nan, np.nan, np.nan)
        return nan, nan, nan
    g, h = _det2(sx, dx2, sy, dy2) / det, _det2(dx1, sx, dy1, sy) / det
    return ((x[1] - x[0] + g * x[1], x[3] - x[0] + h * x[3], x[0]),
            (y[1] - y[0] + g * y[1], y[3] - y[0] + h * y[3], y[0]),
            (g, h, 1.0))


@njit(cache=True, inline="always")
def adjugate(m):
    """The adjugate of a 3 x 3 matrix (row tuples): its inverse up to scale, which is all a
    homography needs."""
    return ((m[1][1] * m[2][2] - m[1][2] * m[2][1], m[0][2] * m[2][1] - m[0][1] * m[2][2],
             m[0][1] * m[1][2] - m[0][2] * m[1][1]),
            (m[1][2] * m[2][0] - m[1][0] * m[2][2], m[0][0] * m[2][2] - m[0][2] * m[2][0],
             m[0][2] * m[1][0] - m[0][0] * m[1][2]),
            (m[1][0] * m[2][1] - m[1][1] * m[2][0], m[0][1] * m[2][0] - m[0][0] * m[2][1],
             m[0][0] * m[1][1] - m[0][1] * m[1][0]))


@njit(cache=True, inline="always")
def _compose(a, b):
    """a @ b for 3 x 3 matrices as row tuples."""
    return ((a[0][0] * b[0][0] + a[0][1] * b[1][0] + a[0][2] * b[2][0],
             a[0][0] * b[0][1] + a[0][1] * b[1][1] + a[0][2] * b[2][1],
             a[0][0] * b[0][2] + a[0][1] * b[1][2] + a[0][2] * b[2][2]),
            (a[1][0] * b[0][0] + a[1][1] * b[1][0] + a[1][2] * b[2][0],
             a[1][0] * b[0][1] + a[1][1] * b[1][1] + a[1][2] * b[2][1],
             a[1][0] * b[0][2] + a[1][1] * b[1][2] + a[1][2] * b[2][2]),
            (a[2][0] * b[0][0] + a[2][1] * b[1][0] + a[2][2] * b[2][0],
             a[2][0] * b[0][1] + a[2][1] * b[1][1] + a[2][2] * b[2][1],
             a[2][0] * b[0][2] + a[2][1] * b[1][2] + a[2][2] * b[2][2]))


@njit(cache=True)
def _translation(rotation, model, rays):
    """The camera-frame centre t that best fits P_i^c = R (q_i, 0) + t to the rays in the
    algebraic sense (x_i z - x = 0, y_i z - y = 0 for each point, linear in t): the 3 x 3 normal
    equations. NaN when singular."""
    a00 = a01 = a02 = a11 = a12 = a22 = b0 = b1 = b2 = 0.0
    for i in range(4):
        p0 = rotation[0][0] * model[i, 0] + rotation[0][1] * model[i, 1]
        p1 = rotation[1][0] * model[i, 0] + rotation[1][1] * model[i, 1]
        p2 = rotation[2][0] * model[i, 0] + rotation[2][1] * model[i, 1]
        x, y = rays[i, 0] / rays[i, 2], rays[i, 1] / rays[i, 2]
        # Rows (-1, 0, x) and (0, -1, y) times t equal p0 - x p2 and p1 - y p2.
        r0, r1 = p0 - x * p2, p1 - y * p2
        a00 += 1.0
        a11 += 1.0
        a02 -= x
        a12 -= y
        a22 += x * x + y * y
        b0 -= r0
        b1 -= r1
        b2 += x * r0 + y * r1
    # a01 = 0; solve the symmetric system by Cramer's rule (it is 3 x 3 and well scaled).
    det = a00 * (a11 * a22 - a12 * a12) - a01 * (a01 * a22 - a12 * a02) + a02 * (a01 * a12 - a11 * a02)
    if not abs(det) > 1e-300:
        return np.nan, np.nan, np.nan
    t0 = (b0 * (a11 * a22 - a12 * a12) - a01 * (b1 * a22 - a12 * b2) + a02 * (b1 * a12 - a11 * b2)) / det
    t1 = (a00 * (b1 * a22 - a12 * b2) - b0 * (a01 * a22 - a12 * a02) + a02 * (a01 * b2 - b1 * a02)) / det
    t2 = (a00 * (a11 * b2 - b1 * a12) - a01 * (a01 * b2 - b1 * a02) + b0 * (a01 * a12 - a11 * a02)) / det
    return t0, t1, t2


@njit(cache=True)
def planar_branches(rays, model, model_from_square, world_from_luminaire, centre, rotation_out, position_out):
    """Write the two branches' world_from_camera rotations (2, 3, 3) and camera centres (2, 3).

    rays: (4, 3) viewing rays of P1..P4 (any positive scale); model: (4, 2) the vertices in the
    luminaire frame; model_from_square: the `adjugate` of `square_to_quad` of the model points.
    Returns False (outputs untouched) when the homography or its first-order part is singular.
    """
    x = (rays[0, 0] / rays[0, 2], rays[1, 0] / rays[1, 2], rays[2, 0] / rays[2, 2], rays[3, 0] / rays[3, 2])
    y = (rays[0, 1] / rays[0, 2], rays[1, 1] / rays[1, 2], rays[2, 1] / rays[2, 2], rays[3, 1] / rays[3, 2])
    h = _compose(square_to_quad(x, y), model_from_square)
    if not (math.isfinite(h[2][2]) and h[2][2] != 0.0):
        return False
    # The image v of the model origin and the Jacobian J of the homography there.
    v0, v1 = h[0][2] / h[2][2], h[1][2] / h[2][2]
    j00, j01 = (h[0][0] - v0 * h[2][0]) / h[2][2], (h[0][1] - v0 * h[2][1]) / h[2][2]
    j10, j11 = (h[1][0] - v1 * h[2][0]) / h[2][2], (h[1][1] - v1 * h[2][1]) / h[2][2]
    # R_v: the minimal rotation taking the optical axis to the ray through v.
    u, _ = unit((v0, v1, 1.0))
    k = 1.0 / (1.0 + u[2])
    rv = ((1.0 - k * u[0] * u[0], -k * u[0] * u[1], u[0]),
          (-k * u[0] * u[1], 1.0 - k * u[1] * u[1], u[1]),
          (-u[0], -u[1], u[2]))
    # B = [I2, -v] R_v restricted to R_v's first two columns; J = B R'_2x2 / t_z with R = R_v R'.
    b00, b01 = rv[0][0] - v0 * rv[2][0], rv[0][1] - v0 * rv[2][1]
    b10, b11 = rv[1][0] - v1 * rv[2][0], rv[1][1] - v1 * rv[2][1]
    det_b = b00 * b11 - b01 * b10
    if not abs(det_b) > 1e-300:
        return False
    a00 = (b11 * j00 - b01 * j10) / det_b
    a01 = (b11 * j01 - b01 * j11) / det_b
    a10 = (-b10 * j00 + b00 * j10) / det_b
    a11 = (-b10 * j01 + b00 * j11) / det_b
    # gamma = 1 / t_z, the larger singular value of A (a rotation's 2 x 2 block has it 1).
    frobenius = a00 * a00 + a01 * a01 + a10 * a10 + a11 * a11
    det_a = a00 * a11 - a01 * a10
    gamma = math.sqrt(0.5 * (frobenius + math.sqrt(max(0.0, frobenius * frobenius - 4.0 * det_a * det_a))))
    if not gamma > 0.0:
        return False
    r00, r01, r10, r11 = a00 / gamma, a01 / gamma, a10 / gamma, a11 / gamma
    # The third row (b0, b1) completes both columns to unit length, orthogonal to each other.
    c0 = math.sqrt(max(0.0, 1.0 - r00 * r00 - r10 * r10))
    c1 = math.sqrt(max(0.0, 1.0 - r01 * r01 - r11 * r11))
    if r00 * r01 + r10 * r11 > 0.0:
        c1 = -c1
    for branch in range(2):
        sign = 1.0 if branch == 0 else -1.0
        first = (r00, r10, sign * c0)
        second = (r01, r11, sign * c1)
        third = cross(first, second)
        # camera_from_luminaire = R_v R', columns first, second, third.
        local = ((first[0], second[0], third[0]), (first[1], second[1], third[1]), (first[2], second[2], third[2]))
        camera_from_luminaire = _compose(rv, local)
        t = _translation(camera_from_luminaire, model, rays)
        # world_from_camera = world_from_luminaire (camera_from_luminaire)^T.
        for i in range(3):
            for j in range(3):
                rotation_out[branch, i, j] = (world_from_luminaire[i, 0] * camera_from_luminaire[j][0]
                                              + world_from_luminaire[i, 1] * camera_from_luminaire[j][1]
                                              + world_from_luminaire[i, 2] * camera_from_luminaire[j][2])
        # The camera centre: P^c = 0 at P^w = centre - world_from_camera t.
        for i in range(3):
            position_out[branch, i] = centre[i] - (rotation_out[branch, i, 0] * t[0] + rotation_out[branch, i, 1] * t[1]
                                                   + rotation_out[branch, i, 2] * t[2])
    return True
