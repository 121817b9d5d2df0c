"""Reading captures and camera files, writing poses: what the `vlcpose` command touches on disk."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from .camera import Camera
from .capture import Capture, CaptureError, camera_from_dict
from .errors import VlcposeError

IMAGE_SUFFIXES = (".png", ".tif", ".tiff", ".bmp", ".jpg", ".jpeg", ".pgm")
VIDEO_SUFFIXES = (".avi", ".mp4", ".mkv", ".mov")


def load_capture(path, fps: float | None = None) -> Capture:
    """An `.npz` capture, a folder of images (sorted by name, `fps` required) or a video (its own
    frame rate unless `fps` is given)."""
    path = Path(path)
    if not path.exists():
        raise CaptureError(f"input {str(path)!r} does not exist")
    if path.is_dir():
        return _load_folder(path, fps)
    if path.suffix.lower() == ".npz":
        return Capture.load(path)
    if path.suffix.lower() in VIDEO_SUFFIXES:
        return _load_video(path, fps)
    raise CaptureError(f"input {str(path)!r}: expected an .npz, a folder of images or a video ({', '.join(VIDEO_SUFFIXES)})")


def _load_folder(path: Path, fps):
    import cv2

    files = sorted(p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise CaptureError(f"folder {str(path)!r} holds no images ({', '.join(IMAGE_SUFFIXES)})")
    if not fps:
        raise CaptureError("a folder of images needs the frame rate: pass --fps")
    frames = []
    for file in files:
        image = cv2.imread(str(file), cv2.IMREAD_UNCHANGED)
        if image is None:
            raise CaptureError(f"image {str(file)!r} cannot be read")
        frames.append(image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY))
    if len({f.shape for f in frames}) > 1:
        raise CaptureError(f"images in {str(path)!r} differ in size")
    return Capture(np.stack(frames), np.arange(len(frames)) / float(fps))


def _load_video(path: Path, fps):
    import cv2

    video = cv2.VideoCapture(str(path))
    if not video.isOpened():
        raise CaptureError(f"video {str(path)!r} cannot be opened (unsupported codec or not a video)")
    rate = fps or video.get(cv2.CAP_PROP_FPS)
    frames = []
    while True:
        ok, image = video.read()
        if not ok:
            break
        frames.append(image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY))
    video.release()
    if not frames:
        raise CaptureError(f"video {str(path)!r} holds no readable frames")
    if not rate or not np.isfinite(rate) or rate <= 0:
        raise CaptureError(f"video {str(path)!r} does not state its frame rate: pass --fps")
    return Capture(np.stack(frames), np.arange(len(frames)) / float(rate))


def save_capture(capture: Capture, path) -> None:
    """To an `.npz`, a folder of PNGs (a path without suffix) or a video (.avi, lossless FFV1 if
    available, else MJPG)."""
    import cv2

    path = Path(path)
    if path.suffix.lower() == ".npz":
        capture.save(path)
    elif path.suffix == "":
        path.mkdir(parents=True, exist_ok=True)
        for k, frame in enumerate(capture.frames):
            cv2.imwrite(str(path / f"frame_{k:06d}.png"), frame)
    elif path.suffix.lower() in VIDEO_SUFFIXES:
        height, width = capture.frames.shape[1:]
        rate = 1.0 / np.median(np.diff(capture.times)) if capture.times.size > 1 else 30.0
        writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"FFV1"), rate, (width, height), False)
        if not writer.isOpened():
            writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), rate, (width, height), False)
        for frame in capture.frames:
            writer.write(np.clip(frame, 0, 255).astype(np.uint8))
        writer.release()
    else:
        raise CaptureError(f"output {str(path)!r}: expected .npz, a folder name or a video file")


def load_camera(path) -> Camera:
    """A camera from JSON or YAML: {fx, fy, cx, cy, width, height, dist}, or OpenCV's calibration
    output (camera_matrix / cameraMatrix, distortion_coefficients / dist_coeffs, image_width,
    image_height), as written by cv2.FileStorage or OpenCV's calibration sample."""
    import cv2

    path = Path(path)
    if not path.is_file():
        raise CaptureError(f"camera file {str(path)!r} does not exist")
    text = path.read_text(errors="replace")
    if path.suffix.lower() == ".json" and "opencv_storage" not in text:
        try:
            values = json.loads(text)
        except json.JSONDecodeError as exc:
            raise CaptureError(f"camera file {str(path)!r} is not valid JSON: {exc}") from exc
        if not isinstance(values, dict):
            raise CaptureError(f"camera file {str(path)!r} must hold an object")
        if "fx" in values or "camera_matrix" not in values:
            return _camera(values, path)
        return _from_opencv_fields(values, path)
    try:
        storage = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ | cv2.FILE_STORAGE_FORMAT_AUTO)
    except (cv2.error, SystemError) as exc:  # OpenCV's parser reports some malformed files as SystemError
        raise CaptureError(f"camera file {str(path)!r} cannot be parsed as YAML/JSON/XML: {exc}") from exc
    if not storage.isOpened():
        raise CaptureError(f"camera file {str(path)!r} cannot be parsed as YAML/JSON/XML")
    try:
        values = {key: _node_value(storage.getNode(key)) for key in storage.root().keys()}
    except (cv2.error, SystemError, UnicodeDecodeError) as exc:
        raise CaptureError(f"camera file {str(path)!r} cannot be parsed as YAML/JSON/XML: {exc}") from exc
    finally:
        storage.release()
    if "fx" in values:
        return _camera(values, path)
    return _from_opencv_fields(values, path)


