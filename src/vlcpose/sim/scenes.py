"""Seeded random scenes: a camera somewhere in a room that sees the whole luminaire.

The receiver rule (the paper does not give one): position uniform in the room's floor plan and
in `height_range`; the optical axis aimed at the luminaire's centre, then turned away from it by
an angle uniform in [0, `aim_offset_deg`] in a uniform direction; roll uniform in (-pi, pi].
A draw is kept when all four vertices are in front of the camera and at least `margin_px`
inside the image, and the camera is on the luminaire's lit side (below its plane), else drawn
again. The same seed gives the same scenes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import OptionError
from ..model import rotation as rot
from ..model.camera import Camera
from ..model.luminaire import Luminaire
from ..model.pose import Pose

ROOM = (5.0, 5.0, 3.0)


def table2_camera() -> Camera:
    """Table II's camera: 640 x 480, principal point (320, 240), fu = fv = 800."""
    return Camera(800.0, 800.0, 320.0, 240.0, 640, 480)


def table3_camera() -> Camera:
    """Table III's camera: f = 0.8 cm, dx = dy = 5.84e-4 cm, (u0, v0) = (960, 600), 1920 x 1200."""
    return Camera.from_pixel_size(0.8, 5.84e-4, 5.84e-4, 960.0, 600.0, 1920, 1200)


def table2_luminaire(width=0.40, tilt_deg=0.0, tilt_axis=(0.0, 1.0, 0.0), length=1.20) -> Luminaire:
    """Table II's luminaire: 120 cm along X^w, `width` along Y^w, centred on the 3 m ceiling of the
    5 m x 5 m room, tilted by `tilt_deg` about `tilt_axis` through its centre."""
    return Luminaire.rectangle(length, width, (ROOM[0] / 2, ROOM[1] / 2, ROOM[2]), tilt_deg, tilt_axis)


@dataclass(frozen=True, eq=False)
class Scenes:
    """N scenes: true poses (batch Pose) and noise-free pixels (N, 4, 2) of P1..P4."""

    camera: Camera
    luminaire: Luminaire
    poses: Pose
    pixels: np.ndarray
    seed: int

    def __len__(self) -> int:
        return self.pixels.shape[0]


def look_at(position, target, roll) -> np.ndarray:
    """world_from_camera rotations (N, 3, 3) whose optical axis (camera +Z) points from
    `position` (N, 3) to `target` (N, 3), turned by `roll` (N,) radians about that axis."""
    forward = target - position
    forward = forward / np.linalg.norm(forward, axis=-1, keepdims=True)
    reference = np.where(np.abs(forward[:, 2:3]) < 0.9, (0.0, 0.0, 1.0), (1.0, 0.0, 0.0))
    right = np.cross(forward, reference)
    right /= np.linalg.norm(right, axis=-1, keepdims=True)
    down = np.cross(forward, right)
    return np.stack((right, down, forward), axis=-1) @ rot.rot_z(roll)


def _perpendicular_turn(forward: np.ndarray, angle: np.ndarray, azimuth: np.ndarray) -> np.ndarray:
    """Turn unit vectors `forward` (N, 3) by `angle` towards a direction at `azimuth` around them."""
    reference = np.where(np.abs(forward[:, 2:3]) < 0.9, (0.0, 0.0, 1.0), (1.0, 0.0, 0.0))
    u = np.cross(forward, reference)
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    w = np.cross(forward, u)
    side = np.cos(azimuth)[:, None] * u + np.sin(azimuth)[:, None] * w
    return np.cos(angle)[:, None] * forward + np.sin(angle)[:, None] * side


