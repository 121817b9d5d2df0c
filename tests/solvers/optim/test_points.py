"""The pose from K >= 3 known points (`vlcpose.solve_points`, solvers/points.py and
solvers/point_starts.py): exact on noise-free points, the luminaire solver's pose on a
luminaire's corners, points not seen, and its checks."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import vlcpose
from vlcpose.model import rotation as rot
from vlcpose.sim import observe, random_scenes, table2_luminaire

from ...conftest import cameras, point_scene

EXACT = 1e-9


def _closest_error(result, rotation, position):
    """The position and rotation errors of whichever of the pose and its alternative is nearer."""
    errors = []
    for pose in (result.pose, result.alternative):
        if np.isfinite(pose.position).all():
            errors.append(
                (
                    np.linalg.norm(pose.position - position) / max(1.0, np.linalg.norm(position)),
                    float(rot.angle_between(pose.rotation, rotation)),
                )
            )
    return min(errors)


def _assert_exact(result, rotation, position, context):
    # "uncertain" too: a small or distant set's error bars at 1 px can exceed a tenth of its
    # distance, which the status says, exact as the pose is.
    assert result.status in ("ok", "ambiguous", "uncertain"), context
    position_error, rotation_error = _closest_error(result, rotation, position)
    assert position_error < EXACT and rotation_error < EXACT, context


def test_noise_free_points_give_the_exact_pose_for_4_5_and_8_points():
    rng = np.random.default_rng(90)
    pinhole = vlcpose.Camera(800, 820, 320, 240, 640, 480)
    distorted = vlcpose.Camera(800, 790, 330, 235, 640, 480, dist=(-0.2, 0.05, 0.001, -0.001, 0.0))
    for camera in (pinhole, distorted):
        for count in (4, 5, 8):
            for coplanar in (False, True):
                for trial in range(4):
                    rotation, position, world, pixels = point_scene(rng, camera, count, coplanar)
                    result = vlcpose.solve_points(pixels, camera, world)
                    _assert_exact(result, rotation, position, f"K {count}, coplanar {coplanar}, trial {trial}")
                    assert result.reprojection_rms < 1e-9


def test_three_points_fit_exactly_and_several_poses_make_them_ambiguous():
    rng = np.random.default_rng(91)
    camera = vlcpose.Camera(800, 800, 320, 240, 640, 480)
    statuses = set()
    for trial in range(20):
        rotation, position, world, pixels = point_scene(rng, camera, 3, coplanar=False)
        result = vlcpose.solve_points(pixels, camera, world)
        statuses.add(result.status)
        assert result.status in ("ok", "ambiguous") and result.reprojection_rms < 1e-9, f"trial {trial}"
        if result.status == "ambiguous":
            assert np.linalg.norm(result.alternative.position - result.pose.position) > 1e-6
    assert "ambiguous" in statuses


def test_points_not_seen_are_left_out_and_too_few_have_no_pose():
    rng = np.random.default_rng(92)
    camera = vlcpose.Camera(800, 800, 320, 240, 640, 480)
    rotation, position, world, pixels = point_scene(rng, camera, 7, coplanar=False)
    pixels[[1, 4]] = np.nan
    _assert_exact(vlcpose.solve_points(pixels, camera, world), rotation, position, "two rows not seen")
    pixels[[0, 2, 3, 5]] = np.nan
    with pytest.raises(vlcpose.DegenerateGeometryError, match="three"):
        vlcpose.solve_points(pixels, camera, world)
    batch = vlcpose.solve_points(np.stack([pixels, pixels]), camera, world)
    assert list(batch.status) == ["degenerate"] * 2 and np.isnan(batch.pose.position).all()


def test_single_calls_give_the_batch_rows_to_the_bit():
    lum = table2_luminaire(0.4, 20.0)
    s = random_scenes(30, luminaire=lum, seed=93)
    # The four corners and the centre, seen with 1 px noise.
    world = np.vstack((lum.vertices_world, lum.center))
    centre_pixels = s.camera.project(s.poses.world_to_camera(np.broadcast_to(lum.center, (30, 1, 3))))
    pixels = observe(np.concatenate((s.pixels, centre_pixels), axis=1), 1.0, 1, seed=94)
    batch = vlcpose.solve_points(pixels, s.camera, world)
    assert batch.ok.mean() > 0.9 and batch.covariance.shape == (30, 6, 6)
    for i in range(30):
        one = vlcpose.solve_points(pixels[i], s.camera, world)
        assert one.status == batch.status[i]
        np.testing.assert_array_equal(one.pose.position, batch.pose.position[i])
        np.testing.assert_array_equal(one.pose.rotation, batch.pose.rotation[i])
        np.testing.assert_array_equal(one.covariance, batch.covariance[i])
        assert one.reprojection_rms == batch.reprojection_rms[i]


def test_a_luminaires_corners_give_solves_pose_and_covariance():
    # One core for both: the maximum-likelihood pose is the same minimum of the same cost.
    lum = table2_luminaire(0.4, 20.0)
    s = random_scenes(300, luminaire=lum, seed=95)
    sigma = 2 / np.sqrt(20)
    pixels = observe(s.pixels, sigma, 1, seed=96)
    corners = vlcpose.solve(pixels, s.camera, lum, sigma_px=sigma)
    points = vlcpose.solve_points(pixels, s.camera, lum.vertices_world, sigma_px=sigma)
    both = corners.ok & points.ok
    assert both.mean() > 0.95
    gap = np.linalg.norm(points.pose.position - corners.pose.position, axis=1)[both]
    spread = np.sqrt(np.trace(corners.covariance[both][:, 3:, 3:], axis1=1, axis2=2))
    # Both stop within about 1e-5 of a standard deviation of the minimum.
    assert np.all(gap < 1e-4 * spread)
    np.testing.assert_allclose(
        points.covariance[both], corners.covariance[both], rtol=1e-3, atol=1e-6 * np.abs(corners.covariance[both]).max()
    )


@pytest.mark.parametrize(
    "points, world, error, match",
    [
        (np.zeros((4, 2)), np.zeros((2, 3)), vlcpose.ShapeError, "world_points"),
        (np.zeros((4, 2)), np.full((4, 3), np.nan), vlcpose.NonFiniteError, "world_points"),
        (np.zeros((3, 2)), np.zeros((4, 3)), vlcpose.ShapeError, "points"),
        (np.zeros((0, 4, 2)), np.zeros((4, 3)), vlcpose.ShapeError, "empty"),
        (np.full((4, 2), np.inf), np.zeros((4, 3)), vlcpose.NonFiniteError, "points"),
        (np.array([[1.0, np.nan]] * 4), np.zeros((4, 3)), vlcpose.NonFiniteError, "points"),
    ],
)
def test_bad_inputs_raise(points, world, error, match):
    with pytest.raises(error, match=match):
        vlcpose.solve_points(points, vlcpose.Camera(800, 800, 320, 240, 640, 480), world)


def test_bad_options_raise():
    camera = vlcpose.Camera(800, 800, 320, 240, 640, 480)
    with pytest.raises(vlcpose.CameraError):
        vlcpose.solve_points(np.zeros((4, 2)), "camera", np.zeros((4, 3)))
    with pytest.raises(vlcpose.VlcposeError, match="sigma_px"):
        vlcpose.solve_points(np.zeros((4, 2)), camera, np.zeros((4, 3)), sigma_px=0.0)


@given(cameras(distorted=True), st.integers(4, 9), st.booleans(), st.integers(0, 2**31 - 1))
def test_any_point_set_of_four_or_more_is_solved_exactly(camera, count, coplanar, seed):
    rotation, position, world, pixels = point_scene(np.random.default_rng(seed), camera, count, coplanar)
    _assert_exact(vlcpose.solve_points(pixels, camera, world), rotation, position, f"seed {seed}")
