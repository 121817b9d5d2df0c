"""Scores of estimates against a truth: pose errors, NEES, and the chi-square quantile of the gate."""

from __future__ import annotations

import math

import numpy as np

from ..model import rotation as rot
from ..model.pose import Pose


def chi_square_quantile_6(probability: float) -> float:
    """The `probability` quantile of the chi-square law with 6 degrees of freedom, whose upper
    tail is exp(-x/2) (1 + x/2 + x^2/8) in closed form (no SciPy in the package)."""
    return _quantile(lambda x: math.exp(-x / 2) * (1 + x / 2 + x * x / 8), probability)


def chi_square_quantile_3(probability: float) -> float:
    """The same with 3 degrees of freedom, upper tail erfc(sqrt(x/2)) + sqrt(2x/pi) exp(-x/2)."""
    return _quantile(lambda x: math.erfc(math.sqrt(x / 2)) + math.sqrt(2 * x / math.pi) * math.exp(-x / 2), probability)


def _quantile(upper_tail, probability: float) -> float:
    """Where the decreasing `upper_tail` falls to 1 - probability, by bisection."""
    low, high = 0.0, 1000.0
    for _ in range(200):
        middle = 0.5 * (low + high)
        if upper_tail(middle) > 1 - probability:
            low = middle
        else:
            high = middle
    return 0.5 * (low + high)


def pose_errors(estimated: Pose, true: Pose) -> np.ndarray:
    """The error of batch poses `estimated` against `true` in the covariance's parametrisation:
    (N, 6), the world-frame rotation vector (rad) then the position error (m)."""
    omega = rot.to_rotvec(estimated.rotation @ np.swapaxes(true.rotation, -1, -2))
    return np.concatenate((omega, estimated.position - true.position), axis=-1)


def nees(estimated: Pose, covariances: np.ndarray, true: Pose) -> np.ndarray:
    """Normalised estimation error squared of each pose, (N,): e^T covariance^-1 e with e from
    `pose_errors`; chi-square with 6 degrees of freedom when the covariance is honest. NaN where
    a pose or a covariance is NaN."""
    errors = pose_errors(estimated, true)
    valid = np.isfinite(errors).all(axis=1) & np.isfinite(covariances).all(axis=(1, 2))
    out = np.full(errors.shape[0], np.nan)
    solved = np.linalg.solve(covariances[valid], errors[valid][..., None])[..., 0]
    out[valid] = np.einsum("ni,ni->n", errors[valid], solved)
    return out
