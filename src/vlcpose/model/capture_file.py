"""A capture's file: the `.npz` that `Capture.save` writes and `Capture.load` and the stream
read (`NpzWriter`, `read_npz_header`, `iter_npz_frames`), with the camera as JSON text.

The arrays are deflated at zlib's fastest level: the frames are mostly sensor noise, which the
slower levels shrink little at many times the time (docs/performance.md, "Behind the comments"
16). The frames are stored in chunks of a few frames, each a member of its own
(`frames_000000.npy`, ... each (k, H, W)), so that readers on several threads inflate them at
once (zlib releases the GIL); a capture of one (T, H, W) `frames.npy` (numpy.savez's, and this
module's before the chunks) is read as well.
"""

from __future__ import annotations

import json
import os
import zipfile
import zlib
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import CaptureError
from .camera import Camera
from .luminaire import Luminaire
from .pose import Pose

# Frames read or written between two progress reports.
_CHUNK = 16
# Bytes of frames per stored chunk: one full frame (1920 x 1200) a chunk, and enough of a region
# of interest's small frames that a chunk's own cost (a member opened) is spread over many.
CHUNK_BYTES = 1 << 21
# Threads inflating a chunked capture's frames at once, and chunks read ahead of the caller.
READ_THREADS = max(1, min(4, os.cpu_count() or 1))


