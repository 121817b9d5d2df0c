"""A whole recording tracked: the filter over every frame, and the smoother on request."""

from __future__ import annotations

import numpy as np

from .._checks import as_float_array, finite
from ..errors import OptionError, ShapeError
from ..pose import Pose
from ..solving import PoseResult
from .bank import Tracker
from .inputs import _frame, _frame_result, _mask, _sequence
from .smoother import _smoothed
from .state import _POSE, Track, TrackState


def track(times, results: PoseResult, gyro=None, gravity=None, smooth: bool = False,
          tracker: Tracker | None = None, measured=None) -> Track:
    """Filter (and with `smooth`, smooth) a whole recording.

    times: (T,) float, seconds, non-decreasing. results: the batch `PoseResult` of the T frames
    (`solve` on (T, 4, 2) points; a frame without a pose has a status other than "ok" and
    "ambiguous"). gyro: (T, 3) rad/s camera-frame angular velocity, or None; gravity: (T, 3)
    camera-frame direction of gravity (down), or None; a NaN row in either is a frame without
    that reading. smooth: the Rauch-Tung-Striebel smoother's estimates (each given every frame)
    instead of the filter's (each given the frames up to it). tracker: the settings (a fresh
    `Tracker()` by default; its state is left as it was). measured: (T,) bool, the frames whose
    pose is a measurement, or None (all): a frame False only predicts, as for one without a pose.
    A pose repeated over frames, as the pipeline's poses of one detection are
    (`vlcpose.pipeline.Located.measured`), is one measurement: taken in at every frame, it would
    shrink the covariance as if each copy were new information.
    """
    stamps = finite(as_float_array(times, "times"), "times")
    if stamps.ndim != 1 or stamps.size == 0:
        raise ShapeError(f"times must have shape (T,) with T >= 1, got {stamps.shape}")
    if np.any(np.diff(stamps) < 0):
        raise OptionError("times must not decrease")
    if not isinstance(results, PoseResult) or not results.pose.is_batch:
        raise OptionError("results must be a batch vlcpose.PoseResult (solve on (T, 4, 2) points)")
    if len(results) != stamps.size:
        raise ShapeError(f"results holds {len(results)} frames but times {stamps.size}")
    settings = tracker or Tracker()
    taken = _mask(measured, stamps.size)
    gyros, gravities = _sequence(gyro, "gyro", stamps.size), _sequence(gravity, "gravity", stamps.size)
    state, trail_of, statuses, counts, estimates = TrackState(), (), [], [], []
    for k, time in enumerate(stamps):
        frame = _frame(_frame_result(results, k) if taken[k] else None, gyros[k], gravities[k],
                       settings.pose_covariance)
        step = settings._step(state, float(time), frame)
        # Each hypothesis's trail: its frames back to where it started, for the smoother.
        trail_of = tuple((k, h.motion, step.predictions[i], step.transitions[i],
                          trail_of[step.parents[i]] if step.parents[i] >= 0 else None)
                         for i, h in enumerate(step.state.hypotheses))
        state = step.state
        statuses.append(step.status)
        counts.append(len(state.hypotheses))
        estimates.append(state.hypotheses[0].motion if state.hypotheses else None)
    if smooth and trail_of:
        estimates = _smoothed(estimates, trail_of[0])
    return _assemble(stamps, estimates, statuses, counts, smooth)



def _assemble(times, estimates, statuses, counts, smoothed) -> Track:
    count = times.size
    rotations, positions = np.full((count, 3, 3), np.nan), np.full((count, 3), np.nan)
    covariances = np.full((count, 6, 6), np.nan)
    angular, linear = np.full((count, 3), np.nan), np.full((count, 3), np.nan)
    for k, motion in enumerate(estimates):
        if motion is not None:
            rotations[k], positions[k], covariances[k] = motion.rotation, motion.position, motion.covariance[_POSE, _POSE]
            angular[k], linear[k] = motion.angular_velocity, motion.velocity
    return Track(times, Pose._trusted(rotations, positions), covariances, angular, linear, np.array(statuses),
                 np.array(counts), smoothed)
