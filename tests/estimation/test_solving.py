"""The public `solve` entry point: argument checks, options and statuses."""

import numpy as np
import pytest

import vlcpose
from vlcpose.sim import random_scenes, table2_luminaire


@pytest.fixture
def scene():
    return random_scenes(4, seed=17)


def test_single_and_batch_result_shapes(scene):
    one = vlcpose.solve(scene.pixels[0], scene.camera, scene.luminaire)
    assert isinstance(one.ok, bool) and isinstance(one.status, str) and isinstance(one.reprojection_rms, float)
    assert one.pose.rotation.shape == (3, 3)
    many = vlcpose.solve(scene.pixels, scene.camera, scene.luminaire)
    assert many.ok.shape == (4,) and many.status.shape == (4,) and many.pose.rotation.shape == (4, 3, 3)
    assert len(many) == 4


@pytest.mark.parametrize("method", sorted(vlcpose.SOLVERS))
def test_single_calls_equal_the_batch_rows_for_every_method(method):
    # Single scenes take their own path (a SceneEstimate for "ml"); a batch of one does not.
    lum = table2_luminaire(0.4, 20.0)
    s = random_scenes(6, luminaire=lum, seed=23)
    batch = vlcpose.solve(s.pixels, s.camera, lum, method=method)
    for i in range(6):
        one = vlcpose.solve(s.pixels[i], s.camera, lum, method=method)
        assert one.status == batch.status[i] and one.ok == batch.ok[i] and isinstance(one.ok, bool)
        np.testing.assert_allclose(one.pose.rotation, batch.pose.rotation[i], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(one.pose.position, batch.pose.position[i], rtol=1e-12, atol=1e-12)
        assert one.reprojection_rms == pytest.approx(batch.reprojection_rms[i], rel=1e-9, abs=1e-12)
        assert (one.covariance is None) == (batch.covariance is None) == (method != "ml")
        assert not one.pose.rotation.flags.writeable and not one.pose.position.flags.writeable
    first = vlcpose.solve(s.pixels[:1], s.camera, lum, method=method)
    assert first.pose.rotation.shape == (1, 3, 3) and first.status.shape == (1,)


@pytest.mark.parametrize(
    "points, error, match",
    [
        (np.zeros((3, 2)), vlcpose.ShapeError, "points"),
        (np.zeros((2, 4, 3)), vlcpose.ShapeError, "points"),
        (np.zeros((0, 4, 2)), vlcpose.ShapeError, "empty"),
        (np.full((4, 2), np.inf), vlcpose.NonFiniteError, "points"),
        ("abcd", vlcpose.ShapeError, "points"),
    ],
)
def test_bad_points_raise(scene, points, error, match):
    with pytest.raises(error, match=match):
        vlcpose.solve(points, scene.camera, scene.luminaire)


def test_errors_are_value_errors(scene):
    with pytest.raises(ValueError):
        vlcpose.solve(np.zeros((3, 2)), scene.camera, scene.luminaire)
    assert issubclass(vlcpose.VlcposeError, ValueError)


def test_unknown_method_and_options_raise(scene):
    with pytest.raises(vlcpose.OptionError, match="method"):
        vlcpose.solve(scene.pixels, scene.camera, scene.luminaire, method="p3p")
    with pytest.raises(vlcpose.OptionError, match="room_height"):
        vlcpose.solve(scene.pixels, scene.camera, scene.luminaire, method="vp4l-basic", room_height=3.0)
    tilted = table2_luminaire(0.4, 20.0)
    with pytest.raises(vlcpose.OptionError, match="steps"):
        vlcpose.solve(scene.pixels, scene.camera, tilted, method="vp4l-dh", steps=(0.01, 0.1))
    with pytest.raises(vlcpose.OptionError, match="camera_height"):
        vlcpose.solve(scene.pixels, scene.camera, tilted, method="vp4l-dh", camera_height=np.ones(3))
    with pytest.raises(vlcpose.VlcposeError, match="room_height"):
        vlcpose.solve(scene.pixels, scene.camera, tilted, method="vp4l-dh", room_height=-1.0)
    with pytest.raises(vlcpose.CameraError, match="camera"):
        vlcpose.solve(scene.pixels, "camera", scene.luminaire)
    with pytest.raises(vlcpose.LuminaireError, match="luminaire"):
        vlcpose.solve(scene.pixels, scene.camera, np.zeros((4, 3)))


def test_search_outside_the_room_is_flagged():
    lum = table2_luminaire(0.4, 25.0)
    s = random_scenes(200, luminaire=lum, seed=18, height_range=(1.2, 2.0))
    result = vlcpose.solve(s.pixels, s.camera, lum, method="vp4l-dh", room_height=1.0)
    # Every camera is above the searched range: none may come back "ok".
    assert not result.ok.any()
    assert np.all(np.isin(result.status, ["search-edge", "inconsistent", "behind-camera", "degenerate"]))


def test_inconsistent_pose_is_flagged_by_reprojection(scene):
    # Points of a different luminaire do not fit this one.
    other = vlcpose.Luminaire.rectangle(1.2, 0.9, (2.5, 2.5, 3.0))
    result = vlcpose.solve(scene.pixels, scene.camera, other, max_reprojection=0.01)
    assert not result.ok.any()
    with pytest.raises(vlcpose.VlcposeError, match="max_reprojection"):
        vlcpose.solve(scene.pixels, scene.camera, scene.luminaire, max_reprojection=0.0)


def test_no_nan_in_a_pose_that_is_ok():
    rng = np.random.default_rng(19)
    points = rng.uniform(0, 640, (2000, 4, 2))
    result = vlcpose.solve(points, vlcpose.sim.table2_camera(), table2_luminaire(0.4, 15.0))
    assert np.isfinite(result.pose.position[result.ok]).all()
    assert np.isfinite(result.pose.rotation[result.ok]).all()
    assert np.isnan(result.pose.position[result.status == "degenerate"]).all()
