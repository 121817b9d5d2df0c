"""Tracking over frames: an error-state Kalman filter with a constant-velocity motion model on the
pose, a bank of hypotheses for the two poses of ambiguous frames, and an RTS smoother.

The model (docs/tracking.md). The state is the pose (`rotation`, world_from_camera, and
`position`, m), the angular velocity `angular_velocity` (rad/s, in the world frame) and the
velocity (m/s). Its error is 12 numbers, `(omega, position, angular velocity, velocity)`, with
`omega` the world-frame rotation perturbation of docs/conventions.md ("Uncertainty":
`rotation = exp([omega]x) @ rotation_estimate`), so that the first six are the pose's covariance
exactly as `solve` reports it. Between frames the rotation turns at the angular velocity and the
position moves at the velocity; both velocities wander as white noise (white angular and linear
acceleration of spectral densities `angular_acceleration_density`, rad^2/s^3, and
`acceleration_density`, m^2/s^3).

Each frame's pose is a measurement with its own 6 x 6 covariance, gated at the innovation's
covariance by a chi-square test with 6 degrees of freedom. The bank of hypotheses is a
multiple-hypothesis tracker: each hypothesis alive has a child for each pose of the frame inside
its gate (an "ambiguous" frame has two) and one that takes none of them (the frame's poses are
outliers for it, with probability `outlier_probability`, at the likelihood of a pose on the gate's
edge). Children are weighed by the likelihood of all they took in (poses, gyroscope and gravity)
and normalised into probabilities; one less likely than `prune_ratio` times the best is dropped,
that is once the motion or the IMU has ruled it out; two come to the same pose merge. When every
hypothesis refuses the frame's poses, a new one starts from them (`birth_probability`): the track
follows the camera back rather than coasting on a branch the frames contradict. The estimate is
the likeliest hypothesis; "ambiguous" while its probability is below `confidence`, and from an
ambiguous frame the track cannot place (both poses inside its gate, or a valley's two ends) until
`doubt_ok_frames` "ok" frames are taken in (`doubt_unplaced`); its covariance taken over all of
them. A pose far from the prediction is taken at a Student t's wider covariance (`pose_dof`). A gyroscope
(camera-frame angular velocity) and a gravity direction (camera-frame unit vector, down) are
optional extra measurements.

The Tracker holds its state (`Tracker.state`, a frozen `TrackState`): a caller in a live loop
wants each frame's estimate back from `update`, not a state to thread through, and the frozen
state can still be kept and resumed (`dataclasses.replace(tracker, state=saved)`) to replay frames.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import OptionError
from ..estimation.result import PoseResult
from .inputs import _covariance, _Frame, _frame, _time
from .metrics import chi_square_quantile_3, chi_square_quantile_6
from .model import (
    _corrected,
    _gravity_innovation,
    _gyro_innovation,
    _heavy_tailed,
    _pose_innovation,
    _predict,
    _process_noise,
    _rotation_square,
)
from .options import SETTINGS, TrackerOptions, _options
from .state import (
    _ANGULAR,
    _POSE,
    _POSITION,
    _VELOCITY,
    Hypothesis,
    Motion,
    TrackedPose,
    TrackState,
    _estimate,
    _pose_difference,
)


@dataclass(frozen=True, eq=False)
class _Step:
    """What one update made: the new state; for each new hypothesis, the index of the one it
    came from (-1: started afresh), its prediction and the transition to it (for the smoother);
    the frame's status."""

    state: TrackState
    parents: tuple[int, ...]
    predictions: tuple[Motion | None, ...]
    transitions: tuple[np.ndarray | None, ...]
    status: str


@dataclass(frozen=True, eq=False)
class _Child:
    """A candidate hypothesis: the one it came from (-1: born from the frame), its motion, log
    weight, what it took and when its line was born."""

    parent: int
    motion: Motion
    log_weight: float
    took: str
    born: float


