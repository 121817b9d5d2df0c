"""From a rolling-shutter photo of tone beacons to a pose (photos.py, `vlcpose locate PHOTO --site`)."""

import json

import cv2
import numpy as np
import pytest

import vlcpose
from vlcpose.cli.commands import main
from vlcpose.locating.photos import locate_image
from vlcpose.model.capture import camera_to_dict
from vlcpose.sim.photo import luxapose_rig, render_photo, rig_scenes


def rig_camera(row_time=None):
    """The Luxapose phone's focal length and row time on a 1600 x 1600 crop (fast photos)."""
    _, phone = luxapose_rig()
    return vlcpose.Camera(
        5620.0, 5620.0, 799.5, 799.5, 1600, 1600, row_time=phone.row_time if row_time is None else row_time
    )


def rig_photos(count, site=None, seed=0):
    rig, _ = luxapose_rig()
    site = rig if site is None else site
    camera = rig_camera()
    scenes = rig_scenes(count, camera, distance=(2.5, 4.0), max_tilt_deg=8.0, margin_px=40.0, seed=seed)
    for k in range(count):
        photo = render_photo(camera, site, scenes.poses[k], jpeg_quality=70 + (7 * k) % 26, seed=seed + k)
        yield photo, scenes.poses[k], site


def true_beacons(photo, located):
    """Each blob's beacon in the truth: the one whose true pixel is nearest its centre."""
    return np.array(
        [int(np.argmin(np.linalg.norm(photo.truth.pixels - blob.centre, axis=1))) for blob in located.blobs.blobs]
    )


@pytest.mark.slow
def test_photos_of_the_rig_give_ok_poses_within_their_uncertainty():
    """Seeded: 20 photos; every blob assigned to its beacon, every pose ok, and the errors no
    larger than the reported standard deviations say (their RMS in units of sigma at most 1.2)."""
    normalised = []
    for k, (photo, truth, site) in enumerate(rig_photos(20)):
        located = locate_image(photo.image, photo.camera, site)
        assert located.ok, (k, located.status)
        np.testing.assert_array_equal(located.beacon, true_beacons(photo, located), err_msg=f"photo {k}")
        sigma = np.sqrt(np.diag(located.result.covariance[0])[3:])
        normalised.append((located.result.pose.position[0] - truth.position) / sigma)
    normalised = np.array(normalised)
    assert np.abs(normalised).max() < 4.0
    assert np.sqrt(np.mean(normalised**2)) <= 1.2


def test_the_geometry_decides_what_the_tones_leave_open():
    """Tones 100 Hz apart fall in each other's gates (4 sd of a 1 % row_time, 124 Hz at 3 kHz):
    the tones alone call both blobs "ambiguous", and only the right assignment fits the photo."""
    rig, _ = luxapose_rig()
    site = vlcpose.Site((), [2000.0, 2500.0, 3000.0, 3100.0, 4000.0], rig.beacon_positions)
    photo, truth, site = next(rig_photos(1, site, seed=4))
    located = locate_image(photo.image, photo.camera, site)
    assert "ambiguous" in set(located.assignment.status)
    assert located.ok
    np.testing.assert_array_equal(located.beacon, true_beacons(photo, located))


def test_a_site_whose_tones_the_photo_lacks_gives_no_pose():
    rig, _ = luxapose_rig()
    elsewhere = vlcpose.Site((), [6000.0, 6500.0, 7000.0, 7500.0, 8000.0], rig.beacon_positions)
    photo, _, _ = next(rig_photos(1))
    located = locate_image(photo.image, photo.camera, elsewhere)
    assert located.status == "too-few-beacons" and not located.ok and located.photo.result is None
    assert (located.beacon == -1).all()


def test_bad_input_is_refused_by_name():
    rig, _ = luxapose_rig()
    photo, _, _ = next(rig_photos(1))
    with pytest.raises(vlcpose.OptionError, match="row_time"):
        locate_image(photo.image, rig_camera(row_time=0.0), rig)
    with pytest.raises(vlcpose.OptionError, match="site"):
        locate_image(photo.image, photo.camera, vlcpose.Site((), [2000.0, 3000.0], [[0, 0, 2], [1, 0, 2]]))
    with pytest.raises(vlcpose.OptionError, match="calibration_px"):
        locate_image(photo.image, photo.camera, rig, calibration_px=-1.0)


