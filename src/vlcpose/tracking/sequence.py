"""A whole recording tracked: the filter over every frame, and the smoother on request."""

from __future__ import annotations

import math

import numpy as np

from ..checks import as_float_array, finite
from ..errors import OptionError, ShapeError
from ..estimation.result import PoseResult
from ..model.pose import Pose
from .bank import Tracker
from .inputs import _covariances_or_none, _frame, _frame_result, _mask, _sequence
from .options import TrackerOptions
from .smoother import _smoothed
from .state import Track, TrackedPose, TrackState, _estimate


def track(
    times,
    results: PoseResult,
    gyro=None,
    gravity=None,
    smooth: bool = False,
    tracker: Tracker | None = None,
    measured=None,
    alternative_covariances=None,
    options: TrackerOptions | None = None,
) -> Track:
    """Filter (and with `smooth`, smooth) a whole recording.

    Parameters
    ----------
    times : (T,) array
        Seconds, non-decreasing.
    results : PoseResult
        The batch of the T frames (`solve` on (T, 4, 2) points); a frame without a pose has a
        status other than "ok" and "ambiguous".
    gyro : (T, 3) array or None
        rad/s, camera-frame angular velocity; a NaN row is a frame without a reading.
    gravity : (T, 3) array or None
        Camera-frame direction of gravity (down); a NaN row is a frame without a reading.
    smooth : bool
        The Rauch-Tung-Striebel smoother's estimates (each given every frame) instead of the
        filter's (each given the frames up to it).
    tracker : Tracker or None
        Whose settings to use (its state is left as it was); not with `options`.
    measured : (T,) bool array or None
        The frames whose pose is a measurement (None: all); a frame False only predicts. A pose
        repeated over frames, as the locate paths' poses of one detection are
        (`vlcpose.locating.frames.Located.measured`), is one measurement: taken in at every
        frame, it would shrink the covariance as if each copy were new information.
    alternative_covariances : (T, 6, 6) array or None
        The covariance of each ambiguous frame's `alternative` pose (`vlcpose.crlb` at it, as
        `vlcpose.sim.alternative_covariances` gives; NaN where there is none). None: the results'
        covariances are their first poses' only, so a second pose is taken at a bound of the
        first's (docs/tracking.md, "The bank of hypotheses").
    options : TrackerOptions or None
        The settings (None: those of `tracker`, else the defaults); not with `tracker`.

    Returns
    -------
    Track
        T estimates: poses, (T, 6, 6) covariances, statuses, hypotheses, probabilities.

    Raises
    ------
    vlcpose.OptionError, vlcpose.ShapeError, vlcpose.NonFiniteError
        A bad argument, naming it; `tracker` and `options` both given.

    Examples
    --------
    >>> import numpy as np
    >>> import vlcpose
    >>> camera = vlcpose.Camera(fx=800, fy=800, cx=320, cy=240, width=640, height=480)
    >>> luminaire = vlcpose.Luminaire.rectangle(1.2, 0.4, center=(2.5, 2.5, 3.0))
    >>> points = np.array([[378.77, 74.18], [267.69, 74.34], [246.43, 414.35], [368.86, 419.65]])
    >>> results = vlcpose.solve(np.stack([points] * 30), camera, luminaire, sigma_px=0.5)
    >>> times = np.arange(30) / 30
    >>> filtered = vlcpose.track(times, results, options=vlcpose.TrackerOptions(acceleration_density=0.1))
    >>> smoothed = vlcpose.track(times, results, smooth=True)
    >>> filtered.covariances.shape, bool(filtered.covariances[-1, 3, 3] < results.covariance[-1, 3, 3])
    ((30, 6, 6), True)
    >>> bool(smoothed.covariances[0, 3, 3] < filtered.covariances[0, 3, 3])
    True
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
    if tracker is not None and options is not None:
        raise OptionError("track: give the settings once, as tracker= or as options=, not both")
    if tracker is not None and not isinstance(tracker, Tracker):
        raise OptionError(f"tracker must be a vlcpose.Tracker, got {type(tracker).__name__}")
    settings = tracker if tracker is not None else Tracker(options=options)
    taken = _mask(measured, stamps.size)
    gyros, gravities = _sequence(gyro, "gyro", stamps.size), _sequence(gravity, "gravity", stamps.size)
    alternatives = _covariances_or_none(alternative_covariances, "alternative_covariances", stamps.size)
    # A node of a trail: (frame, motion, prediction, transition, previous node or None, took).
    trail_of: tuple[tuple, ...] = ()
    state, estimates, doubted = TrackState(), [], []
    for k, time in enumerate(stamps):
        frame = _frame(
            _frame_result(results, k) if taken[k] else None,
            gyros[k],
            gravities[k],
            settings.pose_covariance,
            alternatives[k],
            settings.one_well_distance,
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
        doubted.append(state.doubting)
    if smooth and trail_of:
        decided = math.exp(state.hypotheses[0].log_weight) >= settings.confidence
        estimates = _smoothed(estimates, trail_of[0], decided, settings.lost_sigma, doubted)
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
