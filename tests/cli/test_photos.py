"""The command line's photos (photo_cli.py, photo_plot.py): `vlcpose render --beacons SITE`,
`vlcpose locate PHOTO --plot`, a folder of photos and a video given to `locate --site`; and a
photo whose tones cannot tell two assignments apart."""

import csv
import json

import cv2
import numpy as np
import pytest

import vlcpose
from vlcpose.cli.commands import main
from vlcpose.io import load_camera
from vlcpose.locating.photos import locate_image
from vlcpose.model.capture import camera_to_dict
from vlcpose.sim.photo import luxapose_rig, render_photo, rig_scenes


@pytest.fixture
def files(tmp_path):
    """The rig's site file and a camera file of the Luxapose phone's focal length and row time
    on a 1600 x 1600 crop (fast photos)."""
    rig, phone = luxapose_rig()
    camera = vlcpose.Camera(5620.0, 5620.0, 799.5, 799.5, 1600, 1600, row_time=phone.row_time)
    site_file, camera_file = tmp_path / "rig.json", tmp_path / "crop.json"
    site_file.write_text(json.dumps(rig.to_dict()))
    camera_file.write_text(json.dumps(camera_to_dict(camera)))
    return tmp_path, str(site_file), str(camera_file)


def _render(files, out, *extra):
    tmp_path, site_file, camera_file = files
    return main(
        [
            "render",
            "--beacons",
            site_file,
            "--camera",
            camera_file,
            "--out",
            str(tmp_path / out),
            "--distance",
            "2.5",
            "3.5",
            "--tilt",
            "8",
            "--margin",
            "40",
            "--seed",
            "5",
            *extra,
        ]
    )


def _within(position, truth, covariance, sds=4.0):
    return (np.abs(np.asarray(position) - truth) < sds * np.sqrt(np.diag(np.asarray(covariance))[3:])).all()


