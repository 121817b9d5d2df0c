"""Capture files, their sidecars, camera files and pose files (io.py, capture.py)."""

import csv
import json
import zipfile
from dataclasses import replace

import cv2
import numpy as np
import pytest

import vlcpose
from vlcpose.errors import ArgumentError, CaptureError
from vlcpose.io import load_camera, load_capture, pose_rows, save_capture, sidecar_path, write_poses
from vlcpose.io.captures import _gathered
from vlcpose.locating.located import Located
from vlcpose.model.capture import Capture, camera_to_dict
from vlcpose.sim import look_at
from vlcpose.sim.render import render
from vlcpose.vlc import encode

CAMERA = vlcpose.Camera(300.0, 300.0, 79.5, 59.5, 160, 120)
LUMINAIRE = vlcpose.Luminaire.rectangle(0.5, 0.4, (2.5, 2.5, 3.0))


def _capture(frames=40, roi=None, seed=3):
    """A small noisy capture; with roi, a region of it plus the full key frame."""
    position = np.array([2.55, 2.46, 1.0])
    pose = vlcpose.Pose(look_at(position[None], LUMINAIRE.center[None], np.array([0.3]))[0], position)
    return render(CAMERA, LUMINAIRE, pose, np.arange(frames) / 500.0, encode(LUMINAIRE, 5), 200.0, roi=roi, seed=seed)


@pytest.mark.parametrize("suffix", [".mkv", ".avi"])
def test_video_is_lossless_and_its_sidecar_restores_the_rest(tmp_path, suffix):
    capture = _capture(roi=(40, 80, 0, 160))
    path = tmp_path / f"cap{suffix}"
    save_capture(capture, path)
    assert sidecar_path(path).name == f"cap{suffix}.json"
    loaded = load_capture(path)
    np.testing.assert_array_equal(loaded.frames, capture.frames)
    np.testing.assert_array_equal(loaded.key_frame, capture.key_frame)
    np.testing.assert_array_equal(loaded.times, capture.times)
    assert loaded.camera == CAMERA and loaded.chip_rate == 200.0 and loaded.roi_origin == (40, 0)
    # The caller's frame rate overrides the sidecar's times.
    np.testing.assert_allclose(load_capture(path, fps=100.0).times, np.arange(40) / 100.0)


def test_folder_with_its_sidecar_needs_no_frame_rate(tmp_path):
    capture = _capture(frames=12)
    save_capture(capture, tmp_path / "frames")
    loaded = load_capture(tmp_path / "frames")
    np.testing.assert_array_equal(loaded.frames, capture.frames)
    np.testing.assert_array_equal(loaded.times, capture.times)
    assert loaded.camera == CAMERA and loaded.chip_rate == 200.0
    sidecar_path(tmp_path / "frames").unlink()
    with pytest.raises(ArgumentError) as error:
        load_capture(tmp_path / "frames")
    assert str(error.value).endswith("pass fps=") and error.value.naming({"fps": "--fps"}).endswith("pass --fps")
    meta = {"times": [0.0, 0.1]}
    sidecar_path(tmp_path / "frames").write_text(json.dumps(meta))
    with pytest.raises(CaptureError, match="2 frame times for the 12 frames"):
        load_capture(tmp_path / "frames")


def test_npz_is_deflated_reports_progress_and_reads_numpy_own(tmp_path):
    capture = _capture()
    reports = []
    capture.save(tmp_path / "c.npz", progress=lambda done, total: reports.append((done, total)))
    assert reports[-1] == (40, 40) and [d for d, _ in reports] == sorted(d for d, _ in reports)
    with zipfile.ZipFile(tmp_path / "c.npz") as archive:
        chunks = [info for info in archive.infolist() if info.filename.startswith("frames_")]
    # 40 frames of 160 x 120 bytes, in chunks of up to 2 MB: one chunk holds them all.
    assert [c.filename for c in chunks] == ["frames_000000.npy"]
    assert all(c.compress_type == zipfile.ZIP_DEFLATED and c.compress_size < 0.7 * c.file_size for c in chunks)
    loaded = load_capture(tmp_path / "c.npz")
    np.testing.assert_array_equal(loaded.frames, capture.frames)
    np.testing.assert_array_equal(loaded.truth.position, capture.truth.position)
    assert loaded.camera == CAMERA and loaded.luminaire.vertices_world.tolist() == LUMINAIRE.vertices_world.tolist()
    # A capture numpy itself wrote (the format before this reader) still loads.
    np.savez_compressed(
        tmp_path / "numpy.npz",
        frames=capture.frames,
        times=capture.times,
        meta=np.array(json.dumps({"chip_rate": 200.0})),
    )
    assert load_capture(tmp_path / "numpy.npz").chip_rate == 200.0


