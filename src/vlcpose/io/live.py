"""Live sources: a V4L2 camera (`/dev/video0`, or its index) and a network stream (RTSP, HTTP,
...), both through OpenCV (its V4L2 backend; its FFmpeg backend for URLs).

A live frame's capture time is the backend's timestamp when it gives one (a V4L2 buffer's, a
stream's presentation time), else its arrival, both counted from the first frame. The camera
controls that VLC needs (a short exposure for the LED's chips, the gain that keeps the panel
below saturation, the frame rate, a region of interest as a frame size) are asked for where the
backend takes them and always read back: `SourceInfo.controls` holds what the camera runs at,
which may differ from what was asked (a driver rounds or ignores some).
"""

from __future__ import annotations

import re
import time
from pathlib import Path

from ..errors import SourceError
from .sources import QUEUE, TIMEOUT, Source, SourceInfo

_URL = re.compile(r"^[a-z][a-z0-9+.-]*://", re.IGNORECASE)
_DEVICE = re.compile(r"^/dev/video\d+$")

# Controls a device may be given, with OpenCV's property for each (looked up when used).
CONTROLS = {
    "exposure": "CAP_PROP_EXPOSURE",
    "gain": "CAP_PROP_GAIN",
    "fps": "CAP_PROP_FPS",
    "width": "CAP_PROP_FRAME_WIDTH",
    "height": "CAP_PROP_FRAME_HEIGHT",
}


def is_live(source) -> bool:
    """Whether `source` names a live source: a URL, a V4L2 device path, or a device index."""
    if isinstance(source, bool):
        return False
    if isinstance(source, int):
        return True
    if isinstance(source, Path):
        source = str(source)
    return isinstance(source, str) and bool(_URL.match(source) or _DEVICE.match(source) or source.isdigit())


def open_live(source, *, fps=None, controls=None, timeout=TIMEOUT, queue=QUEUE) -> Source:
    """The `Source` of a device or a URL (`is_live`). controls: {name: value} of `CONTROLS` for a
    device (a URL takes none); fps: the frame rate to ask a device for (as controls' fps)."""
    import cv2

    controls = dict(controls or {})
    unknown = sorted(set(controls) - set(CONTROLS))
    if unknown:
        raise SourceError(f"source {source!r}: unknown camera controls {unknown}; known: {sorted(CONTROLS)}")
    if fps:
        controls.setdefault("fps", fps)
    url = isinstance(source, str) and bool(_URL.match(source))
    name = str(source)
    if url:
        if controls:
            raise SourceError(f"source {name!r}: a network stream takes no camera controls ({', '.join(controls)})")
        milliseconds = int(1000 * timeout)
        params = [cv2.CAP_PROP_OPEN_TIMEOUT_MSEC, milliseconds, cv2.CAP_PROP_READ_TIMEOUT_MSEC, milliseconds]
        video = cv2.VideoCapture(source, cv2.CAP_FFMPEG, params)
    else:
        index = int(source) if not isinstance(source, str) or source.isdigit() else int(source[len("/dev/video") :])
        if isinstance(source, str) and not source.isdigit() and not Path(source).exists():
            raise SourceError(f"source {name!r}: no such device")
        video = cv2.VideoCapture(index, cv2.CAP_V4L2)
    if not video.isOpened():
        raise SourceError(f"source {name!r} cannot be opened (no such device or stream, or not a video)")
    read_back = _apply(video, controls)
    rate = video.get(cv2.CAP_PROP_FPS)
    # A device's driver drops frames its reader leaves (so do we: `live`); a stream over TCP waits
    # for its reader, and one that loses frames (RTSP over UDP) shows it as gaps in its times.
    info = SourceInfo(
        name, "url" if url else "device", live=not url, fps=rate if rate > 0 else None, controls=read_back
    )
    return Source(info, lambda: _frames(video), timeout=timeout, queue=queue)


def _apply(video, controls: dict) -> dict:
    """Sets `controls` on an open capture and reads every control back: {name: value}."""
    import cv2

    if "exposure" in controls:
        # V4L2's manual exposure: auto-exposure "1" (manual mode) first, or the driver ignores it.
        video.set(cv2.CAP_PROP_AUTO_EXPOSURE, 1)
    for name, value in controls.items():
        video.set(getattr(cv2, CONTROLS[name]), float(value))
    # A backend answers -1 (or 0) for a control it does not have.
    values = {name: video.get(getattr(cv2, prop)) for name, prop in CONTROLS.items()}
    return {name: value for name, value in values.items() if value > 0}


def _frames(video):
    """(capture time, grey image) pairs of an open capture until it ends."""
    import cv2

    rate = video.get(cv2.CAP_PROP_FPS)
    # Timestamps kept to the millisecond (Matroska's, most backends') cannot tell apart frames
    # under 2 ms apart: such a stream is timed by its rate, frame k at k / rate.
    counted = rate >= 500.0
    first_stamp = first_arrival = last = None
    index = 0
    try:
        while True:
            ok, image = video.read()
            arrival = time.monotonic()
            if not ok:
                return
            stamp = video.get(cv2.CAP_PROP_POS_MSEC) / 1000.0
            if first_arrival is None:
                first_stamp, first_arrival = stamp, arrival
            if counted:
                seconds = index / rate
            else:
                # A backend without timestamps gives 0 (or stands still): the arrival is the time then.
                seconds = stamp - first_stamp if stamp > first_stamp else arrival - first_arrival
                if last is not None and seconds <= last:
                    seconds = last + (1.0 / rate if rate > 0 else 1e-6)
            if image.ndim == 3:
                image = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
            last, index = seconds, index + 1
            yield seconds, image
    finally:
        video.release()
