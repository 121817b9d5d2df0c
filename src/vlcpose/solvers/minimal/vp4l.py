"""Sections IV and V: the basic V-P4L algorithm and its height correction V-P4L-DH (Algorithm 1).

Each step is a small compiled function of one scene, named for the equations it implements;
the batch functions loop over scenes in compiled code (Numba), so a batch of any size runs
without a Python loop over scenes and the height search needs no per-candidate arrays.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from ... import status
from ...jit.flags import INLINED
from ...model.luminaire import Luminaire
from ..vec3 import dot, row, rows4, unit_pair
from .camera_frame import REASON_NONE, CameraFrameLuminaire


class Estimate(NamedTuple):
    """A solver's raw output: rotation (N, 3, 3) world_from_camera, position (N, 3), status (N,)
    int8; a maximum-likelihood solver adds the covariance (N, 6, 6) and the alternative pose of
    an ambiguous scene (NaN where there is none), and the reprojection RMS (N,) pixels when it
    has assessed its poses itself (`vlcpose.estimation.assessment.assess`'s rules)."""

    rotation: np.ndarray
    position: np.ndarray
    status: np.ndarray
    covariance: np.ndarray | None = None
    alternative_rotation: np.ndarray | None = None
    alternative_position: np.ndarray | None = None
    reprojection_rms: np.ndarray | None = None


class SceneEstimate(NamedTuple):
    """A solver's raw output for one scene (`Observation.single`), which a solver may return
    instead of an `Estimate` of one row: rotation (3, 3), position (3,), status code (int);
    covariance (6, 6) for a maximum-likelihood solver, else None; the alternative pose of an
    ambiguous scene ((3, 3), (3,)), else None; the reprojection RMS (float, pixels) when the
    solver has assessed its pose itself, else None. Arrays are read-only."""

    rotation: np.ndarray
    position: np.ndarray
    status: int
    covariance: np.ndarray | None = None
    alternative_rotation: np.ndarray | None = None
    alternative_position: np.ndarray | None = None
    reprojection_rms: float | None = None


@njit(**INLINED)
def tilt_rows(c):
    """Eqs. (18), (20) and (30): the rows (a, b, c) of Ry(theta) Rx(phi) from an estimate of its
    third row c = (c1, c2, c3).

    theta = -arcsin(c1) as the paper's first equation; phi = atan2(c2, c3), the ratio of the
    other two, which keeps the quadrant (the paper restricts phi to (-pi/2, pi/2); atan2 also
    covers a camera rolled past 90 degrees). c1 is clipped to [-1, 1] because the LLS estimate
    of eq. (29) is not a unit vector under noise. The rows need only the angles' sines and
    cosines, which follow from c without the angles: sin theta = -c1, cos theta =
    sqrt(1 - c1^2), (cos phi, sin phi) = (c3, c2) / |(c3, c2)| (docs/paper.md).
    """
    st = -c[0]
    st = 1.0 if st > 1.0 else (-1.0 if st < -1.0 else st)
    ct = math.sqrt(1.0 - st * st)
    cp, sp = unit_pair(c[2], c[1])
    return (ct, st * sp, st * cp), (0.0, cp, -sp), (-st, ct * sp, ct * cp)


@njit(**INLINED)
def yaw_and_plan_position(a, b, vertices_camera, vertices_world):
    """Eqs. (21)-(26): the LLS estimate of x = (cos psi, sin psi, t_x, t_y).

    Stacks all four vertices (eq. (26) names one pair, with inconsistent indices; the LLS over
    all four uses all the data). The normal equations of this 8 x 4 system have the closed form
    of a 2D similarity fit, used here. vertices_camera, vertices_world: four 3-tuples. Returns
    (cos psi, sin psi) of psi = atan2(sin, cos) of the estimate, t_x, t_y; NaN where the fit is
    undefined.
    """
    p = vertices_camera
    x = (dot(a, p[0]), dot(a, p[1]), dot(a, p[2]), dot(a, p[3]))
    y = (dot(b, p[0]), dot(b, p[1]), dot(b, p[2]), dot(b, p[3]))
    x_mean, y_mean = 0.25 * (x[0] + x[1] + x[2] + x[3]), 0.25 * (y[0] + y[1] + y[2] + y[3])
    w = vertices_world
    xw_mean = 0.25 * (w[0][0] + w[1][0] + w[2][0] + w[3][0])
    yw_mean = 0.25 * (w[0][1] + w[1][1] + w[2][1] + w[3][1])
    spread = cos_sum = sin_sum = 0.0
    for i in range(4):
        dx, dy = x[i] - x_mean, y[i] - y_mean
        dxw, dyw = w[i][0] - xw_mean, w[i][1] - yw_mean
        spread += dx * dx + dy * dy
        cos_sum += dx * dxw + dy * dyw
        sin_sum += dx * dyw - dy * dxw
    # NaN where the fit is undefined, with no branch (see `vec3.unit`).
    inverse = 1.0 / spread if spread > 0.0 else np.nan
    cos_psi, sin_psi = cos_sum * inverse, sin_sum * inverse
    t_x = xw_mean - cos_psi * x_mean + sin_psi * y_mean
    t_y = yw_mean - sin_psi * x_mean - cos_psi * y_mean
    cz, sz = unit_pair(cos_psi, sin_psi)
    return cz, sz, t_x, t_y


@njit(**INLINED)
def _pose(cz, sz, a, b, c, t_x, t_y, t_z):
    """Eq. (16): R_c^w = Rz(psi) @ [a; b; c], rows of eq. (20), as a 9-tuple of rows, and
    t_c^w = (t_x, t_y, t_z); cz, sz: cos psi, sin psi."""
    return (
        (
            cz * a[0] - sz * b[0],
            cz * a[1] - sz * b[1],
            cz * a[2] - sz * b[2],
            sz * a[0] + cz * b[0],
            sz * a[1] + cz * b[1],
            sz * a[2] + cz * b[2],
            c[0],
            c[1],
            c[2],
        ),
        (t_x, t_y, t_z),
    )


@njit(**INLINED)
def write_pose(q, t, rotation_out, position_out):
    """A pose as tuples (9-tuple rows, 3-tuple) into arrays (3, 3) and (3,)."""
    for i in range(3):
        position_out[i] = t[i]
        for j in range(3):
            rotation_out[i, j] = q[3 * i + j]


@njit(**INLINED)
def plan_from_row(third_row, vertices_camera, vertices_world):
    """Eqs. (18)-(26) from an estimate of R_c^w's third row (eq. (17)'s normal, or eq. (30)'s
    c(t_z)): (cos psi, sin psi, t_x, t_y, a, b, c). vertices_camera, vertices_world: four
    3-tuples."""
    a, b, c = tilt_rows(third_row)
    cz, sz, t_x, t_y = yaw_and_plan_position(a, b, vertices_camera, vertices_world)
    return cz, sz, t_x, t_y, a, b, c


@njit(**INLINED)
def plan_pose(third_row, vertices_camera, vertices_world, t_z):
    """`plan_from_row`'s pose at camera height t_z, or at eq. (28)'s where t_z is NaN.
    Returns the pose (9-tuple rows, 3-tuple)."""
    cz, sz, t_x, t_y, a, b, c = plan_from_row(third_row, vertices_camera, vertices_world)
    # Eq. (28): the mean over the four vertices of z_i^w - c . P_i^c.
    mean_height = 0.0
    for i in range(4):
        mean_height += 0.25 * (vertices_world[i][2] - dot(c, vertices_camera[i]))
    return _pose(cz, sz, a, b, c, t_x, t_y, mean_height if math.isnan(t_z) else t_z)


@njit(**INLINED)
def basic_row(normal, chirality, up):
    """Eq. (17): R_c^w's third row, the luminaire's normal in the camera frame facing up."""
    s = chirality * up
    return s * normal[0], s * normal[1], s * normal[2]


@njit(**INLINED)
def basic_scene(normal, vertices_camera, chirality, vertices_world, up, t_z):
    """One scene of eqs. (17)-(28); t_z by eq. (28) when it is NaN. vertices_camera,
    vertices_world: four 3-tuples. Returns the pose (9-tuple rows, 3-tuple)."""
    return plan_pose(basic_row(normal, chirality, up), vertices_camera, vertices_world, t_z)


@njit(cache=True, error_model="numpy")
def _basic_batch(normal, vertices, chirality, reason, vertices_world, up, heights, rotation, position):
    world = rows4(vertices_world)
    for n in range(normal.shape[0]):
        if reason[n] == REASON_NONE:
            q, t = basic_scene(row(normal, n), rows4(vertices[n]), chirality[n], world, up, heights[n])
            write_pose(q, t, rotation[n], position[n])


def _outputs(n: int):
    """NaN rotation (n, 3, 3) and position (n, 3): what a scene the kernels skip keeps."""
    rotation, position = np.empty((n, 3, 3)), np.empty((n, 3))
    rotation.fill(np.nan)
    position.fill(np.nan)
    return rotation, position


def _heights(camera_height, n: int) -> np.ndarray:
    if camera_height is None:
        return np.full(n, np.nan)
    return np.ascontiguousarray(np.broadcast_to(np.asarray(camera_height, dtype=float), (n,)))


def basic(frame: CameraFrameLuminaire, luminaire: Luminaire, camera_height=None) -> Estimate:
    """Section IV, the basic V-P4L for a level luminaire: eqs. (17)-(28).

    Eq. (17) with n_LED^w = (0, 0, 1) makes the camera-frame normal the third row of R_c^w;
    the sign of the vertex order (`frame.chirality`) lets the camera be on either side of the
    luminaire (the paper's case, camera below, has sign +1). t_z comes from eq. (28), or from
    `camera_height` where given (Algorithm 1, line 15). A luminaire that is not `level` is
    still solved (the paper does so in Fig. 3) but its status says "not-level".
    """
    n = frame.reason.shape[0]
    rotation, position = _outputs(n)
    _basic_batch(
        frame.normal_camera,
        frame.vertices_camera,
        frame.chirality,
        frame.reason,
        luminaire.vertices_world,
        luminaire.order_sign,
        _heights(camera_height, n),
        rotation,
        position,
    )
    codes = np.full(n, status.OK if luminaire.is_level else status.NOT_LEVEL, dtype=np.int8)
    return Estimate(rotation, position, codes)