def random_scenes(
    n: int,
    camera: Camera | None = None,
    luminaire: Luminaire | None = None,
    seed: int = 0,
    room: tuple[float, float, float] = ROOM,
    height_range: tuple[float, float] = (0.0, 2.0),
    aim_offset_deg: float = 10.0,
    margin_px: float = 5.0,
    max_view_deg: float | None = None,
) -> Scenes:
    """`n` random scenes of `luminaire` (default: Table II, 40 cm, level) seen by `camera`
    (default: Table II's), drawn by the rule in this module's docstring from `seed`.
    max_view_deg: if given, also reject cameras that see the luminaire's centre further than
    this from its normal (near edge-on views, whose pose is ill-conditioned)."""
    camera = camera or table2_camera()
    luminaire = luminaire or table2_luminaire()
    if n < 1:
        raise OptionError(f"n must be at least 1, got {n}")
    rng = np.random.default_rng(seed)
    center = luminaire.center
    lit_side = -luminaire.normal
    rotations, positions, pixels = [], [], []
    accepted, draws = 0, 0
    while accepted < n:
        m = max(64, 2 * (n - accepted))
        draws += m
        if draws > 1000 * n + 100_000:
            raise OptionError("no camera pose in the given room sees the whole luminaire; widen the ranges")
        position = np.column_stack(
            (rng.uniform(0, room[0], m), rng.uniform(0, room[1], m), rng.uniform(*height_range, m))
        )
        aim = center - position
        aim /= np.linalg.norm(aim, axis=-1, keepdims=True)
        offset = np.radians(aim_offset_deg) * rng.uniform(0, 1, m)
        axis = _perpendicular_turn(aim, offset, rng.uniform(-np.pi, np.pi, m))
        rotation = look_at(position, position + axis, rng.uniform(-np.pi, np.pi, m))
        pose = Pose(rotation, position)
        vertices_camera = pose.world_to_camera(np.broadcast_to(luminaire.vertices_world, (m, 4, 3)))
        pix = camera.project(vertices_camera)
        inside = (
            np.all(vertices_camera[..., 2] > 0, axis=1)
            & np.all((pix[..., 0] >= margin_px) & (pix[..., 0] <= camera.width - 1 - margin_px), axis=1)
            & np.all((pix[..., 1] >= margin_px) & (pix[..., 1] <= camera.height - 1 - margin_px), axis=1)
            & ((position - center) @ lit_side > 0)
        )
        if max_view_deg is not None:
            sight = (position - center) / np.linalg.norm(position - center, axis=-1, keepdims=True)
            inside &= sight @ lit_side > np.cos(np.radians(max_view_deg))
        keep = np.flatnonzero(inside)[: n - accepted]
        rotations.append(rotation[keep])
        positions.append(position[keep])
        pixels.append(pix[keep])
        accepted += keep.size
    poses = Pose(np.concatenate(rotations), np.concatenate(positions))
    return Scenes(camera, luminaire, poses, np.concatenate(pixels), seed)


def observe(pixels: np.ndarray, sigma_px: float, images: int = 1, seed: int = 0) -> np.ndarray:
    """Noisy pixels: the mean over `images` frames, each with white Gaussian noise of standard
    deviation `sigma_px` on every coordinate (Section VI-A). pixels: (N, 4, 2)."""
    rng = np.random.default_rng(seed)
    if sigma_px == 0:
        return np.array(pixels, dtype=float)
    noise = rng.normal(0.0, sigma_px, (images,) + np.shape(pixels)).mean(axis=0)
    return pixels + noise


def gravity_readings(poses: Pose, sigma_rad: float, seed: int = 0) -> np.ndarray:
    """What an IMU at rest would give `solve(gravity=)` for each pose: the camera-frame direction
    of gravity, R^T (0, 0, -1), turned by a random rotation of `sigma_rad` per axis (so by
    sigma_rad per axis across the direction, as `motion.Imu`'s readings), seeded. (N, 3) unit,
    or (3,) for one pose."""
    rotation = np.reshape(poses.rotation, (-1, 3, 3))
    rng = np.random.default_rng(seed)
    down = -rotation[:, 2, :]
    if sigma_rad > 0:
        down = (rot.from_rotvec(rng.normal(0.0, sigma_rad, (len(rotation), 3))) @ down[..., None])[..., 0]
    return down if poses.is_batch else down[0]


def orientation_errors(estimated: Pose, true: Pose) -> np.ndarray:
    """The paper's E_O = |Theta_true - Theta_est| for each Euler angle (phi, theta, psi), radians,
    wrapped to [0, pi]: (N, 3)."""
    difference = np.stack(estimated.euler(), axis=-1) - np.stack(true.euler(), axis=-1)
    return np.abs((difference + np.pi) % (2 * np.pi) - np.pi)
