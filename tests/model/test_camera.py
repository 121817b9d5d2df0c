import cv2
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import vlcpose
from vlcpose.sim import table3_camera

from ..conftest import cameras


def test_table3_form_gives_focal_ratios():
    camera = table3_camera()
    assert camera.fx == pytest.approx(0.8 / 5.84e-4, rel=1e-12)
    assert camera.fy == camera.fx
    assert (camera.cx, camera.cy, camera.width, camera.height) == (960.0, 600.0, 1920, 1200)


def test_from_matrix_round_trips_and_rejects_skew():
    K = np.array([[900.0, 0, 310], [0, 880, 250], [0, 0, 1]])
    camera = vlcpose.Camera.from_matrix(K, (640, 480), dist=(0.1, 0.01, 0, 0))
    np.testing.assert_array_equal(camera.matrix, K)
    skewed = K.copy()
    skewed[0, 1] = 3.0
    with pytest.raises(vlcpose.CameraError, match="skew"):
        vlcpose.Camera.from_matrix(skewed, (640, 480))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(fx=-1.0), "fx"),
        (dict(fy=np.nan), "fy"),
        (dict(cx=np.inf), "cx"),
        (dict(width=0), "width"),
        (dict(height=2.5), "height"),
        (dict(dist=(0.1, 0.2, 0.3)), "dist"),
        (dict(dist=(0.1, np.nan, 0, 0)), "dist"),
        (dict(width=[640]), "width"),
        (dict(height="tall"), "height"),
        (dict(width=10**400), "width"),
        (dict(row_time=-2e-5), "row_time must be a finite number of seconds >= 0"),
        (dict(row_time=np.inf), "row_time"),
        (dict(row_time=np.nan), "row_time"),
        (dict(row_time="fast"), "row_time"),
        (dict(row_time=True), "row_time"),
        (dict(row_time=[2e-5]), "row_time"),
    ],
)
def test_bad_intrinsics_raise_naming_the_argument(kwargs, match):
    args = dict(fx=800.0, fy=800.0, cx=320.0, cy=240.0, width=640, height=480)
    args.update(kwargs)
    with pytest.raises(vlcpose.VlcposeError, match=match):
        vlcpose.Camera(**args)


def test_row_time_defaults_to_a_global_shutter_and_is_kept():
    assert vlcpose.Camera(800, 800, 320, 240, 640, 480).row_time == 0.0
    phone = vlcpose.Camera(5620, 5620, 3855.5, 2175.5, 7712, 4352, None, 1 / 47540)
    assert phone.row_time == 1 / 47540 and isinstance(phone.row_time, float)
    K = np.array([[900.0, 0, 310], [0, 880, 250], [0, 0, 1]])
    assert vlcpose.Camera.from_matrix(K, (640, 480), row_time=np.float32(3e-5)).row_time == pytest.approx(3e-5)
    # Solvers take the camera as `parameters`, which the row time does not enter.
    assert phone.parameters.shape == (16,)
    assert phone != vlcpose.Camera(5620, 5620, 3855.5, 2175.5, 7712, 4352)


@given(cameras(distorted=True), st.integers(0, 2**31 - 1))
def test_project_matches_opencv(camera, seed):
    rng = np.random.default_rng(seed)
    points = np.column_stack((rng.uniform(-0.5, 0.5, (20, 2)), rng.uniform(1.0, 4.0, 20)))
    dist = np.zeros(5) if camera.dist is None else np.array(camera.dist)
    expected, _ = cv2.projectPoints(points, np.zeros(3), np.zeros(3), camera.matrix, dist)
    np.testing.assert_allclose(camera.project(points), expected[:, 0], atol=1e-7)


@given(cameras(distorted=True), st.integers(0, 2**31 - 1))
def test_rays_invert_project_exactly(camera, seed):
    rng = np.random.default_rng(seed)
    points = np.column_stack((rng.uniform(-0.4, 0.4, (50, 2)), np.full(50, 1.0)))
    rays = camera.rays(camera.project(points))
    np.testing.assert_allclose(rays, points, atol=1e-12)


def test_rays_agree_with_opencv_undistort():
    camera = vlcpose.Camera(800, 790, 330, 235, 640, 480, dist=(-0.2, 0.05, 0.001, -0.001, 0.0))
    pixels = np.array([[10.0, 20.0], [320.0, 240.0], [600.0, 450.0], [100.0, 400.0]])
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-15)
    expected = cv2.undistortPoints(pixels[:, None], camera.matrix, np.array(camera.dist), None, None, None, criteria)
    np.testing.assert_allclose(camera.rays(pixels)[:, :2], expected[:, 0], atol=1e-9)


def test_points_behind_the_camera_have_no_pixel():
    camera = vlcpose.Camera(800, 800, 320, 240, 640, 480)
    pixels = camera.project([[0.1, 0.2, -1.0], [0.0, 0.0, 0.0], [0.1, 0.1, 2.0]])
    assert np.isnan(pixels[:2]).all() and np.isfinite(pixels[2]).all()


def test_project_rejects_wrong_shape():
    camera = vlcpose.Camera(800, 800, 320, 240, 640, 480)
    with pytest.raises(vlcpose.ShapeError, match="points_camera"):
        camera.project(np.zeros((4, 2)))
    with pytest.raises(vlcpose.ShapeError, match="pixels"):
        camera.rays(np.zeros((4, 3)))


def test_parameters_hold_the_intrinsics_then_the_coefficients_read_only():
    camera = vlcpose.Camera(800.0, 810.0, 320.0, 240.0, 640, 480, (0.1, -0.02, 0.001, 0.002, 0.003))
    np.testing.assert_array_equal(camera.parameters[:4], (800.0, 810.0, 320.0, 240.0))
    np.testing.assert_array_equal(camera.parameters[4:], camera.coefficients)
    assert camera.parameters.shape == (16,) and not camera.parameters.flags.writeable


def test_a_quarter_turn_moves_the_principal_point_with_the_pixels_and_four_are_none():
    camera = vlcpose.Camera(700.0, 710.0, 300.0, 200.0, 640, 480, dist=(0.1, -0.02, 0.0, 0.0, 0.001), row_time=1e-5)
    turned = camera.turned(1)
    assert (turned.width, turned.height, turned.fx, turned.fy) == (480, 640, 710.0, 700.0)
    # Pixel (u, v) of the camera is (height - 1 - v, u) of the turned one.
    point = np.array([0.3, -0.2, 2.0])
    u, v = camera.project(point)
    turned_point = np.array([-point[1], point[0], point[2]])
    np.testing.assert_allclose(turned.project(turned_point), [camera.height - 1 - v, u], atol=1e-9)
    assert camera.turned(4) == camera and camera.turned(2).turned(2) == camera
    assert camera.turned(-1) == camera.turned(3) and turned.row_time == camera.row_time


def test_for_image_fits_the_camera_to_a_photo_or_names_both_sizes():
    camera = vlcpose.Camera(700.0, 700.0, 319.5, 239.5, 640, 480)
    assert camera.for_image((480, 640)) is camera and camera.for_image((480, 640, 3)) is camera
    assert camera.for_image((640, 480)) == camera.turned(1)
    with pytest.raises(vlcpose.CameraError, match=r"320 x 240 px, the camera 640 x 480"):
        camera.for_image((240, 320))
    with pytest.raises(vlcpose.CameraError, match="tangential"):
        vlcpose.Camera(700.0, 700.0, 319.5, 239.5, 640, 480, dist=(0.0, 0.0, 0.01, 0.0)).turned(1)
