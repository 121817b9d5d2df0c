"""Reading captures and camera files, writing poses: what the `vlcpose` command touches on disk."""

from __future__ import annotations

import csv
import json
import re
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..checks import prefixed
from ..model.documents import parse_yaml_or_json, read_text
from ..model.camera import Camera, intrinsics_from_matrix
from ..model.capture import Capture, CaptureArgumentError, CaptureError, camera_from_dict, camera_to_dict, require
from ..errors import VlcposeError

IMAGE_SUFFIXES = (".png", ".tif", ".tiff", ".bmp", ".jpg", ".jpeg", ".pgm")
VIDEO_SUFFIXES = (".avi", ".mp4", ".mkv", ".mov")


def sidecar_path(path) -> Path:
    """`<path>.json`: what `save_capture` writes beside a video or a folder of images, that they
    cannot hold themselves (camera, chip rate, frame times, the key frame's file and origin)."""
    path = Path(path)
    return path.with_name(path.name + ".json")


def load_capture(path, fps: float | None = None, progress=None) -> Capture:
    """An `.npz` capture, a folder of images (sorted by name) or a video. The frame times are
    `fps`'s when given, else those of the sidecar (`sidecar_path`) when there is one, else a
    video's own frame rate; the sidecar also gives the camera, the chip rate and a key frame.
    progress: called as progress(done, total) as frames are read."""
    path = Path(path)
    if not path.exists():
        raise CaptureError(f"input {str(path)!r} does not exist")
    if path.is_dir():
        frames, rate = _load_folder(path, progress), None
    elif path.suffix.lower() == ".npz":
        capture = Capture.load(path, progress)
        if fps:
            capture = replace(capture, times=np.arange(capture.frames.shape[0]) / float(fps))
        return capture
    elif path.suffix.lower() in VIDEO_SUFFIXES:
        frames, rate = _load_video(path, progress)
    else:
        raise CaptureError(f"input {str(path)!r}: expected an .npz, a folder of images or a video"
                           f" ({', '.join(VIDEO_SUFFIXES)})")
    return _with_sidecar(frames, path, fps, rate)


def require_to_locate(path, camera, chip_rate, fps) -> None:
    """For a video or a folder of images: raises CaptureError when it cannot be read, and
    CaptureArgumentError when neither the caller nor the sidecar gives what locating it needs
    (the camera, the chip rate, and a folder's frame times: a video has its own rate). Called
    before the frames are read, which takes a minute for a long video, so that the caller is not
    told only after that."""
    path = Path(path)
    if path.is_dir():
        _folder_images(path)
    elif path.suffix.lower() in VIDEO_SUFFIXES and path.exists():
        _open_video(path).release()
    else:
        return
    meta = _read_sidecar(path)
    require(camera=camera or meta.get("camera"), chip_rate=chip_rate or meta.get("chip_rate"),
            fps=fps or meta.get("times") is not None or not path.is_dir())


def _with_sidecar(frames: np.ndarray, path: Path, fps, rate) -> Capture:
    """The capture of `frames` read from `path`, with what its sidecar says; fps: the caller's
    frame rate, rate: the video's own (None for a folder)."""
    meta = _read_sidecar(path)
    if fps:
        times = np.arange(frames.shape[0]) / float(fps)
    elif meta.get("times") is not None:
        times = np.asarray(meta["times"], float)
        if times.shape != frames.shape[:1]:
            raise CaptureError(f"{str(sidecar_path(path))!r} lists {times.size} frame times for the"
                               f" {frames.shape[0]} frames of {str(path)!r}")
    elif rate and np.isfinite(rate) and rate > 0:
        times = np.arange(frames.shape[0]) / float(rate)
    else:
        kind = "the images of folder" if path.is_dir() else "video"
        raise CaptureArgumentError("{kind} {path!r} come with no frame rate (no {sidecar!r} beside them):"
                                   " pass {fps}", kind=kind, path=str(path), sidecar=sidecar_path(path).name)
    try:
        camera = None if meta.get("camera") is None else camera_from_dict(meta["camera"])
    except VlcposeError as exc:
        raise CaptureError(f"{str(sidecar_path(path))!r}: {exc}") from exc
    key_frame, origin = None, meta.get("roi_origin")
    if meta.get("key_frame") is not None:
        key_frame = read_image(path.with_name(meta["key_frame"]))
    return Capture(frames, times, camera, meta.get("chip_rate"), key_frame, None if origin is None else tuple(origin))


