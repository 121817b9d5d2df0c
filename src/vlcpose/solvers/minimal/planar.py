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

from ...jit.flags import INLINED
from ..vec3 import cross, unit


@njit(**INLINED)
def _det2(a, b, c, d):
    return a * d - b * c


@njit(**INLINED)
def square_to_quad(x, y):
    """The homography (3 x 3 as three row tuples) taking the unit square's corners (0, 0),
    (1, 0), (1, 1), (0, 1) to the points (x[k], y[k]), k = 0..3; NaN rows when three of them
    are collinear."""
    sx, sy = x[0] - x[1] + x[2] - x[3], y[0] - y[1] + y[2] - y[3]
    dx1, dx2, dy1, dy2 = x[1] - x[2], x[3] - x[2], y[1] - y[2], y[3] - y[2]
    det = _det2(dx1, dx2, dy1, dy2)
    # Added to every entry: NaN rows when det = 0, without a branch.
    poison = np.nan if det == 0.0 else 0.0
    inverse = 1.0 / det
    g, h = _det2(sx, dx2, sy, dy2) * inverse, _det2(dx1, sx, dy1, sy) * inverse
    return (
        (x[1] - x[0] + g * x[1] + poison, x[3] - x[0] + h * x[3] + poison, x[0] + poison),
        (y[1] - y[0] + g * y[1] + poison, y[3] - y[0] + h * y[3] + poison, y[0] + poison),
        (g + poison, h + poison, 1.0 + poison),
    )


@njit(**INLINED)
def adjugate(m):
    """The adjugate of a 3 x 3 matrix (row tuples): its inverse up to scale, which is all a
    homography needs."""
    return (
        (
            m[1][1] * m[2][2] - m[1][2] * m[2][1],
            m[0][2] * m[2][1] - m[0][1] * m[2][2],
            m[0][1] * m[1][2] - m[0][2] * m[1][1],
        ),
        (
            m[1][2] * m[2][0] - m[1][0] * m[2][2],
            m[0][0] * m[2][2] - m[0][2] * m[2][0],
            m[0][2] * m[1][0] - m[0][0] * m[1][2],
        ),
        (
            m[1][0] * m[2][1] - m[1][1] * m[2][0],
            m[0][1] * m[2][0] - m[0][0] * m[2][1],
            m[0][0] * m[1][1] - m[0][1] * m[1][0],
        ),
    )


@njit(**INLINED)
def _compose(a, b):
    """a @ b for 3 x 3 matrices as row tuples."""
    return (
        (
            a[0][0] * b[0][0] + a[0][1] * b[1][0] + a[0][2] * b[2][0],
            a[0][0] * b[0][1] + a[0][1] * b[1][1] + a[0][2] * b[2][1],
            a[0][0] * b[0][2] + a[0][1] * b[1][2] + a[0][2] * b[2][2],
        ),
        (
            a[1][0] * b[0][0] + a[1][1] * b[1][0] + a[1][2] * b[2][0],
            a[1][0] * b[0][1] + a[1][1] * b[1][1] + a[1][2] * b[2][1],
            a[1][0] * b[0][2] + a[1][1] * b[1][2] + a[1][2] * b[2][2],
        ),
        (
            a[2][0] * b[0][0] + a[2][1] * b[1][0] + a[2][2] * b[2][0],
            a[2][0] * b[0][1] + a[2][1] * b[1][1] + a[2][2] * b[2][1],
            a[2][0] * b[0][2] + a[2][1] * b[1][2] + a[2][2] * b[2][2],
        ),
    )