def test_locate_a_photo_from_the_command_line(tmp_path, capsys):
    photo, truth, site = next(rig_photos(1, seed=9))
    image, camera_file, site_file = tmp_path / "photo.jpg", tmp_path / "phone.json", tmp_path / "rig.json"
    cv2.imwrite(str(image), photo.image, [cv2.IMWRITE_JPEG_QUALITY, 90])
    camera_file.write_text(json.dumps(camera_to_dict(photo.camera)))
    site_file.write_text(json.dumps(site.to_dict()))
    out = tmp_path / "pose.json"
    assert main(["locate", str(image), "--camera", str(camera_file), "--site", str(site_file), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert printed.count("blob at") == 5 and "status ok" in printed
    pose = json.loads(out.read_text())
    assert pose["status"] == "ok" and len(pose["beacons"]) == 5
    assert np.array(pose["covariance"]).shape == (6, 6) and np.array(pose["rotation"]).shape == (3, 3)
    sigma = np.sqrt(np.diag(pose["covariance"])[3:])
    assert (np.abs(np.array(pose["position"]) - truth.position) < 4 * sigma).all()
    for beacon in pose["beacons"]:
        assert abs(beacon["measured_frequency"] - beacon["frequency"]) < 0.05 * beacon["frequency"]
    # Without the camera, or to a CSV, the command says which flag.
    assert main(["locate", str(image), "--site", str(site_file)]) == 2
    assert "--camera" in capsys.readouterr().err
    assert (
        main(
            [
                "locate",
                str(image),
                "--camera",
                str(camera_file),
                "--site",
                str(site_file),
                "--out",
                str(tmp_path / "pose.csv"),
            ]
        )
        == 2
    )
    assert "--out" in capsys.readouterr().err


def test_a_portrait_photo_takes_the_landscape_camera_turned_and_the_same_position():
    """A 1200 x 1600 photo with the 1600 x 1200 sensor's camera: the camera is turned a quarter
    clockwise to match; the principal point at the image's centre, the two turns are one camera
    (to the pixel) and the position is the same as with the portrait camera itself."""
    rig, _ = luxapose_rig()
    sensor = vlcpose.Camera(5620.0, 5620.0, 799.5, 599.5, 1600, 1200, row_time=rig_camera().row_time)
    pose = rig_scenes(1, sensor, distance=(3.8, 4.5), max_tilt_deg=5.0, margin_px=60.0, seed=2).poses[0]
    photo = render_photo(sensor, rig, pose, portrait=True, jpeg_quality=90, seed=2)
    assert photo.image.shape == (1600, 1200)
    with_sensor = locate_image(photo.image, sensor, rig)
    with_portrait = locate_image(photo.image, photo.camera, rig)
    assert with_sensor.camera == photo.camera == sensor.turned(1)
    assert with_sensor.ok and with_portrait.ok
    np.testing.assert_allclose(
        with_sensor.photo.result.pose.position, with_portrait.photo.result.pose.position, atol=1e-9
    )
    assert _within(with_sensor.photo.result, pose)
    # Turned the other way (counter-clockwise) the camera differs by a pixel in its principal
    # point only (the centre is (W - 1) / 2): a shift the position does not feel at this size.
    other = locate_image(photo.image, sensor.turned(3), rig)
    assert np.linalg.norm(other.photo.result.pose.position - with_sensor.photo.result.pose.position) < 1e-9 + 1e-3


def _within(result, truth, sds=4.0):
    sigma = np.sqrt(np.diag(result.covariance)[3:])
    return bool((np.abs(result.pose.position - truth.position) < sds * sigma).all())


def test_a_photo_that_fits_the_camera_in_neither_orientation_is_refused_naming_both_sizes():
    photo, _, site = next(rig_photos(1))
    with pytest.raises(vlcpose.CameraError, match=r"800 x 800 px, the camera 1600 x 1600"):
        locate_image(cv2.resize(photo.image, (800, 800)), photo.camera, site)


def bad_photo(**options):
    photo, _, site = next(rig_photos(1))
    rig, _ = luxapose_rig()
    scenes = rig_scenes(1, rig_camera(), distance=(2.5, 4.0), max_tilt_deg=8.0, margin_px=40.0, seed=0)
    return render_photo(rig_camera(), rig, scenes.poses[0], jpeg_quality=85, seed=0, **options), rig


@pytest.mark.parametrize(
    "what, make, words",
    [
        # An exposure of a whole period of the lowest tone or more: no bands left.
        ("a long exposure", lambda: bad_photo(exposure=1 / 1000), "no bands"),
        # A frame washed out: the room as bright as the LEDs' cores.
        ("an over-exposed frame", lambda: bad_photo(background=1.2), "no light"),
        ("a photo of no LED", lambda: (np.full((1600, 1600), 3, np.uint8), luxapose_rig()[0]), "no light"),
        (
            "a photo of another site",
            lambda: (
                bad_photo()[0],
                vlcpose.Site((), [6000.0, 6500.0, 7000.0, 7500.0, 8000.0], luxapose_rig()[0].beacon_positions),
            ),
            "another site",
        ),
    ],
)
def test_bad_photos_give_a_status_and_a_one_line_reason_never_an_ok_pose(what, make, words):
    photo, site = make()
    image = photo.image if hasattr(photo, "image") else photo
    result = locate_image(image, rig_camera(), site)
    assert not result.ok and result.status == "too-few-beacons" and result.photo.result is None, what
    assert words in result.reason and "\n" not in result.reason, (what, result.reason)


def test_the_sites_map_error_makes_a_map_off_by_centimetres_consistent():
    """Beacons placed 2 mm off where the site says (seeded): at the blobs' own sigmas the pose
    is "inconsistent"; with the site's position_sigma of 2 mm it is ok, its error within its
    (larger) error bars, and the blobs' sigmas carry the map's error projected."""
    rig, _ = luxapose_rig()
    rng = np.random.default_rng(5)
    moved = vlcpose.Site((), rig.beacon_frequencies, rig.beacon_positions + rng.normal(0.0, 0.002, (5, 3)))
    camera = rig_camera()
    pose = rig_scenes(1, camera, distance=(2.5, 3.0), max_tilt_deg=8.0, margin_px=40.0, seed=6).poses[0]
    photo = render_photo(camera, moved, pose, jpeg_quality=90, seed=6)
    exact = locate_image(photo.image, camera, rig)
    assert exact.status == "inconsistent" and "position_sigma" in exact.reason
    honest = locate_image(photo.image, camera, rig.with_position_sigma(0.002))
    assert honest.ok and _within(honest.photo.result, pose, 3.0)
    # 2 mm at 2.5-3 m is 3.7-4.5 px: the sigmas the solve took.
    assert np.all((honest.sigma_px > 3.0) & (honest.sigma_px < 6.0)), honest.sigma_px
