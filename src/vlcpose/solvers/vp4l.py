"""Sections IV and V: the basic V-P4L algorithm and its height correction V-P4L-DH (Algorithm 1).

Every function works on a batch of N scenes that share one luminaire; arrays carry the batch
on their leading axes and broadcast, so the height search evaluates a grid of candidate camera
heights per scene without a Python loop over scenes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import status
from ..rotation import rot_z
from .camera_frame import CameraFrameLuminaire

# Scenes per block in the height search, so the (scenes, candidates, 4) arrays stay small.
_SEARCH_BLOCK = 1 << 14


@dataclass(frozen=True, eq=False)
class Estimate:
    """A solver's raw output: rotation (N, 3, 3) world_from_camera, position (N, 3), status (N,)."""

    rotation: np.ndarray
    position: np.ndarray
    status: np.ndarray


def tilt_from_third_row(c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eqs. (18) and (30): (phi, theta) from the third row (c1, c2, c3) of Ry(theta) Rx(phi).

    theta = -arcsin(c1) as the paper's first equation; phi = atan2(c2, c3), the ratio of the
    other two, which keeps the quadrant (the paper restricts phi to (-pi/2, pi/2); atan2 also
    covers a camera rolled past 90 degrees). c1 is clipped to [-1, 1] because the LLS estimate
    of eq. (29) is not a unit vector under noise.
    """
    theta = -np.arcsin(np.clip(c[..., 0], -1.0, 1.0))
    phi = np.arctan2(c[..., 1], c[..., 2])
    return phi, theta


def tilt_rows(phi: np.ndarray, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. (20): the rows (a, b, c) of Ry(theta) Rx(phi), each (..., 3)."""
    sp, cp, st, ct = np.sin(phi), np.cos(phi), np.sin(theta), np.cos(theta)
    a = np.stack((ct, st * sp, st * cp), axis=-1)
    b = np.stack((np.zeros_like(cp), cp, -sp), axis=-1)
    c = np.stack((-st, ct * sp, ct * cp), axis=-1)
    return a, b, c


def yaw_and_plan_position(a, b, vertices_camera, vertices_world):
    """Eqs. (21)-(26): the LLS estimate of x = (cos psi, sin psi, t_x, t_y).

    a, b: (..., 3) rows of eq. (20); vertices_camera: (..., 4, 3), broadcasting against them;
    vertices_world: (4, 3). Stacks all four vertices (eq. (26) names one pair, with
    inconsistent indices; the LLS over all four uses all the data). The normal equations of
    this 8 x 4 system have the closed form of a 2D similarity fit, used here. Returns psi
    = atan2(sin, cos) of the estimate, t_x, t_y, each (...,); NaN where the fit is undefined.
    """
    x = np.sum(a[..., None, :] * vertices_camera, axis=-1)
    y = np.sum(b[..., None, :] * vertices_camera, axis=-1)
    xw, yw = vertices_world[:, 0], vertices_world[:, 1]
    x_mean, y_mean = x.mean(axis=-1), y.mean(axis=-1)
    dx, dy = x - x_mean[..., None], y - y_mean[..., None]
    dxw, dyw = xw - xw.mean(), yw - yw.mean()
    spread = np.sum(dx * dx + dy * dy, axis=-1)
    spread = np.where(spread > 0, spread, np.nan)
    cos_psi = np.sum(dx * dxw + dy * dyw, axis=-1) / spread
    sin_psi = np.sum(dx * dyw - dy * dxw, axis=-1) / spread
    t_x = xw.mean() - cos_psi * x_mean + sin_psi * y_mean
    t_y = yw.mean() - sin_psi * x_mean - cos_psi * y_mean
    return np.arctan2(sin_psi, cos_psi), t_x, t_y


def _rotation(psi, a, b, c) -> np.ndarray:
    """Eq. (16): Rz(psi) @ [a; b; c] with the rows of eq. (20) already at hand."""
    return rot_z(psi) @ np.stack((a, b, c), axis=-2)


def basic(frame: CameraFrameLuminaire, vertices_world: np.ndarray, level: bool, camera_height=None) -> Estimate:
    """Section IV, the basic V-P4L for a level luminaire: eqs. (17)-(28).

    Eq. (17) with n_LED^w = (0, 0, 1) makes the camera-frame normal the third row of R_c^w;
    the sign of the vertex order (`frame.chirality`) lets the camera be on either side of the
    luminaire (the paper's case, camera below, has sign +1). t_z comes from eq. (28), or from
    `camera_height` where given (Algorithm 1, line 15). A luminaire that is not `level` is
    still solved (the paper does so in Fig. 3) but its status says "not-level".
    """
    up = np.sign(_order_normal(vertices_world)[2]) or 1.0
    c = frame.normal_camera * (frame.chirality * up)[:, None]
    phi, theta = tilt_from_third_row(c)
    a, b, c_row = tilt_rows(phi, theta)
    psi, t_x, t_y = yaw_and_plan_position(a, b, frame.vertices_camera, vertices_world)
    if camera_height is None:
        heights = np.sum(c_row[:, None, :] * frame.vertices_camera, axis=-1)
        t_z = np.mean(vertices_world[:, 2] - heights, axis=-1)
    else:
        t_z = np.broadcast_to(camera_height, t_x.shape).astype(float)
    codes = np.full(t_x.shape, status.OK if level else status.NOT_LEVEL, dtype=np.int8)
    return Estimate(_rotation(psi, a, b, c_row), np.stack((t_x, t_y, t_z), axis=-1), codes)


def height_coefficients(vertices_camera: np.ndarray, vertices_world: np.ndarray):
    """Eq. (29) as c(t_z) = g - t_z h: the LLS solution of c . P_i^c = z_i^w - t_z is linear in t_z.

    vertices_camera: (N, 4, 3). Returns g, h, each (N, 3): the normal equations
    (sum P P^T) c = sum P (z - t_z), solved by the adjugate of the 3 x 3 matrix.
    """
    p = vertices_camera
    m = np.einsum("nik,nil->nkl", p, p)
    rows = m[:, 0], m[:, 1], m[:, 2]
    adjugate = np.stack((np.cross(rows[1], rows[2]), np.cross(rows[2], rows[0]), np.cross(rows[0], rows[1])), axis=-1)
    det = np.einsum("nk,nk->n", rows[0], adjugate[:, :, 0])
    det = np.where(np.abs(det) > 0, det, np.nan)
    inverse = adjugate / det[:, None, None]
    g = np.einsum("nkl,nl->nk", inverse, np.einsum("nik,i->nk", p, vertices_world[:, 2]))
    h = np.einsum("nkl,nl->nk", inverse, p.sum(axis=1))
    return g, h


def _plan_solution(g, h, t_z, vertices_camera, vertices_world):
    """Eq. (30) then (20)-(26) at candidate heights t_z (N, ...) broadcasting with g, h (N, ..., 3)."""
    c = g - t_z[..., None] * h
    phi, theta = tilt_from_third_row(c)
    a, b, c_row = tilt_rows(phi, theta)
    psi, t_x, t_y = yaw_and_plan_position(a, b, vertices_camera, vertices_world)
    return phi, theta, psi, a, b, c_row, t_x, t_y


def dh_plan(frame: CameraFrameLuminaire, vertices_world: np.ndarray, camera_height) -> Estimate:
    """Section V-A, V-P4L-DH 2D localisation with the camera height t_z known: eqs. (29)-(30), (20)-(26).

    camera_height: scalar or (N,), metres.
    """
    g, h = height_coefficients(frame.vertices_camera, vertices_world)
    t_z = np.broadcast_to(np.asarray(camera_height, dtype=float), g.shape[:1])
    phi, theta, psi, a, b, c_row, t_x, t_y = _plan_solution(g, h, t_z, frame.vertices_camera, vertices_world)
    codes = np.full(t_z.shape, status.OK, dtype=np.int8)
    return Estimate(_rotation(psi, a, b, c_row), np.stack((t_x, t_y, t_z), axis=-1), codes)


def normal_mismatch(frame: CameraFrameLuminaire, g, h, t_z, vertices_world) -> np.ndarray:
    """Eqs. (31)-(33): Delta G(t_z) = |n_LED^w - R_c^w(t_z) n_LED^c| at candidates t_z (N, G).

    n_LED^w (eq. (32)) is taken as the unit normal on the camera's side of the vertex order, so
    it is the one R_c^w maps n_LED^c to (eq. (32) leaves its length and sign to the order).
    """
    normal_world = _order_normal(vertices_world)[None, :] * frame.chirality[:, None]
    n = frame.normal_camera[:, None, :]
    _, _, psi, a, b, c_row, _, _ = _plan_solution(
        g[:, None, :], h[:, None, :], t_z, frame.vertices_camera[:, None], vertices_world
    )
    tilted = np.stack((np.sum(a * n, -1), np.sum(b * n, -1), np.sum(c_row * n, -1)), axis=-1)
    cos, sin = np.cos(psi), np.sin(psi)
    estimated = np.stack(
        (cos * tilted[..., 0] - sin * tilted[..., 1], sin * tilted[..., 0] + cos * tilted[..., 1], tilted[..., 2]),
        axis=-1,
    )
    mismatch = np.linalg.norm(normal_world[:, None, :] - estimated, axis=-1)
    return np.where(np.isfinite(mismatch), mismatch, np.inf)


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


def dh_search(frame: CameraFrameLuminaire, vertices_world: np.ndarray, room_height: float, steps) -> Estimate:
    """Section V-B, V-P4L-DH 3D localisation: the K-step segmentation search of eqs. (31)-(36).

    Minimises Delta G over t_z in [0, room_height] on the grid of step steps[0], then on each
    finer step inside the previous best's neighbourhood (eq. (36)), and returns the 2D solution
    at the best t_z (Algorithm 1, line 29). A best t_z at an end of the last step's candidates
    means the search did not bracket a minimum: status "search-edge".
    """
    g, h = height_coefficients(frame.vertices_camera, vertices_world)
    grid, offsets = search_grids(room_height, steps)
    n = g.shape[0]
    best = np.empty(n)
    at_edge = np.zeros(n, dtype=bool)
    for start in range(0, n, _SEARCH_BLOCK):
        block = slice(start, min(start + _SEARCH_BLOCK, n))
        sub = _block(frame, block)
        candidates = np.broadcast_to(grid, (block.stop - block.start, grid.size))
        for level in range(len(steps)):
            if level:
                candidates = best_block[:, None] + offsets[level - 1][None, :]
            mismatch = normal_mismatch(sub, g[block], h[block], candidates, vertices_world)
            index = np.argmin(mismatch, axis=1)
            best_block = np.take_along_axis(candidates, index[:, None], axis=1)[:, 0]
        best[block] = best_block
        at_edge[block] = (index == 0) | (index == candidates.shape[1] - 1)
    estimate = dh_plan(frame, vertices_world, best)
    codes = np.where(at_edge, status.SEARCH_EDGE, estimate.status).astype(np.int8)
    return Estimate(estimate.rotation, estimate.position, codes)


def _block(frame: CameraFrameLuminaire, block: slice) -> CameraFrameLuminaire:
    return CameraFrameLuminaire(
        frame.normal_camera[block], frame.vertices_camera[block], frame.chirality[block], frame.reason[block]
    )


def _order_normal(vertices_world: np.ndarray) -> np.ndarray:
    n = np.cross(vertices_world[2] - vertices_world[0], vertices_world[3] - vertices_world[1])
    return n / np.linalg.norm(n)