@dataclass(frozen=True, eq=False, init=False)
class Tracker:
    """A constant-velocity pose filter with a bank of hypotheses (docs/tracking.md).

    Parameters
    ----------
    options : TrackerOptions or None
        The settings (None: `TrackerOptions()`, today's defaults).
    state : TrackState or None
        Where to resume from (None: a fresh tracker, waiting for its first pose).
    **settings
        Any field of `TrackerOptions` as a keyword (`Tracker(acceleration_density=0.5)`), instead
        of `options`: a setting given both ways raises `vlcpose.OptionError`. Each setting reads
        back as an attribute (`tracker.gyro_sigma`).

    Attributes
    ----------
    options : TrackerOptions
    state : TrackState
        The frozen state after the last `update`: keep it (`saved = tracker.state`) and resume
        (`dataclasses.replace(tracker, state=saved)`).

    Examples
    --------
    >>> import numpy as np
    >>> import vlcpose
    >>> camera = vlcpose.Camera(fx=800, fy=800, cx=320, cy=240, width=640, height=480)
    >>> luminaire = vlcpose.Luminaire.rectangle(1.2, 0.4, center=(2.5, 2.5, 3.0))
    >>> points = np.array([[378.77, 74.18], [267.69, 74.34], [246.43, 414.35], [368.86, 419.65]])
    >>> result = vlcpose.solve(points, camera, luminaire, sigma_px=0.5)
    >>> tracker = vlcpose.Tracker(acceleration_density=0.5)
    >>> first = tracker.update(0.0, result)
    >>> second = tracker.update(1 / 30, result)
    >>> second.status, second.hypotheses, second.covariance.shape, second.pose.position.shape
    ('tracked', 1, (6, 6), (3,))
    >>> bool(np.trace(second.covariance) < np.trace(first.covariance))
    True
    """

    options: TrackerOptions
    state: TrackState = field(compare=False, repr=False)

    def __init__(self, *, options: TrackerOptions | None = None, state: TrackState | None = None, **settings):
        resolved = _options(options, settings)
        object.__setattr__(self, "options", resolved)
        object.__setattr__(self, "state", TrackState() if state is None else state)
        if not isinstance(self.state, TrackState):
            raise OptionError(f"state must be a vlcpose.tracking.TrackState, got {type(self.state).__name__}")
        object.__setattr__(self, "gate", chi_square_quantile_6(resolved.gate_probability))
        object.__setattr__(self, "rotation_gate", chi_square_quantile_3(resolved.gate_probability))

    def __getattr__(self, name: str):
        # Called only for what is not an attribute: each setting reads through to the options.
        if name in SETTINGS:
            return getattr(self.options, name)
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def update(
        self, time: float, result: PoseResult | None, gyro=None, gravity=None, alternative_covariance=None
    ) -> TrackedPose:
        """Take one frame in and return its estimate.

        time: s, not before the previous frame's. result: the frame's single-scene `PoseResult`
        (its pose is taken when its status is "ok", both poses when "ambiguous"; any other
        status, a NaN pose or None: the frame only predicts). gyro: (3,) rad/s, the camera-frame
        angular velocity, or None. gravity: (3,) the camera-frame direction of gravity (down),
        normalised here, or None. alternative_covariance: (6, 6), the covariance of an ambiguous
        result's `alternative` pose (`vlcpose.crlb(camera, luminaire, result.alternative,
        sigma_px)`), or None: `result.covariance` is the first pose's only, so the second is then
        taken at a bound of it (docs/tracking.md, "Ambiguity").
        """
        time = _time(time, self.state.time)
        if alternative_covariance is not None:
            alternative_covariance = _covariance(alternative_covariance, "alternative_covariance")
        frame = _frame(result, gyro, gravity, self.pose_covariance, alternative_covariance, self.one_well_distance)
        step = self._step(self.state, time, frame)
        object.__setattr__(self, "state", step.state)
        return _estimate(step.state, step.status)

    def reset(self) -> None:
        """Forget everything: the next frame with a pose starts the filter again."""
        object.__setattr__(self, "state", TrackState())

    def _step(self, state: TrackState, time: float, frame: _Frame) -> _Step:
        if not state.hypotheses:
            if frame.rotations.shape[0] == 0:
                return _Step(TrackState(time), (), (), (), "waiting")
            return self._start(time, frame, "tracked")
        assert state.time is not None  # set with the first hypotheses
        dt = time - state.time
        noise = _process_noise(dt, self.angular_acceleration_density, self.acceleration_density)
        predicted = [_predict(h.motion, dt, noise) for h in state.hypotheses]
        # The IMU first: its likelihood weighs the hypotheses too (gravity tells the two branches
        # of an ambiguity apart by their tilt).
        sensed = [self._imu(motion, frame, h.log_weight) for (motion, _), h in zip(predicted, state.hypotheses)]
        # An ambiguous frame the likeliest hypothesis cannot place makes the track doubt; only
        # "ok" frames taken in end the doubt (`_finish`): a doubting track's prediction comes from
        # frames it could not place, so it cannot place the next ones either.
        unplaced = self._cannot_place(sensed[0][0], frame)
        doubting = state.doubting or unplaced
        confirmed = 0 if unplaced else state.confirmed
        poses = frame.rotations.shape[0]
        if poses == 0:
            children = [
                _Child(parent, motion, weight, "predicted", h.born)
                for parent, ((motion, weight), h) in enumerate(zip(sensed, state.hypotheses))
            ]
            return self._finish(time, children, predicted, frame, state.rejected_since, doubting, confirmed)
        children = []
        outlier = self.ambiguous_outlier_probability if frame.doubtful else self.outlier_probability
        # The poses share 1 - outlier by the pixels' weights of their wells (`inputs._well_weights`).
        taking = math.log(1 - outlier) + _log_weights(frame)
        for parent, ((motion, weight), h) in enumerate(zip(sensed, state.hypotheses)):
            edge = -math.inf
            for j, (rotation, position, covariance) in enumerate(
                zip(frame.rotations, frame.positions, frame.covariances)
            ):
                innovation = _pose_innovation(motion, rotation, position, covariance)
                # The likelihood of a pose on the gate's edge: an outlier's, spread over the gate.
                edge = max(edge, innovation.log_likelihood + 0.5 * (innovation.normalised_square - self.gate))
                if innovation.normalised_square <= self.gate:
                    children.append(
                        _Child(
                            parent,
                            _corrected(
                                motion, _heavy_tailed(innovation, motion, rotation, position, covariance, self.pose_dof)
                            ),
                            weight + taking[j] + innovation.log_likelihood,
                            "tracked",
                            h.born,
                        )
                    )
            children.append(_Child(parent, motion, weight + math.log(outlier) + edge, "rejected", h.born))
        if not any(child.took == "tracked" for child in children):
            # No hypothesis takes any pose: an outlier, or the camera is elsewhere than they say.
            since = state.rejected_since if state.rejected_since is not None else time
            if time - since > self.restart_after:
                return self._start(time, frame, "restarted")
            # Against every hypothesis's refusal (the poses an outlier, at the gate's edge), a new
            # one explains them as the camera's: the odds of the camera being elsewhere.
            born = self._start(time, frame, "tracked").state.hypotheses
            total = _log_sum([child.log_weight for child in children])
            odds = math.log(self.birth_probability * (1 - outlier) / outlier)
            children += [_Child(-1, h.motion, total + odds + h.log_weight, "started", time) for h in born]
            return self._finish(time, children, predicted, frame, since, doubting, confirmed)
        return self._finish(time, children, predicted, frame, None, doubting, confirmed)

    def _start(self, time: float, frame: _Frame, status: str) -> _Step:
        """One hypothesis per pose of the frame, at rest within the initial spreads, weighed by the
        IMU's likelihood."""
        weighed = []
        for rotation, position, covariance, prior in zip(
            frame.rotations, frame.positions, frame.covariances, _log_weights(frame)
        ):
            full = np.zeros((12, 12))
            full[_POSE, _POSE] = covariance
            full[_ANGULAR, _ANGULAR] = self.initial_angular_velocity_sigma**2 * np.eye(3)
            full[_VELOCITY, _VELOCITY] = self.initial_velocity_sigma**2 * np.eye(3)
            weighed.append(self._imu(Motion(rotation, position, np.zeros(3), np.zeros(3), full), frame, prior))
        total = _log_sum([weight for _, weight in weighed])
        hypotheses = sorted(
            (Hypothesis(motion, weight - total, "started") for motion, weight in weighed),
            key=lambda h: -h.log_weight,
        )
        best = hypotheses[0].log_weight
        hypotheses = [h for h in hypotheses if h.log_weight - best >= math.log(self.prune_ratio)]
        count = len(hypotheses)
        state = TrackState(time, tuple(hypotheses), doubting=self._cannot_place(hypotheses[0].motion, frame))
        return _Step(state, (-1,) * count, (None,) * count, (None,) * count, self._status(state, status))

    def _imu(self, motion: Motion, frame: _Frame, log_weight: float) -> tuple[Motion, float]:
        """The motion corrected by the frame's gyroscope and gravity readings, and `log_weight`
        plus their log likelihood."""
        for reading, innovation, sigma in (
            (frame.gyro, _gyro_innovation, self.gyro_sigma),
            (frame.gravity, _gravity_innovation, self.gravity_sigma),
        ):
            if reading is not None:
                measured = innovation(motion, reading, sigma)
                motion, log_weight = _corrected(motion, measured), log_weight + measured.log_likelihood
        return motion, log_weight

    def _cannot_place(self, motion: Motion, frame: _Frame) -> bool:
        """Whether the ambiguous frame is one `motion` cannot place: its two poses both inside the
        gate (the test by which a pose could be the camera's), so that the motion cannot tell which
        of them, or what between them, is the camera; or two close wells taken as one
        measurement, unless the frame's gravity reading has put one of them outside the gate on
        the rotation alone."""
        if frame.ends is None or not self.doubt_unplaced:
            return False
        if frame.rotations.shape[0] == 1:
            # Two close wells taken as one measurement: the ends of one valley, the camera
            # anywhere along it, and the frames of a stretch of them share their bias (seed 5 of
            # bench_tracking's tilted panel: 40 cm followed for half a second), so a prediction
            # made of earlier frames cannot place it. Gravity can: it measures the tilt, in which
            # the valley's ends differ, apart from the frames.
            if frame.gravity is None:
                return True
            return all(
                _rotation_square(motion, rotation, covariance) <= self.rotation_gate
                for rotation, _, covariance in zip(*frame.ends)
            )
        return all(
            _pose_innovation(motion, rotation, position, covariance).normalised_square <= self.gate
            for rotation, position, covariance in zip(*frame.ends)
        )

    def _finish(
        self, time, children: list[_Child], predicted, frame, rejected_since, doubting=False, confirmed=0
    ) -> _Step:
        """Keep the likeliest children, merge those that have come to one pose, normalise; the
        track stops `doubting` once its likeliest hypothesis has taken in `doubt_ok_frames` "ok"
        frames' poses since the last frame it could not place (`confirmed` before this one)."""
        children.sort(key=lambda c: -c.log_weight)
        best = children[0].log_weight
        survivors: list[list] = []  # [child, log weight with the merged ones']
        for child in children:
            # A line born from a frame has restart_after to gather the evidence for it (its
            # velocity unknown at first, its likelihood starts low), the others none.
            if child.log_weight - best < math.log(self.prune_ratio) and time - child.born > self.restart_after:
                continue
            same = next((kept for kept in survivors if _same(child.motion, kept[0].motion, self.merge_distance)), None)
            if same is not None:
                same[1] = float(np.logaddexp(same[1], child.log_weight))
            elif len(survivors) < self.max_hypotheses:
                survivors.append([child, child.log_weight])
        total = _log_sum([weight for _, weight in survivors])
        hypotheses = tuple(
            Hypothesis(child.motion, weight - total, child.took, child.born) for child, weight in survivors
        )
        leader = hypotheses[0].took
        if leader != "rejected":
            rejected_since = None
        located = not frame.doubtful and frame.rotations.shape[0] > 0 and leader in ("tracked", "started")
        confirmed += doubting and located
        still = doubting and confirmed < self.doubt_ok_frames
        state = TrackState(time, hypotheses, rejected_since, still, confirmed if still else 0)
        parents = tuple(child.parent for child, _ in survivors)
        return _Step(
            state,
            parents,
            tuple(predicted[p][0] if p >= 0 else None for p in parents),
            tuple(predicted[p][1] if p >= 0 else None for p in parents),
            self._status(state, {"started": "tracked"}.get(leader, leader)),
        )

    def _status(self, state: TrackState, took: str) -> str:
        leader = state.hypotheses[0]
        if math.exp(leader.log_weight) < self.confidence:
            return "ambiguous"
        if took in ("predicted", "rejected"):
            spread = np.linalg.eigvalsh(leader.motion.covariance[_POSITION, _POSITION])[-1]
            if spread > self.lost_sigma**2:
                return "lost"
        if state.doubting:
            return "ambiguous"
        return took


def _log_weights(frame: _Frame) -> np.ndarray:
    """The log probabilities (K,) of the frame's K poses by the pixels: the frame's own, equal
    where it gives none."""
    count = frame.rotations.shape[0]
    if frame.log_weights is not None and frame.log_weights.shape[0] == count:
        return frame.log_weights
    return np.full(count, -math.log(count)) if count else np.zeros(0)


def _log_sum(log_weights) -> float:
    return float(np.logaddexp.reduce(np.asarray(log_weights, dtype=float)))


def _same(motion: Motion, other: Motion, distance: float) -> bool:
    """Whether two motions' poses lie within squared Mahalanobis `distance` of each other."""
    difference = _pose_difference(motion, other)
    spread = motion.covariance[_POSE, _POSE] + other.covariance[_POSE, _POSE]
    return float(difference @ np.linalg.solve(spread, difference)) < distance