@njit(**INLINED)
def _translation(rotation, model, x, y):
    """The camera-frame centre t that best fits P_i^c = R (q_i, 0) + t to the image points
    (x_i, y_i) in the algebraic sense (x_i z - x = 0, y_i z - y = 0 for each point, linear in
    t): the 3 x 3 normal equations. NaN when singular."""
    a00 = a01 = a02 = a11 = a12 = a22 = b0 = b1 = b2 = 0.0
    for i in range(4):
        p0 = rotation[0][0] * model[i][0] + rotation[0][1] * model[i][1]
        p1 = rotation[1][0] * model[i][0] + rotation[1][1] * model[i][1]
        p2 = rotation[2][0] * model[i][0] + rotation[2][1] * model[i][1]
        # Rows (-1, 0, x) and (0, -1, y) times t equal p0 - x p2 and p1 - y p2.
        r0, r1 = p0 - x[i] * p2, p1 - y[i] * p2
        a00 += 1.0
        a11 += 1.0
        a02 -= x[i]
        a12 -= y[i]
        a22 += x[i] * x[i] + y[i] * y[i]
        b0 -= r0
        b1 -= r1
        b2 += x[i] * r0 + y[i] * r1
    # a01 = 0; solve the symmetric system by Cramer's rule (it is 3 x 3 and well scaled).
    det = a00 * (a11 * a22 - a12 * a12) - a01 * (a01 * a22 - a12 * a02) + a02 * (a01 * a12 - a11 * a02)
    det = det if abs(det) > 1e-300 else np.nan
    inverse = 1.0 / det
    t0 = (b0 * (a11 * a22 - a12 * a12) - a01 * (b1 * a22 - a12 * b2) + a02 * (b1 * a12 - a11 * b2)) * inverse
    t1 = (a00 * (b1 * a22 - a12 * b2) - b0 * (a01 * a22 - a12 * a02) + a02 * (a01 * b2 - b1 * a02)) * inverse
    t2 = (a00 * (a11 * b2 - b1 * a12) - a01 * (a01 * b2 - b1 * a02) + b0 * (a01 * a12 - a11 * a02)) * inverse
    return t0, t1, t2


@njit(**INLINED)
def _branch(sign, r00, r01, r10, r11, c0, c1, rv, model, x, y, world_from_luminaire, centre):
    """One branch's world_from_camera rotation (9-tuple, rows) and camera centre (3-tuple)."""
    first = (r00, r10, sign * c0)
    second = (r01, r11, sign * c1)
    third = cross(first, second)
    # camera_from_luminaire = R_v R', columns first, second, third.
    local = ((first[0], second[0], third[0]), (first[1], second[1], third[1]), (first[2], second[2], third[2]))
    m = _compose(rv, local)
    t = _translation(m, model, x, y)
    # world_from_camera = world_from_luminaire (camera_from_luminaire)^T.
    w = world_from_luminaire
    q = (
        w[0][0] * m[0][0] + w[0][1] * m[0][1] + w[0][2] * m[0][2],
        w[0][0] * m[1][0] + w[0][1] * m[1][1] + w[0][2] * m[1][2],
        w[0][0] * m[2][0] + w[0][1] * m[2][1] + w[0][2] * m[2][2],
        w[1][0] * m[0][0] + w[1][1] * m[0][1] + w[1][2] * m[0][2],
        w[1][0] * m[1][0] + w[1][1] * m[1][1] + w[1][2] * m[1][2],
        w[1][0] * m[2][0] + w[1][1] * m[2][1] + w[1][2] * m[2][2],
        w[2][0] * m[0][0] + w[2][1] * m[0][1] + w[2][2] * m[0][2],
        w[2][0] * m[1][0] + w[2][1] * m[1][1] + w[2][2] * m[1][2],
        w[2][0] * m[2][0] + w[2][1] * m[2][1] + w[2][2] * m[2][2],
    )
    # The camera centre: P^c = 0 at P^w = centre - world_from_camera t.
    position = (
        centre[0] - (q[0] * t[0] + q[1] * t[1] + q[2] * t[2]),
        centre[1] - (q[3] * t[0] + q[4] * t[1] + q[5] * t[2]),
        centre[2] - (q[6] * t[0] + q[7] * t[1] + q[8] * t[2]),
    )
    return q, position


