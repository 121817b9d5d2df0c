"""From a rolling-shutter photo of tone beacons to a pose (photos.py, `vlcpose locate PHOTO --site`)."""

import json

import cv2
import numpy as np
import pytest

import vlcpose
from vlcpose.capture import camera_to_dict
from vlcpose.cli import main
from vlcpose.photos import locate_image
from vlcpose.sim.photo import luxapose_rig, render_photo, rig_scenes


def rig_camera(row_time=None):
    """The Luxapose phone's focal length and row time on a 1600 x 1600 crop (fast photos)."""
    _, phone = luxapose_rig()
    return vlcpose.Camera(5620.0, 5620.0, 799.5, 799.5, 1600, 1600,
                          row_time=phone.row_time if row_time is None else row_time)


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
    return np.array([int(np.argmin(np.linalg.norm(photo.truth.pixels - blob.centre, axis=1)))
                     for blob in located.blobs.blobs])


def test_photos_of_the_rig_give_ok_poses_within_their_uncertainty():
    """Seeded: 20 photos; every blob assigned to its beacon, every pose ok, and the errors no
    larger than the reported standard deviations say (their RMS in units of sigma at most 1.2)."""
    normalised = []
    for k, (photo, truth, site) in enumerate(rig_photos(20)):
        located = locate_image(photo.image, photo.camera, site)
        assert located.ok, (k, located.status)
        np.testing.assert_array_equal(located.beacon, true_beacons(photo, located), err_msg=f"photo {k}")
        sigma = np.sqrt(np.diag(located.result.covariance)[3:])
        normalised.append((located.result.pose.position - truth.position) / sigma)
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
    assert located.status == "too-few-beacons" and not located.ok and located.result is None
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
    assert main(["locate", str(image), "--camera", str(camera_file), "--site", str(site_file),
                 "--out", str(tmp_path / "pose.csv")]) == 2
    assert "--out" in capsys.readouterr().err