def test_a_region_of_interest_capture_reads_back_whole(tmp_path):
    # Every field of a capture written by save: the key frame and its origin, the chip rate, the
    # camera with its row time and calibration error, the truth and the luminaire.
    camera = vlcpose.Camera(300.0, 301.0, 79.5, 59.5, 160, 120, row_time=2e-5, calibration_px=0.3)
    rng = np.random.default_rng(3)
    frames = rng.integers(0, 255, (6, 8, 160), dtype=np.uint8)
    key = rng.integers(0, 255, (120, 160), dtype=np.uint8)
    truth = vlcpose.Pose(np.broadcast_to(np.eye(3), (6, 3, 3)).copy(), np.tile([1.0, 2.0, 0.5], (6, 1)))
    capture = Capture(frames, np.arange(6) / 1500.0, camera, 600.0, key, (40, 0), truth, LUMINAIRE)
    capture.save(tmp_path / "roi.npz")
    loaded = load_capture(tmp_path / "roi.npz")
    np.testing.assert_array_equal(loaded.frames, frames)
    np.testing.assert_array_equal(loaded.times, capture.times)
    np.testing.assert_array_equal(loaded.key_frame, key)
    assert loaded.roi_origin == (40, 0) and loaded.chip_rate == 600.0 and loaded.camera == camera
    assert loaded.camera.calibration_px == 0.3 and loaded.camera.row_time == 2e-5
    np.testing.assert_array_equal(loaded.truth.position, truth.position)
    np.testing.assert_array_equal(loaded.luminaire.vertices_world, LUMINAIRE.vertices_world)
    # numpy's own writer, with a Fortran-ordered array: read back in its order.
    np.savez(
        tmp_path / "fortran.npz",
        frames=np.asfortranarray(frames),
        times=capture.times,
        meta=np.array(json.dumps({"chip_rate": 600.0})),
    )
    np.testing.assert_array_equal(load_capture(tmp_path / "fortran.npz").frames, frames)


def test_a_capture_checks_its_frames_and_times():
    frames = np.zeros((3, 4, 5), np.uint8)
    made = Capture(list(frames), [0, 1, 2])
    assert isinstance(made.frames, np.ndarray) and made.frames.shape == (3, 4, 5)
    assert made.times.dtype == np.float64
    for bad, message in (
        (np.zeros((0, 4, 5), np.uint8), r"frames must have shape \(T, H, W\) with T >= 1, got \(0, 4, 5\)"),
        (np.zeros((4, 5), np.uint8), r"got \(4, 5\)"),
    ):
        with pytest.raises(CaptureError, match=message):
            Capture(bad, np.arange(len(bad)))
    for times, message in (
        ([0.0, 1.0], r"^times must be 3 finite seconds, got shape \(2,\)$"),
        ([0.0, np.nan, 2.0], r"^times must be 3 finite seconds, got shape \(3,\)$"),
        ([0.0, 1.0, 1.0], r"^times must be strictly increasing$"),
    ):
        with pytest.raises(CaptureError, match=message):
            Capture(frames, times)
    with pytest.raises(CaptureError, match="^a region-of-interest capture needs both key_frame and roi_origin$"):
        Capture(frames, [0, 1, 2], key_frame=np.zeros((8, 8), np.uint8))
    assert Capture(frames[:1], [5.0]).times.tolist() == [5.0]