@njit(**INLINED)
def planar_branches(rays, model, model_from_square, world_from_luminaire, centre):
    """The two branches' poses: (found, rotation 0, position 0, rotation 1, position 1), each
    rotation world_from_camera as a 9-tuple of rows and each position the camera centre.

    rays: four 3-tuples, the viewing rays of P1..P4 (any positive scale); model: four 2-tuples,
    the vertices in the luminaire frame; model_from_square: the `adjugate` of `square_to_quad`
    of the model points; world_from_luminaire: three row 3-tuples; centre: the luminaire's
    centre in the world. found is False (and the poses NaN) when the homography or its
    first-order part is singular.
    """
    x = (rays[0][0] / rays[0][2], rays[1][0] / rays[1][2], rays[2][0] / rays[2][2], rays[3][0] / rays[3][2])
    y = (rays[0][1] / rays[0][2], rays[1][1] / rays[1][2], rays[2][1] / rays[2][2], rays[3][1] / rays[3][2])
    h = _compose(square_to_quad(x, y), model_from_square)
    found = math.isfinite(h[2][2]) & (h[2][2] != 0.0)
    # The image v of the model origin and the Jacobian J of the homography there.
    # Reciprocals rather than repeated divisions, as in `vec3.unit`.
    inverse = 1.0 / h[2][2]
    v0, v1 = h[0][2] * inverse, h[1][2] * inverse
    j00, j01 = (h[0][0] - v0 * h[2][0]) * inverse, (h[0][1] - v0 * h[2][1]) * inverse
    j10, j11 = (h[1][0] - v1 * h[2][0]) * inverse, (h[1][1] - v1 * h[2][1]) * inverse
    # R_v: the minimal rotation taking the optical axis to the ray through v.
    u, _ = unit((v0, v1, 1.0))
    k = 1.0 / (1.0 + u[2])
    rv = (
        (1.0 - k * u[0] * u[0], -k * u[0] * u[1], u[0]),
        (-k * u[0] * u[1], 1.0 - k * u[1] * u[1], u[1]),
        (-u[0], -u[1], u[2]),
    )
    # B = [I2, -v] R_v restricted to R_v's first two columns; J = B R'_2x2 / t_z with R = R_v R'.
    b00, b01 = rv[0][0] - v0 * rv[2][0], rv[0][1] - v0 * rv[2][1]
    b10, b11 = rv[1][0] - v1 * rv[2][0], rv[1][1] - v1 * rv[2][1]
    det_b = b00 * b11 - b01 * b10
    found = found & (abs(det_b) > 1e-300)
    inverse_b = 1.0 / det_b
    a00 = (b11 * j00 - b01 * j10) * inverse_b
    a01 = (b11 * j01 - b01 * j11) * inverse_b
    a10 = (-b10 * j00 + b00 * j10) * inverse_b
    a11 = (-b10 * j01 + b00 * j11) * inverse_b
    # gamma = 1 / t_z, the larger singular value of A (a rotation's 2 x 2 block has it 1).
    frobenius = a00 * a00 + a01 * a01 + a10 * a10 + a11 * a11
    det_a = a00 * a11 - a01 * a10
    gamma = math.sqrt(0.5 * (frobenius + math.sqrt(max(0.0, frobenius * frobenius - 4.0 * det_a * det_a))))
    found = found & (gamma > 0.0)
    # No branch: every step runs whatever the scene (see `vec3.unit`), and a scene without
    # branches gets NaN poses.
    gamma = gamma if found else np.nan
    inverse_gamma = 1.0 / gamma
    r00, r01, r10, r11 = a00 * inverse_gamma, a01 * inverse_gamma, a10 * inverse_gamma, a11 * inverse_gamma
    # The third row (b0, b1) completes both columns to unit length, orthogonal to each other.
    c0 = math.sqrt(max(0.0, 1.0 - r00 * r00 - r10 * r10))
    c1 = math.sqrt(max(0.0, 1.0 - r01 * r01 - r11 * r11))
    c1 = -c1 if r00 * r01 + r10 * r11 > 0.0 else c1
    q0, t0 = _branch(1.0, r00, r01, r10, r11, c0, c1, rv, model, x, y, world_from_luminaire, centre)
    q1, t1 = _branch(-1.0, r00, r01, r10, r11, c0, c1, rv, model, x, y, world_from_luminaire, centre)
    return found, q0, t0, q1, t1