def chunk_frames(frame_shape, dtype) -> int:
    """Frames per stored chunk of frames of `frame_shape` (H, W) and `dtype`."""
    return max(1, CHUNK_BYTES // max(1, int(np.prod(frame_shape)) * np.dtype(dtype).itemsize))


def _chunk_name(k: int) -> str:
    return f"frames_{k:06d}.npy"


class NpzWriter:
    """A capture written to the `.npz` file `path` as its frames come, holding none of them:
    `count` frames of `frame_shape` (H, W) and `dtype`, given to `write` in order (one (H, W) or
    a (K, H, W) chunk at a time), then `finish` with the rest of the capture. Used as a context
    manager; a write that stops before `finish` (an error, Ctrl-C) deletes the partial file, which
    no reader could open. deflate: False stores the frames as they are, twice the size of noisy
    frames deflated but read at the disk's (or the page cache's) speed, without inflating."""

    def __init__(self, path, count: int, frame_shape, dtype, deflate: bool = True):
        self.path, self.count = Path(path), int(count)
        self.frame_shape, self.dtype = tuple(int(v) for v in frame_shape), np.dtype(dtype)
        self.written = 0
        self.chunk = chunk_frames(self.frame_shape, self.dtype)
        self._archive = zipfile.ZipFile(self.path, "w", zipfile.ZIP_DEFLATED, compresslevel=1)
        # The frames' members stored or deflated; the small arrays after them always deflated.
        self._frames_compression = zipfile.ZIP_DEFLATED if deflate else zipfile.ZIP_STORED
        self._frames = None  # the chunk member being written

    def _member(self):
        """The chunk member the next frame goes to, opened (and the full one closed) as needed."""
        if self.written % self.chunk == 0:
            if self._frames is not None:
                self._frames.close()
            rows = min(self.chunk, self.count - self.written)
            name: str | zipfile.ZipInfo = _chunk_name(self.written // self.chunk)
            if self._frames_compression == zipfile.ZIP_STORED:  # else the archive's own, level 1
                name = zipfile.ZipInfo(str(name))
                name.compress_type = zipfile.ZIP_STORED
            self._frames = self._archive.open(name, "w", force_zip64=True)
            header = {"descr": np.lib.format.dtype_to_descr(self.dtype), "fortran_order": False}
            np.lib.format.write_array_header_1_0(self._frames, header | {"shape": (rows, *self.frame_shape)})
        return self._frames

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
        for image in chunk:
            self._member().write(np.ascontiguousarray(image).data)
            self.written += 1

    def finish(self, times, camera=None, chip_rate=None, key_frame=None, roi_origin=None, truth=None, luminaire=None):
        """The rest of the capture (as `Capture`'s fields), after the last frame."""
        if self.written != self.count:
            raise CaptureError(f"{str(self.path)!r}: {self.written} frames written of the {self.count} announced")
        if self._frames is not None:
            self._frames.close()
        meta = {
            "frames": {"count": self.count, "shape": list(self.frame_shape), "chunk": self.chunk},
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
            if self._frames is not None:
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

            meta, times = json.loads(str(read("meta"))), read("times")
            if not isinstance(meta, dict):
                raise CaptureError(f"{str(path)!r} is not a vlcpose capture: its metadata is not an object")
            shape, fortran, dtype, chunk = _frames_layout(archive, meta)
            if with_frames and chunk is None:
                with archive.open("frames.npy") as handle:
                    frames = _read_npy(handle, frames_progress)
            elif with_frames and chunk is not None:
                frames = np.empty(shape, dtype)
                for k, image in enumerate(_chunked(archive, shape, dtype, chunk, READ_THREADS)):
                    frames[k] = image
                    if frames_progress and ((k + 1) % _CHUNK == 0 or k + 1 == shape[0]):
                        frames_progress(k + 1, shape[0])
            key = read("key_frame") if "key_frame.npy" in names else None
            truth = Pose(read("truth_rotation"), read("truth_position")) if "truth_rotation.npy" in names else None
    except (OSError, ValueError, KeyError, TypeError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
        raise CaptureError(f"{str(path)!r} is not a vlcpose capture: {exc}") from exc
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


def _frames_layout(archive: zipfile.ZipFile, meta: dict) -> tuple[tuple, bool, np.dtype, int | None]:
    """(shape (T, H, W), fortran_order, dtype, frames per chunk) of a capture's frames: chunk None
    for one `frames.npy` (numpy.savez's layout), else read from the first chunk and the metadata."""
    layout = meta.get("frames")
    if not isinstance(layout, dict):
        with archive.open("frames.npy") as handle:
            shape, fortran, dtype = _npy_header(handle)
        return tuple(shape), fortran, dtype, None
    with archive.open(_chunk_name(0)) as handle:
        first, fortran, dtype = _npy_header(handle)
    count, chunk = int(layout["count"]), int(layout["chunk"])
    if len(first) != 3 or fortran or chunk < 1 or count < 1:
        raise ValueError(f"its frames' layout {layout} and first chunk {first} do not fit")
    return (count, *first[1:]), False, dtype, chunk


def iter_npz_frames(path, threads: int | None = None):
    """The frames (H, W) of the `.npz` capture `path`, read and inflated one at a time, each a
    new array (the caller may keep it); a chunked capture's chunks inflated on `threads` threads
    at once (READ_THREADS by default), a few chunks ahead of the caller. Raises CaptureError
    where the file ends early."""
    path = Path(path)
    try:
        with zipfile.ZipFile(path) as archive:
            with archive.open("meta.npy") as handle:
                meta = json.loads(str(_read_npy(handle, None)))
            shape, _, dtype, chunk = _frames_layout(archive, meta if isinstance(meta, dict) else {})
            if chunk is not None:
                yield from _chunked(archive, shape, dtype, int(chunk), threads or READ_THREADS)
                return
            with archive.open("frames.npy") as handle:
                _npy_header(handle)
                for index in range(shape[0]):
                    yield _read_frame(handle, shape, dtype, index)
    except (OSError, ValueError, KeyError, TypeError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
        raise CaptureError(f"capture file {str(path)!r} cannot be read: {exc}") from exc


def _chunked(archive: zipfile.ZipFile, shape: tuple, dtype: np.dtype, chunk: int, threads: int):
    """The frames of a chunked capture in order, each chunk inflated on one of `threads` threads
    (one archive's members may be read at once from several threads), at most 2 x threads chunks
    held ahead."""
    count = shape[0]

    def read(start: int) -> list[np.ndarray]:
        rows = min(chunk, count - start)
        with archive.open(_chunk_name(start // chunk)) as handle:
            got, _, got_dtype = _npy_header(handle)
            if tuple(got) != (rows, *shape[1:]) or got_dtype != dtype:
                raise ValueError(f"its chunk {start // chunk} holds {got} {got_dtype}, not {(rows, *shape[1:])}")
            return [_read_frame(handle, shape, dtype, index) for index in range(start, start + rows)]

    starts = iter(range(0, count, chunk))
    with ThreadPoolExecutor(threads, thread_name_prefix="vlcpose inflate") as pool:
        ahead: deque = deque()
        try:
            ahead.extend(pool.submit(read, start) for _, start in zip(range(2 * threads), starts))
            while ahead:
                images = ahead.popleft().result()
                following = next(starts, None)
                if following is not None:
                    ahead.append(pool.submit(read, following))
                yield from images
        finally:
            for future in ahead:
                future.cancel()


def _read_frame(handle: Any, shape: tuple, dtype: np.dtype, index: int) -> np.ndarray:
    """Frame `index` (H, W) of `shape` (T, H, W), the next in `handle`, as an array of its own."""
    image = np.empty(shape[1:], dtype)
    if handle.readinto(memoryview(image.view(np.uint8).data).cast("B")) != image.nbytes:
        raise EOFError(f"it ends after {index} of its {shape[0]} frames")
    return image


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