def test_bad_outputs_and_inputs_are_refused(tmp_path):
    capture = _capture(frames=3)
    with pytest.raises(CaptureError, match="expected .npz"):
        save_capture(capture, tmp_path / "c.txt")
    deep = Capture(capture.frames.astype(np.uint16) * 16, capture.times)
    with pytest.raises(CaptureError, match="8-bit"):
        save_capture(deep, tmp_path / "c.mkv")
    with pytest.raises(CaptureError, match="does not exist"):
        load_capture(tmp_path / "missing.npz")
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(CaptureError, match="not a vlcpose capture"):
        load_capture(tmp_path / "bad.npz")
    (tmp_path / "bad.avi").write_bytes(b"not a video")
    with pytest.raises(CaptureError, match="video"):
        load_capture(tmp_path / "bad.avi")


def test_camera_files_including_opencv_calibration(tmp_path):
    storage = cv2.FileStorage(str(tmp_path / "calibration.yml"), cv2.FILE_STORAGE_WRITE)
    storage.write("image_width", 1920)
    storage.write("image_height", 1200)
    storage.write("camera_matrix", np.array([[1369.9, 0, 960.0], [0, 1369.9, 600.0], [0, 0, 1.0]]))
    storage.write("distortion_coefficients", np.array([[-0.1, 0.02, 0.0, 0.0, 0.0]]))
    storage.release()
    camera = load_camera(tmp_path / "calibration.yml")
    assert camera.fx == pytest.approx(1369.9) and camera.dist[0] == pytest.approx(-0.1) and camera.width == 1920
    (tmp_path / "camera.json").write_text(
        json.dumps({"fx": 800, "fy": 810, "cx": 320, "cy": 240, "width": 640, "height": 480})
    )
    assert load_camera(tmp_path / "camera.json").fy == 810
    (tmp_path / "partial.json").write_text(json.dumps({"fx": 800, "fy": 810, "cx": 320, "cy": 240, "width": 640}))
    with pytest.raises(CaptureError, match="height"):
        load_camera(tmp_path / "partial.json")
    with pytest.raises(CaptureError, match="does not exist"):
        load_camera(tmp_path / "nope.yml")


# One realistic file of each format, as the tool that writes it lays it out (values made up).
OPENCV_YAML = """%YAML:1.0
---
calibration_time: "Tue 12 Mar 2024 10:02:11 CET"
nframes: 25
image_width: 1920
image_height: 1200
board_width: 9
board_height: 6
square_size: 2.5000000000000000e-02
flags: 0
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1.3699012345678901e+03, 0., 9.6012345678901234e+02, 0.,
       1.3702345678901234e+03, 6.0198765432109876e+02, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 5
   cols: 1
   dt: d
   data: [ -1.0123456789012345e-01, 2.3456789012345678e-02,
       1.2345678901234567e-04, -2.3456789012345678e-04,
       -3.4567890123456789e-03 ]
avg_reprojection_error: 2.8901234567890123e-01
"""

ROS_YAML = """image_width: 640
image_height: 480
camera_name: narrow_stereo
camera_matrix:
  rows: 3
  cols: 3
  data: [612.4813, 0, 318.7702, 0, 613.0951, 241.1198, 0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0.1182, -0.2411, 0.0013, -0.0021, 0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [619.8, 0, 317.4, 0, 0, 623.9, 242.2, 0, 0, 0, 1, 0]
"""

KALIBR_YAML = """cam0:
  T_cam_imu:
  - [0.0148655429818, -0.999880929698, 0.00414029679422, -0.0216401454975]
  - [0.999557249008, 0.0149672133247, 0.025715529948, -0.064676986768]
  - [-0.0257744366974, 0.00375618835797, 0.999660727178, 0.00981073058949]
  - [0.0, 0.0, 0.0, 1.0]
  cam_overlaps: [1]
  camera_model: pinhole
  distortion_coeffs: [-0.2811, 0.0791, 0.00021, 1.8e-05]
  distortion_model: radtan
  intrinsics: [461.12, 459.87, 366.03, 249.41]
  resolution: [752, 480]
  rostopic: /cam0/image_raw
  timeshift_cam_imu: 0.0057
cam1:
  T_cn_cnm1:
  - [0.999997, 0.002312, 0.000376, -0.110074]
  - [-0.002317, 0.999898, 0.014090, 0.000399]
  - [-0.000343, -0.014091, 0.999901, -0.000854]
  - [0.0, 0.0, 0.0, 1.0]
  cam_overlaps: [0]
  camera_model: pinhole
  distortion_coeffs: [-0.2790, 0.0733, -0.00011, -3.6e-05]
  distortion_model: radtan
  intrinsics: [458.43, 457.02, 381.17, 254.66]
  resolution: [752, 480]
  rostopic: /cam1/image_raw
"""

