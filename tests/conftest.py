import os

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, settings
from hypothesis import strategies as st

import vlcpose
from vlcpose.model import rotation as rot
from vlcpose.sim import random_scenes

settings.register_profile(
    "vlcpose",
    deadline=None,
    max_examples=40,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
# CI runs the same examples every time (a failure there is reproducible from its log); a
# developer's run explores new ones.
settings.register_profile("ci", parent=settings.get_profile("vlcpose"), derandomize=True)
settings.load_profile("ci" if os.environ.get("CI") else "vlcpose")


@st.composite
def cameras(draw, distorted=False):
    """Random pinhole cameras, fx != fy in general, with a moderate OpenCV distortion if asked."""
    fx = draw(st.floats(400.0, 1200.0))
    fy = fx * draw(st.floats(0.85, 1.15))
    width, height = draw(st.sampled_from([(640, 480), (1280, 720), (1920, 1200)]))
    cx = width / 2 + draw(st.floats(-20.0, 20.0))
    cy = height / 2 + draw(st.floats(-20.0, 20.0))
    dist = None
    if distorted:
        dist = (
            draw(st.floats(-0.3, 0.3)),
            draw(st.floats(-0.1, 0.1)),
            draw(st.floats(-0.002, 0.002)),
            draw(st.floats(-0.002, 0.002)),
            draw(st.floats(-0.02, 0.02)),
        )
        assume(_radially_invertible(dist, fx, fy, cx, cy, width, height))
    return vlcpose.Camera(fx, fy, cx, cy, width, height, dist)


def _radially_invertible(dist, fx, fy, cx, cy, width, height) -> bool:
    """Whether the radial distortion r (1 + k1 r^2 + k2 r^4 + k3 r^6) still rises where it reaches
    the image's farthest corner: past its fold two rays share a pixel, and no solver can say which
    one a corner there was (k1 = -0.25, k2 = -0.0625 at fx = 400 folds inside a 640 x 480 image)."""
    k1, k2, _, _, k3 = dist
    corners_x = (np.array([0.0, width - 1.0]) - cx) / fx
    corners_y = (np.array([0.0, height - 1.0]) - cy) / fy
    farthest = np.hypot(np.abs(corners_x).max(), np.abs(corners_y).max())
    r = np.linspace(0.0, 3.0, 3001)
    radial = r * (1 + k1 * r**2 + k2 * r**4 + k3 * r**6)
    reached = np.flatnonzero(radial >= 1.05 * farthest)
    return reached.size > 0 and bool(np.all(np.diff(radial[: reached[0] + 1]) > 0))


@st.composite
def luminaires(draw, tilted=None):
    """Random rectangles on a 3 m ceiling; `tilted` True forces a tilt of 5-40 degrees about a
    random horizontal-ish axis, False forces level, None draws either."""
    length = draw(st.floats(0.3, 1.5))
    width = draw(st.floats(0.1, 1.0))
    center = (draw(st.floats(1.5, 3.5)), draw(st.floats(1.5, 3.5)), 3.0)
    if tilted is None:
        tilted = draw(st.booleans())
    if not tilted:
        return vlcpose.Luminaire.rectangle(length, width, center, 0.0, (0, 0, 1))
    azimuth = draw(st.floats(-np.pi, np.pi))
    elevation = draw(st.floats(-0.5, 0.5))
    axis = (np.cos(azimuth) * np.cos(elevation), np.sin(azimuth) * np.cos(elevation), np.sin(elevation))
    return vlcpose.Luminaire.rectangle(length, width, center, draw(st.floats(5.0, 40.0)), axis)


@st.composite
def scenes(draw, tilted=None, distorted=False, count=3):
    camera = draw(cameras(distorted=distorted))
    luminaire = draw(luminaires(tilted=tilted))
    seed = draw(st.integers(0, 2**31 - 1))
    # Views within 15 degrees of edge-on are the curated grazing cases' business, not exactness's.
    return random_scenes(count, camera, luminaire, seed=seed, max_view_deg=75.0)


def point_scene(rng, camera, count, coplanar):
    """`count` world points seen by a random pose of `camera` at 1.5-5 m, inside its view, all
    on one plane if `coplanar`: (rotation, position, world (K, 3), pixels (K, 2))."""
    depth = rng.uniform(1.5, 5.0)
    x, y = rng.uniform(-0.35, 0.35, (2, count)) * depth
    z = np.full(count, depth) if coplanar else depth + rng.uniform(-0.5, 0.5, count)
    camera_points = np.column_stack((x, y, z))
    if coplanar:
        # A plane tilted by up to 30 degrees about a random axis through its centre.
        tilt = rot.from_rotvec(rng.normal(size=3) * 0.3)
        camera_points = (camera_points - [0, 0, depth]) @ tilt.T + [0, 0, depth]
    rotation = rot.from_rotvec(rng.normal(size=3))
    position = rng.uniform(-3.0, 3.0, 3)
    world = camera_points @ rotation.T + position
    return rotation, position, np.ascontiguousarray(world), camera.project(camera_points)


@pytest.fixture
def table2_scenes():
    return random_scenes(200, seed=11)


def position_error(result, scenes) -> np.ndarray:
    return np.linalg.norm(result.pose.position - scenes.poses.position, axis=-1)


def rotation_error(result, scenes) -> np.ndarray:
    return vlcpose.model.rotation.angle_between(result.pose.rotation, scenes.poses.rotation)


# A small full-frame capture that decodes: 160 x 120 px at 500 fps, 200 chips/s, 4.2 s (two VLC
# frames): its poses come from 21 windows of 16 frames, each its own detection. Rendered once
# per test process (1 s), for the command-line tests of locate's flags.
SMALL_CAMERA = vlcpose.Camera(300.0, 300.0, 79.5, 59.5, 160, 120)
SMALL_LUMINAIRE = vlcpose.Luminaire.rectangle(0.5, 0.4, (2.5, 2.5, 3.0))
SMALL_POSITION = np.array([2.55, 2.46, 1.0])


def small_pose() -> vlcpose.Pose:
    from vlcpose.sim import look_at

    return vlcpose.Pose(look_at(SMALL_POSITION[None], SMALL_LUMINAIRE.center[None], np.array([0.3]))[0], SMALL_POSITION)


def small_capture(frames: int = 2100, seed: int = 2, poses=None, **options):
    """The capture above (or its first `frames`; poses: one per frame, default the still
    `small_pose()`); options go to `render`."""
    from vlcpose.sim.render import render
    from vlcpose.vlc import encode

    return render(
        SMALL_CAMERA,
        SMALL_LUMINAIRE,
        small_pose() if poses is None else poses,
        np.arange(frames) / 500.0,
        encode(SMALL_LUMINAIRE, 5),
        200.0,
        seed=seed,
        **options,
    )


@pytest.fixture(scope="session")
def small_capture_file(tmp_path_factory):
    """The small full-frame capture as an .npz (it carries its camera and chip rate)."""
    path = tmp_path_factory.mktemp("small") / "small.npz"
    small_capture().save(path)
    return path
