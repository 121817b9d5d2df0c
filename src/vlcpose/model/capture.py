"""A capture: camera frames with their times, and what is known of how they were taken.

Saved as an `.npz` with the arrays below and the camera and ground truth as JSON text, deflated
at zlib's fastest level: the frames are mostly sensor noise, which the slower levels shrink by
under a tenth at ten times the time (a full frame: 1.15 MB in 21 ms against 1.07 MB in 230 ms).
"""

from __future__ import annotations

import json
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import CaptureArgumentError, CaptureError
from .camera import Camera
from .luminaire import Luminaire
from .pose import Pose

# What the arguments that a capture may lack are called in its error.
_NOUNS = {"camera": "camera", "chip_rate": "chip rate", "fps": "frame rate"}


def require(**values) -> None:
    """Raises CaptureArgumentError when any of `values` (camera=, chip_rate=, fps=) is missing
    (None or 0), naming all the missing at once, so that one error tells all that must be passed."""
    missing = [name for name, value in values.items() if not value]
    if missing:
        raise CaptureArgumentError(
            f"the capture carries no {' and no '.join(_NOUNS[name] for name in missing)}:"
            f" pass {' and '.join(f'{{{name}}}' for name in missing)}"
        )


# Frames read or written between two progress reports.
_CHUNK = 16


@dataclass(frozen=True, eq=False)
class Capture:
    """frames: (T, H, W) uint8 or uint16 images; times: (T,) seconds, increasing.

    key_frame: a full frame (H_full, W_full) when `frames` are a region of interest, with
    `roi_origin` = (row, col) of the region in the full frame; the geometry is measured on the
    key frame and the VLC stream on the region. camera, chip_rate, truth (per-frame `Pose`) and
    luminaire are what the renderer knew; a real capture may lack them.
    """

    frames: np.ndarray
    times: np.ndarray
    camera: Camera | None = None
    chip_rate: float | None = None
    key_frame: np.ndarray | None = None
    roi_origin: tuple[int, int] | None = None
    truth: Pose | None = None
    luminaire: Luminaire | None = None

    def __post_init__(self):
        frames = np.asarray(self.frames)
        times = np.asarray(self.times, dtype=float)
        if frames.ndim != 3 or frames.shape[0] == 0:
            raise CaptureError(f"frames must have shape (T, H, W) with T >= 1, got {frames.shape}")
        if times.shape != frames.shape[:1] or not np.all(np.isfinite(times)):
            raise CaptureError(f"times must be {frames.shape[0]} finite seconds, got shape {times.shape}")
        if times.size > 1 and not np.all(np.diff(times) > 0):
            raise CaptureError("times must be strictly increasing")
        if (self.key_frame is None) != (self.roi_origin is None):
            raise CaptureError("a region-of-interest capture needs both key_frame and roi_origin")
        object.__setattr__(self, "frames", frames)
        object.__setattr__(self, "times", times)

    def save(self, path, progress=None) -> None:
        """To the `.npz` file `path`; progress: called as progress(done, total) over the frames."""
        meta = {
            "camera": None if self.camera is None else camera_to_dict(self.camera),
            "chip_rate": self.chip_rate,
            "roi_origin": None if self.roi_origin is None else list(map(int, self.roi_origin)),
            "luminaire": None if self.luminaire is None else self.luminaire.vertices_world.tolist(),
        }
        arrays = {"frames": self.frames, "times": self.times, "meta": np.array(json.dumps(meta))}
        if self.key_frame is not None:
            arrays["key_frame"] = self.key_frame
        if self.truth is not None:
            arrays["truth_rotation"] = self.truth.rotation
            arrays["truth_position"] = self.truth.position
        with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED, compresslevel=1) as archive:
            for name, array in arrays.items():
                with archive.open(f"{name}.npy", "w", force_zip64=True) as handle:
                    _write_npy(handle, array, progress if name == "frames" else None)

    @classmethod
    def load(cls, path, progress=None) -> Capture:
        """From an `.npz` file written by `save` (or by numpy.savez); progress as for `save`."""
        path = Path(path)
        if not path.is_file():
            raise CaptureError(f"capture file {str(path)!r} does not exist")
        try:
            with zipfile.ZipFile(path) as archive:
                names = set(archive.namelist())

                def read(name, report=None):
                    with archive.open(f"{name}.npy") as handle:
                        return _read_npy(handle, report)

                meta = json.loads(str(read("meta")))
                frames, times = read("frames", progress), read("times")
                key = read("key_frame") if "key_frame.npy" in names else None
                truth = Pose(read("truth_rotation"), read("truth_position")) if "truth_rotation.npy" in names else None
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
            raise CaptureError(f"{str(path)!r} is not a vlcpose capture: {exc}") from exc
        if not isinstance(meta, dict):
            raise CaptureError(f"{str(path)!r} is not a vlcpose capture: its metadata is not an object")
        camera = None if meta.get("camera") is None else camera_from_dict(meta["camera"])
        luminaire = None if meta.get("luminaire") is None else Luminaire(np.array(meta["luminaire"]))
        origin = None if meta.get("roi_origin") is None else tuple(meta["roi_origin"])
        return cls(frames, times, camera, meta.get("chip_rate"), key, origin, truth, luminaire)


