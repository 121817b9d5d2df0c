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

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from . import rotation as rot
from ._checks import as_float_array, finite, positive_scalar
from .errors import NonFiniteError, OptionError, ShapeError
from .pose import Pose
from .solving import _ROS_ORDER, PoseResult

# Error-state layout: (omega, position, angular velocity, velocity), three numbers each.
_POSE, _RATE = slice(0, 6), slice(6, 12)
_OMEGA, _POSITION, _ANGULAR, _VELOCITY = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12)
_DOWN = np.array([0.0, 0.0, -1.0])
_MEASURING = ("ok", "ambiguous")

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


def chi_square_quantile_6(probability: float) -> float:
    """The `probability` quantile of the chi-square law with 6 degrees of freedom, whose upper
    tail is exp(-x/2) (1 + x/2 + x^2/8) in closed form (no SciPy in the package)."""
    low, high = 0.0, 1000.0
    for _ in range(200):
        middle = 0.5 * (low + high)
        half = middle / 2
        if math.exp(-half) * (1 + half + half * half / 2) > 1 - probability:
            low = middle
        else:
            high = middle
    return 0.5 * (low + high)


def _rotation_jacobian(rotvec: np.ndarray) -> np.ndarray:
    """The left Jacobian of SO(3) at `rotvec` (3,): exp([rotvec + d]x) = exp([J d]x) exp([rotvec]x)
    to first order in d."""
    angle = float(np.linalg.norm(rotvec))
    k = rot.cross_matrix(rotvec)
    if angle < 1e-6:
        return np.eye(3) + 0.5 * k + k @ k / 6.0
    return (np.eye(3) + (1 - math.cos(angle)) / angle**2 * k
            + (angle - math.sin(angle)) / angle**3 * (k @ k))


def _transition(motion: Motion, dt: float) -> np.ndarray:
    """The error state's transition over `dt` seconds, (12, 12)."""
    turn = motion.angular_velocity * dt
    transition = np.eye(12)
    transition[_OMEGA, _OMEGA] = rot.from_rotvec(turn)
    transition[_OMEGA, _ANGULAR] = dt * _rotation_jacobian(turn)
    transition[_POSITION, _VELOCITY] = dt * np.eye(3)
    return transition


@functools.lru_cache(maxsize=64)
def _process_noise(dt: float, angular_density: float, linear_density: float) -> np.ndarray:
    """White angular and linear acceleration integrated over `dt` into (pose, velocity), (12, 12),
    read-only (cached: frames mostly come at one rate)."""
    # In the (pose, rate) order of each of the two groups: rotation with angular velocity,
    # position with velocity; the error state interleaves the groups as (pose, pose, rate, rate).
    block = np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
    densities = np.diag([angular_density, linear_density])
    noise = np.kron(block, np.kron(densities, np.eye(3)))
    noise.setflags(write=False)
    return noise


def _symmetric(matrix: np.ndarray) -> np.ndarray:
    return 0.5 * (matrix + matrix.T)


def _predict(motion: Motion, dt: float, noise: np.ndarray) -> tuple[Motion, np.ndarray]:
    """The motion `dt` seconds on, and the transition used (for the smoother)."""
    transition = _transition(motion, dt)
    covariance = _symmetric(transition @ motion.covariance @ transition.T + noise)
    moved = Motion(rot.from_rotvec(motion.angular_velocity * dt) @ motion.rotation,
                   motion.position + motion.velocity * dt, motion.angular_velocity, motion.velocity, covariance)
    return moved, transition


def _inject(motion: Motion, error: np.ndarray, covariance: np.ndarray) -> Motion:
    """The motion corrected by the error-state estimate `error` (12,)."""
    return Motion(rot.from_rotvec(error[_OMEGA]) @ motion.rotation, motion.position + error[_POSITION],
                  motion.angular_velocity + error[_ANGULAR], motion.velocity + error[_VELOCITY], covariance)


@dataclass(frozen=True, eq=False)
class _Innovation:
    """A linearised measurement of a motion: residual (m,), jacobian (m, 12), noise (m, m); the
    innovation covariance, its normalised square and the log likelihood."""

    residual: np.ndarray
    jacobian: np.ndarray
    noise: np.ndarray
    covariance: np.ndarray = field(init=False)
    normalised_square: float = field(init=False)
    log_likelihood: float = field(init=False)

    def with_prior(self, prior: np.ndarray) -> _Innovation:
        covariance = _symmetric(self.jacobian @ prior @ self.jacobian.T + self.noise)
        solved = np.linalg.solve(covariance, self.residual)
        square = float(self.residual @ solved)
        _, log_det = np.linalg.slogdet(2 * np.pi * covariance)
        object.__setattr__(self, "covariance", covariance)
        object.__setattr__(self, "normalised_square", square)
        object.__setattr__(self, "log_likelihood", -0.5 * (square + log_det))
        return self


