"""Per-point pixel noise (`solve_points(..., sigma_px=(K,))`, vlcpose/estimation/weighted.py) and the
calibration error a camera file states (`Camera.calibration_px`), as a photo's pose uses them."""

import json

import numpy as np
import pytest

import vlcpose
from vlcpose.io import load_camera
from vlcpose.locating.photos import locate_image
from vlcpose.model import rotation as rot
from vlcpose.sim.photo import luxapose_rig, render_photo, rig_scenes

from ..conftest import point_scene

CAMERA = vlcpose.Camera(800, 800, 320, 240, 640, 480)


def _scene(seed, count=6):
    rng = np.random.default_rng(seed)
    return point_scene(rng, CAMERA, count, coplanar=False)


def test_equal_sigmas_give_the_one_sigma_solve():
    rotation, position, world, pixels = _scene(1)
    noisy = pixels + np.random.default_rng(2).normal(0, 0.5, pixels.shape)
    one = vlcpose.solve_points(noisy, CAMERA, world, sigma_px=0.5)
    each = vlcpose.solve_points(noisy, CAMERA, world, sigma_px=np.full(6, 0.5))
    assert each.status == one.status
    np.testing.assert_allclose(each.pose.position, one.pose.position, atol=1e-9)
    np.testing.assert_allclose(each.pose.rotation, one.pose.rotation, atol=1e-9)
    np.testing.assert_allclose(each.covariance, one.covariance, rtol=1e-6, atol=1e-15)


def test_noise_free_points_stay_exact_under_any_weights():
    rotation, position, world, pixels = _scene(3)
    result = vlcpose.solve_points(pixels, CAMERA, world, sigma_px=[0.1, 0.3, 1.0, 2.0, 0.5, 0.2])
    assert result.ok and result.reprojection_rms < 1e-9
    assert np.linalg.norm(result.pose.position - position) < 1e-9
    assert rot.angle_between(result.pose.rotation, rotation) < 1e-9


def test_weighted_poses_are_at_their_covariance_and_beat_one_sigma():
    """Seeded Monte Carlo, one scene and 400 noise draws with sigmas from 0.1 to 3 px: the
    weighted pose's normalised error (NEES, 6 degrees of freedom) averages about 6, and its
    position error is smaller than that of one sigma for all points (their RMS)."""
    rotation, position, world, pixels = _scene(5)
    sigmas = np.array([0.1, 0.2, 3.0, 0.4, 2.0, 0.15])
    rng = np.random.default_rng(6)
    noisy = pixels + rng.normal(size=(400, 6, 2)) * sigmas[:, None]
    weighted = vlcpose.solve_points(noisy, CAMERA, world, sigma_px=sigmas)
    uniform = vlcpose.solve_points(noisy, CAMERA, world, sigma_px=float(np.sqrt(np.mean(sigmas**2))))
    fitted = np.isin(weighted.status, ("ok", "uncertain"))
    assert fitted.mean() > 0.99
    omega = rot.to_rotvec(weighted.pose.rotation @ rotation.T)
    error = np.concatenate((omega, weighted.pose.position - position), axis=-1)[fitted]
    nees = np.einsum("ni,nij,nj->n", error, np.linalg.inv(weighted.covariance[fitted]), error)
    assert 5.0 < nees.mean() < 7.2
    weighted_rms = np.sqrt(np.mean(np.sum((weighted.pose.position - position) ** 2, axis=-1)))
    uniform_rms = np.sqrt(np.mean(np.sum((uniform.pose.position - position) ** 2, axis=-1)))
    assert weighted_rms < 0.8 * uniform_rms


def test_an_outlier_is_judged_by_its_own_sigma():
    """The same 3 px shift of one point: "inconsistent" when that point claims 0.1 px, fits
    when it claims 3 px (the others 0.1 px either way)."""
    rotation, position, world, pixels = _scene(7)
    shifted = pixels.copy()
    shifted[2] += (3.0, 0.0)
    tight, loose = np.full(6, 0.1), np.full(6, 0.1)
    loose[2] = 3.0
    assert vlcpose.solve_points(shifted, CAMERA, world, sigma_px=tight).status == "inconsistent"
    assert vlcpose.solve_points(shifted, CAMERA, world, sigma_px=loose).status == "ok"


