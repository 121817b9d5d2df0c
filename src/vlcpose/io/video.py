"""Lossless video through PyAV (FFmpeg's libraries): FFV1, grey, encoded on every core.

OpenCV's writer passes FFmpeg no codec options, so its FFV1 runs on one thread; PyAV sets
FFV1's version 3 with slices, which FFmpeg encodes in parallel (`threads`, 0 = one per core).
FFV1 is lossless: a frame read back (`read_video`) is the frame written, to the bit; 8-bit frames
are stored as FFmpeg's "gray", 9- to 16-bit ones as "gray16le" (OpenCV could write only 8).
"""

from __future__ import annotations

import queue
import threading
from fractions import Fraction
from pathlib import Path

import numpy as np

from ..errors import CaptureError

# FFV1 slices per frame: each is coded on its own, so up to this many threads share a frame.
# More slices cost a little size (each starts its contexts afresh); 4 fills two cores.
SLICES = 4
# Frames that may wait for the encoder: enough to even out the renderer's pace and the encoder's.
QUEUED = 4


def _pixel_format(dtype) -> str:
    return "gray" if np.dtype(dtype) == np.uint8 else "gray16le"


class VideoWriter:
    """A lossless FFV1 video written frame by frame to `path` (.mkv, .avi, .mp4; FFmpeg's .mov
    takes no FFV1): frames (H, W) = frame_shape of `dtype` (uint8 or uint16) at `rate` frames/s;
    threads: FFV1's encoding threads (0: one per core). Frames are encoded on a thread of the
    writer's own (PyAV releases the GIL while FFmpeg encodes), so that the caller makes the next
    frame meanwhile; at most `QUEUED` wait. A context manager: the file is finished (closed
    validly) on leaving it, an error or Ctrl-C included, and then holds every frame written."""

    def __init__(self, path, frame_shape, dtype, rate: float, threads: int = 0):
        import av

        self.path = Path(path)
        self.frame_shape, self.dtype = tuple(int(v) for v in frame_shape), np.dtype(dtype)
        if self.dtype not in (np.uint8, np.uint16):
            raise CaptureError(f"output {str(self.path)!r}: a video holds 8- or 16-bit frames, not {self.dtype}")
        self.written = self._encoded = 0
        try:
            self._container = av.open(str(self.path), "w")
            stream = self._container.add_stream(
                "ffv1", rate=Fraction(rate).limit_denominator(1000), options={"level": "3", "slices": str(SLICES)}
            )
        except (av.FFmpegError, ValueError) as exc:
            self.path.unlink(missing_ok=True)
            raise CaptureError(f"output {str(self.path)!r}: this FFmpeg cannot write FFV1 to it ({exc})") from exc
        stream.height, stream.width = self.frame_shape
        stream.pix_fmt = _pixel_format(self.dtype)
        stream.thread_type = "SLICE"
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