VLCPOSE_YAML = """# the Luxapose phone (issue 26): principal point at the image centre, row time 1/47,540 s
fx: 5620
fy: 5620
cx: 3855.5
cy: 2175.5
width: 7712
height: 4352
dist: null
row_time: 2.1034917963819942e-05
"""


@pytest.mark.parametrize(
    "name, text, expected",
    [
        (
            "calibration.yml",
            OPENCV_YAML,
            dict(
                fx=1369.9012345678901,
                fy=1370.2345678901234,
                cx=960.12345678901234,
                cy=601.98765432109876,
                width=1920,
                height=1200,
                row_time=0.0,
                dist=(
                    -0.10123456789012345,
                    0.023456789012345678,
                    1.2345678901234567e-04,
                    -2.3456789012345678e-04,
                    -3.4567890123456789e-03,
                ),
            ),
        ),
        (
            "camera_info.yaml",
            ROS_YAML,
            dict(
                fx=612.4813,
                fy=613.0951,
                cx=318.7702,
                cy=241.1198,
                width=640,
                height=480,
                row_time=0.0,
                dist=(0.1182, -0.2411, 0.0013, -0.0021, 0.0),
            ),
        ),
        (
            "camchain.yaml",
            KALIBR_YAML,
            dict(
                fx=461.12,
                fy=459.87,
                cx=366.03,
                cy=249.41,
                width=752,
                height=480,
                row_time=0.0,
                dist=(-0.2811, 0.0791, 0.00021, 1.8e-05),
            ),
        ),
        (
            "phone.yaml",
            VLCPOSE_YAML,
            dict(fx=5620.0, fy=5620.0, cx=3855.5, cy=2175.5, width=7712, height=4352, row_time=1 / 47540, dist=None),
        ),
    ],
)
def test_each_camera_file_format_lands_in_the_right_fields(tmp_path, name, text, expected):
    (tmp_path / name).write_text(text)
    camera = load_camera(tmp_path / name)
    # A copy: the parameters are shared by every run of the test in one process.
    expected = dict(expected)
    dist = expected.pop("dist")
    for field, value in expected.items():
        assert getattr(camera, field) == pytest.approx(value, rel=1e-15), field
    if dist is None:
        assert camera.dist is None
    else:  # Camera keeps all 12 of OpenCV's coefficients, zero-padded
        np.testing.assert_allclose(camera.dist, np.pad(dist, (0, 12 - len(dist))), rtol=1e-15)


def test_a_row_time_added_to_another_format_is_read_and_names_pick_kalibr_cameras(tmp_path):
    (tmp_path / "calibration.yml").write_text(OPENCV_YAML + "row_time: 1.5e-05\n")
    assert load_camera(tmp_path / "calibration.yml").row_time == 1.5e-05
    (tmp_path / "camera_info.yaml").write_text(ROS_YAML + "row_time: 2.0e-05\n")
    assert load_camera(tmp_path / "camera_info.yaml").row_time == 2.0e-05
    (tmp_path / "rational.yaml").write_text(
        ROS_YAML.replace("plumb_bob", "rational_polynomial").replace(
            "cols: 5\n  data: [0.1182, -0.2411, 0.0013, -0.0021, 0]",
            "cols: 8\n  data: [0.1, -0.2, 0.001, -0.002, 0.01, 0.3, -0.1, 0.02]",
        )
    )
    assert load_camera(tmp_path / "rational.yaml").dist[:8] == pytest.approx(
        (0.1, -0.2, 0.001, -0.002, 0.01, 0.3, -0.1, 0.02)
    )
    (tmp_path / "camchain.yaml").write_text(
        KALIBR_YAML.replace("  rostopic: /cam1/image_raw", "  rostopic: /cam1/image_raw\n  row_time: 3.0e-05")
    )
    cam1 = load_camera(tmp_path / "camchain.yaml", name="cam1")
    assert (cam1.fx, cam1.cx, cam1.row_time) == (458.43, 381.17, 3.0e-05)
    assert load_camera(tmp_path / "camchain.yaml").fx == 461.12  # cam0 unless named
    # vlcpose's own JSON, and its writer's output, carry the row time too.
    phone = vlcpose.Camera(5620, 5620, 3855.5, 2175.5, 7712, 4352, (0.01, 0, 0, 0), 1 / 47540)
    (tmp_path / "phone.json").write_text(json.dumps(camera_to_dict(phone)))
    assert load_camera(tmp_path / "phone.json") == phone


