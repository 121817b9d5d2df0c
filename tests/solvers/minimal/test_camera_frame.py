"""Section III (solvers/camera_frame.py): the luminaire in the camera frame, eqs. (3)-(12)."""

import numpy as np
import pytest
from hypothesis import given

import vlcpose
from vlcpose.sim import look_at, table2_camera

from ...conftest import scenes


def _truth(s):
    vertices = s.poses.world_to_camera(np.broadcast_to(s.luminaire.vertices_world, (len(s), 4, 3)))
    normal = np.cross(vertices[:, 2] - vertices[:, 0], vertices[:, 3] - vertices[:, 1])
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
    normal *= np.sign(np.einsum("nk,nk->n", normal, vertices[:, 0]))[:, None]
    return normal, vertices


@given(scenes(distorted=True))
def test_exact_on_noise_free_scenes(s):
    found = vlcpose.luminaire_in_camera(s.pixels, s.camera, s.luminaire)
    normal, vertices = _truth(s)
    np.testing.assert_allclose(found.vertices_camera, vertices, atol=1e-9)
    np.testing.assert_allclose(found.normal_camera, normal, atol=1e-9)


def _single_view(position, target, roll, luminaire):
    rotation = look_at(np.array([position], float), np.array([target], float), np.array([roll]))
    pose = vlcpose.Pose(rotation[0], np.array(position, float))
    camera = table2_camera()
    return camera, pose, camera.project(pose.world_to_camera(luminaire.vertices_world))


@pytest.mark.parametrize("roll", [0.0, np.pi / 2, np.pi - 1e-7])
def test_fronto_parallel_with_edges_parallel_to_the_image_axes(roll):
    # Eq. (4)'s axis intercepts do not exist for these lines; the ray cross products do.
    lum = vlcpose.Luminaire.rectangle(1.2, 0.4, (2.5, 2.5, 3.0))
    camera, pose, pixels = _single_view((2.5, 2.5, 1.0), (2.5, 2.5, 3.0), roll, lum)
    found = vlcpose.luminaire_in_camera(pixels, camera, lum)
    np.testing.assert_allclose(found.vertices_camera, pose.world_to_camera(lum.vertices_world), atol=1e-12)
    np.testing.assert_allclose(abs(found.normal_camera[2]), 1.0, atol=1e-12)


def test_edges_through_the_principal_point():
    # P1 straight above the camera: l12 and l41 pass through the principal point (rho = 0 in eq. (3)).
    lum = vlcpose.Luminaire.rectangle(0.6, 0.4, (2.5, 2.5, 3.0))
    p1 = lum.vertices_world[0]
    camera, pose, pixels = _single_view((p1[0], p1[1], 0.5), (p1[0], p1[1], 3.0), 0.3, lum)
    assert np.allclose(pixels[0], (camera.cx, camera.cy))
    found = vlcpose.luminaire_in_camera(pixels, camera, lum)
    np.testing.assert_allclose(found.vertices_camera, pose.world_to_camera(lum.vertices_world), atol=1e-12)


@pytest.mark.parametrize(
    "pixels, match",
    [
        ([[100, 100], [200, 200], [300, 300], [400, 400]], "collinear"),
        ([[100, 100], [100, 100], [300, 300], [100, 300]], "coincide"),
        ([[100, 100], [300, 300], [300, 100], [100, 300]], "convex"),
    ],
)
def test_degenerate_points_raise_for_one_scene(pixels, match):
    lum = vlcpose.Luminaire.rectangle(1.2, 0.4, (2.5, 2.5, 3.0))
    with pytest.raises(vlcpose.DegenerateGeometryError, match=match):
        vlcpose.luminaire_in_camera(pixels, table2_camera(), lum)