def test_three_weighted_points_keep_their_ambiguity():
    """Three points fit several poses exactly, at any weights: "ambiguous" whenever the
    one-sigma solve says so, with an alternative that fits as exactly."""
    seen = 0
    for seed in range(40):
        rotation, position, world, pixels = _scene(100 + seed, count=3)
        one = vlcpose.solve_points(pixels, CAMERA, world, sigma_px=1.0)
        each = vlcpose.solve_points(pixels, CAMERA, world, sigma_px=[0.2, 1.0, 3.0])
        assert each.status == one.status, seed
        if each.status == "ambiguous":
            seen += 1
            reprojected = CAMERA.project(each.alternative.world_to_camera(world))
            np.testing.assert_allclose(reprojected, pixels, atol=1e-6)
    assert seen > 0


@pytest.mark.parametrize("sigma", [[0.5, 0.5], [0.5] * 5 + [-1.0], [0.5] * 5 + [np.nan], "fast"])
def test_bad_sigmas_are_refused_by_name(sigma):
    rotation, position, world, pixels = _scene(9)
    with pytest.raises(vlcpose.VlcposeError, match="sigma_px"):
        vlcpose.solve_points(pixels, CAMERA, world, sigma_px=sigma)


@pytest.mark.parametrize("value", [-0.5, np.inf, "good", True])
def test_a_bad_calibration_error_is_refused_by_name(value):
    with pytest.raises(vlcpose.VlcposeError, match="calibration_px"):
        vlcpose.Camera(800, 800, 320, 240, 640, 480, calibration_px=value)


def test_the_camera_file_states_its_calibration_and_the_photo_uses_it(tmp_path):
    site, _ = luxapose_rig()
    sensor = vlcpose.Camera(5620.0, 5620.0, 799.5, 799.5, 1600, 1600, row_time=1 / 47_540)
    pose = rig_scenes(1, sensor, distance=(2.5, 3.5), max_tilt_deg=8.0, margin_px=40.0, seed=3).poses[0]
    photo = render_photo(sensor, site, pose, jpeg_quality=90, seed=3)
    values = {
        "fx": 5620.0,
        "fy": 5620.0,
        "cx": 799.5,
        "cy": 799.5,
        "width": 1600,
        "height": 1600,
        "row_time": 1 / 47_540,
        "calibration_px": 2.0,
    }
    (tmp_path / "phone.json").write_text(json.dumps(values))
    camera = load_camera(tmp_path / "phone.json")
    assert camera.calibration_px == 2.0
    values["calibration_px"] = -1
    (tmp_path / "bad.json").write_text(json.dumps(values))
    with pytest.raises(vlcpose.VlcposeError, match="calibration_px"):
        load_camera(tmp_path / "bad.json")
    calibrated = locate_image(photo.image, camera, site)
    perfect = locate_image(photo.image, camera, site, calibration_px=0.0)
    assert calibrated.calibration_px == 2.0 and perfect.calibration_px == 0.0
    own = np.array([np.sqrt(np.diag(b.covariance)) for b in calibrated.blobs.blobs])
    np.testing.assert_allclose(calibrated.sigma_px, np.hypot(own, 2.0))
    assert calibrated.ok and perfect.ok
    # 2 px of calibration error on blobs of about 0.15 px: the position's error bars an order wider.
    spread = [np.sqrt(np.trace(p.photo.result.covariance[3:, 3:])) for p in (calibrated, perfect)]
    assert spread[0] > 5 * spread[1]
    sigma = np.sqrt(np.diag(calibrated.photo.result.covariance)[3:])
    assert (np.abs(calibrated.photo.result.pose.position - pose.position) < 4 * sigma).all()


def test_the_point_bound_is_the_luminaire_bound_on_its_corners():
    """`weighted.point_crlb` on a luminaire's four vertices is `vlcpose.crlb`; each point's
    sigma scales its share (all doubled: the bound four times)."""
    from vlcpose.estimation.bounds import point_crlb
    from vlcpose.sim import random_scenes

    scenes = random_scenes(3, seed=12)
    for k in range(3):
        bound = vlcpose.crlb(scenes.camera, scenes.luminaire, scenes.poses[k], 0.7)
        points = point_crlb(scenes.camera, scenes.luminaire.vertices_world, scenes.poses[k], 0.7)
        np.testing.assert_allclose(points, bound, rtol=1e-6, atol=1e-14)
        doubled = point_crlb(scenes.camera, scenes.luminaire.vertices_world, scenes.poses[k], np.full(4, 1.4))
        np.testing.assert_allclose(doubled, 4 * bound, rtol=1e-6, atol=1e-14)