def _ros(old: str, new: str) -> str:
    assert old in ROS_YAML
    return ROS_YAML.replace(old, new)


def _kalibr(old: str, new: str) -> str:
    assert old in KALIBR_YAML
    return KALIBR_YAML.replace(old, new, 1)


@pytest.mark.parametrize(
    "name, text, options, message",
    [
        (
            "info.yaml",
            _ros("plumb_bob", "equidistant"),
            {},
            "distortion_model 'equidistant' is not supported: vlcpose reads plumb_bob and rational_polynomial",
        ),
        (
            "info.yaml",
            _ros(
                "cols: 5\n  data: [0.1182, -0.2411, 0.0013, -0.0021, 0]",
                "cols: 4\n  data: [0.1182, -0.2411, 0.0013, -0.0021]",
            ),
            {},
            "distortion_coefficients must hold 5 numbers, got 4",
        ),
        (
            "info.yaml",
            _ros("318.7702, 0, 613.0951", "318.7702, 613.0951"),
            {},
            "camera_matrix is declared 3 x 3 but holds 8 numbers",
        ),
        (
            "info.yaml",
            _ros("  rows: 3\n  cols: 3\n  data: [612.4813", "  rows: 3\n  cols: 3\n  values: [612.4813"),
            {},
            "camera_matrix lacks data",
        ),
        (
            "info.yaml",
            _ros("612.4813, 0, 318.7702", "612.4813, 2.5, 318.7702"),
            {},
            r"camera_matrix must be \[\[fx, 0, cx\], \[0, fy, cy\], \[0, 0, 1\]\] \(no skew\)",
        ),
        (
            "info.yaml",
            _ros("data: [0.1182, -0.2411", "data: [strong, -0.2411"),
            {},
            "distortion_coefficients must hold numbers",
        ),
        ("info.yaml", _ros("image_height: 480\n", ""), {}, "lacks image_height"),
        ("info.yaml", _ros("image_width: 640", "image_width: -640"), {}, "width must be a positive whole number"),
        ("info.yaml", ROS_YAML, {"name": "cam1"}, r"name='cam1': the file holds one camera"),
        (
            "chain.yaml",
            _kalibr("camera_model: pinhole", "camera_model: omni"),
            {},
            "cam0: camera_model 'omni' is not supported: vlcpose reads Kalibr's pinhole camera with radtan distortion",
        ),
        (
            "chain.yaml",
            _kalibr("distortion_model: radtan", "distortion_model: equidistant"),
            {},
            "cam0: distortion_model 'equidistant' is not supported",
        ),
        (
            "chain.yaml",
            _kalibr("[461.12, 459.87, 366.03, 249.41]", "[0.6, 461.12, 459.87, 366.03, 249.41]"),
            {},
            "cam0: intrinsics must hold 4 numbers, got 5",
        ),
        ("chain.yaml", _kalibr("  resolution: [752, 480]\n", ""), {}, "cam0: lacks resolution"),
        (
            "chain.yaml",
            _kalibr("resolution: [752, 480]", "resolution: [752.5, 480]"),
            {},
            "cam0: width must be a positive whole number",
        ),
        ("chain.yaml", KALIBR_YAML, {"name": "cam2"}, "name='cam2': the camchain holds cam0, cam1"),
        ("chain.yaml", "cam0: [461.12, 459.87, 366.03, 249.41]\n", {}, "cam0: must be a mapping of fields, got list"),
        (
            "calibration.yml",
            OPENCV_YAML.replace(
                "rows: 3\n   cols: 3\n   dt: d\n   data: [ 1.3699012345678901e+03, 0.,"
                " 9.6012345678901234e+02, 0.,\n       1.3702345678901234e+03,"
                " 6.0198765432109876e+02, 0., 0., 1. ]",
                "rows: 2\n   cols: 2\n   dt: d\n   data: [ 1369.9, 0., 0., 1370.2 ]",
            ),
            {},
            "camera_matrix must hold 9 numbers, got 4",
        ),
        ("calibration.yml", OPENCV_YAML.replace("image_height: 1200\n", ""), {}, "lacks image_height"),
        ("calibration.yml", "%YAML:1.0\n---\ncamera_matrix: [: :\n", {}, "cannot be parsed as YAML/JSON/XML"),
        (
            "phone.yaml",
            VLCPOSE_YAML.replace("row_time: 2.1034917963819942e-05", "row_time: -2.1e-05"),
            {},
            "row_time must be a finite number of seconds >= 0",
        ),
        ("phone.yaml", VLCPOSE_YAML.replace("row_time: 2.1034917963819942e-05", "row_time: fast"), {}, "row_time"),
        ("phone.yaml", VLCPOSE_YAML.replace("height: 4352\n", ""), {}, "lacks height"),
        ("phone.yaml", "fx: [5620\n", {}, "is not valid YAML: line 2, column 1"),
        ("phone.yaml", "- 5620\n- 5620\n", {}, "must hold a mapping of fields, got list"),
    ],
)
def test_a_malformed_camera_file_is_refused_naming_the_file_and_the_field(tmp_path, name, text, options, message):
    (tmp_path / name).write_text(text)
    with pytest.raises(CaptureError, match=message) as error:
        load_camera(tmp_path / name, **options)
    assert str(error.value).startswith(f"camera file {str(tmp_path / name)!r}") and "\n" not in str(error.value)


