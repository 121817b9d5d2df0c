"""V-P4L-DH (Section V): the pose of a tilted luminaire at a known camera height (`dh_plan`: the
third rotation row from the height, eqs. (28)-(33)) or at a height searched over the room
(`dh_search`: eqs. (34)-(36))."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ... import status
from ...jit.flags import INLINED
from ...model.luminaire import Luminaire
from ..vec3 import dot, row, rows4
from .camera_frame import REASON_NONE, CameraFrameLuminaire
from .vp4l import Estimate, _heights, _outputs, _pose, plan_from_row, plan_pose, write_pose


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