def _write_npy(handle, array: np.ndarray, progress) -> None:
    """`array` in numpy's .npy format, written a few frames at a time to report progress."""
    array = np.asarray(array, order="C")  # (ascontiguousarray would make a 0-d array 1-d)
    np.lib.format.write_array_header_1_0(handle, np.lib.format.header_data_from_array_1_0(array))
    rows = array.reshape(array.shape[0] if array.ndim else 1, -1)
    for start in range(0, rows.shape[0], _CHUNK):
        handle.write(rows[start : start + _CHUNK].tobytes())
        if progress:
            progress(min(start + _CHUNK, rows.shape[0]), rows.shape[0])


def _read_npy(handle, progress) -> np.ndarray:
    """An array in numpy's .npy format (no Python objects), read a few frames at a time."""
    version = np.lib.format.read_magic(handle)
    header = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
    shape, fortran, dtype = header(handle)
    if dtype.hasobject:
        raise ValueError("it holds Python objects")
    array = np.empty(int(np.prod(shape)), dtype)
    data = memoryview(array.view(np.uint8))
    rows = shape[0] if shape else 1
    row_bytes = data.nbytes // rows if rows else 0
    for start in range(0, rows, _CHUNK):
        part = data[start * row_bytes : min(start + _CHUNK, rows) * row_bytes]
        if handle.readinto(part) != part.nbytes:
            raise EOFError("it ends early")
        if progress:
            progress(min(start + _CHUNK, rows), rows)
    return array.reshape(shape, order="F" if fortran else "C")


def camera_to_dict(camera: Camera) -> dict:
    return {
        "fx": camera.fx,
        "fy": camera.fy,
        "cx": camera.cx,
        "cy": camera.cy,
        "width": camera.width,
        "height": camera.height,
        "dist": None if camera.dist is None else list(camera.dist),
        "row_time": camera.row_time,
        "calibration_px": camera.calibration_px,
    }


def camera_from_dict(values: dict) -> Camera:
    """A Camera from {fx, fy, cx, cy, width, height, dist, row_time, calibration_px}; a missing
    field is named. dist, row_time and calibration_px may be left out (no distortion; a global
    shutter, as files written before row_time was a field; a calibration error of 0)."""
    missing = [k for k in ("fx", "fy", "cx", "cy", "width", "height") if k not in values]
    if missing:
        raise CaptureError(f"camera description lacks {', '.join(missing)}")
    return Camera(
        values["fx"],
        values["fy"],
        values["cx"],
        values["cy"],
        values["width"],
        values["height"],
        values.get("dist"),
        values.get("row_time", 0.0),
        values.get("calibration_px", 0.0),
    )
