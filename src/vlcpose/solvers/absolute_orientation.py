"""Absolute orientation from Section III's camera-frame vertices: the pose for any tilt, no search.

Section III gives the luminaire's vertices P_i^c and unit normal in the camera frame; the world
vertices P_i^w are broadcast. The rotation that best maps one set onto the other, with the
normals matched exactly (both sets are planar, so the normal is the best-determined direction),
is the minimal rotation taking n^c to n^w followed by the in-plane rotation of the 2D
Procrustes problem, both closed-form; the position follows from the centroids.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .. import status
from ..luminaire import Luminaire
from .camera_frame import REASON_NONE
from .vec3 import cross, dot, row, scale, sub, unit


@njit(cache=True, inline="always")
def align(a, b, out):
    """The minimal rotation taking unit vector a to unit vector b, written to out (3, 3)."""
    v = cross(a, b)
    c = dot(a, b)
    if c < -1.0 + 1e-12:
        # Antiparallel: a half turn about any axis perpendicular to a.
        helper = (1.0, 0.0, 0.0) if abs(a[0]) < 0.9 else (0.0, 1.0, 0.0)
        u = unit(cross(a, helper))[0]
        for i in range(3):
            for j in range(3):
                out[i, j] = 2.0 * u[i] * u[j] - (1.0 if i == j else 0.0)
        return
    k = 1.0 / (1.0 + c)
    out[0, 0] = 1.0 - k * (v[1] * v[1] + v[2] * v[2])
    out[1, 1] = 1.0 - k * (v[0] * v[0] + v[2] * v[2])
    out[2, 2] = 1.0 - k * (v[0] * v[0] + v[1] * v[1])
    out[0, 1] = -v[2] + k * v[0] * v[1]
    out[1, 0] = v[2] + k * v[0] * v[1]
    out[0, 2] = v[1] + k * v[0] * v[2]
    out[2, 0] = -v[1] + k * v[0] * v[2]
    out[1, 2] = -v[0] + k * v[1] * v[2]
    out[2, 1] = v[0] + k * v[1] * v[2]


@njit(cache=True, inline="always")
def _apply(m, v):
    return (m[0, 0] * v[0] + m[0, 1] * v[1] + m[0, 2] * v[2],
            m[1, 0] * v[0] + m[1, 1] * v[1] + m[1, 2] * v[2],
            m[2, 0] * v[0] + m[2, 1] * v[1] + m[2, 2] * v[2])


@njit(cache=True)
def absolute_orientation(normal_camera, vertices_camera, order_normal_world, vertices_world, rotation_out, position_out):
    """world_from_camera (rotation_out) and camera centre (position_out) that carry the
    camera-frame vertices (4, 3) with their order normal `normal_camera` onto the world vertices."""
    first = np.empty((3, 3))
    align(normal_camera, order_normal_world, first)
    centre_c = scale(
        (vertices_camera[0, 0] + vertices_camera[1, 0] + vertices_camera[2, 0] + vertices_camera[3, 0],
         vertices_camera[0, 1] + vertices_camera[1, 1] + vertices_camera[2, 1] + vertices_camera[3, 1],
         vertices_camera[0, 2] + vertices_camera[1, 2] + vertices_camera[2, 2] + vertices_camera[3, 2]), 0.25)
    centre_w = scale(
        (vertices_world[0, 0] + vertices_world[1, 0] + vertices_world[2, 0] + vertices_world[3, 0],
         vertices_world[0, 1] + vertices_world[1, 1] + vertices_world[2, 1] + vertices_world[3, 1],
         vertices_world[0, 2] + vertices_world[1, 2] + vertices_world[2, 2] + vertices_world[3, 2]), 0.25)
    sin_sum = cos_sum = 0.0
    for i in range(4):
        q = _apply(first, sub(row(vertices_camera, i), centre_c))
        w = sub(row(vertices_world, i), centre_w)
        sin_sum += dot(order_normal_world, cross(q, w))
        cos_sum += dot(q, w)
    angle = math.atan2(sin_sum, cos_sum)
    # Rodrigues: rotation by `angle` about the world normal, then composed with `first`.
    n = order_normal_world
    c, s = math.cos(angle), math.sin(angle)
    in_plane = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            in_plane[i, j] = (1 - c) * n[i] * n[j] + (c if i == j else 0.0)
    in_plane[0, 1] -= s * n[2]
    in_plane[1, 0] += s * n[2]
    in_plane[0, 2] += s * n[1]
    in_plane[2, 0] -= s * n[1]
    in_plane[1, 2] -= s * n[0]
    in_plane[2, 1] += s * n[0]
    for i in range(3):
        for j in range(3):
            rotation_out[i, j] = in_plane[i, 0] * first[0, j] + in_plane[i, 1] * first[1, j] + in_plane[i, 2] * first[2, j]
    moved = _apply(rotation_out, centre_c)
    for k in range(3):
        position_out[k] = centre_w[k] - moved[k]


@njit(cache=True)
def mirror_branch(normal_camera, vertices_camera, vertices_out):
    """The other branch of the planar two-fold ambiguity: the plane turned about its centroid so
    that its normal is reflected in the line of sight to the centroid (the two normals a planar
    target's image cannot tell apart to first order). Returns the mirrored normal; writes the
    turned vertices (4, 3)."""
    centre = (0.25 * (vertices_camera[0, 0] + vertices_camera[1, 0] + vertices_camera[2, 0] + vertices_camera[3, 0]),
              0.25 * (vertices_camera[0, 1] + vertices_camera[1, 1] + vertices_camera[2, 1] + vertices_camera[3, 1]),
              0.25 * (vertices_camera[0, 2] + vertices_camera[1, 2] + vertices_camera[2, 2] + vertices_camera[3, 2]))
    sight = unit(centre)[0]
    along = 2.0 * dot(normal_camera, sight)
    mirrored = unit(sub(scale(sight, along), normal_camera))[0]
    turn = np.empty((3, 3))
    align(normal_camera, mirrored, turn)
    for i in range(4):
        q = _apply(turn, sub(row(vertices_camera, i), centre))
        for k in range(3):
            vertices_out[i, k] = centre[k] + q[k]
    return mirrored


@njit(cache=True)
def _absolute_batch(normal, vertices, chirality, reason, order_normal_world, vertices_world, rotation, position):
    for n in range(normal.shape[0]):
        if reason[n] != REASON_NONE:
            continue
        order_normal_camera = scale(row(normal, n), chirality[n])
        absolute_orientation(order_normal_camera, vertices[n], order_normal_world, vertices_world, rotation[n], position[n])


def absolute(frame, luminaire: Luminaire):
    """Section III's camera-frame luminaire plus absolute orientation: (rotation (N, 3, 3), position (N, 3), status)."""
    n = frame.reason.shape[0]
    rotation, position = np.empty((n, 3, 3)), np.empty((n, 3))
    rotation.fill(np.nan)
    position.fill(np.nan)
    _absolute_batch(
        frame.normal_camera, frame.vertices_camera, frame.chirality, frame.reason,
        luminaire.order_normal, luminaire.vertices_world, rotation, position,
    )
    return rotation, position, np.full(n, status.OK, dtype=np.int8)


@njit(cache=True)
def _mirror_starts(normal, vertices, chirality, reason, order_normal_world, vertices_world, rotation, position):
    turned = np.empty((4, 3))
    for n in range(normal.shape[0]):
        if reason[n] != REASON_NONE:
            rotation[n] = np.nan
            position[n] = np.nan
            continue
        mirrored = mirror_branch(row(normal, n), vertices[n], turned)
        absolute_orientation(scale(mirrored, chirality[n]), turned, order_normal_world, vertices_world,
                             rotation[n], position[n])


def starts(frame, luminaire: Luminaire, absolute_pose, paper_pose):
    """The three starts of the maximum-likelihood refinement: the absolute-orientation pose
    (rotation, position) given, its mirror branch, and the paper's pose given. Returns rotations
    (N, 3, 3, 3) and positions (N, 3, 3)."""
    n = frame.reason.shape[0]
    rotation, position = np.empty((n, 3, 3, 3)), np.empty((n, 3, 3))
    rotation[:, 0], position[:, 0] = absolute_pose
    rotation[:, 2], position[:, 2] = paper_pose
    mirror_rotation, mirror_position = np.empty((n, 3, 3)), np.empty((n, 3))
    _mirror_starts(frame.normal_camera, frame.vertices_camera, frame.chirality, frame.reason, luminaire.order_normal,
                   luminaire.vertices_world, mirror_rotation, mirror_position)
    rotation[:, 1], position[:, 1] = mirror_rotation, mirror_position
    return rotation, position
