"""How far to trust a pose: finite, in front of the camera, consistent with the image points."""

import math

import numpy as np
from numba import njit

from .. import status
from ..model.camera import Camera, project_point


@njit(cache=True)
def _assess_batch(rotation, position, vertices_world, points, fx, fy, cx, cy, d, max_reprojection, codes, rms):
    for n in range(rotation.shape[0]):
        finite = True
        for k in range(3):
            finite = finite and math.isfinite(position[n, k])
            for j in range(3):
                finite = finite and math.isfinite(rotation[n, k, j])
        if not finite:
            rotation[n] = np.nan
            position[n] = np.nan
            rms[n] = np.nan
            codes[n] = status.DEGENERATE
            continue
        behind = False
        squared = 0.0
        for i in range(4):
            offset = (
                vertices_world[i, 0] - position[n, 0],
                vertices_world[i, 1] - position[n, 1],
                vertices_world[i, 2] - position[n, 2],
            )
            # Pc = R^T (Pw - t), eq. (2) inverted.
            pc = (
                rotation[n, 0, 0] * offset[0] + rotation[n, 1, 0] * offset[1] + rotation[n, 2, 0] * offset[2],
                rotation[n, 0, 1] * offset[0] + rotation[n, 1, 1] * offset[1] + rotation[n, 2, 1] * offset[2],
                rotation[n, 0, 2] * offset[0] + rotation[n, 1, 2] * offset[1] + rotation[n, 2, 2] * offset[2],
            )
            behind = behind or not pc[2] > 0
            u, v = project_point(pc, fx, fy, cx, cy, d)
            squared += (u - points[n, i, 0]) ** 2 + (v - points[n, i, 1]) ** 2
        rms[n] = math.sqrt(0.25 * squared)
        diagonal = max(
            math.hypot(points[n, 2, 0] - points[n, 0, 0], points[n, 2, 1] - points[n, 0, 1]),
            math.hypot(points[n, 3, 0] - points[n, 1, 0], points[n, 3, 1] - points[n, 1, 1]),
        )
        if behind:
            codes[n] = status.BEHIND_CAMERA
        elif codes[n] == status.OK and not rms[n] <= max_reprojection * diagonal:
            codes[n] = status.INCONSISTENT


def assess(rotation, position, codes, points, camera: Camera, vertices_world, max_reprojection: float):
    """Update the solver's status codes (N,) in place and return the reprojection RMS (N,) pixels.

    A pose that is not finite becomes NaN with status "degenerate"; one that puts a vertex on or
    behind the camera's plane gets "behind-camera" (and a NaN RMS); an otherwise "ok" pose whose
    RMS exceeds `max_reprojection` times the longer image diagonal of p1..p4 gets "inconsistent".
    rotation (N, 3, 3) and position (N, 3) are overwritten with NaN where degenerate.
    """
    rms = np.empty(rotation.shape[0])
    _assess_batch(
        rotation,
        position,
        np.ascontiguousarray(vertices_world),
        np.ascontiguousarray(points),
        camera.fx,
        camera.fy,
        camera.cx,
        camera.cy,
        camera.coefficients,
        float(max_reprojection),
        codes,
        rms,
    )
    return rms
