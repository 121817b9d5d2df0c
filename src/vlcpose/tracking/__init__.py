"""Tracking over frames (docs/tracking.md)."""

from .bank import STATUSES, Hypothesis, Motion, Track, TrackedPose, Tracker, TrackState, chi_square_quantile_6, nees, pose_errors, track

__all__ = ["STATUSES", "Hypothesis", "Motion", "Track", "TrackState", "TrackedPose", "Tracker", "chi_square_quantile_6",
           "nees", "pose_errors", "track"]
