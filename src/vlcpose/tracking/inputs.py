"""The tracker's inputs checked: times, one frame's `PoseResult` and IMU readings, sequences of
them; each bad input raises an exception of ours naming the argument."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..checks import as_float_array, finite
from ..errors import NonFiniteError, OptionError, ShapeError
from ..estimation.result import PoseResult

_MEASURING = ("ok", "ambiguous")


@dataclass(frozen=True, eq=False)
class _Frame:
    """One frame's measurements, checked: poses (K, 3, 3) and (K, 3) with their covariances
    (K, 6, 6), K = 0, 1 or 2 (an ambiguous frame's two); gyro (3,) or None; gravity (3,) or None."""

    rotations: np.ndarray
    positions: np.ndarray
    covariances: np.ndarray
    gyro: np.ndarray | None
    gravity: np.ndarray | None
    doubtful: bool = False


def _time(time, previous: float | None) -> float:
    try:
        value = float(time)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"time must be a number of seconds, got {time!r}") from exc
    if not math.isfinite(value):
        raise NonFiniteError(f"time must be finite, got {time!r}")
    if previous is not None and value < previous:
        raise OptionError(f"time must not go back: {value!r} s after {previous!r} s")
    return value


def _covariance(value, name: str) -> np.ndarray:
    matrix = finite(as_float_array(value, name), name)
    if matrix.shape != (6, 6):
        raise ShapeError(f"{name} must have shape (6, 6), got {matrix.shape}")
    if not np.allclose(matrix, matrix.T, rtol=1e-9, atol=1e-15) or np.any(np.linalg.eigvalsh(matrix) <= 0):
        raise OptionError(f"{name} must be symmetric positive definite")
    return matrix


def _unit_or_none(value, name: str, normalise: bool):
    """(3,) finite, or None (also for a NaN reading: that sensor has no sample this frame)."""
    if value is None:
        return None
    vector = as_float_array(value, name)
    if vector.shape != (3,):
        raise ShapeError(f"{name} must have shape (3,), got {vector.shape}")
    if np.isnan(vector).all():
        return None
    finite(vector, name)
    if normalise:
        norm = float(np.linalg.norm(vector))
        if norm == 0:
            raise OptionError(f"{name} must be a non-zero vector")
        vector = vector / norm
    return vector


def _alternative_bound(covariance: np.ndarray) -> np.ndarray:
    """A covariance for an ambiguous frame's second pose when the caller gives none of its own:
    `PoseResult.covariance` is the first pose's, whose error ellipsoid the second pose's does not
    share (they differ in orientation, not much in size: at 1.5 px on the tilted panel of
    docs/tracking.md, its own first-order covariance's trace is 1.0-1.9 times the first's). Any
    covariance C is at most 2 diag(C_rotation, C_position) (the cross terms bounded), and each
    block at most its largest eigenvalue times the identity; twice that again covers the size:
    (6, 6), isotropic in rotation and in position."""
    rotation = np.linalg.eigvalsh(covariance[:3, :3])[-1]
    position = np.linalg.eigvalsh(covariance[3:, 3:])[-1]
    return np.diag([4 * rotation] * 3 + [4 * position] * 3)


def _frame(result, gyro, gravity, fallback_covariance, alternative_covariance=None) -> _Frame:
    if result is not None and not isinstance(result, PoseResult):
        raise OptionError(f"result must be a vlcpose.PoseResult or None, got {type(result).__name__}")
    if result is not None and result.pose.is_batch:
        raise ShapeError(f"result must be one frame's PoseResult, got a batch of {len(result)}")
    rotations, positions, covariances = np.empty((0, 3, 3)), np.empty((0, 3)), np.empty((0, 6, 6))
    if result is not None and result.status in _MEASURING and np.isfinite(result.pose.position).all():
        covariance = result.covariance if result.covariance is not None else fallback_covariance
        if covariance is None:
            raise OptionError(
                'result carries no covariance (a method other than "ml"): give the Tracker a pose_covariance'
            )
        poses = [result.pose]
        alternative = result.alternative
        if result.status == "ambiguous" and alternative is not None and np.isfinite(alternative.position).all():
            poses.append(alternative)
        if np.isfinite(covariance).all():
            rotations = np.stack([p.rotation for p in poses])
            positions = np.stack([p.position for p in poses])
            if alternative_covariance is None or not np.isfinite(alternative_covariance).all():
                alternative_covariance = _alternative_bound(covariance)
            covariances = np.stack([covariance, alternative_covariance][: len(poses)])
    doubtful = result is not None and result.status != "ok"
    return _Frame(
        rotations,
        positions,
        covariances,
        _unit_or_none(gyro, "gyro", False),
        _unit_or_none(gravity, "gravity", True),
        doubtful,
    )


def _sequence(value, name: str, count: int):
    """(T, 3) readings or None; a NaN row is a frame without that reading."""
    if value is None:
        return [None] * count
    array = as_float_array(value, name)
    if array.shape != (count, 3):
        raise ShapeError(f"{name} must have shape ({count}, 3) for {count} frames, got {array.shape}")
    return list(array)


def _covariances_or_none(value, name: str, count: int):
    """(T, 6, 6) covariances or None; a NaN one is a frame without it."""
    if value is None:
        return [None] * count
    array = as_float_array(value, name)
    if array.shape != (count, 6, 6):
        raise ShapeError(f"{name} must have shape ({count}, 6, 6) for {count} frames, got {array.shape}")
    return list(array)


def _mask(measured, count: int) -> np.ndarray:
    if measured is None:
        return np.ones(count, dtype=bool)
    mask = np.asarray(measured)
    if mask.dtype != bool or mask.shape != (count,):
        raise ShapeError(
            f"measured must be a boolean array of shape ({count},) for {count} frames, got {mask.dtype} {mask.shape}"
        )
    return mask


def _frame_result(results: PoseResult, k: int) -> PoseResult:
    alternative = results.alternative[k] if results.alternative is not None else None
    covariance = results.covariance[k] if results.covariance is not None else None
    return PoseResult._trusted(
        results.pose[k],
        float(results.reprojection_rms[k]),
        bool(results.ok[k]),
        str(results.status[k]),
        results.method,
        results.points[k],
        covariance,
        alternative,
    )
