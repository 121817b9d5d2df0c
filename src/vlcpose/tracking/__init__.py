"""Tracking over frames (docs/tracking.md): a bank of error-state Kalman filters with a
constant-velocity motion model on the pose, one per hypothesis of the ambiguous frames, and a
Rauch-Tung-Striebel smoother.

- `state`: the values (a hypothesis's `Motion`, the bank's `TrackState`, `TrackedPose`, `Track`);
- `model`: the filter's prediction, measurements and update;
- `options`: `TrackerOptions`, the settings;
- `bank`: the `Tracker`, which keeps, weighs and prunes the hypotheses;
- `inputs`: the checks of what a caller gives;
- `smoother`: the RTS smoother;
- `sequence`: `track`, a whole recording;
- `metrics`: pose errors and NEES against a truth.
"""

from .bank import Tracker
from .metrics import chi_square_quantile_6, nees, pose_errors
from .options import TrackerOptions
from .sequence import track
from .state import STATUSES, Hypothesis, Motion, Track, TrackedPose, TrackState

__all__ = [
    "STATUSES",
    "Hypothesis",
    "Motion",
    "Track",
    "TrackState",
    "TrackedPose",
    "Tracker",
    "TrackerOptions",
    "chi_square_quantile_6",
    "nees",
    "pose_errors",
    "track",
]
