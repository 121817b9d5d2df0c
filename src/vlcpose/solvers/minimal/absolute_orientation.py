"""Absolute orientation from Section III's camera-frame vertices: the pose for any tilt, no search.

Section III gives the luminaire's vertices P_i^c and unit normal in the camera frame; the world
vertices P_i^w are broadcast. The rotation that best maps one set onto the other, with the
normals matched exactly (both sets are planar, so the normal is the best-determined direction),
is the minimal rotation taking n^c to n^w followed by the in-plane rotation of the 2D
Procrustes problem, both closed-form; the position follows from the centroids.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ... import status
from ...jit.flags import INLINED
from ...model.luminaire import Luminaire
from ..vec3 import centroid, column, cross, dot, row, rows4, scale, sub, unit, unit_pair
from .camera_frame import REASON_NONE


@njit(**INLINED)
def _pick(condition, a, b):
    """a if condition else b, for 3-tuples, element by element."""
    return (a[0] if condition else b[0], a[1] if condition else b[1], a[2] if condition else b[2])


@njit(**INLINED)
def align(a, b):
    """The minimal rotation taking unit vector a to unit vector b, as three row 3-tuples; for
    antiparallel vectors, a half turn about an axis perpendicular to a. Both are computed and
    one picked, with no branch (see `vec3.unit`)."""
    v = cross(a, b)
    c = dot(a, b)
    helper = (1.0, 0.0, 0.0) if abs(a[0]) < 0.9 else (0.0, 1.0, 0.0)
    u = unit(cross(a, helper))[0]
    half_turn = (
        (2.0 * u[0] * u[0] - 1.0, 2.0 * u[0] * u[1], 2.0 * u[0] * u[2]),
        (2.0 * u[1] * u[0], 2.0 * u[1] * u[1] - 1.0, 2.0 * u[1] * u[2]),
        (2.0 * u[2] * u[0], 2.0 * u[2] * u[1], 2.0 * u[2] * u[2] - 1.0),
    )
    antiparallel = c < -1.0 + 1e-12
    k = 1.0 / (1.0 + c)
    minimal = (
        (1.0 - k * (v[1] * v[1] + v[2] * v[2]), -v[2] + k * v[0] * v[1], v[1] + k * v[0] * v[2]),
        (v[2] + k * v[0] * v[1], 1.0 - k * (v[0] * v[0] + v[2] * v[2]), -v[0] + k * v[1] * v[2]),
        (-v[1] + k * v[0] * v[2], v[0] + k * v[1] * v[2], 1.0 - k * (v[0] * v[0] + v[1] * v[1])),
    )
    return (
        _pick(antiparallel, half_turn[0], minimal[0]),
        _pick(antiparallel, half_turn[1], minimal[1]),
        _pick(antiparallel, half_turn[2], minimal[2]),
    )


@njit(**INLINED)
def _apply(m, v):
    """m v for m given as three row 3-tuples."""
    return dot(m[0], v), dot(m[1], v), dot(m[2], v)


@njit(**INLINED)
def absolute_orientation(normal_camera, vertices_camera, order_normal_world, vertices_world):
    """world_from_camera (9-tuple, rows) and camera centre (3-tuple) that carry the camera-frame
    vertices (four 3-tuples) with their order normal `normal_camera` onto the world vertices
    (four 3-tuples)."""
    first = align(normal_camera, order_normal_world)
    centre_c = centroid(vertices_camera)
    centre_w = centroid(vertices_world)
    n = order_normal_world
    sin_sum = cos_sum = 0.0
    for i in range(4):
        q = _apply(first, sub(vertices_camera[i], centre_c))
        w = sub(vertices_world[i], centre_w)
        sin_sum += dot(n, cross(q, w))
        cos_sum += dot(q, w)
    # The in-plane angle's cosine and sine without the angle: atan2's, then cos and sin of it.
    c, s = unit_pair(cos_sum, sin_sum)
    # Rodrigues: the rotation by that angle about the world normal, composed with `first`.
    in_plane = (
        ((1 - c) * n[0] * n[0] + c, (1 - c) * n[0] * n[1] - s * n[2], (1 - c) * n[0] * n[2] + s * n[1]),
        ((1 - c) * n[1] * n[0] + s * n[2], (1 - c) * n[1] * n[1] + c, (1 - c) * n[1] * n[2] - s * n[0]),
        ((1 - c) * n[2] * n[0] - s * n[1], (1 - c) * n[2] * n[1] + s * n[0], (1 - c) * n[2] * n[2] + c),
    )
    q = (
        dot(in_plane[0], column(first, 0)),
        dot(in_plane[0], column(first, 1)),
        dot(in_plane[0], column(first, 2)),
        dot(in_plane[1], column(first, 0)),
        dot(in_plane[1], column(first, 1)),
        dot(in_plane[1], column(first, 2)),
        dot(in_plane[2], column(first, 0)),
        dot(in_plane[2], column(first, 1)),
        dot(in_plane[2], column(first, 2)),
    )
    position = (
        centre_w[0] - (q[0] * centre_c[0] + q[1] * centre_c[1] + q[2] * centre_c[2]),
        centre_w[1] - (q[3] * centre_c[0] + q[4] * centre_c[1] + q[5] * centre_c[2]),
        centre_w[2] - (q[6] * centre_c[0] + q[7] * centre_c[1] + q[8] * centre_c[2]),
    )
    return q, position


@njit(cache=True, error_model="numpy")
def _absolute_batch(normal, vertices, chirality, reason, order_normal_world, vertices_world, rotation, position):
    world = rows4(vertices_world)
    for n in range(normal.shape[0]):
        if reason[n] != REASON_NONE:
            continue
        order_normal_camera = scale(row(normal, n), chirality[n])
        q, t = absolute_orientation(order_normal_camera, rows4(vertices[n]), order_normal_world, world)
        for i in range(3):
            position[n, i] = t[i]
            for j in range(3):
                rotation[n, i, j] = q[3 * i + j]


def absolute(frame, luminaire: Luminaire):
    """Section III's camera-frame luminaire plus absolute orientation: (rotation (N, 3, 3), position (N, 3), status)."""
    n = frame.reason.shape[0]
    rotation, position = np.empty((n, 3, 3)), np.empty((n, 3))
    rotation.fill(np.nan)
    position.fill(np.nan)
    _absolute_batch(
        frame.normal_camera,
        frame.vertices_camera,
        frame.chirality,
        frame.reason,
        luminaire.order_normal,
        luminaire.vertices_world,
        rotation,
        position,
    )
    return rotation, position, np.full(n, status.OK, dtype=np.int8)
