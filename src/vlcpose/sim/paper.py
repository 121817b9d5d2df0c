"""Section VI's scenarios: the occlusion of Fig. 2 / Fig. 3(b) and the experiment of Table III / Fig. 10."""

from __future__ import annotations

import numpy as np

from ..model import rotation as rot
from ..model.luminaire import Luminaire
from ..model.pose import Pose
from ..vision.lines import fit_line
from .scenes import Scenes, table3_camera

# Fig. 2: the visible share of each edge next to the hidden p2, and points sampled per image.
VISIBLE_FRACTION = 0.5
EDGE_SAMPLES = 10
# Table III / Fig. 10: the LED array, the receiver grid and its height, the tilt of the DH case.
EXPERIMENT_LEDS = np.array([[0, 0, 175], [0, 40, 175], [40, 40, 175], [40, 0, 175]]) / 100.0
EXPERIMENT_POINTS = np.array([(x, y) for x in (5, 25, 45) for y in (5, 25, 45)]) / 100.0
EXPERIMENT_HEIGHT = 0.27
EXPERIMENT_TILT_DEG = 10.0
EXPERIMENT_RECEIVER_TILT_DEG = 10.0
EXPERIMENT_MARGIN_PX = 10
# Pixel noise of an LED centroid on the Table III camera, and the survey error of the LED
# coordinates (docs/reproduction.md).
EXPERIMENT_SIGMA_PX = 0.5
EXPERIMENT_SURVEY_M = 0.002


def occluded_observation(scenes: Scenes, sigma_px: float, images: int, seed: int):
    """p2 hidden as Fig. 2: returns points (N, 4, 2) with a NaN row for p2 and edge_lines (N, 4, 3).

    The visible vertices get the usual noise averaged over `images`. l12 and l23 are fitted by
    total least squares to EDGE_SAMPLES points per image spread over the VISIBLE_FRACTION of
    each edge next to p1 and p3 (the part near p2 is behind the occluder), each point with white
    Gaussian noise of `sigma_px` per coordinate. l34 and l41 are not needed and are NaN.
    """
    rng = np.random.default_rng(seed)
    pixels = scenes.pixels
    n = pixels.shape[0]
    noise = rng.normal(0.0, sigma_px, (images, n, 4, 2)).mean(axis=0) if sigma_px > 0 else 0.0
    points = pixels + noise
    points[:, 1] = np.nan
    lines = np.full((n, 4, 3), np.nan)
    fractions = np.linspace(0.0, VISIBLE_FRACTION, EDGE_SAMPLES)
    for line, start in ((0, 0), (1, 2)):
        edge = pixels[:, 1] - pixels[:, start]
        samples = pixels[:, None, start] + fractions[None, :, None] * edge[:, None, :]
        samples = np.broadcast_to(samples[None], (images,) + samples.shape)
        samples = (samples + rng.normal(0.0, sigma_px, samples.shape)).transpose(1, 0, 2, 3).reshape(n, -1, 2)
        lines[:, line] = fit_line(samples)
    return points, lines


def experiment_luminaire(tilted: bool) -> Luminaire:
    """The 40 cm four-LED array at 175 cm; tilted by EXPERIMENT_TILT_DEG about Y^w through its
    centre for the different-height case."""
    if not tilted:
        return Luminaire(EXPERIMENT_LEDS)
    centre = EXPERIMENT_LEDS.mean(axis=0)
    turn = rot.from_rotvec(np.array([0.0, np.radians(EXPERIMENT_TILT_DEG), 0.0]))
    return Luminaire(centre + (EXPERIMENT_LEDS - centre) @ turn.T)


def experiment_scenes(tilted: bool, repeats: int, seed: int) -> Scenes:
    """The nine receiver points of Fig. 10 at 27 cm, each `repeats` times, with random tilts:
    the optical axis up (+Z^w) turned by up to EXPERIMENT_RECEIVER_TILT_DEG in a uniform
    direction, and a uniform yaw; a tilt that puts an LED within EXPERIMENT_MARGIN_PX of the
    image border is drawn again."""
    rng = np.random.default_rng(seed)
    camera = table3_camera()
    luminaire = experiment_luminaire(tilted)
    n = repeats * len(EXPERIMENT_POINTS)
    grid = np.tile(EXPERIMENT_POINTS, (repeats, 1))
    position = np.column_stack((grid, np.full(n, EXPERIMENT_HEIGHT)))
    rotation = np.empty((n, 3, 3))
    pending = np.arange(n)
    # Redraw the tilt of any receiver that would not see all four LEDs.
    while pending.size:
        m = pending.size
        tilt = np.radians(EXPERIMENT_RECEIVER_TILT_DEG) * np.sqrt(rng.uniform(0, 1, m))
        azimuth = rng.uniform(-np.pi, np.pi, m)
        axis = np.column_stack((np.sin(tilt) * np.cos(azimuth), np.sin(tilt) * np.sin(azimuth), np.cos(tilt)))
        # With world_from_camera = identity the optical axis +Z^c already points up (+Z^w).
        rotation[pending] = _align_batch(np.array([0.0, 0.0, 1.0]), axis) @ rot.rot_z(rng.uniform(-np.pi, np.pi, m))
        poses = Pose(rotation[pending], position[pending])
        pixels = camera.project(poses.world_to_camera(np.broadcast_to(luminaire.vertices_world, (m, 4, 3))))
        margin = EXPERIMENT_MARGIN_PX
        inside = np.all(
            (pixels >= margin) & (pixels <= (camera.width - 1 - margin, camera.height - 1 - margin)), axis=(1, 2)
        )
        pending = pending[~inside]
    poses = Pose(rotation, position)
    vertices = poses.world_to_camera(np.broadcast_to(luminaire.vertices_world, (n, 4, 3)))
    return Scenes(camera, luminaire, poses, camera.project(vertices), seed)


def _align_batch(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Minimal rotations (N, 3, 3) taking unit vector a (3,) to unit vectors b (N, 3)."""
    axis = np.cross(a, b)
    angle = np.arctan2(np.linalg.norm(axis, axis=-1), b @ a)
    norm = np.linalg.norm(axis, axis=-1, keepdims=True)
    unit = np.where(norm > 0, axis / np.where(norm > 0, norm, 1.0), 0.0)
    return rot.from_rotvec(unit * angle[:, None])


def surveyed(luminaire: Luminaire, seed: int) -> Luminaire:
    """The luminaire as a survey with EXPERIMENT_SURVEY_M standard error per coordinate would
    broadcast it (the parallelogram is restored by moving P4, as a transmitter must send one)."""
    rng = np.random.default_rng(seed)
    v = luminaire.vertices_world + rng.normal(0.0, EXPERIMENT_SURVEY_M, (4, 3))
    v[3] = v[0] + v[2] - v[1]
    # Luminaire.__post_init__ replaces a None tolerance by the default it resolves.
    assert luminaire.tolerance is not None
    return Luminaire(v, tolerance=max(luminaire.tolerance, 10 * EXPERIMENT_SURVEY_M))
