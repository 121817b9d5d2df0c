"""Section III: the luminaire's unit normal and vertices in the camera frame, eqs. (3)-(12).

The paper writes each image line l_ij in point-normal form (3) and builds the lateral face
Pi_ij from its intercepts with the image axes (4); both are undefined for a line through the
principal point or parallel to an axis. Here the face normal is the cross product of the two
vertex rays, r_i x r_j, which is the same plane and is defined for every pair of distinct rays.
Eq. (6) then says the luminaire normal is orthogonal to n_34 x n_12 and to n_41 x n_23, the
directions of the edge pairs L12 || L34 and L23 || L41, so it is their cross product. Eq. (9)
puts P_i on the ray r_i; eqs. (11)-(12) fix the scale from the known area S.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ...jit.flags import INLINED
from ..vec3 import cross, dot, rows4, scale, sub, unit

# Reasons a scene is degenerate, reported in the error message of a single scene.
REASON_NONE = 0
REASON_COINCIDENT = 1
REASON_COLLINEAR = 2
REASON_NON_CONVEX = 3
REASON_HORIZON = 4
REASON_NON_FINITE = 5

REASON_TEXT = {
    REASON_COINCIDENT: "two image points coincide",
    REASON_COLLINEAR: "the image points are collinear or the edge directions cannot be separated",
    REASON_NON_CONVEX: "the image quadrilateral p1 p2 p3 p4 is not convex (self-intersecting or a reflex corner)",
    REASON_HORIZON: "the luminaire is seen edge-on (a ray within 0.1 degree of its plane) or its plane passes behind"
    " the camera",
    REASON_NON_FINITE: "an image point has no ray (undistortion failed or a hidden vertex could not be recovered)",
}

_EPS_ANGLE = 1e-9
# A vertex ray within 0.1 degree of the luminaire's plane: the view is edge-on, and eq. (9)'s
# depths, which divide by that angle, are not to be trusted. The pixels still fix the pose there
# (at 0.45 px "ml" finds it near the Cramer-Rao bound from the homography's and P3P's starts:
# `luminaire_starts.edge_on`).
_EPS_GRAZING = 0.00175


@dataclass(frozen=True, eq=False)
class CameraFrameLuminaire:
    """Section III's output for a batch of N scenes (arrays in the camera frame, metres).

    normal_camera: (N, 3) unit normal n_LED^c, pointing away from the camera (eqs. (7)-(8)).
    vertices_camera: (N, 4, 3) P_1^c..P_4^c (eq. (10)).
    chirality: (N,) +1 or -1, the sign that turns `normal_camera` into the right-hand normal of
        the vertex order P1 -> P2 -> P3, so `R @ (chirality * normal_camera) = order_normal_world`.
    reason: (N,) int8, REASON_NONE for a usable scene, else why not; the arrays are NaN there.
    """

    normal_camera: np.ndarray
    vertices_camera: np.ndarray
    chirality: np.ndarray
    reason: np.ndarray


@njit(**INLINED)
def _turn(x, y, i, j, k):
    """The cross product of the image edges p_i p_j and p_j p_k (normalised coordinates)."""
    return (x[j] - x[i]) * (y[k] - y[j]) - (y[j] - y[i]) * (x[k] - x[j])


@njit(**INLINED)
def _convex(x, y) -> bool:
    """Consecutive turns of p1 p2 p3 p4 in the normalised image plane share one sign."""
    turns = (_turn(x, y, 0, 1, 2), _turn(x, y, 1, 2, 3), _turn(x, y, 2, 3, 0), _turn(x, y, 3, 0, 1))
    return ((turns[0] > 0) & (turns[1] > 0) & (turns[2] > 0) & (turns[3] > 0)) | (
        (turns[0] < 0) & (turns[1] < 0) & (turns[2] < 0) & (turns[3] < 0)
    )


@njit(**INLINED)
def reconstruct_scene(rays, area):
    """One scene of eqs. (3)-(12). rays: four 3-tuples, the viewing rays of p1..p4 (any
    positive scale). Returns (reason, chirality, normal_camera 3-tuple, vertices_camera four
    3-tuples); NaN normal and vertices unless the reason is REASON_NONE.

    It computes every step whatever the scene and picks its outputs at the end, with no
    branch, so that `lockstep` runs it on several scenes at once in SIMD instructions."""
    finite = True
    for i in range(4):
        finite = finite & math.isfinite(rays[i][0]) & math.isfinite(rays[i][1]) & math.isfinite(rays[i][2])
    r = (unit(rays[0])[0], unit(rays[1])[0], unit(rays[2])[0], unit(rays[3])[0])
    # Eq. (4): normals of the lateral faces Pi_12, Pi_23, Pi_34, Pi_41.
    n12, s12 = unit(cross(r[0], r[1]))
    n23, s23 = unit(cross(r[1], r[2]))
    n34, s34 = unit(cross(r[2], r[3]))
    n41, s41 = unit(cross(r[3], r[0]))
    coincident = min(min(s12, s23), min(s34, s41)) < _EPS_ANGLE
    # Eq. (6): v_L34 . n_12 = 0 and v_L41 . n_23 = 0 with v_Lij = n_LED x n_ij.
    direction_12, sin_12 = unit(cross(n34, n12))
    direction_23, sin_23 = unit(cross(n41, n23))
    normal, sin_normal = unit(cross(direction_12, direction_23))
    collinear = (sin_12 < _EPS_ANGLE) | (sin_23 < _EPS_ANGLE) | (sin_normal < _EPS_ANGLE)
    x = (rays[0][0] / rays[0][2], rays[1][0] / rays[1][2], rays[2][0] / rays[2][2], rays[3][0] / rays[3][2])
    y = (rays[0][1] / rays[0][2], rays[1][1] / rays[1][2], rays[2][1] / rays[2][2], rays[3][1] / rays[3][2])
    convex = _convex(x, y)
    # Eqs. (7)-(8) with the sign of (5): the plane n . x = d > 0 lies in front along every ray.
    facing = dot(normal, r[0]) + dot(normal, r[1]) + dot(normal, r[2]) + dot(normal, r[3])
    normal = scale(normal, -1.0 if facing < 0 else 1.0)
    c0, c1, c2, c3 = dot(normal, r[0]), dot(normal, r[1]), dot(normal, r[2]), dot(normal, r[3])
    horizon = min(min(c0, c1), min(c2, c3)) < _EPS_GRAZING
    # Eqs. (9)-(12): P_i^c on ray r_i and on the plane; the area S sets the distance.
    q = (scale(r[0], 1.0 / c0), scale(r[1], 1.0 / c1), scale(r[2], 1.0 / c2), scale(r[3], 1.0 / c3))
    signed_area = 0.5 * dot(cross(sub(q[2], q[0]), sub(q[3], q[1])), normal)
    distance = math.sqrt(area / abs(signed_area))
    reason = (
        REASON_NON_FINITE
        if not finite
        else REASON_COINCIDENT
        if coincident
        else REASON_COLLINEAR
        if collinear
        else REASON_NON_CONVEX
        if not convex
        else REASON_HORIZON
        if horizon
        else REASON_NONE
    )
    # Added to every output: NaN unless the scene is usable.
    poison = 0.0 if reason == REASON_NONE else np.nan
    distance += poison
    vertices = (scale(q[0], distance), scale(q[1], distance), scale(q[2], distance), scale(q[3], distance))
    normal = (normal[0] + poison, normal[1] + poison, normal[2] + poison)
    return reason, 1.0 if signed_area >= 0 or reason != REASON_NONE else -1.0, normal, vertices


@njit(cache=True, error_model="numpy")
def _reconstruct_batch(rays, area, normal, vertices, chirality, reason):
    for n in range(rays.shape[0]):
        reason[n], chirality[n], normal_camera, vertices_camera = reconstruct_scene(rows4(rays[n]), area)
        for k in range(3):
            normal[n, k] = normal_camera[k]
            for i in range(4):
                vertices[n, i, k] = vertices_camera[i][k]


def reconstruct(rays: np.ndarray, area: float) -> CameraFrameLuminaire:
    """Eqs. (3)-(12) on a batch.

    rays: (N, 4, 3) float, camera frame, viewing rays of p1..p4 (any positive scale).
    area: S, the luminaire's area in m^2.
    """
    n = rays.shape[0]
    normal, vertices = np.empty((n, 3)), np.empty((n, 4, 3))
    chirality, reason = np.empty(n), np.empty(n, dtype=np.int8)
    _reconstruct_batch(np.ascontiguousarray(rays, dtype=float), float(area), normal, vertices, chirality, reason)
    return CameraFrameLuminaire(normal, vertices, chirality, reason)
