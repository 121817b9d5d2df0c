"""The Cramer-Rao lower bounds of the pose, every one of them here: of a luminaire's four vertex
pixels (`crlb`, compiled), of K known points seen or not (`crlb_points`), and of K points each
with its own pixel sigma (`point_crlb`).

Parametrisation (docs/conventions.md, "Uncertainty"): a rotation perturbation omega in the world
frame, radians, with rotation = exp([omega]x) rotation_true, then the camera position in the
world, metres. With independent Gaussian pixel noise of standard deviation sigma on each
coordinate, the Fisher information is J^T J / sigma^2 where J (8, 6) is the Jacobian of the
eight projected coordinates, and the bound is its inverse. With a gravity prior of standard
deviation sigma_g (radians, per axis across the direction: `solvers/optim/refinement.py`), its
information J_g^T J_g / sigma_g^2 adds to it, J_g the Jacobian (2, 6) of the direction's angle.

`crlb` is compiled. A point set (the corners of several luminaires, some unseen) needs the same
expression over any number of points: `crlb_points`, in NumPy, since it serves the benchmarks
and the tests, never a per-frame loop. Its Jacobian is analytic for the pinhole; a distorted
camera is differentiated through `Camera.project` by central differences, whose error (about
1e-9 relative at the step used) is far below what a bound is read to.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..checks import as_float_array, gravity_sigma_of, positive_scalar
from ..errors import CameraError, LuminaireError, PoseError, ShapeError
from ..model.camera import Camera
from ..model.luminaire import Luminaire
from ..model.pose import Pose
from ..solvers.optim.normal_equations import inverse_normal, normal_matrix
from ..solvers.optim.residuals import PRIOR_ROWS, evaluate, evaluate_prior
from .weighted import _weighted, _weights, point_sigmas


@njit(cache=True)
def _crlb_batch(rotation, position, vertices_world, fx, fy, cx, cy, d, distorted, sigma, weight, out):
    """The bound of each pose; `weight` = sigma_px / sigma_g of the gravity prior, 0 for none."""
    jacobian, residual = np.empty((8 + PRIOR_ROWS, 6)), np.empty(8 + PRIOR_ROWS)
    hessian, gradient = np.empty((6, 6)), np.empty(6)
    anywhere = np.zeros((4, 2))
    for n in range(rotation.shape[0]):
        _, front = evaluate(
            rotation[n], position[n], vertices_world, anywhere, fx, fy, cx, cy, d, distorted, jacobian, residual
        )
        # The prior's rows at the true down direction, R^T (0, 0, -1): its Jacobian there.
        down = (-rotation[n, 2, 0], -rotation[n, 2, 1], -rotation[n, 2, 2], weight)
        evaluate_prior(rotation[n], down, jacobian, residual, 8)
        normal_matrix(jacobian, residual, hessian, gradient)
        if not front or not inverse_normal(hessian, sigma * sigma, out[n]):
            out[n] = np.nan


def crlb(camera: Camera, luminaire: Luminaire, pose: Pose, sigma_px, gravity_sigma=None) -> np.ndarray:
    """The Cramer-Rao bound sigma^2 (J^T J)^-1 on the covariance of (omega, position).

    pose: the true `Pose`, one or a batch of N. sigma_px: pixel noise standard deviation per
    coordinate. gravity_sigma: radians, the standard deviation of a gravity prior (`solve`'s
    `gravity_sigma=`): the bound of the maximum a posteriori pose with it. Returns (6, 6) or
    (N, 6, 6); NaN where a vertex is behind the camera or the pose is unobservable. The position RMS bound
    is `sqrt(trace(bound[..., 3:, 3:]))`.

    Examples
    --------
    >>> import numpy as np
    >>> import vlcpose
    >>> camera = vlcpose.Camera(fx=800, fy=800, cx=320, cy=240, width=640, height=480)
    >>> luminaire = vlcpose.Luminaire.rectangle(1.2, 0.4, center=(2.5, 2.5, 3.0))
    >>> points = np.array([[378.77, 74.18], [267.69, 74.34], [246.43, 414.35], [368.86, 419.65]])
    >>> pose = vlcpose.solve(points, camera, luminaire, sigma_px=0.5).pose
    >>> bound = vlcpose.crlb(camera, luminaire, pose, 0.5)  # (6, 6): rotation (rad), then position (m)
    >>> np.round(100 * np.sqrt(np.diag(bound)[3:]), 1).tolist()
    [3.3, 3.8, 1.6]
    """
    if not isinstance(camera, Camera):
        raise CameraError(f"camera must be a vlcpose.Camera, got {type(camera).__name__}")
    if not isinstance(luminaire, Luminaire):
        raise LuminaireError(f"luminaire must be a vlcpose.Luminaire, got {type(luminaire).__name__}")
    if not isinstance(pose, Pose):
        raise PoseError(f"pose must be a vlcpose.Pose, got {type(pose).__name__}")
    sigma = positive_scalar(sigma_px, "sigma_px")
    weight = 0.0 if gravity_sigma is None else sigma / gravity_sigma_of(gravity_sigma)
    rotation = np.ascontiguousarray(pose.rotation.reshape(-1, 3, 3))
    position = np.ascontiguousarray(pose.position.reshape(-1, 3))
    out = np.empty((rotation.shape[0], 6, 6))
    _crlb_batch(
        rotation,
        position,
        luminaire.vertices_world,
        camera.fx,
        camera.fy,
        camera.cx,
        camera.cy,
        camera.coefficients,
        camera.dist is not None,
        sigma,
        weight,
        out,
    )
    return out if pose.is_batch else out[0]


def position_rms(covariance: np.ndarray) -> np.ndarray:
    """sqrt(trace) of the position block of (..., 6, 6) covariances: metres."""
    return np.sqrt(np.trace(covariance[..., 3:, 3:], axis1=-2, axis2=-1))


def rotation_rms(covariance: np.ndarray) -> np.ndarray:
    """sqrt(trace) of the rotation block of (..., 6, 6) covariances: radians."""
    return np.sqrt(np.trace(covariance[..., :3, :3], axis1=-2, axis2=-1))


_STEP = 1e-6  # radians and metres: the central-difference step for a distorted camera


def _skew(a: np.ndarray) -> np.ndarray:
    """[a]x for a (..., 3): (..., 3, 3)."""
    out = np.zeros(a.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2], out[..., 1, 2] = -a[..., 2], a[..., 1], -a[..., 0]
    out[..., 1, 0], out[..., 2, 0], out[..., 2, 1] = a[..., 2], -a[..., 1], a[..., 0]
    return out


def _project(camera: Camera, rotation, position, world) -> np.ndarray:
    """Pixels (N, K, 2) of world (N, K, 3) seen from world_from_camera (N, 3, 3), centres (N, 3)."""
    camera_points = np.einsum("nji,nkj->nki", rotation, world - position[:, None, :])
    return camera.project(camera_points)


def _rotated(omega: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """exp([omega]x) @ rotation for one small omega (3,) and rotations (N, 3, 3) (Rodrigues)."""
    angle = np.linalg.norm(omega)
    k = _skew(omega / angle)
    turn = np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)
    return turn @ rotation


def point_jacobian(camera: Camera, pose: Pose, world_points) -> np.ndarray:
    """(N, K, 2, 6): d(pixel) / d(omega, position) of each world point (K, 3) at each pose."""
    rotation = pose.rotation.reshape(-1, 3, 3)
    position = pose.position.reshape(-1, 3)
    world = np.broadcast_to(world_points, (rotation.shape[0],) + world_points.shape)
    if camera.dist is not None:
        columns = []
        for j in range(6):
            step = np.zeros(6)
            step[j] = _STEP
            moved = []
            for sign in (1.0, -1.0):
                r = _rotated(sign * step[:3], rotation) if j < 3 else rotation
                moved.append(_project(camera, r, position + sign * step[3:], world))
            columns.append((moved[0] - moved[1]) / (2 * _STEP))
        return np.stack(columns, axis=-1)
    relative = world - position[:, None, :]
    pc = np.einsum("nji,nkj->nki", rotation, relative)
    # Pc = R^T (Pw - p); with R = exp([w]x) R0: dPc/dw = R0^T [Pw - p]x, dPc/dp = -R0^T.
    rt = np.swapaxes(rotation, -1, -2)[:, None]
    d_omega = rt @ _skew(relative)
    d_position = -np.broadcast_to(rt, d_omega.shape)
    x, y, z = pc[..., 0], pc[..., 1], pc[..., 2]
    projection = np.zeros(pc.shape[:-1] + (2, 3))
    projection[..., 0, 0], projection[..., 0, 2] = camera.fx / z, -camera.fx * x / z**2
    projection[..., 1, 1], projection[..., 1, 2] = camera.fy / z, -camera.fy * y / z**2
    return np.concatenate((projection @ d_omega, projection @ d_position), axis=-1)


def crlb_points(camera: Camera, world_points, pose: Pose, sigma_px, seen=None) -> np.ndarray:
    """The bound sigma^2 (J^T J)^-1 on the covariance of (omega, position) from points.

    world_points: (K, 3) metres; pose: the true `Pose`, one or a batch of N; seen: (K,) or
    (N, K) bools, the points that are measured (default all). Returns (6, 6) or (N, 6, 6); NaN
    where a seen point is behind the camera or the seen points do not fix the pose.
    """
    if not isinstance(camera, Camera):
        raise CameraError(f"camera must be a vlcpose.Camera, got {type(camera).__name__}")
    if not isinstance(pose, Pose):
        raise PoseError(f"pose must be a vlcpose.Pose, got {type(pose).__name__}")
    world = as_float_array(world_points, "world_points")
    if world.ndim != 2 or world.shape[1] != 3:
        raise ShapeError(f"world_points must have shape (K, 3), got {world.shape}")
    sigma = positive_scalar(sigma_px, "sigma_px")
    count = pose.rotation.reshape(-1, 3, 3).shape[0]
    mask = np.ones((count, world.shape[0]), bool) if seen is None else np.asarray(seen, bool)
    if mask.shape not in ((world.shape[0],), (count, world.shape[0])):
        raise ShapeError(f"seen must have shape ({world.shape[0]},) or ({count}, {world.shape[0]}), got {mask.shape}")
    mask = np.broadcast_to(mask, (count, world.shape[0]))
    jacobian = point_jacobian(camera, pose, world)
    relative = world[None] - pose.position.reshape(-1, 3)[:, None, :]
    # A point's depth along the optical axis (the camera's third column in the world).
    depth = np.einsum("nkj,nj->nk", relative, pose.rotation.reshape(-1, 3, 3)[:, :, 2])
    jacobian = np.where(mask[..., None, None], jacobian, 0.0).reshape(count, -1, 6)
    information = np.swapaxes(jacobian, -1, -2) @ jacobian
    out = np.full((count, 6, 6), np.nan)
    for n in range(count):
        if np.any(mask[n] & ~(depth[n] > 0)) or np.linalg.cond(information[n]) > 1e14:
            continue
        out[n] = sigma * sigma * np.linalg.inv(information[n])
    return out if pose.is_batch else out[0]


def point_crlb(camera, world_points, pose, sigma_px) -> np.ndarray:
    """The Cramer-Rao bound (J^T W J)^-1 on the covariance of (omega, position) for K known
    points seen from the true `pose` (one `Pose`), W = diag(1 / sigma_i^2): sigma_px one number
    or (K,). The points' counterpart of `crlb`, as `solve_points` weighs them; NaN where a point is behind the
    camera."""
    world = np.ascontiguousarray(world_points, dtype=float)
    sigmas = point_sigmas(sigma_px, world.shape[0])
    sigmas = np.full(world.shape[0], float(sigma_px)) if sigmas is None else sigmas
    weights = _weights(sigmas)
    jacobian, residual = np.empty((weights.size, 6)), np.empty(weights.size)
    anywhere = np.zeros((world.shape[0], 2))
    _, front = _weighted(
        np.ascontiguousarray(pose.rotation, dtype=float),
        np.array(pose.position, dtype=float),
        world,
        anywhere,
        camera,
        weights,
        jacobian,
        residual,
    )
    if not front:
        return np.full((6, 6), np.nan)
    return np.linalg.inv(jacobian.T @ jacobian)