def test_the_sidecar_carries_the_row_time(tmp_path):
    capture = _capture(frames=3)
    capture = replace(capture, camera=replace(CAMERA, row_time=2.5e-5))
    save_capture(capture, tmp_path / "frames")
    assert load_capture(tmp_path / "frames").camera.row_time == 2.5e-5
    # A sidecar written before row_time was a field reads as a global shutter.
    meta = json.loads(sidecar_path(tmp_path / "frames").read_text())
    del meta["camera"]["row_time"]
    sidecar_path(tmp_path / "frames").write_text(json.dumps(meta))
    assert load_capture(tmp_path / "frames").camera == CAMERA


def test_pose_files_name_their_units(tmp_path):
    # Poses built from known angles and places: the file must give those numbers back in the
    # units its columns name (degrees, metres, seconds), not whatever the code computes.
    angles = np.array([[10.0, -20.0, 30.0], [-45.0, 5.0, 170.0], [0.5, 60.0, -90.0]])
    positions = np.array([[1.0, 2.0, 0.5], [1.25, 2.5, 0.75], [-0.5, 3.0, 1.0]])
    rotations = np.stack([vlcpose.model.rotation.from_euler(*np.radians(a)) for a in angles])
    luminaire = vlcpose.Luminaire.rectangle(0.6, 0.3, (1.0, 2.0, 3.0))
    result = vlcpose.PoseResult(
        vlcpose.Pose(rotations, positions),
        np.array([0.25, 0.5, 0.75]),
        np.ones(3, bool),
        np.full(3, "ok"),
        "absolute",
        np.zeros((3, 4, 2)),
    )
    located = Located.of_poses(np.array([4, 9, 16]), np.array([0.0, 0.5, 1.25]), result, luminaire, 7)
    rows = pose_rows(located)
    assert list(rows[0])[:11] == [
        "frame",
        "time_s",
        "status",
        "ok",
        "x_m",
        "y_m",
        "z_m",
        "phi_deg",
        "theta_deg",
        "psi_deg",
        "reprojection_rms_px",
    ]
    write_poses(located, tmp_path / "poses.csv")
    with open(tmp_path / "poses.csv", newline="") as handle:
        table = list(csv.DictReader(handle))
    write_poses(located, tmp_path / "poses.json")
    saved = json.loads((tmp_path / "poses.json").read_text())
    assert saved["luminaire_id"] == 7
    np.testing.assert_allclose(saved["luminaire_m"], luminaire.vertices_world, rtol=1e-15)
    for written in (rows, table, saved["poses"]):
        assert [int(r["frame"]) for r in written] == [4, 9, 16]
        np.testing.assert_allclose([float(r["time_s"]) for r in written], [0.0, 0.5, 1.25])
        np.testing.assert_allclose([[float(r[f"{a}_m"]) for a in "xyz"] for r in written], positions, rtol=1e-15)
        np.testing.assert_allclose(
            [[float(r[f"{a}_deg"]) for a in ("phi", "theta", "psi")] for r in written], angles, rtol=1e-12
        )
        np.testing.assert_allclose([float(r["reprojection_rms_px"]) for r in written], [0.25, 0.5, 0.75])
        assert [r["status"] for r in written] == ["ok"] * 3


