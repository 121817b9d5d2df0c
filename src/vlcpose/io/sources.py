"""Sources of frames, read as they come: a capture file (an `.npz` inflated frame by frame, a
video decoded frame by frame, a folder of images one at a time), a `Capture` in memory, any
iterable of frames, and (`io.live`) a V4L2 camera or a network stream.

A source is read on a thread of its own into a bounded queue, so that reading (inflating,
decoding: zlib, FFmpeg and OpenCV release the GIL) runs on one core while the frames are located
on the other, and no more than `queue` frames wait. A source that plays in real time (a camera, a
URL, a file with `realtime=True`) does not wait for its reader: when the queue is full the oldest
frame waiting is dropped and counted (`Source.dropped`), as a camera's driver drops them. A file
read as fast as it can be waits instead, and drops nothing. A source that delivers no frame for
`timeout` seconds raises `SourceTimeoutError` naming it, never hangs.
"""

from __future__ import annotations

import queue as queues
import threading
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..errors import CaptureError, SourceError, SourceTimeoutError
from ..model.camera import Camera
from ..model.capture import Capture, NpzHeader, iter_npz_frames, read_npz_header
from ..model.luminaire import Luminaire
from ..model.pose import Pose

# Frames that may wait between the reader and the locator: a few windows' worth, a few tens of MB
# of full frames; enough to ride out a slow solve without holding the capture.
QUEUE = 48
# Seconds a source may stay silent before it is taken as stalled.
TIMEOUT = 10.0


@dataclass(frozen=True, eq=False)
class Frame:
    """One frame as a source delivers it: index (0, 1, ... in the source's order, counting the
    frames dropped), time (s, the frame's capture time), image (H, W) grey, arrival
    (time.monotonic() when the source handed it over: latency is measured from it). Unpacks as
    (index, time, image, arrival)."""

    index: int
    time: float
    image: np.ndarray
    arrival: float

    def __iter__(self):
        return iter((self.index, self.time, self.image, self.arrival))


@dataclass(frozen=True, eq=False)
class SourceInfo:
    """What a source says of itself before its first frame. name: how errors name it; kind:
    "npz", "video", "folder", "capture", "frames", "device" or "url"; live: it plays in real time
    (frames are dropped rather than waited for); fps: its frame rate, None if unknown; count: its
    frames, None if unknown (live); camera, chip_rate, key_frame, roi_origin, truth, luminaire:
    as `Capture`'s, from the file, its sidecar, or None; controls: a camera's settings read back
    ({name: value}; `io.live`)."""

    name: str
    kind: str
    live: bool = False
    fps: float | None = None
    count: int | None = None
    camera: Camera | None = None
    chip_rate: float | None = None
    key_frame: np.ndarray | None = None
    roi_origin: tuple[int, int] | None = None
    truth: Pose | None = None
    luminaire: Luminaire | None = None
    controls: dict = field(default_factory=dict)


_END = object()


class _Failed(NamedTuple):
    error: BaseException


