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

from dataclasses import dataclass

import numpy as np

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
    REASON_HORIZON: "the luminaire's plane passes through or behind the camera (viewed edge-on)",
    REASON_NON_FINITE: "an image point has no ray (undistortion failed or a hidden vertex could not be recovered)",
}

_EPS_ANGLE = 1e-9
_EPS_GRAZING = 1e-6


@dataclass(frozen=True, eq=False)
class CameraFrameLuminaire:
    """Section III's output for a batch of N scenes (arrays in the camera frame, metres).

    normal_camera: (N, 3) unit normal n_LED^c, pointing away from the camera (eqs. (7)-(8)).
    vertices_camera: (N, 4, 3) P_1^c..P_4^c (eq. (10)).
    chirality: (N,) +1 or -1, the sign that turns `normal_camera` into the right-hand normal of
        the vertex order P1 -> P2 -> P3, so `R @ (chirality * normal_camera) = order_normal_world`.
    reason: (N,) int, REASON_NONE for a usable scene, else why not.
    """

    normal_camera: np.ndarray
    vertices_camera: np.ndarray
    chirality: np.ndarray
    reason: np.ndarray


def _unit(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    norm = np.linalg.norm(v, axis=-1)
    return v / np.where(norm > 0, norm, 1.0)[..., None], norm


def reconstruct(rays: np.ndarray, area: float) -> CameraFrameLuminaire:
    """Eqs. (3)-(12) on a batch.

    rays: (N, 4, 3) float, camera frame, viewing rays of p1..p4 (any positive scale).
    area: S, the luminaire's area in m^2.
    """
    reason = np.full(rays.shape[0], REASON_NONE, dtype=np.int8)
    finite_rays = np.all(np.isfinite(rays), axis=(1, 2))
    reason[~finite_rays] = REASON_NON_FINITE
    r, _ = _unit(np.where(finite_rays[:, None, None], rays, (0.0, 0.0, 1.0)))
    r_next = np.roll(r, -1, axis=1)
    # Eq. (4): normals of the lateral faces Pi_12, Pi_23, Pi_34, Pi_41.
    face_normals, face_sin = _unit(np.cross(r, r_next))
    reason[(reason == REASON_NONE) & np.any(face_sin < _EPS_ANGLE, axis=1)] = REASON_COINCIDENT

    # Convexity in the normalised image plane: consecutive turns share one sign.
    xy = r[..., :2] / r[..., 2:3]
    edge = np.roll(xy, -1, axis=1) - xy
    turn = edge[..., 0] * np.roll(edge, -1, axis=1)[..., 1] - edge[..., 1] * np.roll(edge, -1, axis=1)[..., 0]
    convex = np.all(turn > 0, axis=1) | np.all(turn < 0, axis=1)

    # Eq. (6): v_L34 . n_12 = 0 and v_L41 . n_23 = 0 with v_Lij = n_LED x n_ij.
    n12, n23, n34, n41 = (face_normals[:, k] for k in range(4))
    direction_12, sin_12 = _unit(np.cross(n34, n12))
    direction_23, sin_23 = _unit(np.cross(n41, n23))
    normal, sin_normal = _unit(np.cross(direction_12, direction_23))
    separable = (sin_12 > _EPS_ANGLE) & (sin_23 > _EPS_ANGLE) & (sin_normal > _EPS_ANGLE)
    reason[(reason == REASON_NONE) & ~separable] = REASON_COLLINEAR
    reason[(reason == REASON_NONE) & ~convex] = REASON_NON_CONVEX

    # Eqs. (7)-(8) with the sign of (5): the plane n . x = d > 0 is in front along every ray.
    cosines = np.einsum("nk,nik->ni", normal, r)
    sign = np.where(cosines.sum(axis=1) >= 0, 1.0, -1.0)
    normal = normal * sign[:, None]
    cosines = cosines * sign[:, None]
    reason[(reason == REASON_NONE) & np.any(cosines < _EPS_GRAZING, axis=1)] = REASON_HORIZON

    # Eqs. (9)-(12): P_i^c on ray r_i and on the plane; the area S sets the distance.
    usable = reason == REASON_NONE
    safe_cos = np.where(usable[:, None], cosines, 1.0)
    unit_plane = r / safe_cos[..., None]
    diagonal_cross = np.cross(unit_plane[:, 2] - unit_plane[:, 0], unit_plane[:, 3] - unit_plane[:, 1])
    signed_area = 0.5 * np.einsum("nk,nk->n", diagonal_cross, normal)
    safe_area = np.where(usable & (np.abs(signed_area) > 0), np.abs(signed_area), 1.0)
    distance = np.sqrt(area / safe_area)
    vertices = unit_plane * distance[:, None, None]

    nan = ~usable
    normal[nan] = np.nan
    vertices[nan] = np.nan
    return CameraFrameLuminaire(
        normal_camera=normal,
        vertices_camera=vertices,
        chirality=np.where(signed_area >= 0, 1.0, -1.0),
        reason=reason,
    )
