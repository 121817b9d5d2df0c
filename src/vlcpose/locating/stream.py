"""Poses as frames arrive: a source of frames (`io.sources`: a file read as it plays, a camera, a
URL, a `Capture`, any iterable of frames) fed to the one `Locator`, one result per frame.

The source is read on its own threads (inflating, decoding) while this one locates and the
locator's worker detects, so that they share the cores; between them at most the source's queue
of frames waits, and the locator holds two windows' images at most: memory does not grow with
the stream's length. With geometry "previous" a frame's pose is made the moment it arrives, from
the latest window's corners (a live camera's latency: for a live source the windows are detected
on the worker meanwhile, `Locator`'s detect_ahead); with "own-window" (the default for files) a
window's frames come when the window after it completes, as `locate` makes them.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass
from functools import cached_property

from ..errors import CaptureError
from ..io.sources import QUEUE, TIMEOUT, Source, open_source
from ..model.capture import require
from ..model.site import Site
from .located import FramePose, Located
from .locator import WINDOW, Locator


@dataclass(frozen=True, eq=False)
class Streamed:
    """One frame's outcome as the stream hands it out: frame, its `FramePose`; arrival, when the
    source handed the frame over, and solved, when its result was made (both `time.monotonic()`
    seconds); decoded: a luminaire had been decoded by the frame's time (the frames `locate`
    returns); located: the frame's `Located` (M = 1), made when first asked for (a stream of
    thousands of frames a second need not build one per frame)."""

    frame: FramePose
    arrival: float
    solved: float
    decoded: bool
    locator: Locator

    @cached_property
    def located(self) -> Located:
        return self.locator.located([self.frame])

    @property
    def latency(self) -> float:
        """Seconds from the frame's arrival to its result."""
        return self.solved - self.arrival


class Stream:
    """The frames of `source` located one by one (`stream`'s arguments); iterate it once for a
    `Streamed` per frame, in frame order. source: the open `io.sources.Source` (its counts:
    delivered, dropped, status); locator: the `Locator`; frames: results handed out so far."""

    def __init__(
        self,
        source,
        camera=None,
        site: Site | None = None,
        *,
        chip_rate: float | None = None,
        method: str = "ml",
        window: int = WINDOW,
        fps: float | None = None,
        realtime: bool = False,
        timeout: float = TIMEOUT,
        queue: int = QUEUE,
        geometry: str = "own-window",
        mode: str | None = None,
        **options,
    ):
        self.source: Source = open_source(source, fps=fps, realtime=realtime, timeout=timeout, queue=queue)
        info = self.source.info
        camera = camera or info.camera
        chip_rate = chip_rate or info.chip_rate
        require(camera=camera, chip_rate=chip_rate)
        # A live source's frames answered at arrival do not wait for a window's detection.
        options.setdefault("detect_ahead", True if self.source.live and geometry == "previous" else None)
        self.locator = Locator(
            camera,
            site,
            chip_rate=float(chip_rate or 0),
            method=method,
            window=window,
            roi_origin=info.roi_origin or (0, 0),
            key_frame=info.key_frame,
            geometry=geometry,
            mode=mode,
            **options,
        )
        self.frames = 0

    def __iter__(self) -> Iterator[Streamed]:
        arrivals: dict[int, float] = {}
        try:
            for frame in self.source:
                arrivals[frame.index] = frame.arrival
                yield from self._handed(self.locator.push(frame.index, frame.time, frame.image), arrivals)
            yield from self._handed(self.locator.finish(), arrivals)
        finally:
            self.source.close()

    def _handed(self, results: list[FramePose], arrivals: dict) -> Iterator[Streamed]:
        decoded = min((t.decoded_at for t in self.locator.tracks), default=float("inf"))
        for result in results:
            solved = time.monotonic()
            arrival = arrivals.pop(result.index, solved)
            self.frames += 1
            yield Streamed(result, arrival, solved, result.time >= decoded, self.locator)

    def __enter__(self) -> Stream:
        return self

    def __exit__(self, *exc) -> None:
        self.source.close()


def stream(source, camera=None, site: Site | None = None, **options) -> Iterator[Located]:
    """Poses of `source`'s frames as they arrive: one `Located` (M = 1) per frame, in frame order.

    Parameters
    ----------
    source : str, Path, int, Capture, Source or iterable
        A capture file (.npz, a video, a folder of images: read frame by frame), a V4L2 device
        ("/dev/video0" or its index), a URL (rtsp://, http://), a `Capture`, or an iterable of
        (time, image) pairs or of images (then give fps).
    camera : Camera, optional
        The source's own (a capture's, its sidecar's) by default.
    site : Site, optional
        The decoded ids are checked against it (`Locator`).
    **options
        chip_rate (the source's own by default), method, window, mode, geometry ("own-window":
        a window's frames when it completes, as `locate`; "previous": each frame as it arrives,
        from the latest window's corners), sigma_px, points_noise and `vlcpose.solve`'s options (`Locator`);
        fps, realtime (play a file at its own frame rate), timeout (s without a frame before
        `SourceTimeoutError`), queue (frames that may wait) for the source
        (`io.sources.open_source`).

    Yields
    ------
    Located
        One frame's: frame_indices (1,), times (1,), result (PoseResult of 1), status (1,):
        the pose's, or why there is none yet ("not-decoded" before a luminaire is decoded,
        "no-luminaire").

    Raises
    ------
    CaptureArgumentError
        Neither the source nor the caller gives the camera or the chip rate.
    SourceError, SourceTimeoutError
        The source cannot be read, or stalls (named).

    Examples
    --------
    >>> import numpy as np, vlcpose
    >>> from vlcpose.sim import look_at
    >>> from vlcpose.sim.render import render
    >>> camera = vlcpose.Camera(300.0, 300.0, 79.5, 59.5, 160, 120)
    >>> luminaire = vlcpose.Luminaire.rectangle(0.5, 0.4, (2.5, 2.5, 3.0))
    >>> position = np.array([[2.55, 2.46, 1.0]])
    >>> pose = vlcpose.Pose(look_at(position, luminaire.center[None], np.array([0.3])), position)
    >>> chips = vlcpose.vlc.encode(luminaire, 5)
    >>> capture = render(camera, luminaire, pose, np.arange(2100) / 500.0, chips, 200.0, seed=2)
    >>> poses = list(vlcpose.stream(capture, sigma_px=0.1))
    >>> len(poses), str(poses[0].status[0]), str(poses[-1].status[0])
    (2100, 'not-decoded', 'ok')
    >>> bool(np.linalg.norm(poses[-1].result.pose.position[0] - position[0]) < 0.015)
    True
    """
    if source is None:
        raise CaptureError("source must be a path, a URL, a device, a Capture or an iterable of frames, got None")
    with Stream(source, camera, site, **options) as run:
        for streamed in run:
            yield streamed.located
