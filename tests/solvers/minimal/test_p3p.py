"""P3P on three of a luminaire's vertices (solvers/p3p.py)."""

import itertools

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from vlcpose.model import rotation as rot
from vlcpose.solvers.minimal import p3p

from ...conftest import scenes

EXACT = 1e-9
TRIPLES = list(itertools.combinations(range(4), 3))


def _poses(rays, points):
    rotation, position = np.empty((p3p.MAX_POSES, 3, 3)), np.empty((p3p.MAX_POSES, 3))
    count = p3p.poses(tuple(map(tuple, rays)), tuple(map(tuple, points)), rotation, position)
    return rotation[:count], position[:count]


def _camera_points(pose, points):
    """points (K, 3) world into the camera frame of pose (rotation world_from_camera)."""
    return (points - pose[1]) @ pose[0]


def _off_danger_cylinder(vertices, position):
    """How far a camera centre is from the cylinder on the rectangle's circumcircle, normal to
    its plane, as a fraction of the circle's radius. Every triple of the vertices shares that
    circle, and P3P's solution is a double one for a camera on it: its precision falls there
    to about the root of the rounding error."""
    centre = vertices.mean(axis=0)
    normal = np.cross(vertices[1] - vertices[0], vertices[3] - vertices[0])
    normal /= np.linalg.norm(normal)
    offset = position - centre
    radial = np.linalg.norm(offset - (offset @ normal) * normal)
    radius = np.linalg.norm(vertices[0] - centre)
    return abs(radial - radius) / radius


@given(scenes(count=2))
def test_the_true_pose_is_among_each_triples_poses_on_noise_free_rays(s):
    vertices = s.luminaire.vertices_world
    for n in range(len(s.poses.position)):
        truth = s.poses.rotation[n], s.poses.position[n]
        camera = _camera_points(truth, vertices)
        distance = np.linalg.norm(truth[1] - vertices.mean(axis=0))
        # On 60,000 triples of bench scenes: 1.2e-9 at worst beyond 10 % of the radius, 4e-8
        # within 2 %; Hypothesis found 1.9e-9 beyond 10 % (seed 329, a steep 1.2 m panel).
        tolerance = 1e-8 if _off_danger_cylinder(vertices, truth[1]) > 0.1 else 1e-6
        for triple in TRIPLES:
            # Rays of any positive scale.
            rays = camera[list(triple)] * np.array([[0.5], [2.0], [1.0]])
            rotation, position = _poses(rays, vertices[list(triple)])
            assert len(rotation) > 0, f"seed {s.seed}, triple {triple}"
            gap = np.linalg.norm(position - truth[1], axis=1) / distance + rot.angle_between(rotation, truth[0])
            assert gap.min() < tolerance, f"seed {s.seed}, triple {triple}"


@given(scenes(count=1), st.integers(0, 2**31 - 1))
def test_every_pose_puts_the_three_points_on_their_rays_in_front(s, seed):
    # Noisy rays have poses of their own: each one returned fits them exactly.
    rng = np.random.default_rng(seed)
    truth = s.poses.rotation[0], s.poses.position[0]
    camera = _camera_points(truth, s.luminaire.vertices_world)
    for triple in TRIPLES:
        points = s.luminaire.vertices_world[list(triple)]
        rays = camera[list(triple)] + rng.normal(scale=0.01, size=(3, 3))
        rotation, position = _poses(rays, points)
        for r, t in zip(rotation, position):
            np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
            assert np.linalg.det(r) > 0.0
            seen = _camera_points((r, t), points)
            assert (seen[:, 2] > 0).all(), f"seed {s.seed}, {seed}"
            along = seen / np.linalg.norm(seen, axis=1)[:, None] - rays / np.linalg.norm(rays, axis=1)[:, None]
            assert np.abs(along).max() < 1e-9, f"seed {s.seed}, {seed}"


def test_a_triple_has_up_to_four_poses():
    # Three points seen from a camera on the axis of their equilateral triangle: the classic
    # configuration with four real solutions (Fischler and Bolles, 1981).
    points = np.array([[1.0, 0.0, 0.0], [-0.5, np.sqrt(3) / 2, 0.0], [-0.5, -np.sqrt(3) / 2, 0.0]])
    camera = points - np.array([0.0, 0.0, -1.5])
    rotation, position = _poses(camera, points)
    assert len(rotation) == 4
    for r, t in zip(rotation, position):
        seen = _camera_points((r, t), points)
        for i, j in itertools.combinations(range(3), 2):
            assert np.isclose(np.linalg.norm(seen[i] - seen[j]), np.linalg.norm(points[i] - points[j]), atol=1e-12)
    # The truth (camera on the axis, 1.5 m from the plane, looking along +z) is one of them.
    assert np.min(np.linalg.norm(position - np.array([0.0, 0.0, -1.5]), axis=1)) < EXACT


def test_collinear_or_coincident_points_have_no_pose():
    rays = np.array([[0.0, 0.0, 1.0], [0.1, 0.0, 1.0], [0.0, 0.1, 1.0]])
    collinear = np.array([[0.0, 0.0, 3.0], [0.5, 0.0, 3.0], [1.0, 0.0, 3.0]])
    coincident = np.array([[0.0, 0.0, 3.0], [0.0, 0.0, 3.0], [1.0, 0.0, 3.0]])
    assert len(_poses(rays, collinear)[0]) == 0
    assert len(_poses(rays, coincident)[0]) == 0
