"""The tracker's settings in one frozen value (`TrackerOptions`), checked once, and their merge with
the keywords `Tracker(...)` also takes (docs/tracking.md, "Parameters and defaults")."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from ..checks import positive_scalar
from ..errors import OptionError
from .inputs import _covariance

_POSITIVE = (
    "angular_acceleration_density",
    "acceleration_density",
    "gyro_sigma",
    "gravity_sigma",
    "merge_distance",
    "one_well_distance",
    "lost_sigma",
    "restart_after",
    "initial_velocity_sigma",
    "initial_angular_velocity_sigma",
)
_PROBABILITIES = (
    "gate_probability",
    "prune_ratio",
    "outlier_probability",
    "ambiguous_outlier_probability",
    "birth_probability",
    "confidence",
)


@dataclass(frozen=True, eq=False)
class TrackerOptions:
    """The settings of a `Tracker` (and of `track`), checked; every default is today's.

    Parameters
    ----------
    angular_acceleration_density : float
        rad^2/s^3, spectral density of the white angular acceleration per world axis (1: a
        hand-held phone's sway and turns).
    acceleration_density : float
        m^2/s^3, the same for the linear acceleration (1: a walker's step bob and sway).
    gyro_sigma : float
        rad/s, 1-sigma error of each gyroscope axis reading, noise and bias together (0.03: a
        phone's 0.005 rad/s/sqrt(Hz) read at 30 Hz, plus a 0.01 rad/s bias).
    gravity_sigma : float
        rad, 1-sigma error of the gravity direction (1 degree).
    gate_probability : float
        The chi-square gate (6 degrees of freedom) on each pose's innovation: a pose beyond this
        quantile is not taken (0.9999: 27.9).
    outlier_probability : float
        Prior probability that an "ok" frame's pose is not the camera's within its covariance:
        the weight of the child that takes none (0.02: 1.2-1.9 % of the "ok" frames lie beyond
        the gate at 1.5 px on docs/tracking.md's tilted panel).
    ambiguous_outlier_probability : float
        The same for an "ambiguous" frame (0.1: 10-11 % of them there).
    birth_probability : float
        Prior probability that the camera is elsewhere than every hypothesis says, given a frame
        whose poses all of them refuse: the weight of a hypothesis started from them (1e-3).
    confidence : float
        The likeliest hypothesis's probability from which its pose is confident; below it the
        status is "ambiguous" (0.95).
    lost_sigma : float
        m, a prediction whose position standard deviation (largest axis) exceeds this is "lost"
        (0.5).
    prune_ratio : float
        A hypothesis whose weight falls below this fraction of the best one's is dropped (1e-3).
    max_hypotheses : int
        At most this many are kept, the likeliest (4).
    merge_distance : float
        Two hypotheses whose poses lie within this squared Mahalanobis distance (at the sum of
        their pose covariances) are one and merge (2).
    one_well_distance : float
        An "ambiguous" frame whose two poses lie within this squared Mahalanobis distance of each
        other (at the sum of their covariances) is one measurement: the two wells' mixture, its
        mean and second moment (500: nearer than that, each well's own first-order covariance
        is too small, docs/tracking.md, "Two wells close together").
    restart_after : float
        s, a line born from refused poses is not pruned for this long; poses rejected for longer,
        with no such line taking over (only with max_hypotheses=1), restart the filter (1).
    initial_velocity_sigma, initial_angular_velocity_sigma : float
        m/s and rad/s, the velocities' spread when the filter starts from one pose (2 and 2).
    pose_covariance : (6, 6) array or None
        The covariance taken for a pose whose result carries none (a method other than "ml");
        None: such results raise.
    doubt_unplaced : bool
        An "ambiguous" frame the track cannot place (its two poses both inside the likeliest
        hypothesis's gate, or two ends of one valley taken as one measurement) makes the track
        "ambiguous" until it takes in `doubt_ok_frames` "ok" frames (True, docs/tracking.md, "The
        bank of hypotheses", item 5); False: only the likeliest hypothesis's probability sets
        "ambiguous".
    doubt_ok_frames : int
        The "ok" frames, taken in after the last frame the track could not place, that end its
        doubt (2: one "ok" frame is now and then a wrong well's, and the doubting track's
        prediction, made of frames it could not place, agrees with it as readily).
    pose_dof : float
        The degrees of freedom of the Student t that a frame's pose error follows at its
        covariance (its scale): a pose whose innovation's normalised square r exceeds its 6
        degrees of freedom is taken at its covariance times (pose_dof + r) / (pose_dof + 6), the
        t's covariance given r; never below its own covariance, which is a Cramer-Rao bound
        (15: fitted to the frames' errors of docs/tracking.md's recordings; math.inf: Gaussian).

    Raises
    ------
    vlcpose.OptionError, vlcpose.NonFiniteError, vlcpose.ShapeError
        A setting out of its range, naming it.

    Examples
    --------
    >>> import vlcpose
    >>> options = vlcpose.TrackerOptions(acceleration_density=0.5, confidence=0.9)
    >>> tracker = vlcpose.Tracker(options=options)
    >>> tracker.acceleration_density, tracker.confidence, tracker.gyro_sigma
    (0.5, 0.9, 0.03)
    >>> vlcpose.Tracker(acceleration_density=0.5).options.acceleration_density
    0.5
    >>> vlcpose.Tracker(options=options, confidence=0.8)
    Traceback (most recent call last):
    ...
    vlcpose.errors.OptionError: confidence given both as a keyword and in options: give it once
    """

    angular_acceleration_density: float = 1.0
    acceleration_density: float = 1.0
    gyro_sigma: float = 0.03
    gravity_sigma: float = math.radians(1.0)
    gate_probability: float = 0.9999
    outlier_probability: float = 0.02
    ambiguous_outlier_probability: float = 0.1
    birth_probability: float = 1e-3
    confidence: float = 0.95
    lost_sigma: float = 0.5
    prune_ratio: float = 1e-3
    max_hypotheses: int = 4
    merge_distance: float = 2.0
    one_well_distance: float = 500.0
    restart_after: float = 1.0
    initial_velocity_sigma: float = 2.0
    initial_angular_velocity_sigma: float = 2.0
    pose_covariance: np.ndarray | None = None
    doubt_unplaced: bool = True
    doubt_ok_frames: int = 2
    pose_dof: float = 15.0

    def __post_init__(self):
        if not isinstance(self.doubt_unplaced, bool):
            raise OptionError(f"doubt_unplaced must be True or False, got {self.doubt_unplaced!r}")
        for name in ("max_hypotheses", "doubt_ok_frames"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise OptionError(f"{name} must be a positive integer, got {value!r}")
        # math.inf (a Gaussian) is a valid number of degrees of freedom, unlike for the others.
        dof = math.inf if self.pose_dof == math.inf else positive_scalar(self.pose_dof, "pose_dof")
        object.__setattr__(self, "pose_dof", dof)
        for name in _POSITIVE:
            object.__setattr__(self, name, positive_scalar(getattr(self, name), name))
        for name in _PROBABILITIES:
            value = positive_scalar(getattr(self, name), name)
            if value >= 1:
                raise OptionError(f"{name} must lie between 0 and 1, got {value!r}")
            object.__setattr__(self, name, value)
        if self.pose_covariance is not None:
            object.__setattr__(self, "pose_covariance", _covariance(self.pose_covariance, "pose_covariance"))


SETTINGS = tuple(f.name for f in fields(TrackerOptions))


def _options(options: TrackerOptions | None, settings: dict) -> TrackerOptions:
    """`options` with the keyword `settings` (name: value) added; a setting given by both, or a
    name that is none, raises."""
    unknown = sorted(set(settings) - set(SETTINGS))
    if unknown:
        raise OptionError(f"unknown tracker setting(s) {', '.join(unknown)}: the settings are {', '.join(SETTINGS)}")
    if options is None:
        return TrackerOptions(**settings)
    if not isinstance(options, TrackerOptions):
        raise OptionError(f"options must be a vlcpose.TrackerOptions, got {type(options).__name__}")
    for name in settings:
        raise OptionError(f"{name} given both as a keyword and in options: give it once")
    return options
