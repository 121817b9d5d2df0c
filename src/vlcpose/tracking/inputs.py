"""The tracker's inputs checked: times, one frame's `PoseResult` and IMU readings, sequences of
them; each bad input raises an exception of ours naming the argument."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..checks import as_float_array, finite
from ..errors import NonFiniteError, OptionError, ShapeError
from ..estimation.result import PoseResult
from ..model import rotation as rot

_MEASURING = ("ok", "ambiguous")


@dataclass(frozen=True, eq=False)
class _Frame:
    """One frame's measurements, checked: poses (K, 3, 3) and (K, 3) with their covariances
    (K, 6, 6), K = 0, 1 or 2 (an ambiguous frame's two); gyro (3,) or None; gravity (3,) or None;
    log_weights (K,): the log of the pixels' share of each pose (`_well_weights`); None: equal;
    ends: an ambiguous frame's two poses as the solver gave them, (2, 3, 3), (2, 3) and (2, 6, 6),
    also where they are taken as one measurement (`_one_well`); None for any other frame."""

    rotations: np.ndarray
    positions: np.ndarray
    covariances: np.ndarray
    gyro: np.ndarray | None
    gravity: np.ndarray | None
    doubtful: bool = False
    log_weights: np.ndarray | None = None
    ends: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None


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


def _well_weights(covariances: np.ndarray, likelihood, own: bool) -> np.ndarray:
    """The probabilities (2,) of an ambiguous frame's two wells by the pixels alone: each well's
    likelihood at its minimum times its volume, exp(-C_k / (2 sigma^2)) sqrt(det P_k) (the pixels'
    likelihood integrated over a well taken as a Gaussian of covariance P_k, the Laplace
    approximation), from the result's `alternative_likelihood` (the ratio of the first factors).
    The volumes only when the second covariance is the solver's own (`own`), not a bound; equal
    weights where the result gives no likelihood ratio (a result made elsewhere)."""
    if likelihood is None or not np.isfinite(likelihood) or likelihood <= 0:
        return np.array([0.5, 0.5])
    ratio = float(likelihood)
    if own:
        signs, logs = np.linalg.slogdet(covariances)
        if (signs > 0).all():
            ratio *= math.exp(0.5 * (logs[1] - logs[0]))
    return np.array([1.0, ratio]) / (1.0 + ratio)


def _one_well(
    rotations: np.ndarray, positions: np.ndarray, covariances: np.ndarray, distance: float, weights=(0.5, 0.5)
):
    """An ambiguous frame's two poses, (2, 3, 3), (2, 3) and (2, 6, 6), as one measurement when they
    lie within squared Mahalanobis `distance` of each other at the sum of their covariances: the
    mixture of the two wells at equal weights, its mean (halfway, on the manifold) and its second
    moment about it, (P1 + P2) / 2 + d d^T / 4 with d their difference; (1, ...) each. Farther
    apart they come back as they are (two branches). Why (docs/tracking.md, "Two wells close
    together"): where the two minima of the cost near each other, the cost between them is no
    quadratic bowl and each minimum's first-order covariance is too small (on the tilted panel at
    1.5 px, the nearer pose's NEES mean is 11-16 within 500, 6.5-7.5 beyond), while the mixture's
    moment covers both (3-5). `weights` (2,): the wells' probabilities (`_well_weights`); the
    mixture's mean is then w1 x1 + w2 x2 and its moment w1 P1 + w2 P2 + w1 w2 d d^T."""
    difference = np.concatenate((rot.to_rotvec(rotations[1] @ rotations[0].T), positions[1] - positions[0]))
    if float(difference @ np.linalg.solve(covariances[0] + covariances[1], difference)) > distance:
        return rotations, positions, covariances
    first, second = float(weights[0]), float(weights[1])
    shift = second * difference
    rotation = rot.from_rotvec(shift[:3]) @ rotations[0]
    covariance = first * covariances[0] + second * covariances[1] + first * second * np.outer(difference, difference)
    return rotation[None], (positions[0] + shift[3:])[None], covariance[None]


def _frame(result, gyro, gravity, fallback_covariance, alternative_covariance=None, one_well=0.0) -> _Frame:
    if result is not None and not isinstance(result, PoseResult):
        raise OptionError(f"result must be a vlcpose.PoseResult or None, got {type(result).__name__}")
    if result is not None and result.pose.is_batch:
        raise ShapeError(f"result must be one frame's PoseResult, got a batch of {len(result)}")
    rotations, positions, covariances = np.empty((0, 3, 3)), np.empty((0, 3)), np.empty((0, 6, 6))
    log_weights = np.zeros(0)
    ends = None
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
                # The solver's own, where it gives one (vlcpose.crlb at the second pose).
                alternative_covariance = result.alternative_covariance
            own = alternative_covariance is not None and bool(np.isfinite(alternative_covariance).all())
            if not own:
                alternative_covariance = _alternative_bound(covariance)
            covariances = np.stack([covariance, alternative_covariance][: len(poses)])
            log_weights = np.zeros(1)
            if len(poses) == 2:
                weights = _well_weights(covariances, result.alternative_likelihood, own)
                ends = (rotations, positions, covariances)
                rotations, positions, covariances = _one_well(rotations, positions, covariances, one_well, weights)
                log_weights = np.log(weights) if rotations.shape[0] == 2 else np.zeros(1)
    doubtful = result is not None and result.status != "ok"
    return _Frame(
        rotations,
        positions,
        covariances,
        _unit_or_none(gyro, "gyro", False),
        _unit_or_none(gravity, "gravity", True),
        doubtful,
        log_weights,
        ends,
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
    second: tuple = (None, None, None)
    if results.alternative_covariance is not None:
        second = (
            results.alternative_covariance[k],
            float(np.asarray(results.alternative_reprojection_rms)[k]),
            float(np.asarray(results.alternative_likelihood)[k]),
        )
    return PoseResult._trusted(
        results.pose[k],
        # A batch's: arrays, as np.asarray leaves them.
        float(np.asarray(results.reprojection_rms)[k]),
        bool(np.asarray(results.ok)[k]),
        str(results.status[k]),
        results.method,
        results.points[k],
        covariance,
        alternative,
        *second,
    )