def test_pose_files_carry_the_quaternion_and_the_ros_covariance(tmp_path):
    scenes = vlcpose.sim.random_scenes(3, seed=4)
    result = vlcpose.solve(scenes.pixels, scenes.camera, scenes.luminaire, method="absolute")
    # Without a covariance (not "ml"), the quaternion alone.
    assert list(pose_rows(Located.of_poses(np.arange(3), np.arange(3) / 10.0, result, scenes.luminaire, 7))[0])[
        11:
    ] == ["qx", "qy", "qz", "qw", "luminaire_ids"]
    # As "ml" would report it: a covariance whose two blocks tell rotation from position.
    covariance = np.stack([np.diag([1e-4, 2e-4, 3e-4, 4e-4, 5e-4, 6e-4]) + k * 1e-6 for k in range(3)])
    result = replace(result, covariance=covariance)
    located = Located.of_poses(np.arange(3), np.arange(3) / 10.0, result, scenes.luminaire, 7)
    rows = pose_rows(located)
    assert list(rows[0])[11:] == ["qx", "qy", "qz", "qw", "covariance_rad_m", "ros_covariance_m_rad", "luminaire_ids"]
    write_poses(located, tmp_path / "poses.csv")
    with open(tmp_path / "poses.csv", newline="") as handle:
        table = list(csv.DictReader(handle))
    write_poses(located, tmp_path / "poses.json")
    saved = json.loads((tmp_path / "poses.json").read_text())["poses"]
    for k in range(3):
        quaternion = [float(table[k][f"q{axis}"]) for axis in "xyzw"]
        np.testing.assert_allclose(quaternion, result.pose.quaternion()[k], rtol=1e-15)
        np.testing.assert_array_equal([saved[k][f"q{axis}"] for axis in "xyzw"], result.pose.quaternion()[k])
        for cell in (json.loads(table[k]["ros_covariance_m_rad"]), saved[k]["ros_covariance_m_rad"]):
            np.testing.assert_array_equal(cell, result.ros_covariance()[k])
        assert np.diag(json.loads(table[k]["ros_covariance_m_rad"]))[0] == pytest.approx(4e-4 + k * 1e-6)


@pytest.mark.parametrize("expected", [0, 2, 5, 9])
def test_frames_are_gathered_whatever_count_the_container_gives(expected):
    images = [np.full((3, 4), k, np.uint8) for k in range(5)]
    frames = _gathered(iter(images), expected, None, "frames")
    np.testing.assert_array_equal(frames, np.stack(images))


def test_a_folder_of_images_that_differ_in_size_or_depth_is_refused(tmp_path):
    for name, image in (
        ("a.png", np.zeros((4, 6), np.uint8)),
        ("b.png", np.zeros((4, 6), np.uint16)),
        ("c.png", np.zeros((5, 6), np.uint8)),
    ):
        folder = tmp_path / name
        folder.mkdir()
        cv2.imwrite(str(folder / "0.png"), np.zeros((4, 6), np.uint8))
        cv2.imwrite(str(folder / "1.png"), image)
        if name == "a.png":
            assert load_capture(folder, fps=10.0).frames.shape == (2, 4, 6)
        else:
            with pytest.raises(CaptureError, match="differ in size or depth: frame 1"):
                load_capture(folder, fps=10.0)


