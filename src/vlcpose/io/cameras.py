"""Camera calibration files: vlcpose's own, OpenCV's, ROS camera_info and Kalibr camchains."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..checks import prefixed
from ..errors import CaptureError
from ..model.camera import Camera, intrinsics_from_matrix
from ..model.capture import camera_from_dict
from ..model.documents import parse_yaml_or_json, read_text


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
        chain = sorted(
            (k for k in values if isinstance(k, str) and re.fullmatch(r"cam\d+", k)), key=lambda k: int(k[3:])
        )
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
    missing = ([] if matrix_key else ["camera_matrix"]) + [
        k for k in ("image_width", "image_height") if values.get(k) is None
    ]
    if missing:
        raise CaptureError(f"lacks {', '.join(missing)}")
    assert matrix_key is not None  # else `missing` names camera_matrix
    dist_key = next((k for k in _DIST_KEYS if values.get(k) is not None), None)
    dist = None if dist_key is None else _numbers(values[dist_key], dist_key)
    return _pinhole(values, _numbers(values[matrix_key], matrix_key, 9), matrix_key, dist)


# ROS's distortion models that are OpenCV's, with their number of coefficients.
_ROS_DISTORTION = {"plumb_bob": 5, "rational_polynomial": 8}


def _from_ros(values: dict) -> Camera:
    """A camera from the fields of a ROS camera_info YAML file."""
    missing = [
        k for k in ("image_width", "image_height", "camera_matrix", "distortion_coefficients") if k not in values
    ]
    if missing:
        raise CaptureError(f"lacks {', '.join(missing)} (a ROS camera_info file, as its distortion_model says)")
    model = values["distortion_model"]
    if not isinstance(model, str) or model not in _ROS_DISTORTION:
        raise CaptureError(
            f"distortion_model {model!r} is not supported: vlcpose reads"
            f" {' and '.join(_ROS_DISTORTION)} (OpenCV's own models)"
        )
    dist = _numbers(values["distortion_coefficients"], "distortion_coefficients", _ROS_DISTORTION[model])
    return _pinhole(values, _numbers(values["camera_matrix"], "camera_matrix", 9), "camera_matrix", dist)


def _pinhole(values: dict, matrix: np.ndarray, matrix_key: str, dist) -> Camera:
    """The camera of the camera matrix `matrix` (9 numbers, row by row) named `matrix_key`, the
    image_width, image_height and row_time of `values`, and distortion coefficients `dist`."""
    fx, fy, cx, cy = intrinsics_from_matrix(matrix.reshape(3, 3), matrix_key)
    return Camera(
        fx,
        fy,
        cx,
        cy,
        values["image_width"],
        values["image_height"],
        dist,
        values.get("row_time", 0.0),
        values.get("calibration_px", 0.0),
    )


def _from_kalibr(values: dict, chain: list[str], name: str) -> Camera:
    """Camera `name` of a Kalibr camchain whose cameras are `chain`."""
    if name not in chain:
        raise CaptureError(f"name={name!r}: the camchain holds {', '.join(chain)}")
    with prefixed(CaptureError, name):
        camera = values[name]
        if not isinstance(camera, dict):
            raise CaptureError(f"must be a mapping of fields, got {type(camera).__name__}")
        missing = [
            k
            for k in ("camera_model", "intrinsics", "distortion_model", "distortion_coeffs", "resolution")
            if k not in camera
        ]
        if missing:
            raise CaptureError(f"lacks {', '.join(missing)}")
        for key, supported in (("camera_model", "pinhole"), ("distortion_model", "radtan")):
            if camera[key] != supported:
                raise CaptureError(
                    f"{key} {camera[key]!r} is not supported: vlcpose reads Kalibr's pinhole camera"
                    " with radtan distortion (OpenCV's k1, k2, p1, p2)"
                )
        fu, fv, pu, pv = _numbers(camera["intrinsics"], "intrinsics", 4)
        width, height = _numbers(camera["resolution"], "resolution", 2)
        return Camera(
            fu,
            fv,
            pu,
            pv,
            width,
            height,
            tuple(_numbers(camera["distortion_coeffs"], "distortion_coeffs", 4).tolist()),
            camera.get("row_time", 0.0),
            camera.get("calibration_px", 0.0),
        )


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
    if declared is not None and not (
        all(isinstance(n, int) for n in declared) and declared[0] * declared[1] == numbers.size
    ):
        raise CaptureError(f"{key} is declared {declared[0]!r} x {declared[1]!r} but holds {numbers.size} numbers")
    if count is not None and numbers.size != count:
        raise CaptureError(f"{key} must hold {count} numbers, got {numbers.size}")
    return numbers
