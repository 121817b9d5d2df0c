"""Captures on disk: an `.npz`, a folder of images or a video, with the sidecar beside them; photos."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..errors import CaptureArgumentError, CaptureError, VlcposeError
from ..model.capture import Capture, NpzWriter, camera_from_dict, camera_to_dict, require
from .video import VideoWriter, video_count, video_frames, video_rate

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
        raise CaptureError(
            f"input {str(path)!r}: expected an .npz, a folder of images or a video ({', '.join(VIDEO_SUFFIXES)})"
        )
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
        video_rate(path)
    else:
        return
    meta = _read_sidecar(path)
    require(
        camera=camera or meta.get("camera"),
        chip_rate=chip_rate or meta.get("chip_rate"),
        fps=fps or meta.get("times") is not None or not path.is_dir(),
    )


def _with_sidecar(frames: np.ndarray, path: Path, fps, rate) -> Capture:
    """The capture of `frames` read from `path`, with what its sidecar says; fps: the caller's
    frame rate, rate: the video's own (None for a folder)."""
    meta = _read_sidecar(path)
    if fps:
        times = np.arange(frames.shape[0]) / float(fps)
    elif meta.get("times") is not None:
        times = np.asarray(meta["times"], float)
        if times.shape != frames.shape[:1]:
            raise CaptureError(
                f"{str(sidecar_path(path))!r} lists {times.size} frame times for the"
                f" {frames.shape[0]} frames of {str(path)!r}"
            )
    elif rate and np.isfinite(rate) and rate > 0:
        times = np.arange(frames.shape[0]) / float(rate)
    else:
        kind = "the images of folder" if path.is_dir() else "video"
        raise CaptureArgumentError(
            "{kind} {path!r} come with no frame rate (no {sidecar!r} beside them): pass {fps}",
            kind=kind,
            path=str(path),
            sidecar=sidecar_path(path).name,
        )
    return Capture(frames, times, *sidecar_info(path, meta))


def sidecar_info(path: Path, meta: dict) -> tuple:
    """(camera, chip_rate, key_frame, roi_origin) of a video's or folder's sidecar `meta` (each
    None where it says nothing)."""
    try:
        camera = None if meta.get("camera") is None else camera_from_dict(meta["camera"])
    except VlcposeError as exc:
        raise CaptureError(f"{str(sidecar_path(path))!r}: {exc}") from exc
    key_frame, origin = None, meta.get("roi_origin")
    if meta.get("key_frame") is not None:
        key_frame = read_image(path.with_name(meta["key_frame"]))
    return camera, meta.get("chip_rate"), key_frame, None if origin is None else (int(origin[0]), int(origin[1]))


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
        raise CaptureError(
            f"image {str(path)!r}: EXIF orientation {tag} is a mirror image; only turns (1, 3, 6, 8) are supported"
        )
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
    frames = _gathered((read_image(file) for file in files), len(files), progress, f"images in {str(path)!r}")
    # _folder_images raises for a folder without images, and read_image returns or raises.
    assert frames is not None
    return frames


def _load_video(path: Path, progress):
    """(frames, the video's own frame rate)."""
    rate = video_rate(path)
    # The container's count is a hint (some formats do not keep it): the frames read decide.
    frames = _gathered(video_frames(path), video_count(path), progress, f"frames of video {str(path)!r}")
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
            raise CaptureError(
                f"{where} differ in size or depth: frame {count} is {image.shape} {image.dtype},"
                f" the first {frames.shape[1:]} {frames.dtype}"
            )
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
    raise CaptureError(
        f"output {str(path)!r}: expected .npz, a folder name or a video file ({', '.join(VIDEO_SUFFIXES)})"
    )


def save_capture(capture: Capture, path, progress=None, codec: str = "auto") -> None:
    """To an `.npz`, a folder of PNGs or a video (`output_kind`); a video is lossless (codec: one of
    `io.video.CODECS`): read back, its frames are the same to the bit. Beside a folder or a video,
    `sidecar_path(path)` holds the rest, and `<path>.key.png` a region-of-interest capture's key
    frame. progress: called as progress(done, total) as frames are written."""
    write_frames(
        path,
        iter(capture.frames),
        capture.times,
        lambda: capture.key_frame,
        capture.frames.dtype,
        dict(
            camera=capture.camera,
            chip_rate=capture.chip_rate,
            roi_origin=capture.roi_origin,
            truth=capture.truth,
            luminaire=capture.luminaire,
        ),
        progress,
        codec,
    )


def write_rendering(rendering, path, progress=None, codec: str = "auto") -> int:
    """A `sim.render.Rendering` written to `path` (as `save_capture` writes, a video with `codec`)
    as its frames are made, holding none of them: memory does not grow with the capture's length.
    Returns the frames written."""
    fields = dict(
        camera=rendering.camera,
        chip_rate=rendering.chip_rate,
        roi_origin=rendering.roi_origin,
        truth=rendering.truth,
        luminaire=rendering.luminaire,
    )
    return write_frames(
        path, rendering.frames, rendering.times, rendering.key_frame, rendering.dtype, fields, progress, codec
    )


def write_frames(path, frames, times, key_frame, dtype, fields: dict, progress=None, codec: str = "auto") -> int:
    """The frames (an iterator of (H, W) arrays, one per time of `times` (T,)) written one at a
    time to `path` (`output_kind`; a video with `codec`, one of `io.video.CODECS`), then
    `key_frame()` and `fields` (camera, chip_rate, roi_origin, truth, luminaire); progress(done,
    total) per frame. Returns T."""
    import cv2

    path = Path(path)
    kind = output_kind(path)
    times = np.asarray(times, float)
    count = times.size
    first = next(iter(frames), None)
    if first is None:
        raise CaptureError(f"output {str(path)!r}: no frames to write")

    def each():
        yield first
        yield from frames

    def report(done):
        if progress:
            progress(done, count)

    if kind == "npz":
        with NpzWriter(path, count, first.shape, first.dtype) as writer:
            for image in each():
                writer.write(image)
                report(writer.written)
            writer.finish(times, key_frame=key_frame(), **fields)
        return count
    if kind == "folder":
        path.mkdir(parents=True, exist_ok=True)
        for k, image in enumerate(each()):
            cv2.imwrite(str(path / f"frame_{k:06d}.png"), image)
            report(k + 1)
    else:
        if np.dtype(dtype) != np.uint8:
            raise CaptureError(
                f"output {str(path)!r}: a video holds 8-bit frames, these are {np.dtype(dtype)};"
                " save them to an .npz or a folder of PNGs"
            )
        rate = 1.0 / np.median(np.diff(times)) if count > 1 else 30.0
        with VideoWriter(path, first.shape, first.dtype, rate, codec=codec) as video:
            for image in each():
                video.write(image)
                report(video.written)
    _write_sidecar(path, times, key_frame(), fields)
    return count


def _write_sidecar(path: Path, times: np.ndarray, key_frame, fields: dict) -> None:
    import cv2

    key_name = None
    if key_frame is not None:
        key_name = path.name + ".key.png"
        cv2.imwrite(str(path.with_name(key_name)), key_frame)
    camera, origin = fields.get("camera"), fields.get("roi_origin")
    meta = {
        "camera": None if camera is None else camera_to_dict(camera),
        "chip_rate": fields.get("chip_rate"),
        "times": times.tolist(),
        "roi_origin": None if origin is None else list(map(int, origin)),
        "key_frame": key_name,
    }
    sidecar_path(path).write_text(json.dumps(meta))