@pytest.mark.parametrize("tag, turns", [(1, 0), (3, 2), (6, 1), (8, 3)])
def test_a_photos_exif_orientation_is_honoured(tmp_path, tag, turns):
    from PIL import Image

    from vlcpose.io import read_photo

    stored = np.zeros((60, 80), np.uint8)
    stored[5, 7] = 255
    exif = Image.Exif()
    exif[0x0112] = tag
    path = tmp_path / "photo.jpg"
    Image.fromarray(stored).save(path, quality=100, exif=exif)
    image, applied = read_photo(path)
    assert applied == turns
    expected = np.rot90(stored, -turns)
    assert image.shape == expected.shape
    assert np.unravel_index(np.argmax(image), image.shape) == np.unravel_index(np.argmax(expected), expected.shape)


def test_a_mirrored_exif_orientation_is_refused(tmp_path):
    from PIL import Image

    from vlcpose.io import read_photo

    exif = Image.Exif()
    exif[0x0112] = 2
    path = tmp_path / "mirror.jpg"
    Image.fromarray(np.zeros((20, 30), np.uint8)).save(path, exif=exif)
    with pytest.raises(CaptureError, match="mirror"):
        read_photo(path)


def test_inputs_that_are_no_capture_are_refused_naming_what_is_wrong(tmp_path):
    (tmp_path / "notes.txt").write_text("frames")
    with pytest.raises(
        CaptureError,
        match=r"^input '.*notes.txt': expected an .npz, a folder of images or a video"
        r" \(.avi, .mp4, .mkv, .mov\)$",
    ):
        load_capture(tmp_path / "notes.txt")
    (tmp_path / "empty").mkdir()
    with pytest.raises(CaptureError, match=r"^folder '.*empty' holds no images \(.png"):
        load_capture(tmp_path / "empty", fps=10.0)
    folder = tmp_path / "frames"
    save_capture(_capture(frames=3), folder)
    (folder / "frame_000001.png").write_bytes(b"not a png")
    with pytest.raises(CaptureError, match=r"^image '.*frame_000001.png' cannot be read$"):
        load_capture(folder)
    save_capture(_capture(frames=3), tmp_path / "ok")
    sidecar_path(tmp_path / "ok").write_text("{not json")
    with pytest.raises(CaptureError, match=r"^'.*ok.json' is not valid JSON: "):
        load_capture(tmp_path / "ok")
    sidecar_path(tmp_path / "ok").write_text("[1, 2]")
    with pytest.raises(CaptureError, match=r"^'.*ok.json' must hold an object$"):
        load_capture(tmp_path / "ok")
    scenes = vlcpose.sim.random_scenes(2, seed=4)
    result = vlcpose.solve(scenes.pixels, scenes.camera, scenes.luminaire, method="absolute")
    located = Located.of_poses(np.arange(2), np.arange(2) / 10.0, result, scenes.luminaire, 7)
    with pytest.raises(CaptureError, match=r"^poses output '.*poses.txt': expected .csv or .json$"):
        write_poses(located, tmp_path / "poses.txt")


def test_a_folder_and_a_video_report_progress_and_fps_sets_the_times(tmp_path):
    capture = _capture(frames=20)
    for name in ("frames", "capture.mkv"):
        written = []
        save_capture(capture, tmp_path / name, progress=lambda done, total, into=written: into.append((done, total)))
        assert written[-1] == (20, 20) and [d for d, _ in written] == sorted(d for d, _ in written)
        read = []
        loaded = load_capture(
            tmp_path / name, fps=50.0, progress=lambda done, total, into=read: into.append((done, total))
        )
        assert read[-1] == (20, 20)
        np.testing.assert_allclose(loaded.times, np.arange(20) / 50.0)
        np.testing.assert_array_equal(loaded.frames, capture.frames)
