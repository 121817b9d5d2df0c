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
covariance by a chi-square test with 6 degrees of freedom. The two poses of an "ambiguous" frame
each branch every hypothesis alive; a hypothesis is weighed by the likelihood of the measurements
it took, and dropped once its weight falls below `prune_ratio` times the best one's, that is once
the motion has ruled it out. A gyroscope (camera-frame angular velocity) and a gravity direction
(camera-frame unit vector, down) are optional extra measurements.

The Tracker holds its state (`Tracker.state`, a frozen `TrackState`): a caller in a live loop
wants each frame's estimate back from `update`, not a state to thread through, and the frozen
state can still be kept and resumed (`dataclasses.replace(tracker, state=saved)`) to replay frames.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .. import rotation as rot
from .._checks import positive_scalar
from ..errors import OptionError
from ..pose import Pose
from ..solving import PoseResult
from .inputs import _covariance, _Frame, _frame, _time
from .metrics import chi_square_quantile_6
from .model import _corrected, _gravity_innovation, _gyro_innovation, _pose_innovation, _predict, _process_noise
from .state import _ANGULAR, _POSE, _VELOCITY, Hypothesis, Motion, TrackedPose, TrackState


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
class Tracker:
    """A constant-velocity pose filter (this module's docstring; docs/tracking.md).

    angular_acceleration_density: rad^2/s^3, spectral density of the white angular acceleration
        per world axis (default 1: a hand-held phone's sway and turns, docs/tracking.md).
    acceleration_density: m^2/s^3, the same for the linear acceleration (default 1: a walker's
        step bob and sway).
    gyro_sigma: rad/s, 1-sigma error of each gyroscope axis reading, noise and bias together
        (default 0.03: a phone's 0.005 rad/s/sqrt(Hz) read at 30 Hz, plus a 0.01 rad/s bias).
    gravity_sigma: rad, 1-sigma error of the gravity direction (default 1 degree).
    gate_probability: the chi-square gate (6 degrees of freedom) on each pose's innovation: a
        pose beyond this quantile is rejected (default 0.9999, 29.6).
    prune_ratio: a hypothesis whose weight falls below this fraction of the best one's is dropped
        (default 1e-3: the motion makes it a thousand times less likely).
    max_hypotheses: at most this many are kept, the likeliest (default 4).
    merge_distance: a hypothesis whose pose lies within this squared Mahalanobis distance of a
        likelier one's, at the sum of their pose covariances, is the same hypothesis and is
        dropped (default 2: well inside both; the chi-square median at 6 degrees of freedom
        is 5.35).
    restart_after: s, poses rejected for longer than this restart the filter from the next pose
        (default 1: a filter that has lost the camera must not refuse every pose after).
    initial_velocity_sigma: m/s, and initial_angular_velocity_sigma: rad/s, the spread of the
        velocities when the filter starts from one pose (default 2 and 2).
    pose_covariance: (6, 6), the covariance taken for a pose whose result carries none (a method
        other than "ml"); None: such results raise.
    """

    angular_acceleration_density: float = 1.0
    acceleration_density: float = 1.0
    gyro_sigma: float = 0.03
    gravity_sigma: float = math.radians(1.0)
    gate_probability: float = 0.9999
    prune_ratio: float = 1e-3
    max_hypotheses: int = 4
    merge_distance: float = 2.0
    restart_after: float = 1.0
    initial_velocity_sigma: float = 2.0
    initial_angular_velocity_sigma: float = 2.0
    pose_covariance: np.ndarray | None = None
    state: TrackState = field(default_factory=TrackState, compare=False, repr=False)

    def __post_init__(self):
        for name in ("angular_acceleration_density", "acceleration_density", "gyro_sigma", "gravity_sigma",
                     "merge_distance",
                     "restart_after", "initial_velocity_sigma", "initial_angular_velocity_sigma"):
            object.__setattr__(self, name, positive_scalar(getattr(self, name), name))
        for name in ("gate_probability", "prune_ratio"):
            value = positive_scalar(getattr(self, name), name)
            if value >= 1:
                raise OptionError(f"{name} must lie between 0 and 1, got {value!r}")
            object.__setattr__(self, name, value)
        if not isinstance(self.max_hypotheses, int) or self.max_hypotheses < 1:
            raise OptionError(f"max_hypotheses must be a positive integer, got {self.max_hypotheses!r}")
        if self.pose_covariance is not None:
            object.__setattr__(self, "pose_covariance", _covariance(self.pose_covariance, "pose_covariance"))
        object.__setattr__(self, "gate", chi_square_quantile_6(self.gate_probability))

    def update(self, time: float, result: PoseResult | None, gyro=None, gravity=None) -> TrackedPose:
        """Take one frame in and return its estimate.

        time: s, not before the previous frame's. result: the frame's single-scene `PoseResult`
        (its pose is taken when its status is "ok", both poses when "ambiguous"; any other
        status, a NaN pose or None: the frame only predicts). gyro: (3,) rad/s, the camera-frame
        angular velocity, or None. gravity: (3,) the camera-frame direction of gravity (down),
        normalised here, or None.
        """
        time = _time(time, self.state.time)
        step = self._step(self.state, time, _frame(result, gyro, gravity, self.pose_covariance))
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
        dt = time - state.time
        noise = _process_noise(dt, self.angular_acceleration_density, self.acceleration_density)
        predicted = [_predict(h.motion, dt, noise) for h in state.hypotheses]
        # The IMU first: its likelihood weighs the hypotheses too (gravity tells the two branches
        # of an ambiguity apart by their tilt).
        sensed = [self._imu(motion, frame, h.log_weight) for (motion, _), h in zip(predicted, state.hypotheses)]
        branches = []  # (parent, motion, log weight) for each hypothesis that a pose continues
        held = []  # each hypothesis that took no pose, with the likelihood it gave the poses
        for parent, (motion, weight) in enumerate(sensed):
            likelihoods = []
            for rotation, position, covariance in zip(frame.rotations, frame.positions, frame.covariances):
                innovation = _pose_innovation(motion, rotation, position, covariance)
                likelihoods.append(innovation.log_likelihood)
                if innovation.normalised_square <= self.gate:
                    branches.append((parent, _corrected(motion, innovation), weight + innovation.log_likelihood))
            if not any(b[0] == parent for b in branches):
                held.append((parent, motion, weight + (max(likelihoods) if likelihoods else 0.0)))
        if frame.rotations.shape[0] and not branches:
            # No hypothesis takes any pose: an outlier, unless that has lasted too long.
            since = state.rejected_since if state.rejected_since is not None else time
            if time - since > self.restart_after:
                return self._start(time, frame, "restarted")
            kept = [(parent, motion, weight) for parent, (motion, weight) in enumerate(sensed)]
            return self._finish(time, kept, predicted, frame, since, "rejected")
        status = "tracked" if frame.rotations.shape[0] else "predicted"
        return self._finish(time, branches + held, predicted, frame, None, status)

    def _start(self, time: float, frame: _Frame, status: str) -> _Step:
        """One hypothesis per pose of the frame, at rest within the initial spreads."""
        hypotheses = []
        for rotation, position, covariance in zip(frame.rotations, frame.positions, frame.covariances):
            full = np.zeros((12, 12))
            full[_POSE, _POSE] = covariance
            full[_ANGULAR, _ANGULAR] = self.initial_angular_velocity_sigma**2 * np.eye(3)
            full[_VELOCITY, _VELOCITY] = self.initial_velocity_sigma**2 * np.eye(3)
            hypotheses.append(self._imu(Motion(rotation, position, np.zeros(3), np.zeros(3), full), frame, 0.0))
        best = max(weight for _, weight in hypotheses)
        hypotheses = [Hypothesis(motion, weight - best) for motion, weight in hypotheses
                      if weight - best >= math.log(self.prune_ratio)]
        count = len(hypotheses)
        state = TrackState(time, tuple(sorted(hypotheses, key=lambda h: -h.log_weight)))
        return _Step(state, (-1,) * count, (None,) * count, (None,) * count,
                     "ambiguous" if count > 1 else status)

    def _imu(self, motion: Motion, frame: _Frame, log_weight: float) -> tuple[Motion, float]:
        """The motion corrected by the frame's gyroscope and gravity readings, and `log_weight`
        plus their log likelihood."""
        for reading, innovation, sigma in ((frame.gyro, _gyro_innovation, self.gyro_sigma),
                                           (frame.gravity, _gravity_innovation, self.gravity_sigma)):
            if reading is not None:
                measured = innovation(motion, reading, sigma)
                motion, log_weight = _corrected(motion, measured), log_weight + measured.log_likelihood
        return motion, log_weight

    def _finish(self, time, candidates, predicted, frame, rejected_since, status) -> _Step:
        """Prune the candidates (parent, motion, log weight)."""
        candidates.sort(key=lambda c: -c[2])
        best = candidates[0][2]
        survivors = []
        for candidate in candidates:
            if candidate[2] - best < math.log(self.prune_ratio) or len(survivors) == self.max_hypotheses:
                break
            # Two branches that have come to the same pose are one hypothesis: keep the likelier.
            if not any(_same(candidate[1], kept[1], self.merge_distance) for kept in survivors):
                survivors.append(candidate)
        hypotheses = tuple(Hypothesis(motion, weight - best) for _, motion, weight in survivors)
        state = TrackState(time, hypotheses, rejected_since)
        parents = tuple(parent for parent, _, _ in survivors)
        if len(hypotheses) > 1:
            status = "ambiguous"
        return _Step(state, parents, tuple(predicted[p][0] for p in parents),
                     tuple(predicted[p][1] for p in parents), status)


def _same(motion: Motion, other: Motion, distance: float) -> bool:
    """Whether two motions' poses lie within squared Mahalanobis `distance` of each other."""
    difference = np.concatenate((rot.to_rotvec(motion.rotation @ other.rotation.T), motion.position - other.position))
    spread = motion.covariance[_POSE, _POSE] + other.covariance[_POSE, _POSE]
    return float(difference @ np.linalg.solve(spread, difference)) < distance


def _estimate(state: TrackState, status: str) -> TrackedPose:
    if not state.hypotheses:
        nan = np.full(3, np.nan)
        return TrackedPose(Pose._trusted(np.full((3, 3), np.nan), nan.copy()), np.full((6, 6), np.nan), nan.copy(),
                           nan.copy(), status, 0)
    motion = state.hypotheses[0].motion
    return TrackedPose(Pose._trusted(motion.rotation.copy(), motion.position.copy()),
                       motion.covariance[_POSE, _POSE].copy(), motion.angular_velocity.copy(), motion.velocity.copy(),
                       status, len(state.hypotheses))
