"""Capture files, their sidecars, camera files and pose files (io.py, capture.py)."""

import csv
import json
import zipfile

import cv2
import numpy as np
import pytest

import vlcpose
from vlcpose.capture import Capture, CaptureError
from vlcpose.errors import ArgumentError
from vlcpose.io import load_camera, load_capture, pose_rows, save_capture, sidecar_path, write_poses
from vlcpose.pipeline import Located
from vlcpose.sim import look_at
from vlcpose.sim.render import render
from vlcpose.vlc import encode

CAMERA = vlcpose.Camera(300.0, 300.0, 79.5, 59.5, 160, 120)
LUMINAIRE = vlcpose.Luminaire.rectangle(0.5, 0.4, (2.5, 2.5, 3.0))


def _capture(frames=40, roi=None, seed=3):
    """A small noisy capture; with roi, a region of it plus the full key frame."""
    position = np.array([2.55, 2.46, 1.0])
    pose = vlcpose.Pose(look_at(position[None], LUMINAIRE.center[None], np.array([0.3]))[0], position)
    return render(CAMERA, LUMINAIRE, pose, np.arange(frames) / 500.0, encode(LUMINAIRE, 5), 200.0, roi=roi,
                  seed=seed)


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
        frames = archive.getinfo("frames.npy")
    assert frames.compress_type == zipfile.ZIP_DEFLATED and frames.compress_size < 0.7 * frames.file_size
    loaded = load_capture(tmp_path / "c.npz")
    np.testing.assert_array_equal(loaded.frames, capture.frames)
    np.testing.assert_array_equal(loaded.truth.position, capture.truth.position)
    assert loaded.camera == CAMERA and loaded.luminaire.vertices_world.tolist() == LUMINAIRE.vertices_world.tolist()
    # A capture numpy itself wrote (the format before this reader) still loads.
    np.savez_compressed(tmp_path / "numpy.npz", frames=capture.frames, times=capture.times,
                        meta=np.array(json.dumps({"chip_rate": 200.0})))
    assert load_capture(tmp_path / "numpy.npz").chip_rate == 200.0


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
    (tmp_path / "camera.json").write_text(json.dumps({"fx": 800, "fy": 810, "cx": 320, "cy": 240,
                                                      "width": 640, "height": 480}))
    assert load_camera(tmp_path / "camera.json").fy == 810
    (tmp_path / "partial.json").write_text(json.dumps({"fx": 800, "fy": 810, "cx": 320, "cy": 240, "width": 640}))
    with pytest.raises(CaptureError, match="height"):
        load_camera(tmp_path / "partial.json")
    with pytest.raises(CaptureError, match="does not exist"):
        load_camera(tmp_path / "nope.yml")


def test_pose_files_name_their_units(tmp_path):
    scenes = vlcpose.sim.random_scenes(3, seed=4)
    result = vlcpose.solve(scenes.pixels, scenes.camera, scenes.luminaire, method="absolute")
    located = Located(np.arange(3), np.arange(3) / 10.0, result, scenes.luminaire, 7, [], result.points, "leds",
                      np.zeros(3))
    rows = pose_rows(located)
    assert list(rows[0])[:11] == ["frame", "time_s", "status", "ok", "x_m", "y_m", "z_m", "phi_deg", "theta_deg",
                                  "psi_deg", "reprojection_rms_px"]
    np.testing.assert_allclose([r["phi_deg"] for r in rows], np.degrees(result.pose.euler()[0]))
    write_poses(located, tmp_path / "poses.csv")
    with open(tmp_path / "poses.csv", newline="") as handle:
        table = list(csv.DictReader(handle))
    assert float(table[2]["psi_deg"]) == pytest.approx(np.degrees(result.pose.euler()[2][2]))
    write_poses(located, tmp_path / "poses.json")
    saved = json.loads((tmp_path / "poses.json").read_text())
    assert saved["luminaire_id"] == 7 and saved["poses"][1]["y_m"] == pytest.approx(result.pose.position[1, 1])
