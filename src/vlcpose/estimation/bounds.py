"""The Cramer-Rao lower bound of the pose from the four vertex pixels.

Parametrisation (docs/conventions.md, "Uncertainty"): a rotation perturbation omega in the world
frame, radians, with rotation = exp([omega]x) rotation_true, then the camera position in the
world, metres. With independent Gaussian pixel noise of standard deviation sigma on each
coordinate, the Fisher information is J^T J / sigma^2 where J (8, 6) is the Jacobian of the
eight projected coordinates, and the bound is its inverse. With a gravity prior of standard
deviation sigma_g (radians, per axis across the direction: `solvers/refinement.py`), its
information J_g^T J_g / sigma_g^2 adds to it, J_g the Jacobian (2, 6) of the direction's angle.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..checks import gravity_sigma_of, positive_scalar
from ..errors import CameraError, LuminaireError, PoseError
from ..model.camera import Camera
from ..model.luminaire import Luminaire
from ..model.pose import Pose
from ..solvers.optim.normal_equations import inverse_normal, normal_matrix
from ..solvers.optim.residuals import PRIOR_ROWS, evaluate, evaluate_prior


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
