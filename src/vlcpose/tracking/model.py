"""The filter's model: the constant-velocity prediction on the pose, its process noise, the pose,
gyroscope and gravity measurements and the Kalman update (docs/tracking.md, "The model")."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from ..model import rotation as rot
from .state import _ANGULAR, _OMEGA, _POSE, _POSITION, _VELOCITY, Motion

_DOWN = np.array([0.0, 0.0, -1.0])


def _rotation_jacobian(rotvec: np.ndarray) -> np.ndarray:
    """The left Jacobian of SO(3) at `rotvec` (3,): exp([rotvec + d]x) = exp([J d]x) exp([rotvec]x)
    to first order in d."""
    angle = float(np.linalg.norm(rotvec))
    k = rot.cross_matrix(rotvec)
    if angle < 1e-6:
        return np.eye(3) + 0.5 * k + k @ k / 6.0
    return np.eye(3) + (1 - math.cos(angle)) / angle**2 * k + (angle - math.sin(angle)) / angle**3 * (k @ k)


def _transition(motion: Motion, dt: float) -> np.ndarray:
    """The error state's transition over `dt` seconds, (12, 12)."""
    turn = motion.angular_velocity * dt
    transition = np.eye(12)
    transition[_OMEGA, _OMEGA] = rot.from_rotvec(turn)
    transition[_OMEGA, _ANGULAR] = dt * _rotation_jacobian(turn)
    transition[_POSITION, _VELOCITY] = dt * np.eye(3)
    return transition


@functools.lru_cache(maxsize=64)
def _process_noise(dt: float, angular_density: float, linear_density: float) -> np.ndarray:
    """White angular and linear acceleration integrated over `dt` into (pose, velocity), (12, 12),
    read-only (cached: frames mostly come at one rate)."""
    # In the (pose, rate) order of each of the two groups: rotation with angular velocity,
    # position with velocity; the error state interleaves the groups as (pose, pose, rate, rate).
    block = np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
    densities = np.diag([angular_density, linear_density])
    noise = np.kron(block, np.kron(densities, np.eye(3)))
    noise.setflags(write=False)
    return noise


def _symmetric(matrix: np.ndarray) -> np.ndarray:
    return 0.5 * (matrix + matrix.T)


def _predict(motion: Motion, dt: float, noise: np.ndarray) -> tuple[Motion, np.ndarray]:
    """The motion `dt` seconds on, and the transition used (for the smoother)."""
    transition = _transition(motion, dt)
    covariance = _symmetric(transition @ motion.covariance @ transition.T + noise)
    moved = Motion(
        rot.from_rotvec(motion.angular_velocity * dt) @ motion.rotation,
        motion.position + motion.velocity * dt,
        motion.angular_velocity,
        motion.velocity,
        covariance,
    )
    return moved, transition


def _inject(motion: Motion, error: np.ndarray, covariance: np.ndarray) -> Motion:
    """The motion corrected by the error-state estimate `error` (12,)."""
    return Motion(
        rot.from_rotvec(error[_OMEGA]) @ motion.rotation,
        motion.position + error[_POSITION],
        motion.angular_velocity + error[_ANGULAR],
        motion.velocity + error[_VELOCITY],
        covariance,
    )


@dataclass(frozen=True, eq=False)
class _Innovation:
    """A linearised measurement of a motion: residual (m,), jacobian (m, 12), noise (m, m); the
    innovation covariance, its normalised square and the log likelihood."""

    residual: np.ndarray
    jacobian: np.ndarray
    noise: np.ndarray
    covariance: np.ndarray = field(init=False)
    normalised_square: float = field(init=False)
    log_likelihood: float = field(init=False)

    def with_prior(self, prior: np.ndarray) -> _Innovation:
        covariance = _symmetric(self.jacobian @ prior @ self.jacobian.T + self.noise)
        solved = np.linalg.solve(covariance, self.residual)
        square = float(self.residual @ solved)
        _, log_det = np.linalg.slogdet(2 * np.pi * covariance)
        object.__setattr__(self, "covariance", covariance)
        object.__setattr__(self, "normalised_square", square)
        object.__setattr__(self, "log_likelihood", -0.5 * (square + log_det))
        return self


