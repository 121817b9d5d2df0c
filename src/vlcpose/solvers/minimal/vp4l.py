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


@njit(**INLINED)
def _dot4(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]


@njit(**INLINED)
def _scale4(a, s):
    """s a for a 4-tuple: a division's reciprocal applied, one division where four would do."""
    return a[0] * s, a[1] * s, a[2] * s, a[3] * s


@njit(**INLINED)
def _minus4(a, s, b):
    """a - s b for 4-tuples."""
    return a[0] - s * b[0], a[1] - s * b[1], a[2] - s * b[2], a[3] - s * b[3]


@njit(**INLINED)
def height_coefficients(vertices_camera, vertices_world):
    """Eq. (29) as c(t_z) = g - t_z h: the LLS solution of c . P_i^c = z_i^w - t_z is linear in t_z.

    Solved by a QR factorisation of the 4 x 3 matrix of the P_i^c (Gram-Schmidt, twice for
    orthogonality): the normal equations would square its condition number, which is large
    when the luminaire is small or seen obliquely. vertices_camera, vertices_world: four 3-tuples.
    Returns g, h (3-tuples); NaN when singular.
    """
    # A singular factor gives NaN through `_divisor`, with no branch (see `vec3.unit`).
    v = vertices_camera
    q0 = (v[0][0], v[1][0], v[2][0], v[3][0])
    r00 = _divisor(math.sqrt(_dot4(q0, q0)))
    i00 = 1.0 / r00
    q0 = _scale4(q0, i00)
    q1 = (v[0][1], v[1][1], v[2][1], v[3][1])
    r01 = _dot4(q0, q1)
    q1 = _minus4(q1, r01, q0)
    again = _dot4(q0, q1)
    r01 += again
    q1 = _minus4(q1, again, q0)
    r11 = _divisor(math.sqrt(_dot4(q1, q1)))
    i11 = 1.0 / r11
    q1 = _scale4(q1, i11)
    q2 = (v[0][2], v[1][2], v[2][2], v[3][2])
    r02, r12 = _dot4(q0, q2), _dot4(q1, q2)
    q2 = _minus4(_minus4(q2, r02, q0), r12, q1)
    again0, again1 = _dot4(q0, q2), _dot4(q1, q2)
    r02 += again0
    r12 += again1
    q2 = _minus4(_minus4(q2, again0, q0), again1, q1)
    r22 = _divisor(math.sqrt(_dot4(q2, q2)))
    i22 = 1.0 / r22
    q2 = _scale4(q2, i22)
    z = (vertices_world[0][2], vertices_world[1][2], vertices_world[2][2], vertices_world[3][2])
    ones = (1.0, 1.0, 1.0, 1.0)
    # Back substitution of R x = Q^T b for b = z (giving g) and b = 1 (giving h).
    g2, h2 = _dot4(q2, z) * i22, _dot4(q2, ones) * i22
    g1, h1 = (_dot4(q1, z) - r12 * g2) * i11, (_dot4(q1, ones) - r12 * h2) * i11
    g0 = (_dot4(q0, z) - r01 * g1 - r02 * g2) * i00
    h0 = (_dot4(q0, ones) - r01 * h1 - r02 * h2) * i00
    return (g0, g1, g2), (h0, h1, h2)


@njit(**INLINED)
def _divisor(r):
    """A diagonal entry of R, NaN unless it is positive."""
    return r if r > 0.0 else np.nan


@njit(**INLINED)
def row_at_height(g, h, t_z):
    """Eq. (30): c(t_z) = g - t_z h, `height_coefficients`' estimate of R_c^w's third row."""
    return g[0] - t_z * h[0], g[1] - t_z * h[1], g[2] - t_z * h[2]


@njit(**INLINED)
def plan_at_height(g, h, t_z, vertices_camera, vertices_world):
    """Eq. (30) then (20)-(26) at camera height t_z: (cos psi, sin psi, t_x, t_y, a, b, c)."""
    return plan_from_row(row_at_height(g, h, t_z), vertices_camera, vertices_world)


@njit(**INLINED)
def dh_row(vertices_camera, vertices_world, t_z):
    """Eqs. (29)-(30): the LLS estimate c(t_z) of R_c^w's third row at camera height t_z."""
    g, h = height_coefficients(vertices_camera, vertices_world)
    return row_at_height(g, h, t_z)


@njit(**INLINED)
def dh_plan_scene(vertices_camera, vertices_world, t_z):
    """One scene of eqs. (29)-(30), (20)-(26) at camera height t_z; vertices as four 3-tuples.
    Returns the pose (9-tuple rows, 3-tuple)."""
    return plan_pose(dh_row(vertices_camera, vertices_world, t_z), vertices_camera, vertices_world, t_z)


@njit(cache=True, error_model="numpy")
def _dh_plan_batch(vertices, reason, vertices_world, heights, rotation, position):
    world = rows4(vertices_world)
    for n in range(vertices.shape[0]):
        if reason[n] == REASON_NONE:
            q, t = dh_plan_scene(rows4(vertices[n]), world, heights[n])
            write_pose(q, t, rotation[n], position[n])


