"""The tracker's values: one hypothesis's motion, the bank between frames, one frame's estimate (and how a
bank makes it: the likeliest hypothesis's pose, the covariance over them all) and a
whole recording's (docs/tracking.md)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..estimation.result import ROS_ORDER as _ROS_ORDER
from ..model import rotation as rot
from ..model.pose import Pose
from ..status import MEANINGS, TRACK

# Error-state layout: (omega, position, angular velocity, velocity), three numbers each.
_POSE, _RATE = slice(0, 6), slice(6, 12)
_OMEGA, _POSITION, _ANGULAR, _VELOCITY = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12)

# A track's statuses and their meanings, from the one vocabulary (`vlcpose.status`).
STATUSES = {status: MEANINGS[status] for status in TRACK}


@dataclass(frozen=True, eq=False)
class Motion:
    """One hypothesis's estimate: rotation (3, 3) world_from_camera; position (3,) m;
    angular_velocity (3,) rad/s in the world frame; velocity (3,) m/s; covariance (12, 12) of the
    error (omega, position, angular velocity, velocity)."""

    rotation: np.ndarray
    position: np.ndarray
    angular_velocity: np.ndarray
    velocity: np.ndarray
    covariance: np.ndarray


@dataclass(frozen=True, eq=False)
class Hypothesis:
    """A `Motion`, its log weight (the log of its probability among the hypotheses alive: the
    likelihood of all it took in, poses, IMU and outliers, normalised over the bank) and what it
    did with the last frame (`took`: "tracked", "rejected", "predicted" or "started"); born: the
    time (s) it started from a frame's pose (-inf: at the filter's start)."""

    motion: Motion
    log_weight: float
    took: str = "tracked"
    born: float = -math.inf


@dataclass(frozen=True, eq=False)
class TrackState:
    """The tracker between frames: time (s) of the last frame, None before the first; the live
    hypotheses, likeliest first (empty before the first pose); rejected_since: the time of the
    first of the current run of rejected poses, None when the last pose was taken in; doubting:
    whether the track has lost its confidence on an ambiguous frame it could not place (both of
    its poses inside the likeliest hypothesis's gate, or one valley's two ends) and taken in
    fewer than `TrackerOptions.doubt_ok_frames` "ok" frames since; confirmed: how many it has
    (docs/tracking.md, "The bank of hypotheses", item 5)."""

    time: float | None = None
    hypotheses: tuple[Hypothesis, ...] = ()
    rejected_since: float | None = None
    doubting: bool = False
    confirmed: int = 0


@dataclass(frozen=True, eq=False)
class TrackedPose:
    """One frame's estimate, as `Tracker.update` returns it.

    Attributes
    ----------
    pose : Pose
        Single pose, the likeliest hypothesis's (NaN while "waiting").
    covariance : (6, 6) array
        Over (omega, position), as `PoseResult.covariance`; taken about `pose` over every
        hypothesis, each at its probability (the spread between them counts), so that it is
        honest while they disagree.
    angular_velocity, velocity : (3,) arrays
        rad/s and m/s, world frame.
    status : str
        A key of `vlcpose.tracking.STATUSES` ("tracked", "ambiguous", "rejected", "predicted",
        "lost", "restarted", "waiting").
    hypotheses : int
        How many are alive.
    probability : float
        The likeliest hypothesis's (1 with one alive, NaN while waiting).
    alternative : Pose
        Single pose, the next likeliest hypothesis's (NaN with one alive).

    Examples
    --------
    >>> import numpy as np
    >>> import vlcpose
    >>> camera = vlcpose.Camera(fx=800, fy=800, cx=320, cy=240, width=640, height=480)
    >>> luminaire = vlcpose.Luminaire.rectangle(1.2, 0.4, center=(2.5, 2.5, 3.0))
    >>> points = np.array([[378.77, 74.18], [267.69, 74.34], [246.43, 414.35], [368.86, 419.65]])
    >>> estimate = vlcpose.Tracker().update(0.0, vlcpose.solve(points, camera, luminaire, sigma_px=0.5))
    >>> estimate.status, estimate.hypotheses, estimate.probability, estimate.covariance.shape
    ('tracked', 1, 1.0, (6, 6))
    >>> bool(np.isnan(estimate.alternative.position).all())
    True
    """

    pose: Pose
    covariance: np.ndarray
    angular_velocity: np.ndarray
    velocity: np.ndarray
    status: str
    hypotheses: int
    probability: float = 1.0
    alternative: Pose | None = None


@dataclass(frozen=True, eq=False)
class Track:
    """A whole recording's estimates, as `vlcpose.track` returns them (T frames).

    Attributes
    ----------
    times : (T,) array
        s.
    poses : Pose
        Batch of T (NaN while "waiting").
    covariances : (T, 6, 6) array
        Over (omega, position), as `TrackedPose.covariance`.
    angular_velocities, velocities : (T, 3) arrays
        rad/s and m/s, world frame.
    status : (T,) array of str
        `vlcpose.tracking.STATUSES`.
    hypotheses : (T,) int array
        How many were alive.
    smoothed : bool
        Whether these are the RTS smoother's estimates (each given every frame) or the filter's
        (each given the frames up to it).
    probabilities : (T,) array
        The likeliest hypothesis's (`TrackedPose.probability`).
    alternatives : Pose
        Batch of T, the next likeliest's (NaN where one is alive).

    Examples
    --------
    >>> import numpy as np
    >>> import vlcpose
    >>> camera = vlcpose.Camera(fx=800, fy=800, cx=320, cy=240, width=640, height=480)
    >>> luminaire = vlcpose.Luminaire.rectangle(1.2, 0.4, center=(2.5, 2.5, 3.0))
    >>> points = np.array([[378.77, 74.18], [267.69, 74.34], [246.43, 414.35], [368.86, 419.65]])
    >>> results = vlcpose.solve(np.stack([points] * 3), camera, luminaire, sigma_px=0.5)
    >>> out = vlcpose.track(np.arange(3) / 30, results)
    >>> len(out), out.poses.position.shape, out.covariances.shape, out.ros_covariances().shape
    (3, (3, 3), (3, 6, 6), (3, 6, 6))
    >>> out.status.tolist(), out.smoothed
    (['tracked', 'tracked', 'tracked'], False)
    """

    times: np.ndarray
    poses: Pose
    covariances: np.ndarray
    angular_velocities: np.ndarray
    velocities: np.ndarray
    status: np.ndarray
    hypotheses: np.ndarray
    smoothed: bool
    probabilities: np.ndarray | None = None
    alternatives: Pose | None = None

    def __len__(self) -> int:
        return self.times.size

    def ros_covariances(self) -> np.ndarray:
        """`covariances` in ROS's geometry_msgs/PoseWithCovariance order (position, then rotation
        about the world's axes), as `PoseResult.ros_covariance`: (T, 6, 6)."""
        return self.covariances[..., _ROS_ORDER, :][..., _ROS_ORDER]