class Source:
    """Frames of one source (iterate it once: `Frame`s), read on a thread of its own.

    info: `SourceInfo`; delivered: frames handed to the caller; dropped: frames the reader dropped
    because the caller fell behind a live source; missed: frames the source's own times skip
    (a gap of over 1.5 frame intervals, where its frame rate is known: lost before us); status:
    "open" before and while reading, "ended" once the source ran out, "stopped" if closed
    before, "timeout" or "error" after those errors. Use it as a context manager, or close() it, to stop the reader.

    reader: a callable giving an iterator of (time, image) pairs, run on the reader's thread;
    realtime: play the frames at their own times (sleeping until each is due).
    """

    def __init__(self, info: SourceInfo, reader, *, realtime=False, timeout=TIMEOUT, queue=QUEUE):
        if not timeout > 0:
            raise SourceError(f"source {info.name!r}: timeout must be positive seconds, got {timeout!r}")
        if int(queue) < 1:
            raise SourceError(f"source {info.name!r}: queue must hold at least one frame, got {queue!r}")
        self.info = info
        self.realtime = bool(realtime)
        self.timeout = float(timeout)
        self.delivered = self.dropped = self.missed = 0
        self.status = "open"
        self._reader = reader
        self._queue: queues.Queue = queues.Queue(int(queue))
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def live(self) -> bool:
        """Frames come at their own pace and are dropped, not waited for, when the caller lags."""
        return self.info.live or self.realtime

    def __iter__(self) -> Iterator[Frame]:
        if self._thread is not None:
            raise SourceError(f"source {self.info.name!r} is read once; open it again to read it again")
        self._thread = threading.Thread(target=self._run, name=f"vlcpose source {self.info.name}", daemon=True)
        self._thread.start()
        try:
            while True:
                try:
                    item = self._queue.get(timeout=self.timeout)
                except queues.Empty:
                    self.status = "timeout"
                    raise SourceTimeoutError(
                        f"source {self.info.name!r} delivered no frame for {self.timeout:g} s"
                        f" (after {self.delivered} frames): it stalled or was cut"
                    ) from None
                if item is _END:
                    self.status = "ended"
                    return
                if isinstance(item, _Failed):
                    self.status = "error"
                    if isinstance(item.error, CaptureError):
                        raise item.error
                    raise SourceError(f"source {self.info.name!r} failed: {item.error}") from item.error
                self.delivered += 1
                yield item
        finally:
            if self.status == "open":
                self.status = "stopped"
            self.close()

    def close(self) -> None:
        """Stops the reader (it ends at its next frame; a read blocked in a driver is abandoned)."""
        self._stop.set()

    def __enter__(self) -> Source:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _run(self) -> None:
        start, first = None, None
        try:
            interval = 1.0 / self.info.fps if self.info.fps else None
            previous = None
            for index, (stamp, image) in enumerate(self._reader()):
                if self._stop.is_set():
                    return
                if interval and previous is not None and stamp - previous > 1.5 * interval:
                    self.missed += int(round((stamp - previous) / interval)) - 1
                previous = stamp
                if self.realtime:
                    if start is None:
                        start, first = time.monotonic(), stamp
                    delay = start + (stamp - first) - time.monotonic()
                    if delay > 0:
                        time.sleep(delay)
                self._put(Frame(index, float(stamp), image, time.monotonic()))
            self._put(_END, force=True)
        except BaseException as exc:  # handed to the caller's thread, raised there
            self._put(_Failed(exc), force=True)

    def _put(self, item, force=False) -> None:
        if self.live and not force:
            while True:
                try:
                    self._queue.put_nowait(item)
                    return
                except queues.Full:
                    try:
                        self._queue.get_nowait()
                        self.dropped += 1
                    except queues.Empty:
                        pass
        while not self._stop.is_set():
            try:
                self._queue.put(item, timeout=0.1)
                return
            except queues.Full:
                continue


def open_source(
    source,
    *,
    fps: float | None = None,
    realtime: bool = False,
    timeout: float = TIMEOUT,
    queue: int = QUEUE,
    **controls,
) -> Source:
    """A `Source` of frames from `source`: a path (an `.npz` capture, a video, a folder of images),
    a `Capture`, an iterable of (H, W) images or of (time, image) pairs, a `Source` (returned as
    it is), or a live source (`io.live`): a V4L2 device (`/dev/video0`, or its index as an int or
    a string of digits) or a URL (rtsp://, http://, ...).

    fps: frame rate, overriding the file's frame times (needed for a folder of images without a
    sidecar and for plain images); realtime: play a file at its own frame rate, as a camera would
    deliver it; timeout: seconds without a frame before `SourceTimeoutError`; queue: frames that
    may wait. controls: for a device (`io.live.open_device`): exposure, gain, fps, width, height.
    """
    from . import live

    if isinstance(source, Source):
        return source
    options = {"realtime": realtime, "timeout": timeout, "queue": queue}
    if live.is_live(source):
        return live.open_live(source, fps=fps, controls=controls, timeout=timeout, queue=queue)
    if controls:
        raise SourceError(f"source {source!r}: camera controls ({', '.join(controls)}) apply to a device only")
    if isinstance(source, Capture):
        return _capture_source(source, fps, options)
    if isinstance(source, (str, Path)):
        return _file_source(Path(source), fps, options)
    if isinstance(source, Iterable):
        return _iterable_source(source, fps, options)
    raise SourceError(
        f"source must be a path, a URL, a device, a Capture or an iterable of frames, got {type(source).__name__}"
    )


def _times(count: int, fps, times) -> np.ndarray:
    return np.arange(count) / float(fps) if fps else np.asarray(times, float)