def _read_sidecar(path: Path) -> dict:
    sidecar = sidecar_path(path)
    if not sidecar.is_file():
        return {}
    try:
        meta = json.loads(sidecar.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise CaptureError(f"{str(sidecar)!r} is not valid JSON: {exc}") from exc
    if not isinstance(meta, dict):
        raise CaptureError(f"{str(sidecar)!r} must hold an object")
    return meta


def read_image(path) -> np.ndarray:
    """One image file as a grey (H, W) array of its own depth."""
    import cv2

    path = Path(path)
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED) if path.is_file() else None
    if image is None:
        raise CaptureError(f"image {str(path)!r} cannot be read")
    return image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)


# EXIF orientation tag (0x0112) -> the quarter turns clockwise that show the stored pixels upright.
_EXIF_ORIENTATION = 0x0112
_EXIF_TURNS = {1: 0, 3: 2, 6: 1, 8: 3}


def read_photo(path) -> tuple[np.ndarray, int]:
    """A photo file as its viewer shows it: (grey (H, W) array, quarter turns clockwise applied
    to the stored pixels), the turns those of its EXIF orientation tag (0 without one). A
    mirrored orientation (tags 2, 4, 5, 7) is refused: no pinhole camera takes a mirror image.
    The camera of the stored pixels turned as many times is the photo's (`Camera.turned`)."""
    from PIL import Image, UnidentifiedImageError

    path = Path(path)
    stored = read_image(path)
    try:
        with Image.open(path) as file:
            tag = file.getexif().get(_EXIF_ORIENTATION, 1)
    except (UnidentifiedImageError, OSError):
        tag = 1
    if tag not in _EXIF_TURNS:
        raise CaptureError(f"image {str(path)!r}: EXIF orientation {tag} is a mirror image; only turns (1, 3, 6,"
                           " 8) are supported")
    turns = _EXIF_TURNS[tag]
    return (np.ascontiguousarray(np.rot90(stored, -turns)) if turns else stored), turns


def _folder_images(path: Path) -> list[Path]:
    """The folder's images, sorted by name."""
    files = sorted(p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise CaptureError(f"folder {str(path)!r} holds no images ({', '.join(IMAGE_SUFFIXES)})")
    return files


def _load_folder(path: Path, progress) -> np.ndarray:
    files = _folder_images(path)
    return _gathered((read_image(file) for file in files), len(files), progress, f"images in {str(path)!r}")


def _open_video(path: Path):
    """An open cv2.VideoCapture of the video."""
    import cv2

    video = cv2.VideoCapture(str(path))
    if not video.isOpened():
        raise CaptureError(f"video {str(path)!r} cannot be opened (unsupported codec or not a video)")
    return video


def _load_video(path: Path, progress):
    """(frames, the video's own frame rate)."""
    import cv2

    video = _open_video(path)
    rate = video.get(cv2.CAP_PROP_FPS)
    # The container's count is a hint (some formats do not keep it): the frames read decide.
    expected = int(video.get(cv2.CAP_PROP_FRAME_COUNT))

    def images():
        while True:
            ok, image = video.read()
            if not ok:
                return
            yield image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)

    try:
        frames = _gathered(images(), expected, progress, f"frames of video {str(path)!r}")
    finally:
        video.release()
    if frames is None:
        raise CaptureError(f"video {str(path)!r} holds no readable frames")
    return frames, rate