def test_an_uncalibrated_principal_point_is_inconsistent_unless_the_camera_file_says_so():
    """Photos by the whole Lumia sensor whose principal point is 30 px right of and 20 px above
    the image centre, located with the centre for it. With calibration_px 0 the blobs fit no
    pose on most (the wide field does not let a turn of the camera absorb the shift) and the
    photo says so ("inconsistent", with the best pose, not "too-few-beacons"), and none is a
    silently wrong "ok"; with calibration_px 2 every pose is "ok" and within its error bars.
    Grey photos without JPEG: fast to render at 32 megapixels."""
    site, phone = luxapose_rig()
    true = vlcpose.Camera(
        phone.fx, phone.fy, phone.cx + 30, phone.cy - 20, phone.width, phone.height, row_time=phone.row_time
    )
    scenes = rig_scenes(4, true, distance=(1.5, 3.5), seed=4)
    statuses = []
    for k in range(4):
        photo = render_photo(true, site, scenes.poses[k], seed=k)
        for calibration in (0.0, 2.0):
            located = locate_image(photo.image, phone, site, calibration_px=calibration)
            assert located.photo.result is not None, (k, calibration, located.status)
            if calibration == 0.0:
                statuses.append(located.photo.status)
                continue
            omega = rot.to_rotvec(located.photo.result.pose.rotation @ scenes.poses[k].rotation.T)
            error = np.concatenate((omega, located.photo.result.pose.position - scenes.poses[k].position))
            assert located.ok and (np.abs(error) < 3 * np.sqrt(np.diag(located.photo.result.covariance))).all(), k
    assert "too-few-beacons" not in statuses and statuses.count("inconsistent") >= 2, statuses


def test_a_map_known_to_world_sigma_m_gives_errors_within_the_combined_error_bars():
    """Seeded Monte Carlo: world points moved by 5 mm (normal, each coordinate) from where the
    solve is told they are, pixels with 0.2 px noise. With world_sigma_m = 0.005 the position's
    errors over their reported sd have an RMS near 1 (measured 0.999 at this seed, 0.99-1.01 over
    seeds 11-13; 0.9-1.1 allowed, some four standard errors of the RMS of 900); without it the
    pose claims some 7.5 times too little."""
    rng = np.random.default_rng(11)
    honest, claimed = [], []
    for _ in range(300):
        _, position, world, pixels = point_scene(rng, CAMERA, 6, coplanar=False)
        told = world + rng.normal(0.0, 0.005, world.shape)
        noisy = pixels + rng.normal(0.0, 0.2, pixels.shape)
        with_map = vlcpose.solve_points(noisy, CAMERA, told, sigma_px=0.2, world_sigma_m=0.005)
        without = vlcpose.solve_points(noisy, CAMERA, told, sigma_px=0.2)
        honest.append((with_map.pose.position - position) / np.sqrt(np.diag(with_map.covariance)[3:]))
        claimed.append((without.pose.position - position) / np.sqrt(np.diag(without.covariance)[3:]))
    ratio = np.sqrt(np.mean(np.square(honest)))
    assert 0.9 < ratio < 1.1, ratio
    assert np.sqrt(np.mean(np.square(claimed))) > 5 * ratio


def test_world_sigma_m_of_zero_is_the_exact_map_and_bad_values_are_named():
    _, _, world, pixels = _scene(4)
    noisy = pixels + np.random.default_rng(5).normal(0, 0.3, pixels.shape)
    exact = vlcpose.solve_points(noisy, CAMERA, world, sigma_px=0.3)
    zero = vlcpose.solve_points(noisy, CAMERA, world, sigma_px=0.3, world_sigma_m=np.zeros(6))
    np.testing.assert_array_equal(zero.pose.position, exact.pose.position)
    for bad, match in ((-0.01, "world_sigma_m"), ([0.01, 0.02], "world_sigma_m"), (np.nan, "world_sigma_m")):
        with pytest.raises(vlcpose.VlcposeError, match=match):
            vlcpose.solve_points(noisy, CAMERA, world, sigma_px=0.3, world_sigma_m=bad)
    with pytest.raises(vlcpose.OptionError, match="world_sigma_m"):
        vlcpose.solve_points(noisy, CAMERA, world, sigma_px=0.3, world_sigma_m=0.01, bounds=((-9,) * 3, (9,) * 3))
