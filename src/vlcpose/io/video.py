"""Lossless video through PyAV (FFmpeg's libraries): MagicYUV or FFV1, grey, encoded on every core.

OpenCV's writer passes FFmpeg no codec options, so its FFV1 runs on one thread; PyAV sets the
codec's options and its threads. Both codecs are lossless: a frame read back (`video_frames`) is
the frame written, to the bit. MagicYUV costs a tenth of FFV1's CPU a frame, to write and to read,
for a file a tenth larger (docs/performance.md, Streams), but writes 8-bit grey alone and goes
into .avi, .mov and .nut (of these containers, as PyAV asks them, Matroska and MP4 take FFV1
alone). FFV1 stores 8-bit frames as FFmpeg's "gray", 9- to 16-bit ones as "gray16le".
"""

from __future__ import annotations

import queue
import threading
from fractions import Fraction
from pathlib import Path
from typing import cast

import numpy as np

from ..errors import CaptureError

# The lossless codecs a video is written with; "auto" is the cheapest the container and the
# frames' depth take.
CODECS = ("auto", "magicyuv", "ffv1")
# FFV1 slices per frame: each is coded on its own, so up to this many threads share a frame.
# More slices cost a little size (each starts its contexts afresh); 4 fills two cores.
SLICES = 4
# The fastest frame rate FFmpeg's AVI muxer keeps (a faster one fails at the second frame).
AVI_RATE = 1000
# Frames that may wait for the encoder: enough to even out the renderer's pace and the encoder's.
QUEUED = 4


def _pixel_format(dtype) -> str:
    return "gray" if np.dtype(dtype) == np.uint8 else "gray16le"


def _takes(container, codec: str) -> bool:
    return codec in container.supported_codecs


def choose_codec(container, codec: str, dtype) -> str:
    """The codec ("magicyuv" or "ffv1") a video of `dtype` frames is written with into the open
    PyAV output `container`, for the caller's `codec` (one of CODECS); CaptureError naming the
    codec where the container or the depth cannot take it."""
    if codec not in CODECS:
        raise CaptureError(f"codec must be one of {', '.join(CODECS)}, got {codec!r}")
    deep = np.dtype(dtype) != np.uint8
    if codec == "auto":
        return "magicyuv" if not deep and _takes(container, "magicyuv") else "ffv1"
    if codec == "magicyuv" and deep:
        raise CaptureError(
            f"output {container.name!r}: codec 'magicyuv' writes 8-bit frames, these are {np.dtype(dtype)}: use 'ffv1'"
        )
    if not _takes(container, codec):
        raise CaptureError(
            f"output {container.name!r}: codec {codec!r} does not go into {container.format.name}"
            f" (the file's suffix): use {', '.join(c for c in CODECS[1:] if _takes(container, c))}"
        )
    return codec