def _pose_difference(motion: Motion, other: Motion) -> np.ndarray:
    """motion's pose less other's, (6,): (rotation vector, position) as a pose error."""
    return np.concatenate((rot.to_rotvec(motion.rotation @ other.rotation.T), motion.position - other.position))


def _spread_covariance(state: TrackState) -> np.ndarray:
    """The pose covariance about the likeliest hypothesis over all of them, each at its
    probability: sum of p (P + d d^T), d its pose less the likeliest's, (6, 6)."""
    leader = state.hypotheses[0].motion
    covariance = np.zeros((6, 6))
    for hypothesis in state.hypotheses:
        difference = _pose_difference(hypothesis.motion, leader)
        covariance += math.exp(hypothesis.log_weight) * (
            hypothesis.motion.covariance[_POSE, _POSE] + np.outer(difference, difference)
        )
    return covariance


def _estimate(state: TrackState, status: str) -> TrackedPose:
    nan = np.full(3, np.nan)
    nowhere = Pose._trusted(np.full((3, 3), np.nan), nan.copy())
    if not state.hypotheses:
        return TrackedPose(nowhere, np.full((6, 6), np.nan), nan.copy(), nan.copy(), status, 0, math.nan, nowhere)
    motion = state.hypotheses[0].motion
    alternative = nowhere
    if len(state.hypotheses) > 1:
        other = state.hypotheses[1].motion
        alternative = Pose._trusted(other.rotation.copy(), other.position.copy())
    return TrackedPose(
        Pose._trusted(motion.rotation.copy(), motion.position.copy()),
        _spread_covariance(state),
        motion.angular_velocity.copy(),
        motion.velocity.copy(),
        status,
        len(state.hypotheses),
        math.exp(state.hypotheses[0].log_weight),
        alternative,
    )