def test_render_beacons_then_locate_a_folder_of_photos(files, capsys):
    tmp_path, site_file, _ = files
    assert _render(files, "shots", "--photos", "3") == 0
    assert sorted(p.name for p in (tmp_path / "shots").iterdir()) == ["0000.jpg", "0001.jpg", "0002.jpg"]
    truth = json.loads((tmp_path / "shots.truth.json").read_text())["photos"]
    assert [t["file"] for t in truth] == ["0000.jpg", "0001.jpg", "0002.jpg"]
    for out in ("poses.csv", "poses.json"):
        assert (
            main(
                [
                    "locate",
                    str(tmp_path / "shots"),
                    "--camera",
                    str(tmp_path / "shots.camera.json"),
                    "--site",
                    site_file,
                    "--out",
                    str(tmp_path / out),
                ]
            )
            == 0
        )
    assert "3 frames: 3 ok" in capsys.readouterr().out
    with open(tmp_path / "poses.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    poses = json.loads((tmp_path / "poses.json").read_text())["poses"]
    assert len(rows) == len(poses) == 3
    for row, pose, true in zip(rows, poses, truth):
        assert row["file"] == pose["file"] == true["file"] and row["status"] == pose["status"] == "ok"
        position = [float(row[f"{axis}_m"]) for axis in "xyz"]
        np.testing.assert_allclose(position, [pose[f"{axis}_m"] for axis in "xyz"])
        assert _within(position, true["position"], json.loads(row["covariance_rad_m"]))
        assert len(pose["beacons"]) == 5 and "beacons" not in row


def test_a_portrait_photo_rendered_and_located_from_the_command_line(tmp_path, capsys):
    """A 1200 x 1600 sensor (not square, so that portrait and landscape differ): --portrait
    writes a 1600 x 1200 photo and its turned camera; --lamps 3 steady lamps, each one in view
    rejected for its lack of bands; --colour a BGR photo. The photo is located with the portrait camera file and
    with the landscape sensor's, turned to match, to the same pose."""
    rig, phone = luxapose_rig()
    sensor = vlcpose.Camera(5620.0, 5620.0, 799.5, 599.5, 1600, 1200, row_time=phone.row_time)
    site_file, sensor_file = tmp_path / "rig.json", tmp_path / "sensor.json"
    site_file.write_text(json.dumps(rig.to_dict()))
    sensor_file.write_text(json.dumps(camera_to_dict(sensor)))
    assert (
        main(
            [
                "render",
                "--beacons",
                str(site_file),
                "--camera",
                str(sensor_file),
                "--out",
                str(tmp_path / "tall.png"),
                "--distance",
                "3.8",
                "4.5",
                "--tilt",
                "5",
                "--margin",
                "60",
                "--seed",
                "3",
                "--portrait",
                "--jpeg-quality",
                "0",
                "--colour",
                "--lamps",
                "3",
            ]
        )
        == 0
    )
    camera = json.loads((tmp_path / "tall.png.camera.json").read_text())
    image = cv2.imread(str(tmp_path / "tall.png"), cv2.IMREAD_UNCHANGED)
    assert image.shape == (1600, 1200, 3) and (camera["width"], camera["height"]) == (1200, 1600)
    found = vlcpose.vision.beacons.find_blobs(image, load_camera(tmp_path / "tall.png.camera.json"))
    truth = json.loads((tmp_path / "tall.png.truth.json").read_text())["photos"][0]
    lamps = sum(lamp["in_view"] for lamp in truth["lamps"])
    assert found.readout_axis == 1 and len(found.blobs) == 5 and len(truth["lamps"]) == 3 and lamps >= 1
    assert [r.reason for r in found.rejected].count("no bands") == lamps
    positions = []
    for camera_file in (tmp_path / "tall.png.camera.json", sensor_file):
        capsys.readouterr()
        assert (
            main(
                [
                    "locate",
                    str(tmp_path / "tall.png"),
                    "--camera",
                    str(camera_file),
                    "--site",
                    str(site_file),
                    "--out",
                    str(tmp_path / "pose.json"),
                ]
            )
            == 0
        )
        pose = json.loads((tmp_path / "pose.json").read_text())
        assert pose["status"] == "ok" and _within(pose["position"], truth["position"], pose["covariance"])
        positions.append(pose["position"])
    assert "turned a quarter clockwise" in capsys.readouterr().out
    np.testing.assert_allclose(positions[0], positions[1], atol=1e-9)


def test_the_position_sigma_flag_widens_the_error_bars_by_the_maps_error(files, capsys):
    tmp_path, site_file, camera_file = files
    assert _render(files, "one.jpg") == 0
    spreads = []
    for extra in ((), ("--position-sigma", "0.002")):
        assert (
            main(
                [
                    "locate",
                    str(tmp_path / "one.jpg"),
                    "--camera",
                    camera_file,
                    "--site",
                    site_file,
                    "--out",
                    str(tmp_path / "pose.json"),
                    *extra,
                ]
            )
            == 0
        )
        pose = json.loads((tmp_path / "pose.json").read_text())
        spreads.append(np.sqrt(np.trace(np.array(pose["covariance"])[3:, 3:])))
        sigmas = np.ravel([b["sigma_px"] for b in pose["beacons"]])
    # 2 mm at 2.5-3.5 m is 3-4.5 px a beacon, against the blobs' own tenths of a pixel.
    assert 3.0 < min(sigmas) and max(sigmas) < 5.0
    assert spreads[1] > 5 * spreads[0]


def test_the_camera_files_calibration_is_used_unless_the_flag_says_otherwise(files, capsys):
    tmp_path, site_file, camera_file = files
    assert _render(files, "one.jpg") == 0
    values = json.loads(open(camera_file).read())
    values["calibration_px"] = 1.5
    stated = tmp_path / "stated.json"
    stated.write_text(json.dumps(values))
    spreads = {}
    for flags, expected in (([], 1.5), (["--calibration-px", "0"], 0.0)):
        out = tmp_path / f"pose{len(flags)}.json"
        assert (
            main(
                [
                    "locate",
                    str(tmp_path / "one.jpg"),
                    "--camera",
                    str(stated),
                    "--site",
                    site_file,
                    "--out",
                    str(out),
                    *flags,
                ]
            )
            == 0
        )
        pose = json.loads(out.read_text())
        assert pose["calibration_px"] == expected and pose["status"] == "ok"
        assert all(min(b["sigma_px"]) >= expected for b in pose["beacons"])
        spreads[expected] = np.trace(np.array(pose["covariance"])[3:, 3:])
    assert spreads[1.5] > 4 * spreads[0.0]


def test_locate_a_photo_with_a_plot(files, capsys):
    tmp_path, site_file, camera_file = files
    assert _render(files, "one.jpg") == 0
    plot = tmp_path / "one.png"
    assert (
        main(["locate", str(tmp_path / "one.jpg"), "--camera", camera_file, "--site", site_file, "--plot", str(plot)])
        == 0
    )
    assert f"wrote {plot}" in capsys.readouterr().out
    drawn = cv2.imread(str(plot))
    assert drawn is not None and drawn.shape[0] > 500 and drawn.shape[1] > 500
    # The photo's pixels are drawn: the figure is not a blank page.
    assert drawn.std() > 10


def test_a_video_gives_one_pose_per_frame(files, capsys):
    tmp_path, site_file, camera_file = files
    rig, _ = luxapose_rig()
    camera = load_camera(camera_file)
    scenes = rig_scenes(2, camera, distance=(2.5, 3.5), max_tilt_deg=8.0, margin_px=40.0, seed=2)
    video = tmp_path / "walk.mkv"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"FFV1"), 2.0, (1600, 1600), False)
    if not writer.isOpened():
        pytest.skip("this OpenCV cannot write FFV1 video")
    for k in range(2):
        writer.write(render_photo(camera, rig, scenes.poses[k], seed=k).image)
    writer.release()
    out = tmp_path / "poses.json"
    assert main(["locate", str(video), "--camera", camera_file, "--site", site_file, "--out", str(out)]) == 0
    poses = json.loads(out.read_text())["poses"]
    assert [p["frame"] for p in poses] == [0, 1] and all(p["status"] == "ok" for p in poses)
    assert poses[1]["time_s"] > poses[0]["time_s"]
    for pose, truth in zip(poses, scenes.poses.position):
        assert _within([pose[f"{axis}_m"] for axis in "xyz"], truth, pose["covariance_rad_m"])


