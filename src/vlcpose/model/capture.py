"""A capture: camera frames with their times, and what is known of how they were taken.

Saved as an `.npz` with the arrays below and the camera and ground truth as JSON text, deflated
at zlib's fastest level: the frames are mostly sensor noise, which the slower levels shrink
little at many times the time (docs/performance.md, "Behind the comments" 16).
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

    Saved to and loaded from an `.npz` (`save`, `load`); `io.sources.open_source` reads one frame
    by frame instead, holding none but the frame in hand.

    >>> import numpy as np, vlcpose, tempfile, os
    >>> frames = np.zeros((3, 4, 5), np.uint8)
    >>> capture = vlcpose.Capture(frames, [0.0, 0.01, 0.02], chip_rate=400.0)
    >>> path = os.path.join(tempfile.mkdtemp(), "capture.npz")
    >>> capture.save(path)
    >>> back = vlcpose.Capture.load(path)
    >>> back.frames.shape, back.times.tolist(), back.chip_rate
    ((3, 4, 5), [0.0, 0.01, 0.02], 400.0)
    >>> vlcpose.Capture(frames, [0.0, 0.02, 0.01])
    Traceback (most recent call last):
    ...
    vlcpose.errors.CaptureError: times must be strictly increasing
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
        with NpzWriter(path, self.frames.shape[0], self.frames.shape[1:], self.frames.dtype) as writer:
            for start in range(0, self.frames.shape[0], _CHUNK):
                writer.write(self.frames[start : start + _CHUNK])
                if progress:
                    progress(writer.written, self.frames.shape[0])
            writer.finish(
                self.times, self.camera, self.chip_rate, self.key_frame, self.roi_origin, self.truth, self.luminaire
            )

    @classmethod
    def load(cls, path, progress=None) -> Capture:
        """From an `.npz` file written by `save` (or by numpy.savez); progress as for `save`."""
        header, frames = _read_capture(path, frames_progress=progress)
        assert frames is not None  # asked for
        return cls(
            frames,
            header.times,
            header.camera,
            header.chip_rate,
            header.key_frame,
            header.roi_origin,
            header.truth,
            header.luminaire,
        )


class NpzWriter:
    """A capture written to the `.npz` file `path` as its frames come, holding none of them:
    `count` frames of `frame_shape` (H, W) and `dtype`, given to `write` in order (one (H, W) or
    a (K, H, W) chunk at a time), then `finish` with the rest of the capture. Used as a context
    manager; a write that stops before `finish` (an error, Ctrl-C) deletes the partial file, which
    no reader could open."""

    def __init__(self, path, count: int, frame_shape, dtype):
        self.path, self.count = Path(path), int(count)
        self.frame_shape, self.dtype = tuple(int(v) for v in frame_shape), np.dtype(dtype)
        self.written = 0
        self._archive = zipfile.ZipFile(self.path, "w", zipfile.ZIP_DEFLATED, compresslevel=1)
        self._frames = self._archive.open("frames.npy", "w", force_zip64=True)
        header = {"descr": np.lib.format.dtype_to_descr(self.dtype), "fortran_order": False}
        np.lib.format.write_array_header_1_0(self._frames, header | {"shape": (self.count, *self.frame_shape)})

    def write(self, frames: np.ndarray) -> None:
        frames = np.asarray(frames)
        chunk = frames.reshape((-1, *frames.shape[-2:])) if frames.ndim >= 2 else frames
        if chunk.shape[1:] != self.frame_shape or chunk.dtype != self.dtype:
            raise CaptureError(
                f"{str(self.path)!r}: frame {self.written} is {chunk.shape[1:]} {chunk.dtype},"
                f" the capture's {self.frame_shape} {self.dtype}"
            )
        if self.written + chunk.shape[0] > self.count:
            raise CaptureError(f"{str(self.path)!r}: more than the {self.count} frames announced")
        self._frames.write(np.ascontiguousarray(chunk).data)
        self.written += chunk.shape[0]

    def finish(self, times, camera=None, chip_rate=None, key_frame=None, roi_origin=None, truth=None, luminaire=None):
        """The rest of the capture (as `Capture`'s fields), after the last frame."""
        if self.written != self.count:
            raise CaptureError(f"{str(self.path)!r}: {self.written} frames written of the {self.count} announced")
        self._frames.close()
        meta = {
            "camera": None if camera is None else camera_to_dict(camera),
            "chip_rate": chip_rate,
            "roi_origin": None if roi_origin is None else list(map(int, roi_origin)),
            "luminaire": None if luminaire is None else luminaire.vertices_world.tolist(),
        }
        arrays = {"times": np.asarray(times, float), "meta": np.array(json.dumps(meta))}
        if key_frame is not None:
            arrays["key_frame"] = key_frame
        if truth is not None:
            arrays["truth_rotation"], arrays["truth_position"] = truth.rotation, truth.position
        for name, array in arrays.items():
            with self._archive.open(f"{name}.npy", "w", force_zip64=True) as handle:
                np.lib.format.write_array(handle, np.asarray(array, order="C"), allow_pickle=False)
        self._archive.close()
        self._archive = None

    def __enter__(self) -> NpzWriter:
        return self

    def __exit__(self, kind, value, trace) -> None:
        if self._archive is not None:
            self._frames.close()
            self._archive.close()
            self.path.unlink(missing_ok=True)


@dataclass(frozen=True, eq=False)
class NpzHeader:
    """What an `.npz` capture holds besides its frames, read without them: path; count (T) and
    frame_shape (H, W) and dtype of the frames; the rest as `Capture`'s fields."""

    path: Path
    count: int
    frame_shape: tuple[int, int]
    dtype: np.dtype
    times: np.ndarray
    camera: Camera | None
    chip_rate: float | None
    key_frame: np.ndarray | None
    roi_origin: tuple[int, int] | None
    truth: Pose | None
    luminaire: Luminaire | None


def read_npz_header(path) -> NpzHeader:
    """The `NpzHeader` of the capture file `path` (frames not read)."""
    return _read_capture(path, frames_progress=None, with_frames=False)[0]


def _read_capture(path, frames_progress, with_frames: bool = True) -> tuple[NpzHeader, np.ndarray | None]:
    """The header of the capture file `path` and, with_frames, its (T, H, W) frames (read with
    `frames_progress` as `Capture.save`'s progress); one reader for `Capture.load` and the stream."""
    path = Path(path)
    if not path.is_file():
        raise CaptureError(f"capture file {str(path)!r} does not exist")
    frames = None
    try:
        with zipfile.ZipFile(path) as archive:
            names = set(archive.namelist())

            def read(name):
                with archive.open(f"{name}.npy") as handle:
                    return _read_npy(handle, None)

            with archive.open("frames.npy") as handle:
                shape, fortran, dtype = _npy_header(handle)
            if with_frames:
                with archive.open("frames.npy") as handle:
                    frames = _read_npy(handle, frames_progress)
            meta, times = json.loads(str(read("meta"))), read("times")
            key = read("key_frame") if "key_frame.npy" in names else None
            truth = Pose(read("truth_rotation"), read("truth_position")) if "truth_rotation.npy" in names else None
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
        raise CaptureError(f"{str(path)!r} is not a vlcpose capture: {exc}") from exc
    if not isinstance(meta, dict):
        raise CaptureError(f"{str(path)!r} is not a vlcpose capture: its metadata is not an object")
    # Frames read whole may be in either order (numpy.savez keeps a Fortran array's); read one at
    # a time, they must be (T, H, W) in C order.
    if not with_frames and (len(shape) != 3 or fortran):
        raise CaptureError(f"{str(path)!r} is not a vlcpose capture: no (T, H, W) frames in C order and metadata")
    camera = None if meta.get("camera") is None else camera_from_dict(meta["camera"])
    luminaire = None if meta.get("luminaire") is None else Luminaire(np.array(meta["luminaire"]))
    origin = None if meta.get("roi_origin") is None else (int(meta["roi_origin"][0]), int(meta["roi_origin"][1]))
    count, frame_shape = (shape[0], (shape[1], shape[2])) if len(shape) == 3 else (0, (0, 0))
    header = NpzHeader(
        path, count, frame_shape, dtype, times, camera, meta.get("chip_rate"), key, origin, truth, luminaire
    )
    return header, frames


def iter_npz_frames(path):
    """The frames (H, W) of the `.npz` capture `path`, read and inflated one at a time, each a
    new array (the caller may keep it). Raises CaptureError where the file ends early."""
    path = Path(path)
    try:
        with zipfile.ZipFile(path) as archive, archive.open("frames.npy") as handle:
            shape, _, dtype = _npy_header(handle)
            for index in range(shape[0]):
                image = np.empty(shape[1:], dtype)
                if handle.readinto(memoryview(image.view(np.uint8)).cast("B")) != image.nbytes:
                    raise EOFError(f"it ends after {index} of its {shape[0]} frames")
                yield image
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
        raise CaptureError(f"capture file {str(path)!r} cannot be read: {exc}") from exc


def _npy_header(handle):
    """(shape, fortran_order, dtype) of an .npy stream, refusing Python objects."""
    version = np.lib.format.read_magic(handle)
    header = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
    shape, fortran, dtype = header(handle)
    if dtype.hasobject:
        raise ValueError("it holds Python objects")
    return shape, fortran, dtype


def _read_npy(handle, progress) -> np.ndarray:
    """An array in numpy's .npy format (no Python objects), read a few frames at a time."""
    shape, fortran, dtype = _npy_header(handle)
    array = np.empty(int(np.prod(shape)), dtype)
    data = array.view(np.uint8).data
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