class VideoWriter:
    """A lossless video written frame by frame to `path` (.avi, .mov, .nut: MagicYUV; .mkv, .mp4:
    FFV1): frames (H, W) = frame_shape of `dtype` (uint8 or uint16) at `rate` frames/s; codec: one
    of CODECS ("auto": `choose_codec`'s), the one written is `.codec`; threads: the encoder's (0:
    one per core). Frames are encoded on a thread of the writer's own (PyAV releases the GIL while
    FFmpeg encodes), so that the caller makes the next frame meanwhile; at most `QUEUED` wait. A
    context manager: the file is finished (closed validly) on leaving it, an error or Ctrl-C
    included, and then holds every frame written. An .avi holds at most AVI_RATE frames/s."""

    def __init__(self, path, frame_shape, dtype, rate: float, threads: int = 0, codec: str = "auto"):
        import av

        self.path = Path(path)
        self.frame_shape, self.dtype = tuple(int(v) for v in frame_shape), np.dtype(dtype)
        if self.dtype not in (np.uint8, np.uint16):
            raise CaptureError(f"output {str(self.path)!r}: a video holds 8- or 16-bit frames, not {self.dtype}")
        self.written = self._encoded = 0
        try:
            self._container = av.open(str(self.path), "w")
        except (av.FFmpegError, ValueError) as exc:
            raise CaptureError(f"output {str(self.path)!r}: this FFmpeg cannot write a video to it ({exc})") from exc
        try:
            # FFmpeg's AVI muxer caps the time base at 1/1000 s, and then two frames share a time.
            if self._container.format.name == "avi" and rate > AVI_RATE:
                raise CaptureError(
                    f"output {str(self.path)!r}: an .avi holds at most {AVI_RATE} frames/s, these are {rate:g}:"
                    " write a .mov, .mkv or .npz"
                )
            self.codec = choose_codec(self._container, codec, self.dtype)
            # MagicYUV's left prediction: of its three, the smallest file and the cheapest to read.
            options = {"level": "3", "slices": str(SLICES)} if self.codec == "ffv1" else {"pred": "left"}
            added = self._container.add_stream(self.codec, rate=Fraction(rate).limit_denominator(1000), options=options)
        except (av.FFmpegError, ValueError, CaptureError) as exc:
            self._container.close()
            self.path.unlink(missing_ok=True)
            if isinstance(exc, CaptureError):
                raise
            raise CaptureError(f"output {str(self.path)!r}: this FFmpeg cannot write {codec} to it ({exc})") from exc
        stream = cast("av.VideoStream", added)  # a video codec's stream
        stream.height, stream.width = self.frame_shape
        stream.pix_fmt = _pixel_format(self.dtype)
        stream.thread_type = "SLICE"  # both codecs code slices of a frame in parallel
        stream.thread_count = int(threads)
        self._stream = stream
        self._queue: queue.Queue = queue.Queue(QUEUED)
        self._failure: BaseException | None = None
        self._thread = threading.Thread(target=self._encode, name=f"vlcpose writer {self.path.name}", daemon=True)
        self._thread.start()

    def _encode(self) -> None:
        import av

        while (image := self._queue.get()) is not None:
            if self._failure is not None:
                continue
            try:
                frame = av.VideoFrame.from_ndarray(image, format=_pixel_format(self.dtype))
                frame.pts = self._encoded
                self._container.mux(self._stream.encode(frame))
                self._encoded += 1
            except BaseException as exc:  # raised on the caller's thread at its next write or close
                self._failure = exc
        try:
            if self._failure is None:
                self._container.mux(self._stream.encode(None))
        finally:
            self._container.close()

    def _check(self) -> None:
        if self._failure is not None:
            raise CaptureError(f"output {str(self.path)!r}: encoding failed: {self._failure}") from self._failure

    def write(self, image: np.ndarray) -> None:
        """One (H, W) frame (the writer keeps a reference until it is encoded: do not change it)."""
        self._check()
        image = np.asarray(image)
        if image.shape != self.frame_shape or image.dtype != self.dtype:
            raise CaptureError(
                f"{str(self.path)!r}: frame {self.written} is {image.shape} {image.dtype},"
                f" the video's {self.frame_shape} {self.dtype}"
            )
        self._queue.put(np.ascontiguousarray(image))
        self.written += 1

    def close(self) -> None:
        """Encodes the frames still waiting and finishes the file."""
        if self._thread.is_alive():
            self._queue.put(None)
            self._thread.join()
        self._check()

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def video_frames(path, threads: int = 0):
    """The frames (H, W) of a video, decoded one at a time by PyAV, grey at the video's own depth
    (uint8, or uint16 for a deeper grey); threads: decoding threads (0: one per core)."""
    import av

    path = Path(path)
    try:
        container = av.open(str(path))
    except (av.FFmpegError, OSError) as exc:
        raise CaptureError(f"video {str(path)!r} cannot be opened: {exc}") from exc
    with container:
        if not container.streams.video:
            raise CaptureError(f"{str(path)!r} holds no video stream")
        stream = container.streams.video[0]
        stream.thread_type = "AUTO"
        stream.thread_count = int(threads)
        # Deeper than 8 bits (gray16le, gray12le, yuv420p10le, ...): read as 16-bit grey.
        deep = any(bits in str(stream.codec_context.pix_fmt) for bits in ("9", "10", "12", "14", "16"))
        try:
            for frame in container.decode(stream):
                yield frame.to_ndarray(format="gray16le" if deep else "gray")
        except av.FFmpegError as exc:
            raise CaptureError(f"video {str(path)!r} cannot be decoded: {exc}") from exc


def video_count(path) -> int:
    """The frames the video's container says it holds (0 where it does not say: a hint only)."""
    import av

    try:
        with av.open(str(path)) as container:
            return int(container.streams.video[0].frames) if container.streams.video else 0
    except (av.FFmpegError, OSError) as exc:
        raise CaptureError(f"video {str(path)!r} cannot be opened: {exc}") from exc


def video_rate(path) -> float | None:
    """The video's own frame rate, None if it gives none."""
    import av

    try:
        with av.open(str(path)) as container:
            rate = container.streams.video[0].average_rate if container.streams.video else None
    except (av.FFmpegError, OSError) as exc:
        raise CaptureError(f"video {str(path)!r} cannot be opened: {exc}") from exc
    return float(rate) if rate else None
