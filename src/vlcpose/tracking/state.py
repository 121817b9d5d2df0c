"""The tracker's values: one hypothesis's motion, the bank between frames, one frame's estimate and a
whole recording's (docs/tracking.md)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..pose import Pose
from ..solving import _ROS_ORDER

# Error-state layout: (omega, position, angular velocity, velocity), three numbers each.
_POSE, _RATE = slice(0, 6), slice(6, 12)
_OMEGA, _POSITION, _ANGULAR, _VELOCITY = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12)

STATUSES = {
    "waiting": "no pose yet: the filter starts at the first frame with one; the pose is NaN",
    "tracked": "the frame's pose was taken in, one hypothesis alive",
    "predicted": "the frame has no pose (out of view, not decoded, not ok): the motion model alone,"
                 " with the gyroscope and gravity when given",
    "rejected": "the frame's pose failed the chi-square gate for every hypothesis: predicted only",
    "restarted": "poses were rejected for longer than restart_after: the filter started again from this one",
    "ambiguous": "more than one hypothesis is alive after this frame; the pose is the likeliest one's",
}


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
    """A `Motion` and its log weight (the log likelihood of the measurements it took, up to a
    constant shared by all hypotheses)."""

    motion: Motion
    log_weight: float


@dataclass(frozen=True, eq=False)
class TrackState:
    """The tracker between frames: time (s) of the last frame, None before the first; the live
    hypotheses, likeliest first (empty before the first pose); rejected_since: the time of the
    first of the current run of rejected poses, None when the last pose was taken in."""

    time: float | None = None
    hypotheses: tuple[Hypothesis, ...] = ()
    rejected_since: float | None = None


@dataclass(frozen=True, eq=False)
class TrackedPose:
    """One frame's estimate: pose (single `Pose`, NaN while "waiting"); covariance (6, 6) over
    (omega, position) as `PoseResult.covariance`; angular_velocity (3,) rad/s and velocity (3,)
    m/s, world frame; status (a key of `STATUSES`); hypotheses: how many are alive."""

    pose: Pose
    covariance: np.ndarray
    angular_velocity: np.ndarray
    velocity: np.ndarray
    status: str
    hypotheses: int


@dataclass(frozen=True, eq=False)
class Track:
    """A whole sequence's estimates: times (T,) s; poses (batch `Pose` of T, NaN while waiting);
    covariances (T, 6, 6) over (omega, position); angular_velocities (T, 3) rad/s and
    velocities (T, 3) m/s, world frame; status (T,) str (`STATUSES`); hypotheses (T,) int;
    smoothed: whether these are the RTS smoother's estimates (given every frame) or the filter's
    (given the frames up to each one)."""

    times: np.ndarray
    poses: Pose
    covariances: np.ndarray
    angular_velocities: np.ndarray
    velocities: np.ndarray
    status: np.ndarray
    hypotheses: np.ndarray
    smoothed: bool

    def __len__(self) -> int:
        return self.times.size

    def ros_covariances(self) -> np.ndarray:
        """`covariances` in ROS's geometry_msgs/PoseWithCovariance order (position, then rotation
        about the world's axes), as `PoseResult.ros_covariance`: (T, 6, 6)."""
        return self.covariances[..., _ROS_ORDER, :][..., _ROS_ORDER]