def _gathered(images, expected: int, progress, where: str) -> np.ndarray | None:
    """(T, H, W): the images, written into one array as they come, or None for none. Stacked
    from a list, a full-frame capture (gigabytes) was held twice; `expected`, the count if
    known, sizes the array, which grows by half when the count runs past it."""
    frames, count = None, 0
    for image in images:
        if frames is None:
            frames = np.empty((max(expected, 1),) + image.shape, image.dtype)
        elif image.shape != frames.shape[1:] or image.dtype != frames.dtype:
            raise CaptureError(f"{where} differ in size or depth: frame {count} is {image.shape} {image.dtype},"
                               f" the first {frames.shape[1:]} {frames.dtype}")
        if count == len(frames):
            frames = np.concatenate((frames, np.empty((len(frames) // 2 + 1,) + frames.shape[1:], frames.dtype)))
        frames[count] = image
        count += 1
        if progress:
            progress(count, max(expected, count))
    return None if frames is None else frames[:count]


def output_kind(path) -> str:
    """How `save_capture` writes to `path`: "npz" (an .npz), "folder" (a path without suffix: PNGs)
    or "video" (a video suffix)."""
    suffix = Path(path).suffix.lower()
    if suffix == ".npz":
        return "npz"
    if suffix == "":
        return "folder"
    if suffix in VIDEO_SUFFIXES:
        return "video"
    raise CaptureError(f"output {str(path)!r}: expected .npz, a folder name or a video file ({', '.join(VIDEO_SUFFIXES)})")


def save_capture(capture: Capture, path, progress=None) -> None:
    """To an `.npz`, a folder of PNGs or a video (`output_kind`); a video is lossless FFV1: read back,
    its frames are the same to the bit. Beside a folder or a video, `sidecar_path(path)` holds the
    rest, and `<path>.key.png` a region-of-interest capture's key frame. progress: called as
    progress(done, total) as frames are written."""
    import cv2

    path = Path(path)
    kind = output_kind(path)
    if kind == "npz":
        capture.save(path, progress)
        return
    if kind == "folder":
        path.mkdir(parents=True, exist_ok=True)
        for k, frame in enumerate(capture.frames):
            cv2.imwrite(str(path / f"frame_{k:06d}.png"), frame)
            if progress:
                progress(k + 1, capture.frames.shape[0])
    else:
        _write_video(capture, path, progress)
    _write_sidecar(capture, path)


def _write_video(capture: Capture, path: Path, progress) -> None:
    import cv2

    if capture.frames.dtype != np.uint8:
        raise CaptureError(f"output {str(path)!r}: a video holds 8-bit frames, these are {capture.frames.dtype};"
                           " save them to an .npz or a folder of PNGs")
    height, width = capture.frames.shape[1:]
    rate = 1.0 / np.median(np.diff(capture.times)) if capture.times.size > 1 else 30.0
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"FFV1"), rate, (width, height), False)
    if not writer.isOpened():
        # A lossy codec would change the LED's brightness from frame to frame: none is used.
        raise CaptureError(f"output {str(path)!r}: this OpenCV cannot write lossless FFV1 video;"
                           " save to an .npz or a folder of PNGs")
    for k, frame in enumerate(capture.frames):
        writer.write(frame)
        if progress:
            progress(k + 1, capture.frames.shape[0])
    writer.release()


def _write_sidecar(capture: Capture, path: Path) -> None:
    import cv2

    key_name = None
    if capture.key_frame is not None:
        key_name = path.name + ".key.png"
        cv2.imwrite(str(path.with_name(key_name)), capture.key_frame)
    meta = {"camera": None if capture.camera is None else camera_to_dict(capture.camera),
            "chip_rate": capture.chip_rate, "times": capture.times.tolist(),
            "roi_origin": None if capture.roi_origin is None else list(map(int, capture.roi_origin)),
            "key_frame": key_name}
    sidecar_path(path).write_text(json.dumps(meta))


def load_camera(path, name: str | None = None) -> Camera:
    """A camera from a calibration file, its format told by its contents:

    - vlcpose's own, JSON or YAML: {fx, fy, cx, cy, width, height, dist, row_time, calibration_px}
      (`camera_to_dict`);
    - OpenCV's calibration output: camera_matrix (or cameraMatrix, K), distortion_coefficients
      (or dist_coeffs, distCoeffs, D), image_width, image_height; in cv2.FileStorage's YAML
      (`%YAML:1.0`, `!!opencv-matrix`), XML or JSON, or as plain JSON/YAML;
    - ROS camera_info YAML: image_width, image_height, camera_matrix and distortion_coefficients
      as {rows, cols, data}, distortion_model plumb_bob or rational_polynomial (OpenCV's 5- and
      8-coefficient models); its rectification and projection matrices are not used, as vlcpose
      works on the raw image;
    - Kalibr camchain YAML: cam0, cam1, ..., each {camera_model: pinhole, intrinsics: [fu, fv, pu,
      pv], distortion_model: radtan, distortion_coeffs: [k1, k2, r1, r2], resolution: [w, h]};
      `name` picks the camera ("cam1"), cam0 by default. name is refused for the other formats,
      which hold one camera.

    Other camera or distortion models are refused by name. Pixel coordinates are OpenCV's in every
    format. The formats other than vlcpose's have no row time: a `row_time` key (seconds; in a
    camchain, in the camera's own map) is read where added, else the camera has a global shutter;
    likewise `calibration_px` (`Camera.calibration_px`, pixels), else 0.
    Errors: CaptureError naming the file, the camera of a camchain, and the field, or for a value
    that `Camera` refuses, the argument it became (fx, fy, cx, cy, width, height, dist, row_time,
    calibration_px).
    """
    path = Path(path)
    text = read_text(path, CaptureError, "camera file")
    if text.lstrip().startswith(("%YAML:", "<")) or "!!opencv-matrix" in text:
        values = _storage_values(path)  # PyYAML cannot read OpenCV's YAML directive and tags
    else:
        values = parse_yaml_or_json(text, path, CaptureError, "camera file")
    with prefixed(CaptureError, f"camera file {str(path)!r}"):
        if not isinstance(values, dict):
            raise CaptureError(f"must hold a mapping of fields, got {type(values).__name__}")
        chain = sorted((k for k in values if isinstance(k, str) and re.fullmatch(r"cam\d+", k)), key=lambda k: int(k[3:]))
        if chain:
            return _from_kalibr(values, chain, "cam0" if name is None else name)
        if name is not None:
            raise CaptureError(f"name={name!r}: the file holds one camera (name picks one of a Kalibr camchain's)")
        if "fx" in values:
            return camera_from_dict(values)
        if "distortion_model" in values:
            return _from_ros(values)
        return _from_opencv_fields(values)


def _storage_values(path: Path) -> dict:
    """The top-level fields of a cv2.FileStorage file (YAML, XML or JSON)."""
    import cv2

    try:
        storage = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ | cv2.FILE_STORAGE_FORMAT_AUTO)
    except (cv2.error, SystemError) as exc:  # OpenCV's parser reports some malformed files as SystemError
        raise CaptureError(f"camera file {str(path)!r} cannot be parsed as YAML/JSON/XML: {exc}") from exc
    if not storage.isOpened():
        raise CaptureError(f"camera file {str(path)!r} cannot be parsed as YAML/JSON/XML")
    try:
        return {key: _node_value(storage.getNode(key)) for key in storage.root().keys()}
    except (cv2.error, SystemError, UnicodeDecodeError) as exc:
        raise CaptureError(f"camera file {str(path)!r} cannot be parsed as YAML/JSON/XML: {exc}") from exc
    finally:
        storage.release()


def _node_value(node):
    """A FileStorage node as a number, a string or an array (OpenCV matrices are maps)."""
    if node.isInt() or node.isReal():
        return node.real()
    if node.isString():
        return node.string()
    if node.isSeq():
        return np.array([node.at(i).real() for i in range(node.size())])
    return node.mat()


# The spellings of OpenCV's calibration fields in its samples and the tools that follow them.
_MATRIX_KEYS = ("camera_matrix", "cameraMatrix", "K")
_DIST_KEYS = ("distortion_coefficients", "dist_coeffs", "distCoeffs", "D")


def _from_opencv_fields(values: dict) -> Camera:
    """A camera from the fields of OpenCV's calibration output."""
    matrix_key = next((k for k in _MATRIX_KEYS if values.get(k) is not None), None)
    missing = ([] if matrix_key else ["camera_matrix"]) + [k for k in ("image_width", "image_height")
                                                           if values.get(k) is None]
    if missing:
        raise CaptureError(f"lacks {', '.join(missing)}")
    dist_key = next((k for k in _DIST_KEYS if values.get(k) is not None), None)
    dist = None if dist_key is None else _numbers(values[dist_key], dist_key)
    return _pinhole(values, _numbers(values[matrix_key], matrix_key, 9), matrix_key, dist)


# ROS's distortion models that are OpenCV's, with their number of coefficients.
_ROS_DISTORTION = {"plumb_bob": 5, "rational_polynomial": 8}


def _from_ros(values: dict) -> Camera:
    """A camera from the fields of a ROS camera_info YAML file."""
    missing = [k for k in ("image_width", "image_height", "camera_matrix", "distortion_coefficients") if k not in values]
    if missing:
        raise CaptureError(f"lacks {', '.join(missing)} (a ROS camera_info file, as its distortion_model says)")
    model = values["distortion_model"]
    if not isinstance(model, str) or model not in _ROS_DISTORTION:
        raise CaptureError(f"distortion_model {model!r} is not supported: vlcpose reads"
                           f" {' and '.join(_ROS_DISTORTION)} (OpenCV's own models)")
    dist = _numbers(values["distortion_coefficients"], "distortion_coefficients", _ROS_DISTORTION[model])
    return _pinhole(values, _numbers(values["camera_matrix"], "camera_matrix", 9), "camera_matrix", dist)


def _pinhole(values: dict, matrix: np.ndarray, matrix_key: str, dist) -> Camera:
    """The camera of the camera matrix `matrix` (9 numbers, row by row) named `matrix_key`, the
    image_width, image_height and row_time of `values`, and distortion coefficients `dist`."""
    fx, fy, cx, cy = intrinsics_from_matrix(matrix.reshape(3, 3), matrix_key)
    return Camera(fx, fy, cx, cy, values["image_width"], values["image_height"], dist, values.get("row_time", 0.0),
                  values.get("calibration_px", 0.0))


def _from_kalibr(values: dict, chain: list[str], name: str) -> Camera:
    """Camera `name` of a Kalibr camchain whose cameras are `chain`."""
    if name not in chain:
        raise CaptureError(f"name={name!r}: the camchain holds {', '.join(chain)}")
    with prefixed(CaptureError, name):
        camera = values[name]
        if not isinstance(camera, dict):
            raise CaptureError(f"must be a mapping of fields, got {type(camera).__name__}")
        missing = [k for k in ("camera_model", "intrinsics", "distortion_model", "distortion_coeffs", "resolution")
                   if k not in camera]
        if missing:
            raise CaptureError(f"lacks {', '.join(missing)}")
        for key, supported in (("camera_model", "pinhole"), ("distortion_model", "radtan")):
            if camera[key] != supported:
                raise CaptureError(f"{key} {camera[key]!r} is not supported: vlcpose reads Kalibr's pinhole camera"
                                   " with radtan distortion (OpenCV's k1, k2, p1, p2)")
        fu, fv, pu, pv = _numbers(camera["intrinsics"], "intrinsics", 4)
        width, height = _numbers(camera["resolution"], "resolution", 2)
        return Camera(fu, fv, pu, pv, width, height, _numbers(camera["distortion_coeffs"], "distortion_coeffs", 4),
                      camera.get("row_time", 0.0), camera.get("calibration_px", 0.0))


def _numbers(value, key: str, count: int | None = None) -> np.ndarray:
    """The numbers of the field `key`, flat: a list (nested or not), an array (FileStorage's), or
    a matrix as a map {rows, cols, data} (ROS's, OpenCV's JSON); `count` of them when given."""
    declared = None
    if isinstance(value, dict):
        missing = [k for k in ("rows", "cols", "data") if k not in value]
        if missing:
            raise CaptureError(f"{key} lacks {', '.join(missing)} (a matrix is {{rows, cols, data}})")
        declared, value = (value["rows"], value["cols"]), value["data"]
    try:
        numbers = np.asarray(value, dtype=float).ravel()
    except (TypeError, ValueError):
        raise CaptureError(f"{key} must hold numbers, got {value!r}") from None
    if declared is not None and not (all(isinstance(n, int) for n in declared)
                                     and declared[0] * declared[1] == numbers.size):
        raise CaptureError(f"{key} is declared {declared[0]!r} x {declared[1]!r} but holds {numbers.size} numbers")
    if count is not None and numbers.size != count:
        raise CaptureError(f"{key} must hold {count} numbers, got {numbers.size}")
    return numbers
# The columns that hold a 6 x 6 matrix (a JSON array in a CSV cell).
_MATRIX_COLUMNS = ("covariance_rad_m", "ros_covariance_m_rad", "filtered_covariance_rad_m",
                   "filtered_ros_covariance_m_rad")


def pose_rows(located, tracked=None) -> list[dict]:
    """One row per located frame, each column named with its unit: time in s, position in m,
    Euler angles phi/theta/psi (Eq. 16) in degrees as the console prints them, reprojection in px,
    the orientation as the quaternion qx, qy, qz, qw (`Pose.quaternion`), and for a method that
    gives one, the 6 x 6 covariance over the world-frame rotation vector (rad) then the position
    (m), as docs/conventions.md defines it, and the same in ROS's order (`ros_covariance`).
    tracked: a `vlcpose.track.Track` of the same frames; its estimates follow in the columns of
    the same names prefixed "filtered_" (the filter's or the smoother's: `Track.smoothed`), with
    its status per frame in `filtered_status`."""
    rows = _frame_rows(located)
    if tracked is not None:
        for row, extra in zip(rows, _tracked_columns(tracked)):
            row.update(extra)
    return rows


def _tracked_columns(tracked) -> list[dict]:
    angles = np.degrees(np.stack(tracked.poses.euler(), axis=-1))
    quaternions, ros_covariances = tracked.poses.quaternion(), tracked.ros_covariances()
    columns = []
    for i in range(len(tracked)):
        row = {"filtered_status": str(tracked.status[i])}
        row.update({f"filtered_{axis}_m": float(v) for axis, v in zip("xyz", tracked.poses.position[i])})
        row.update({f"filtered_{name}_deg": float(v) for name, v in zip(("phi", "theta", "psi"), angles[i])})
        row.update({f"filtered_q{axis}": float(v) for axis, v in zip("xyzw", quaternions[i])})
        row["filtered_covariance_rad_m"] = tracked.covariances[i].tolist()
        row["filtered_ros_covariance_m_rad"] = ros_covariances[i].tolist()
        columns.append(row)
    return columns


def _frame_rows(located) -> list[dict]:
    result = located.result
    angles = np.degrees(np.stack(result.pose.euler(), axis=-1))
    quaternions, ros_covariances = result.pose.quaternion(), result.ros_covariance()
    rows = []
    for i, k in enumerate(located.frame_indices):
        row = {"frame": int(k), "time_s": float(located.times[i]), "status": str(result.status[i]),
               "ok": bool(result.ok[i])}
        row.update({f"{axis}_m": float(v) for axis, v in zip("xyz", result.pose.position[i])})
        row.update({f"{name}_deg": float(v) for name, v in zip(("phi", "theta", "psi"), angles[i])})
        row["reprojection_rms_px"] = float(result.reprojection_rms[i])
        row.update({f"q{axis}": float(v) for axis, v in zip("xyzw", quaternions[i])})
        if result.covariance is not None:
            row["covariance_rad_m"] = result.covariance[i].tolist()
            row["ros_covariance_m_rad"] = ros_covariances[i].tolist()
        rows.append(row)
    return rows


def write_poses(located, path, tracked=None) -> None:
    """`pose_rows` (with the `tracked` estimates when given) to a .csv (each covariance as a JSON
    array in its cell) or a .json (with the decoded luminaire's vertices, m)."""
    path = Path(path)
    rows = pose_rows(located, tracked)
    if path.suffix.lower() == ".json":
        path.write_text(json.dumps({"luminaire_id": located.luminaire_id,
                                    "luminaire_m": located.luminaire.vertices_world.tolist(), "poses": rows}, indent=1))
    elif path.suffix.lower() == ".csv":
        with open(path, "w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
            writer.writeheader()
            for row in rows:
                writer.writerow({name: json.dumps(v) if name in _MATRIX_COLUMNS else v for name, v in row.items()})
    else:
        raise CaptureError(f"poses output {str(path)!r}: expected .csv or .json")