def _pose_innovation(motion: Motion, rotation: np.ndarray, position: np.ndarray, noise: np.ndarray) -> _Innovation:
    residual = np.concatenate((rot.to_rotvec(rotation @ motion.rotation.T), position - motion.position))
    jacobian = np.zeros((6, 12))
    jacobian[:, _POSE] = np.eye(6)
    return _Innovation(residual, jacobian, noise).with_prior(motion.covariance)


def _heavy_tailed(
    innovation: _Innovation, motion: Motion, rotation: np.ndarray, position: np.ndarray, noise: np.ndarray, dof: float
) -> _Innovation:
    """The pose's innovation at the Student t's covariance given its normalised square r,
    (dof + r) / (dof + 6) times `noise`, where r exceeds its 6 degrees of freedom: the frames'
    errors have heavier tails than a Gaussian (docs/tracking.md, "Heavy tails"), and a pose far
    from where the motion puts it is likelier one of them. Never tighter than the solver's
    covariance, a Cramer-Rao bound (`TrackerOptions.pose_dof`)."""
    square = innovation.normalised_square
    if square <= 6.0 or math.isinf(dof):
        return innovation
    return _pose_innovation(motion, rotation, position, (dof + square) / (dof + 6.0) * noise)


def _rotation_square(motion: Motion, rotation: np.ndarray, noise: np.ndarray) -> float:
    """The squared Mahalanobis distance of `rotation` from `motion`'s on the rotation alone (3
    degrees of freedom), the pose's rotation covariance the first block of `noise` (6, 6)."""
    residual = rot.to_rotvec(rotation @ motion.rotation.T)
    spread = motion.covariance[_OMEGA, _OMEGA] + noise[_OMEGA, _OMEGA]
    return float(residual @ np.linalg.solve(spread, residual))


def _gyro_innovation(motion: Motion, rate_camera: np.ndarray, sigma: float) -> _Innovation:
    """The gyroscope reads rotation.T @ angular_velocity (camera frame)."""
    camera_from_world = motion.rotation.T
    jacobian = np.zeros((3, 12))
    jacobian[:, _OMEGA] = camera_from_world @ rot.cross_matrix(motion.angular_velocity)
    jacobian[:, _ANGULAR] = camera_from_world
    residual = rate_camera - camera_from_world @ motion.angular_velocity
    return _Innovation(residual, jacobian, sigma**2 * np.eye(3)).with_prior(motion.covariance)


def _gravity_innovation(motion: Motion, down_camera: np.ndarray, sigma: float) -> _Innovation:
    """Gravity reads rotation.T @ (0, 0, -1); only its two directions across the predicted one
    carry information (the reading is a unit vector)."""
    predicted = motion.rotation.T @ _DOWN
    helper = np.eye(3)[np.argmin(np.abs(predicted))]
    across = np.cross(predicted, helper)
    across /= np.linalg.norm(across)
    basis = np.stack((across, np.cross(predicted, across)))
    jacobian = np.zeros((2, 12))
    jacobian[:, _OMEGA] = basis @ motion.rotation.T @ rot.cross_matrix(_DOWN)
    return _Innovation(basis @ (down_camera - predicted), jacobian, sigma**2 * np.eye(2)).with_prior(motion.covariance)


def _corrected(motion: Motion, innovation: _Innovation) -> Motion:
    """The Kalman update, Joseph's form (it keeps the covariance symmetric positive definite)."""
    gain = np.linalg.solve(innovation.covariance, innovation.jacobian @ motion.covariance).T
    keep = np.eye(12) - gain @ innovation.jacobian
    covariance = _symmetric(keep @ motion.covariance @ keep.T + gain @ innovation.noise @ gain.T)
    return _inject(motion, gain @ innovation.residual, covariance)
