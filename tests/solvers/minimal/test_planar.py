"""Both branches of the planar ambiguity from the homography (solvers/planar.py)."""

import numpy as np
from hypothesis import given

import vlcpose
from vlcpose.model import rotation as rot
from vlcpose.sim import observe, random_scenes, table2_luminaire
from vlcpose.solvers.minimal import planar

from ...conftest import luminaires, scenes

EXACT = 1e-9


def _branches(camera, pixels, luminaire):
    rays = camera.rays(pixels)
    model = luminaire.vertices_luminaire
    adjugate = planar.adjugate(planar.square_to_quad(tuple(model[:, 0]), tuple(model[:, 1])))
    n = len(rays)
    rotation, position = np.full((n, 2, 3, 3), np.nan), np.full((n, 2, 3), np.nan)
    solved = np.zeros(n, dtype=bool)
    model_rows = tuple(tuple(point) for point in model)
    world_rows = tuple(tuple(r) for r in luminaire.world_from_luminaire)
    for i in range(n):
        solved[i], q0, t0, q1, t1 = planar.planar_branches(
            tuple(tuple(ray) for ray in rays[i]), model_rows, adjugate, world_rows, tuple(luminaire.center)
        )
        rotation[i] = np.reshape(q0, (3, 3)), np.reshape(q1, (3, 3))
        position[i] = t0, t1
    return solved, rotation, position


@given(scenes(distorted=True))
def test_one_branch_is_exact_on_noise_free_scenes(s):
    solved, rotation, position = _branches(s.camera, s.pixels, s.luminaire)
    assert solved.all(), f"seed {s.seed}"
    for k in range(2):
        identity = rotation[:, k] @ np.swapaxes(rotation[:, k], -1, -2)
        # Orthonormal to rounding: steep views of a large luminaire reach a few 1e-12 (seen: 2.9e-12,
        # Hypothesis seed 748, a 1 m panel 30 degrees from edge-on).
        np.testing.assert_allclose(identity, np.broadcast_to(np.eye(3), identity.shape), atol=1e-10)
    gap = np.linalg.norm(position - s.poses.position[:, None], axis=-1)
    angle = np.stack([rot.angle_between(rotation[:, k], s.poses.rotation) for k in range(2)], axis=1)
    exact = np.argmin(gap, axis=1)
    assert gap[np.arange(len(gap)), exact].max() < EXACT, f"seed {s.seed}"
    assert angle[np.arange(len(gap)), exact].max() < EXACT, f"seed {s.seed}"


def test_the_other_branch_is_the_plane_tilted_the_other_way():
    # The second rotation mirrors the luminaire's normal in the line of sight to its centre.
    lum = table2_luminaire(0.4, 20.0)
    s = random_scenes(200, luminaire=lum, seed=41)
    _, rotation, position = _branches(s.camera, s.pixels, lum)
    gap = np.linalg.norm(position - s.poses.position[:, None], axis=-1)
    other = 1 - np.argmin(gap, axis=1)
    index = np.arange(200)
    normal_true = np.einsum("nji,j->ni", s.poses.rotation, lum.order_normal)
    normal_other = np.einsum("nji,j->ni", rotation[index, other], lum.order_normal)
    sight = s.poses.world_to_camera(np.broadcast_to(lum.center, (200, 1, 3)))[:, 0]
    sight /= np.linalg.norm(sight, axis=1, keepdims=True)
    mirrored = 2 * np.sum(normal_true * sight, axis=1, keepdims=True) * sight - normal_true
    np.testing.assert_allclose(normal_other, mirrored, atol=0.05)


def test_branches_start_nearer_the_truth_than_section_iii_under_weak_perspective():
    lum = table2_luminaire(0.4, 20.0)
    s = random_scenes(2000, luminaire=lum, seed=42)
    noisy = observe(s.pixels, 2.0, 20, seed=43)
    _, _, position = _branches(s.camera, noisy, lum)
    branch_error = np.min(np.linalg.norm(position - s.poses.position[:, None], axis=-1), axis=1)
    absolute = vlcpose.solve(noisy, s.camera, lum, method="absolute")
    absolute_error = np.linalg.norm(absolute.pose.position - s.poses.position, axis=1)
    # Measured (seed 42): medians about 2 and 7 cm.
    assert np.median(branch_error) < 0.5 * np.nanmedian(absolute_error)


@given(luminaires())
def test_the_luminaire_frame_holds_the_vertices(lum):
    frame = lum.world_from_luminaire
    np.testing.assert_allclose(frame.T @ frame, np.eye(3), atol=1e-12)
    assert np.linalg.det(frame) > 0
    np.testing.assert_allclose(frame[:, 2], lum.order_normal, atol=1e-12)
    local = np.column_stack((lum.vertices_luminaire, np.zeros(4)))
    np.testing.assert_allclose(lum.center + local @ frame.T, lum.vertices_world, atol=1e-12)


def test_a_homography_of_collinear_points_is_refused():
    h = planar.square_to_quad((0.0, 1.0, 2.0, 3.0), (0.0, 1.0, 2.0, 3.0))
    assert np.isnan(np.array(h)).all()