def _pose_innovation(motion: Motion, rotation: np.ndarray, position: np.ndarray, noise: np.ndarray) -> _Innovation:
    residual = np.concatenate((rot.to_rotvec(rotation @ motion.rotation.T), position - motion.position))
    jacobian = np.zeros((6, 12))
    jacobian[:, _POSE] = np.eye(6)
    return _Innovation(residual, jacobian, noise).with_prior(motion.covariance)


def _gyro_innovation(motion: Motion, rate_camera: np.ndarray, sigma: float) -> _Innovation:
    """The gyroscope reads rotation.T @ angular_velocity (camera frame)."""
    camera_from_world = motion.rotation.T
    jacobian = np.zeros((3, 12))
    jacobian[:, _OMEGA] = camera_from_world @ rot.cross_matrix(motion.angular_velocity)
    jacobian[:, _ANGULAR] = camera_from_world
    residual = rate_camera - camera_from_world @ motion.angular_velocity
    return _Innovation(residual, jacobian, sigma**2 * np.eye(3)).with_prior(motion.covariance)


def _gravity_innovation(motion: Motion, down_camera: np.ndarray, sigma: float) -> _Innovation:
    """Gravity reads rotation.T @ (0, 0, -1); only its two directions across the predicted one
    carry information (the reading is a unit vector)."""
    predicted = motion.rotation.T @ _DOWN
    helper = np.eye(3)[np.argmin(np.abs(predicted))]
    across = np.cross(predicted, helper)
    across /= np.linalg.norm(across)
    basis = np.stack((across, np.cross(predicted, across)))
    jacobian = np.zeros((2, 12))
    jacobian[:, _OMEGA] = basis @ motion.rotation.T @ rot.cross_matrix(_DOWN)
    return _Innovation(basis @ (down_camera - predicted), jacobian, sigma**2 * np.eye(2)).with_prior(motion.covariance)


def _corrected(motion: Motion, innovation: _Innovation) -> Motion:
    """The Kalman update, Joseph's form (it keeps the covariance symmetric positive definite)."""
    gain = np.linalg.solve(innovation.covariance, innovation.jacobian @ motion.covariance).T
    keep = np.eye(12) - gain @ innovation.jacobian
    covariance = _symmetric(keep @ motion.covariance @ keep.T + gain @ innovation.noise @ gain.T)
    return _inject(motion, gain @ innovation.residual, covariance)


@dataclass(frozen=True, eq=False)
class _Frame:
    """One frame's measurements, checked: poses (K, 3, 3) and (K, 3) with their covariances
    (K, 6, 6), K = 0, 1 or 2 (an ambiguous frame's two); gyro (3,) or None; gravity (3,) or None."""

    rotations: np.ndarray
    positions: np.ndarray
    covariances: np.ndarray
    gyro: np.ndarray | None
    gravity: np.ndarray | None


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


def _time(time, previous: float | None) -> float:
    try:
        value = float(time)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"time must be a number of seconds, got {time!r}") from exc
    if not math.isfinite(value):
        raise NonFiniteError(f"time must be finite, got {time!r}")
    if previous is not None and value < previous:
        raise OptionError(f"time must not go back: {value!r} s after {previous!r} s")
    return value


def _covariance(value, name: str) -> np.ndarray:
    matrix = finite(as_float_array(value, name), name)
    if matrix.shape != (6, 6):
        raise ShapeError(f"{name} must have shape (6, 6), got {matrix.shape}")
    if not np.allclose(matrix, matrix.T, rtol=1e-9, atol=1e-15) or np.any(np.linalg.eigvalsh(matrix) <= 0):
        raise OptionError(f"{name} must be symmetric positive definite")
    return matrix


def _unit_or_none(value, name: str, normalise: bool):
    """(3,) finite, or None (also for a NaN reading: that sensor has no sample this frame)."""
    if value is None:
        return None
    vector = as_float_array(value, name)
    if vector.shape != (3,):
        raise ShapeError(f"{name} must have shape (3,), got {vector.shape}")
    if np.isnan(vector).all():
        return None
    finite(vector, name)
    if normalise:
        norm = float(np.linalg.norm(vector))
        if norm == 0:
            raise OptionError(f"{name} must be a non-zero vector")
        vector = vector / norm
    return vector