def dh_plan(frame: CameraFrameLuminaire, luminaire: Luminaire, camera_height) -> Estimate:
    """Section V-A, V-P4L-DH 2D localisation with the camera height t_z known: eqs. (29)-(30), (20)-(26).

    camera_height: scalar or (N,), metres.
    """
    n = frame.reason.shape[0]
    rotation, position = _outputs(n)
    _dh_plan_batch(
        frame.vertices_camera, frame.reason, luminaire.vertices_world, _heights(camera_height, n), rotation, position
    )
    return Estimate(rotation, position, np.full(n, status.OK, dtype=np.int8))


@njit(cache=True, error_model="numpy")
def normal_mismatch(normal_camera, normal_world, g, h, t_z, vertices_camera, vertices_world):
    """Eqs. (31)-(33): Delta G(t_z) = |n_LED^w - R_c^w(t_z) n_LED^c|; +inf where undefined."""
    cz, sz, _, _, a, b, c = plan_at_height(g, h, t_z, vertices_camera, vertices_world)
    tilted = (dot(a, normal_camera), dot(b, normal_camera), dot(c, normal_camera))
    dx = normal_world[0] - (cz * tilted[0] - sz * tilted[1])
    dy = normal_world[1] - (sz * tilted[0] + cz * tilted[1])
    dz = normal_world[2] - tilted[2]
    mismatch = math.sqrt(dx * dx + dy * dy + dz * dz)
    return mismatch if math.isfinite(mismatch) else np.inf


@njit(cache=True, error_model="numpy")
def _dh_search_batch(
    normal,
    vertices,
    chirality,
    reason,
    vertices_world,
    order_normal_world,
    grid,
    offsets,
    offset_counts,
    rotation,
    position,
    at_edge,
):
    world = rows4(vertices_world)
    for n in range(normal.shape[0]):
        if reason[n] != REASON_NONE:
            continue
        camera = rows4(vertices[n])
        g, h = height_coefficients(camera, world)
        nc = row(normal, n)
        # Eq. (32)'s normal, on the camera's side: the one R_c^w maps n_LED^c to.
        nw = (
            order_normal_world[0] * chirality[n],
            order_normal_world[1] * chirality[n],
            order_normal_world[2] * chirality[n],
        )
        best, best_index, count = 0.0, 0, grid.size
        smallest = np.inf
        for j in range(grid.size):
            value = normal_mismatch(nc, nw, g, h, grid[j], camera, world)
            if value < smallest:
                smallest, best, best_index = value, grid[j], j
        # Eq. (36): each finer step searches strictly inside the previous best's neighbourhood.
        for level in range(offsets.shape[0]):
            centre, count = best, offset_counts[level]
            smallest = np.inf
            for j in range(count):
                candidate = centre + offsets[level, j]
                value = normal_mismatch(nc, nw, g, h, candidate, camera, world)
                if value < smallest:
                    smallest, best, best_index = value, candidate, j
        at_edge[n] = best_index == 0 or best_index == count - 1
        cz, sz, t_x, t_y, a, b, c = plan_at_height(g, h, best, camera, world)
        q, t = _pose(cz, sz, a, b, c, t_x, t_y, best)
        write_pose(q, t, rotation[n], position[n])


def search_grids(room_height: float, steps: tuple[float, ...]):
    """Eqs. (35)-(36): the first grid {0, e1, ..., H_m} and each later step's offsets.

    Returns the first grid (G1,) and, for each later step k, the offsets (G_k,) added to the
    previous step's best t_z: -e_{k-1} + j e_k strictly inside (-e_{k-1}, e_{k-1}).
    """
    first = steps[0]
    count = int(np.floor(room_height / first + 1e-9))
    grid = first * np.arange(count + 1)
    if room_height - grid[-1] > 1e-9 * room_height:
        grid = np.append(grid, room_height)
    offsets = []
    for previous, step in zip(steps[:-1], steps[1:]):
        j = np.arange(1, int(np.ceil(2 * previous / step - 1e-9)))
        offsets.append(-previous + j * step)
    return grid, offsets


def dh_search(frame: CameraFrameLuminaire, luminaire: Luminaire, room_height: float, steps) -> Estimate:
    """Section V-B, V-P4L-DH 3D localisation: the K-step segmentation search of eqs. (31)-(36).

    Minimises Delta G over t_z in [0, room_height] on the grid of step steps[0], then on each
    finer step inside the previous best's neighbourhood (eq. (36)), and returns the 2D solution
    at the best t_z (Algorithm 1, line 29). A best t_z at an end of the last step's candidates
    means the search did not bracket a minimum: status "search-edge".
    """
    grid, offsets = search_grids(room_height, steps)
    padded = np.zeros((len(offsets), max((o.size for o in offsets), default=0)))
    for k, o in enumerate(offsets):
        padded[k, : o.size] = o
    counts = np.array([o.size for o in offsets], dtype=np.int64)
    n = frame.reason.shape[0]
    rotation, position = _outputs(n)
    at_edge = np.zeros(n, dtype=np.bool_)
    _dh_search_batch(
        frame.normal_camera,
        frame.vertices_camera,
        frame.chirality,
        frame.reason,
        luminaire.vertices_world,
        luminaire.order_normal,
        grid,
        padded,
        counts,
        rotation,
        position,
        at_edge,
    )
    codes = np.where(at_edge, status.SEARCH_EDGE, status.OK).astype(np.int8)
    return Estimate(rotation, position, codes)
