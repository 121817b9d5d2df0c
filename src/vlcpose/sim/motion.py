"""Seeded motion: a person walking with a phone and a ground robot, seen frame by frame.

Each trajectory is a smooth function of time (the true pose); a recording samples it at a frame
rate and gives, per frame, the luminaire's image points (through `Camera.project`, with white
pixel noise), whether the luminaire is in view, and a phone-grade IMU's readings:

- gyroscope: the camera-frame angular velocity plus a bias and white noise. The bias starts at
  `gyro_bias_sigma` (default 0.01 rad/s per axis) and walks (`gyro_bias_walk`, default
  1e-4 rad/s^2/sqrt(Hz)); the noise density is `gyro_noise_density` (default
  0.005 rad/s/sqrt(Hz), so 0.027 rad/s per reading at 30 Hz);
- gravity: the camera-frame direction of gravity (down) as an accelerometer's low-passed reading
  gives it, turned by white noise of `gravity_sigma` per axis across it (default 1 degree).

A frame is out of view when a vertex is behind the camera or within `margin_px` of the image's
border, or when it falls in one of the `dropouts` intervals (the luminaire hidden, not decoded).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import OptionError
from ..estimation.bounds import crlb
from ..estimation.result import PoseResult
from ..estimation.solving import solve
from ..model import rotation as rot
from ..model.camera import Camera
from ..model.luminaire import Luminaire
from ..model.pose import Pose
from .scenes import table2_camera, table2_luminaire

_DOWN = np.array([0.0, 0.0, -1.0])
# Half the time step of the central difference that gives the true angular velocity, s.
_RATE_STEP = 1e-4


@dataclass(frozen=True)
class Imu:
    """A phone-grade IMU (the module docstring): gyro_noise_density rad/s/sqrt(Hz);
    gyro_bias_sigma rad/s, the initial bias's spread per axis; gyro_bias_walk rad/s^2/sqrt(Hz);
    gravity_sigma rad."""

    gyro_noise_density: float = 0.005
    gyro_bias_sigma: float = 0.01
    gyro_bias_walk: float = 1e-4
    gravity_sigma: float = math.radians(1.0)


@dataclass(frozen=True, eq=False)
class Recording:
    """T frames of a trajectory.

    times (T,) s; poses: the true batch `Pose` (T); camera, luminaire; pixels (T, 4, 2) the noisy
    image points of P1..P4 (NaN out of view); visible (T,) bool; sigma_px the pixel noise;
    angular_velocity (T, 3) rad/s, the true camera-frame angular velocity; gyro (T, 3) rad/s and
    gravity (T, 3) unit, the IMU's readings; imu: its model; seed.
    """

    times: np.ndarray
    poses: Pose
    camera: Camera
    luminaire: Luminaire
    pixels: np.ndarray
    visible: np.ndarray
    sigma_px: float
    angular_velocity: np.ndarray
    gyro: np.ndarray
    gravity: np.ndarray
    imu: Imu
    seed: int

    def __len__(self) -> int:
        return self.times.size


def tracking_luminaire() -> Luminaire:
    """A 60 cm x 20 cm panel at the centre of Table II's 3 m ceiling: small enough to stay whole
    in Table II's camera from a walker's phone (about 2 m away) and a robot's upward camera."""
    return table2_luminaire(width=0.2, length=0.6)