def _frame(result, gyro, gravity, fallback_covariance) -> _Frame:
    if result is not None and not isinstance(result, PoseResult):
        raise OptionError(f"result must be a vlcpose.PoseResult or None, got {type(result).__name__}")
    if result is not None and result.pose.is_batch:
        raise ShapeError(f"result must be one frame's PoseResult, got a batch of {len(result)}")
    rotations, positions, covariances = np.empty((0, 3, 3)), np.empty((0, 3)), np.empty((0, 6, 6))
    if result is not None and result.status in _MEASURING and np.isfinite(result.pose.position).all():
        covariance = result.covariance if result.covariance is not None else fallback_covariance
        if covariance is None:
            raise OptionError("result carries no covariance (a method other than \"ml\"): give the Tracker a"
                              " pose_covariance")
        poses = [result.pose]
        alternative = result.alternative
        if result.status == "ambiguous" and alternative is not None and np.isfinite(alternative.position).all():
            poses.append(alternative)
        if np.isfinite(covariance).all():
            rotations = np.stack([p.rotation for p in poses])
            positions = np.stack([p.position for p in poses])
            covariances = np.broadcast_to(covariance, (len(poses), 6, 6))
    return _Frame(rotations, positions, covariances, _unit_or_none(gyro, "gyro", False),
                  _unit_or_none(gravity, "gravity", True))


def _sequence(value, name: str, count: int):
    """(T, 3) readings or None; a NaN row is a frame without that reading."""
    if value is None:
        return [None] * count
    array = as_float_array(value, name)
    if array.shape != (count, 3):
        raise ShapeError(f"{name} must have shape ({count}, 3) for {count} frames, got {array.shape}")
    return list(array)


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


def _mask(measured, count: int) -> np.ndarray:
    if measured is None:
        return np.ones(count, dtype=bool)
    mask = np.asarray(measured)
    if mask.dtype != bool or mask.shape != (count,):
        raise ShapeError(f"measured must be a boolean array of shape ({count},) for {count} frames,"
                         f" got {mask.dtype} {mask.shape}")
    return mask


def _frame_result(results: PoseResult, k: int) -> PoseResult:
    alternative = results.alternative[k] if results.alternative is not None else None
    covariance = results.covariance[k] if results.covariance is not None else None
    return PoseResult._trusted(results.pose[k], float(results.reprojection_rms[k]), bool(results.ok[k]),
                               str(results.status[k]), results.method, results.points[k], covariance, alternative)


def _smoothed(estimates: list, trail) -> list:
    """The RTS smoother along the likeliest hypothesis's trail, from its last frame back to where
    it started; the frames before that start keep the filter's estimates."""
    nodes = []
    while trail is not None:
        nodes.append(trail)
        trail = trail[4]
    nodes.reverse()
    out = list(estimates)
    later = nodes[-1][1]
    out[nodes[-1][0]] = later
    for node, following in zip(reversed(nodes[:-1]), reversed(nodes[1:])):
        _, filtered, _, _, _ = node
        _, _, prediction, transition, _ = following
        gain = np.linalg.solve(prediction.covariance, transition @ filtered.covariance).T
        error = np.concatenate((rot.to_rotvec(later.rotation @ prediction.rotation.T),
                                later.position - prediction.position,
                                later.angular_velocity - prediction.angular_velocity,
                                later.velocity - prediction.velocity))
        covariance = _symmetric(filtered.covariance + gain @ (later.covariance - prediction.covariance) @ gain.T)
        later = _inject(filtered, gain @ error, covariance)
        out[node[0]] = later
    return out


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


def pose_errors(estimated: Pose, true: Pose) -> np.ndarray:
    """The error of batch poses `estimated` against `true` in the covariance's parametrisation:
    (N, 6), the world-frame rotation vector (rad) then the position error (m)."""
    omega = rot.to_rotvec(estimated.rotation @ np.swapaxes(true.rotation, -1, -2))
    return np.concatenate((omega, estimated.position - true.position), axis=-1)


def nees(estimated: Pose, covariances: np.ndarray, true: Pose) -> np.ndarray:
    """Normalised estimation error squared of each pose, (N,): e^T covariance^-1 e with e from
    `pose_errors`; chi-square with 6 degrees of freedom when the covariance is honest. NaN where
    a pose or a covariance is NaN."""
    errors = pose_errors(estimated, true)
    valid = np.isfinite(errors).all(axis=1) & np.isfinite(covariances).all(axis=(1, 2))
    out = np.full(errors.shape[0], np.nan)
    solved = np.linalg.solve(covariances[valid], errors[valid][..., None])[..., 0]
    out[valid] = np.einsum("ni,ni->n", errors[valid], solved)
    return out


__all__ = ["STATUSES", "Hypothesis", "Motion", "Track", "TrackState", "TrackedPose", "Tracker", "nees",
           "pose_errors", "track", "chi_square_quantile_6"]