def _capture_source(capture: Capture, fps, options) -> Source:
    times = _times(capture.frames.shape[0], fps, capture.times)
    info = _held_info("capture", "capture", fps, times, capture.frames.shape[0], capture)
    return Source(info, lambda: zip(times, capture.frames), **options)


def _held_info(name: str, kind: str, fps, times: np.ndarray, count: int, held: Capture | NpzHeader) -> SourceInfo:
    """The SourceInfo of `count` frames at `times` whose camera, chip rate, key frame, region,
    truth and luminaire are those `held` (a capture in memory or a capture file's header) carries."""
    return SourceInfo(
        name,
        kind,
        fps=fps or _rate(times),
        count=count,
        camera=held.camera,
        chip_rate=held.chip_rate,
        key_frame=held.key_frame,
        roi_origin=held.roi_origin,
        truth=held.truth,
        luminaire=held.luminaire,
    )


def _iterable_source(frames: Iterable, fps, options) -> Source:
    def reader():
        for index, item in enumerate(frames):
            if isinstance(item, tuple) and len(item) == 2:
                yield float(item[0]), np.asarray(item[1])
            elif fps:
                yield index / float(fps), np.asarray(item)
            else:
                raise SourceError("source of images without times: pass fps (or give (time, image) pairs)")

    return Source(SourceInfo("frames", "frames", fps=fps), reader, **options)


def _rate(times: np.ndarray) -> float | None:
    return float(1.0 / np.median(np.diff(times))) if times.size > 1 else None


def _file_source(path: Path, fps, options) -> Source:
    from .captures import VIDEO_SUFFIXES, _folder_images, _read_sidecar, read_image, sidecar_info
    from .video import video_count, video_frames, video_rate

    if not path.exists():
        raise SourceError(f"source {str(path)!r} does not exist")
    if path.suffix.lower() == ".npz":
        head = read_npz_header(path)
        times = _times(head.count, fps, head.times)
        info = _held_info(str(path), "npz", fps, times, head.count, head)
        return Source(info, lambda: zip(times, iter_npz_frames(path)), **options)
    meta = _read_sidecar(path)
    camera, chip_rate, key_frame, origin = sidecar_info(path, meta)
    if path.is_dir():
        files = _folder_images(path)
        times = _sidecar_times(path, len(files), fps, meta.get("times"), None)
        info = SourceInfo(
            str(path), "folder", False, fps or _rate(times), len(files), camera, chip_rate, key_frame, origin
        )
        return Source(info, lambda: zip(times, map(read_image, files)), **options)
    if path.suffix.lower() not in VIDEO_SUFFIXES:
        raise SourceError(f"source {str(path)!r}: expected an .npz, a folder of images, a video or a device or URL")
    rate, count = video_rate(path) or 0.0, video_count(path)
    listed = meta.get("times")

    def reader():
        for index, image in enumerate(video_frames(path)):
            yield _video_time(path, index, fps, listed, rate), image

    known = fps or (_rate(np.asarray(listed, float)) if listed is not None else rate if rate > 0 else None)
    # A sidecar's times count the frames written; a container's count is a hint (.mkv keeps none).
    count = len(listed) if listed is not None else count
    info = SourceInfo(str(path), "video", False, known, count or None, camera, chip_rate, key_frame, origin)
    return Source(info, reader, **options)


def _sidecar_times(path: Path, count: int, fps, listed, rate) -> np.ndarray:
    if fps:
        return np.arange(count) / float(fps)
    if listed is not None:
        times = np.asarray(listed, float)
        if times.size != count:
            raise SourceError(f"source {str(path)!r}: its sidecar lists {times.size} frame times for {count} frames")
        return times
    if rate:
        return np.arange(count) / float(rate)
    raise SourceError(f"source {str(path)!r} comes with no frame rate (no sidecar beside it): pass fps")


def _video_time(path: Path, index: int, fps, listed, rate) -> float:
    """The capture time of a video's frame `index`: fps's, the sidecar's, else the video's rate."""
    if fps:
        return index / float(fps)
    if listed is not None:
        if index >= len(listed):
            raise SourceError(f"source {str(path)!r} holds more frames than the {len(listed)} its sidecar times")
        return float(listed[index])
    if rate > 0:
        return index / float(rate)
    raise SourceError(f"source {str(path)!r} comes with no frame rate (no sidecar beside it): pass fps")