def oriented(forward: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """world_from_camera rotations (N, 3, 3) with the optical axis along `forward` (N, 3) and the
    image's top towards `heading` (N, 3), which must not be parallel to it: a phone or a robot's
    camera held with its top edge in the direction of travel."""
    forward = forward / np.linalg.norm(forward, axis=-1, keepdims=True)
    up = heading - np.sum(heading * forward, axis=-1, keepdims=True) * forward
    down = -up / np.linalg.norm(up, axis=-1, keepdims=True)
    return np.stack((np.cross(down, forward), down, forward), axis=-1)


def _walker(rng: np.random.Generator, luminaire: Luminaire, speed: tuple[float, float]):
    """A walker circling under the luminaire, phone in hand, camera on the luminaire: a function
    of times (N,) -> (rotations (N, 3, 3), positions (N, 3))."""
    centre = luminaire.center
    radius = rng.uniform(0.8, 1.1)
    height = rng.uniform(1.3, 1.5)
    turn = rng.choice((-1.0, 1.0))
    start = rng.uniform(-np.pi, np.pi)
    mean, spread = (speed[0] + speed[1]) / 2, (speed[1] - speed[0]) / 2
    period, phase = rng.uniform(20, 40), rng.uniform(-np.pi, np.pi)
    step_rate, sway_rate = rng.uniform(1.6, 2.0), rng.uniform(0.8, 1.0)
    phases = rng.uniform(-np.pi, np.pi, 6)

    def at(t):
        # Walking speed mean + spread sin(2 pi t / period + phase), integrated into the arc length.
        arc = mean * t - spread * period / (2 * np.pi) * (np.cos(2 * np.pi * t / period + phase) - np.cos(phase))
        angle = start + turn * arc / radius
        radial = np.stack((np.cos(angle), np.sin(angle), 0 * angle), axis=-1)
        heading = turn * np.stack((-np.sin(angle), np.cos(angle), 0 * angle), axis=-1)
        sway = 0.04 * np.sin(2 * np.pi * sway_rate * t + phases[0])  # the hand, sideways, m
        bob = 0.03 * np.sin(2 * np.pi * step_rate * t + phases[1])  # the steps, vertically, m
        position = centre + (radius + sway)[:, None] * radial
        position[:, 2] = height + bob
        # The user looks about the luminaire (within about 5 degrees of its centre).
        glance = 0.15 * np.stack(
            (np.sin(2 * np.pi * 0.11 * t + phases[2]), np.sin(2 * np.pi * 0.07 * t + phases[3]), 0 * t), axis=-1
        )
        rotation = oriented(centre + glance - position, heading)
        # The wrist's tremble about the camera's own axes, 2 and 1.5 degrees.
        wobble = np.radians(
            np.stack(
                (
                    2.0 * np.sin(2 * np.pi * sway_rate * t + phases[4]),
                    1.5 * np.sin(2 * np.pi * step_rate * t + phases[5]),
                    0 * t,
                ),
                axis=-1,
            )
        )
        return rotation @ rot.from_rotvec(wobble), position

    return at


def _robot(rng: np.random.Generator, luminaire: Luminaire, speed: tuple[float, float]):
    """A ground robot on an ellipse under the luminaire, camera 25 cm up looking straight up, its
    top towards the direction of travel: yaw turns of up to about 2 rad/s at the ellipse's ends,
    the speed varying between `speed`'s ends as its axes' ratio makes it."""
    centre = luminaire.center
    major = rng.uniform(0.5, 0.6)
    minor = major * speed[0] / speed[1]
    # The parameter's rate that makes the speed run from minor * rate to major * rate.
    rate = speed[1] / major
    start, turn = rng.uniform(-np.pi, np.pi), rng.choice((-1.0, 1.0))

    def at(t):
        s = start + turn * rate * t
        position = np.stack((centre[0] + major * np.cos(s), centre[1] + minor * np.sin(s), 0.25 + 0 * s), axis=-1)
        heading = turn * np.stack((-major * np.sin(s), minor * np.cos(s), 0 * s), axis=-1)
        forward = np.broadcast_to((0.0, 0.0, 1.0), position.shape)
        return oriented(forward, heading), position

    return at


TRAJECTORIES = {"walking": _walker, "robot": _robot}
SPEEDS = {"walking": (0.5, 1.5), "robot": (0.5, 0.8)}


def record(
    kind: str,
    seconds: float = 60.0,
    rate: float = 30.0,
    seed: int = 0,
    sigma_px: float = 0.5,
    dropouts=(),
    camera: Camera | None = None,
    luminaire: Luminaire | None = None,
    speed=None,
    imu: Imu | None = None,
    margin_px: float = 5.0,
) -> Recording:
    """A seeded recording of trajectory `kind` ("walking" or "robot", `TRAJECTORIES`).

    seconds: its length; rate: frames per second (30-1500 Hz are the cameras in mind);
    sigma_px: pixel noise per coordinate; dropouts: ((start, end), ...) s, intervals with the
    luminaire out of view; camera (default Table II's), luminaire (default
    `tracking_luminaire()`); speed: (slowest, fastest) m/s (default: a walker's 0.5-1.5, a
    robot's 0.5-0.8);
    imu: the `Imu` (its defaults: a phone's).
    """
    if kind not in TRAJECTORIES:
        raise OptionError(f"kind must be one of {sorted(TRAJECTORIES)}, got {kind!r}")
    for name, value in (("seconds", seconds), ("rate", rate)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise OptionError(f"{name} must be a positive number, got {value!r}")
    if not (isinstance(sigma_px, (int, float)) and math.isfinite(sigma_px) and sigma_px >= 0):
        raise OptionError(f"sigma_px must be a non-negative number, got {sigma_px!r}")
    speed = speed or SPEEDS[kind]
    if len(speed) != 2 or not 0 < speed[0] <= speed[1]:
        raise OptionError(f"speed must be (slowest, fastest) with 0 < slowest <= fastest, got {speed!r}")
    camera, luminaire, imu = camera or table2_camera(), luminaire or tracking_luminaire(), imu or Imu()
    rng = np.random.default_rng(seed)
    at = TRAJECTORIES[kind](rng, luminaire, speed)
    times = np.arange(int(round(seconds * rate))) / rate
    rotations, positions = at(times)
    poses = Pose(rotations, positions)
    before, _ = at(times - _RATE_STEP)
    after, _ = at(times + _RATE_STEP)
    angular_velocity = rot.to_rotvec(np.swapaxes(before, -1, -2) @ after) / (2 * _RATE_STEP)

    vertices = poses.world_to_camera(np.broadcast_to(luminaire.vertices_world, (times.size, 4, 3)))
    clean = camera.project(vertices)
    visible = (
        np.all(vertices[..., 2] > 0, axis=1)
        & np.all((clean[..., 0] >= margin_px) & (clean[..., 0] <= camera.width - 1 - margin_px), axis=1)
        & np.all((clean[..., 1] >= margin_px) & (clean[..., 1] <= camera.height - 1 - margin_px), axis=1)
    )
    for interval in dropouts:
        start, end = interval
        visible &= ~((times >= start) & (times < end))
    pixels = clean + rng.normal(0.0, sigma_px, clean.shape)
    pixels[~visible] = np.nan

    dt = 1.0 / rate
    bias = rng.normal(0.0, imu.gyro_bias_sigma, 3) + np.cumsum(
        rng.normal(0.0, imu.gyro_bias_walk * math.sqrt(dt), (times.size, 3)), axis=0
    )
    gyro = angular_velocity + bias + rng.normal(0.0, imu.gyro_noise_density * math.sqrt(rate), (times.size, 3))
    down = _DOWN @ poses.rotation  # rotation.T @ down, row by row
    tilt = rot.from_rotvec(rng.normal(0.0, imu.gravity_sigma, (times.size, 3)))
    gravity = (tilt @ down[..., None])[..., 0]
    return Recording(
        times, poses, camera, luminaire, pixels, visible, float(sigma_px), angular_velocity, gyro, gravity, imu, seed
    )


def solve_recording(recording: Recording, **options) -> PoseResult:
    """`vlcpose.solve` ("ml", at the recording's sigma_px unless `options` say otherwise) on the
    frames in view, as a batch `PoseResult` of all T frames: the frames out of view get a NaN
    pose, status "degenerate" and a NaN covariance, as `solve` gives a scene without a pose."""
    if options.get("method", "ml") == "ml":
        options.setdefault("sigma_px", max(recording.sigma_px, 1e-3))
    seen = np.flatnonzero(recording.visible)
    count = len(recording)
    rotations, positions = np.full((count, 3, 3), np.nan), np.full((count, 3), np.nan)
    alternative_rotations, alternative_positions = rotations.copy(), positions.copy()
    covariances, rms = np.full((count, 6, 6), np.nan), np.full(count, np.nan)
    alternative_covariances, alternative_rms, likelihoods = covariances.copy(), rms.copy(), rms.copy()
    status = np.full(count, "degenerate", dtype="<U16")
    if seen.size:
        result = solve(recording.pixels[seen], recording.camera, recording.luminaire, **options)
        rotations[seen], positions[seen], rms[seen], status[seen] = (
            result.pose.rotation,
            result.pose.position,
            result.reprojection_rms,
            result.status,
        )
        if result.covariance is not None:
            covariances[seen] = result.covariance
        if result.alternative is not None:
            alternative_rotations[seen] = result.alternative.rotation
            alternative_positions[seen] = result.alternative.position
        if result.alternative_covariance is not None:
            alternative_covariances[seen] = result.alternative_covariance
            alternative_rms[seen] = result.alternative_reprojection_rms
            likelihoods[seen] = result.alternative_likelihood
    return PoseResult(
        Pose(rotations, positions),
        rms,
        status == "ok",
        status,
        options.get("method", "ml"),
        recording.pixels,
        covariances,
        Pose(alternative_rotations, alternative_positions),
        alternative_covariances,
        alternative_rms,
        likelihoods,
    )


def alternative_covariances(recording: Recording, result: PoseResult) -> np.ndarray:
    """The first-order covariance (`vlcpose.crlb`, the formula of `solve`'s own covariance) of each
    ambiguous frame's `alternative` pose, at the recording's pixel noise: (T, 6, 6), NaN where a
    frame has no alternative. `PoseResult.covariance` is the first pose's only; the tracker takes
    these for the second (`vlcpose.track(..., alternative_covariances=)`)."""
    out = np.full((len(recording), 6, 6), np.nan)
    if result.alternative is None:
        return out
    ambiguous = np.flatnonzero((result.status == "ambiguous") & np.isfinite(result.alternative.position).all(axis=1))
    if ambiguous.size:
        out[ambiguous] = crlb(
            recording.camera, recording.luminaire, result.alternative[ambiguous], max(recording.sigma_px, 1e-3)
        )
    return out
