"""A whole recording tracked: the filter over every frame, and the smoother on request."""

from __future__ import annotations

import math

import numpy as np

from ..checks import as_float_array, finite
from ..errors import OptionError, ShapeError
from ..estimation.result import PoseResult
from ..model.pose import Pose
from .bank import Tracker, _estimate
from .inputs import _covariances_or_none, _frame, _frame_result, _mask, _sequence
from .smoother import _smoothed
from .state import Track, TrackedPose, TrackState


def track(
    times,
    results: PoseResult,
    gyro=None,
    gravity=None,
    smooth: bool = False,
    tracker: Tracker | None = None,
    measured=None,
    alternative_covariances=None,
) -> Track:
    """Filter (and with `smooth`, smooth) a whole recording.

    times: (T,) float, seconds, non-decreasing. results: the batch `PoseResult` of the T frames
    (`solve` on (T, 4, 2) points; a frame without a pose has a status other than "ok" and
    "ambiguous"). gyro: (T, 3) rad/s camera-frame angular velocity, or None; gravity: (T, 3)
    camera-frame direction of gravity (down), or None; a NaN row in either is a frame without
    that reading. smooth: the Rauch-Tung-Striebel smoother's estimates (each given every frame)
    instead of the filter's (each given the frames up to it). tracker: the settings (a fresh
    `Tracker()` by default; its state is left as it was). measured: (T,) bool, the frames whose
    pose is a measurement, or None (all): a frame False only predicts, as for one without a pose.
    A pose repeated over frames, as the locate paths' poses of one detection are
    (`vlcpose.locating.frames.Located.measured`, `CeilingLocated.measured`), is one measurement:
    taken in at every frame, it would
    shrink the covariance as if each copy were new information. alternative_covariances: (T, 6, 6),
    the covariance of each ambiguous frame's `alternative` pose (`vlcpose.crlb` at it, as
    `vlcpose.sim.alternative_covariances` gives; NaN where there is none), or None: the results'
    covariances are their first poses' only, so a second pose is then taken at a bound of the
    first's (docs/tracking.md, "Ambiguity").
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
    alternatives = _covariances_or_none(alternative_covariances, "alternative_covariances", stamps.size)
    state, trail_of, estimates = TrackState(), (), []
    for k, time in enumerate(stamps):
        frame = _frame(
            _frame_result(results, k) if taken[k] else None,
            gyros[k],
            gravities[k],
            settings.pose_covariance,
            alternatives[k],
        )
        step = settings._step(state, float(time), frame)
        # Each hypothesis's trail: its frames back to where it started, for the smoother.
        trail_of = tuple(
            (
                k,
                h.motion,
                step.predictions[i],
                step.transitions[i],
                trail_of[step.parents[i]] if step.parents[i] >= 0 else None,
                h.took,
            )
            for i, h in enumerate(step.state.hypotheses)
        )
        state = step.state
        estimates.append(_estimate(state, step.status))
    if smooth and trail_of:
        estimates = _smoothed(
            estimates, trail_of[0], math.exp(state.hypotheses[0].log_weight) >= settings.confidence, settings.lost_sigma
        )
    return _assemble(stamps, estimates, smooth)


def _assemble(times, estimates: list[TrackedPose], smoothed: bool) -> Track:
    def poses(pick):
        return Pose._trusted(
            np.stack([pick(e).rotation for e in estimates]), np.stack([pick(e).position for e in estimates])
        )

    return Track(
        times,
        poses(lambda e: e.pose),
        np.stack([e.covariance for e in estimates]),
        np.stack([e.angular_velocity for e in estimates]),
        np.stack([e.velocity for e in estimates]),
        np.array([e.status for e in estimates]),
        np.array([e.hypotheses for e in estimates]),
        smoothed,
        np.array([e.probability for e in estimates]),
        poses(lambda e: e.alternative),
    )