def test_bad_photo_flags_are_named(files, capsys):
    tmp_path, site_file, camera_file = files
    assert _render(files, "one.jpg", "--photos", "2") == 2
    assert "--photos" in capsys.readouterr().err
    assert _render(files, "one.png") == 2
    assert "--jpeg-quality" in capsys.readouterr().err
    assert _render(files, "one.tif") == 2
    assert "--out" in capsys.readouterr().err
    assert _render(files, "one.jpg", "--distance", "3", "2") == 2
    assert "--distance" in capsys.readouterr().err
    assert _render(files, "one.jpg", "--tilt", "90") == 2
    assert "--tilt" in capsys.readouterr().err
    (tmp_path / "folder").mkdir()
    assert (
        main(
            [
                "locate",
                str(tmp_path / "folder"),
                "--camera",
                camera_file,
                "--site",
                site_file,
                "--plot",
                str(tmp_path / "p.png"),
            ]
        )
        == 2
    )
    assert "--plot" in capsys.readouterr().err
    assert main(["locate", str(tmp_path / "folder"), "--camera", camera_file, "--site", site_file]) == 2
    assert "holds no images" in capsys.readouterr().err
    assert main(["locate", str(tmp_path / "folder"), "--camera", camera_file, "--site", site_file, "--track"]) == 2
    assert "--track" in capsys.readouterr().err
    global_shutter = tmp_path / "global.json"
    values = json.loads(open(camera_file).read())
    values["row_time"] = 0.0
    global_shutter.write_text(json.dumps(values))
    assert (
        main(["render", "--beacons", site_file, "--camera", str(global_shutter), "--out", str(tmp_path / "x.jpg")]) == 2
    )
    assert "--camera" in capsys.readouterr().err


def test_tones_that_cannot_tell_two_assignments_apart_give_both_poses():
    """The rectangle's corners in two pairs of tones 100 Hz apart, each pair on a diagonal
    (within each other's gates: 124 and 144 Hz at 3000 and 3500 Hz):
    the rectangle turned 180 degrees about its centre fits the photo as well, and the tones do
    not rule it out. "ambiguous", never ok, with both poses: the true one and its turned
    image (position mirrored through the centre's vertical), neither picked silently."""
    rig, _ = luxapose_rig()
    # P1..P4 go round the rectangle: P1 and P3 are one diagonal, P2 and P4 the other.
    site = vlcpose.Site((), [3000.0, 3500.0, 3100.0, 3600.0, 4000.0], rig.beacon_positions)
    camera = vlcpose.Camera(5620.0, 5620.0, 799.5, 799.5, 1600, 1600, row_time=1 / 47_540)
    scenes = rig_scenes(3, camera, distance=(2.5, 3.5), max_tilt_deg=8.0, margin_px=40.0, seed=8)
    centre = rig.beacon_positions[4]
    for k in range(3):
        truth = scenes.poses[k]
        photo = render_photo(camera, site, truth, jpeg_quality=85, seed=20 + k)
        located = locate_image(photo.image, photo.camera, site)
        assert located.status == "ambiguous" and not located.ok, (k, located.status)
        assert located.alternative is not None
        turned = np.array([2 * centre[0] - truth.position[0], 2 * centre[1] - truth.position[1], truth.position[2]])
        poses = [located.result.pose.position[0], located.alternative.position]
        sigma = np.sqrt(np.diag(located.result.covariance[0])[3:])
        # One of the two is the truth, the other its turned image, each within the error bars.
        matches = sorted(
            ((np.abs(a - truth.position) < 4 * sigma).all(), (np.abs(b - turned) < 4 * sigma).all())
            for a, b in (poses, poses[::-1])
        )
        assert matches[-1] == (True, True), k
        assert located.as_dict(site)["status"] == "ambiguous" and located.as_dict(site)["alternative"] is not None