def _node_value(node):
    """A FileStorage node as a number, a string or an array (OpenCV matrices are maps)."""
    if node.isInt() or node.isReal():
        return node.real()
    if node.isString():
        return node.string()
    if node.isSeq():
        return np.array([node.at(i).real() for i in range(node.size())])
    return node.mat()


def _camera(values: dict, path: Path) -> Camera:
    try:
        return camera_from_dict(values)
    except VlcposeError as exc:
        raise CaptureError(f"camera file {str(path)!r}: {exc}") from exc


def _from_opencv_fields(values: dict, path: Path) -> Camera:
    matrix = next((values[k] for k in ("camera_matrix", "cameraMatrix", "K") if values.get(k) is not None), None)
    dist = next((values[k] for k in ("distortion_coefficients", "dist_coeffs", "distCoeffs", "D")
                 if values.get(k) is not None), None)
    width, height = values.get("image_width"), values.get("image_height")
    missing = [name for name, v in (("camera_matrix", matrix), ("image_width", width), ("image_height", height))
               if v is None]
    if missing:
        raise CaptureError(f"camera file {str(path)!r} lacks {', '.join(missing)}")
    if isinstance(matrix, dict):
        matrix = np.array(matrix.get("data"), float).reshape(3, 3)
    if isinstance(dist, dict):
        dist = np.array(dist.get("data"), float)
    try:
        return Camera.from_matrix(np.array(matrix, float).reshape(3, 3), (int(width), int(height)),
                                  None if dist is None else np.ravel(np.array(dist, float)))
    except (ValueError, TypeError) as exc:
        raise CaptureError(f"camera file {str(path)!r}: {exc}") from exc


def write_poses(located, path) -> None:
    """One row per frame: time, status, position, Euler angles, reprojection, covariance."""
    path = Path(path)
    result = located.result
    phi, theta, psi = result.pose.euler()
    rows = []
    for i, k in enumerate(located.frame_indices):
        row = {"frame": int(k), "time": float(located.times[i]), "status": str(result.status[i]),
               "ok": bool(result.ok[i]), "x": float(result.pose.position[i, 0]), "y": float(result.pose.position[i, 1]),
               "z": float(result.pose.position[i, 2]), "phi": float(phi[i]), "theta": float(theta[i]),
               "psi": float(psi[i]), "reprojection_rms_px": float(result.reprojection_rms[i])}
        if result.covariance is not None:
            row["covariance"] = result.covariance[i].tolist()
        rows.append(row)
    if path.suffix.lower() == ".json":
        path.write_text(json.dumps({"luminaire_id": located.luminaire_id,
                                    "luminaire": located.luminaire.vertices_world.tolist(), "poses": rows}, indent=1))
    elif path.suffix.lower() == ".csv":
        with open(path, "w", newline="") as handle:
            fields = [f for f in rows[0] if f != "covariance"] + (["covariance"] if "covariance" in rows[0] else [])
            writer = csv.DictWriter(handle, fieldnames=fields)
            writer.writeheader()
            for row in rows:
                if "covariance" in row:
                    row = dict(row, covariance=json.dumps(row["covariance"]))
                writer.writerow(row)
    else:
        raise CaptureError(f"poses output {str(path)!r}: expected .csv or .json")
