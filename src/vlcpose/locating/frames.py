"""End to end: a capture's frames in, its luminaires found and decoded, poses out (Section VI-C):
the capture's frames fed to a `Locator` (one luminaire is a site of one), its results collected
from the first decode on."""

from __future__ import annotations

import numpy as np

from ..errors import CaptureError, DetectionError
from ..model.camera import Camera
from ..model.capture import Capture, require
from ..model.site import Site
from ..vlc import FRAME_CHIPS
from .located import FramePose, Located
from .locator import WINDOW, Locator


def locate(
    capture: Capture,
    camera: Camera | None = None,
    site: Site | None = None,
    method: str = "ml",
    chip_rate: float | None = None,
    mode: str | None = None,
    window: int = WINDOW,
    progress=None,
    **options,
) -> Located:
    """Poses from a capture of one luminaire or of several (`Locator`, module docstring there).

    Parameters
    ----------
    capture : Capture
        Full frames, or a region of interest with its key frame.
    camera : Camera, optional
        The capture's own by default.
    site : Site, optional
        The decoded ids are checked against it (and its vertices and kinds used).
    method : str
        `vlcpose.solve`'s method for a frame with one luminaire in view ("ml").
    chip_rate : float, optional
        The transmitters' chips per second; the capture's own by default.
    mode : {"leds", "panel", None}
        Only luminaires of this kind (None: both).
    window : int
        Frames per geometry window of a full-frame capture (the camera is taken to move little
        within one), at least 8.
    progress : callable, optional
        Called as progress(done, total) while frames are processed.
    **options
        To `Locator` (sigma_px, points_noise, geometry) and `vlcpose.solve`.

    Returns
    -------
    Located
        The frames from the first decode on (M of them): `frame_indices` (M,), `result` (batch
        PoseResult of M), `status` (M,), ...

    Raises
    ------
    DetectionError
        No luminaire in any frame.
    CaptureError
        No luminaire's VLC frame decoded.

    Examples
    --------
    >>> import numpy as np, vlcpose
    >>> from vlcpose.sim import look_at
    >>> from vlcpose.sim.render import render
    >>> camera = vlcpose.Camera(300.0, 300.0, 79.5, 59.5, 160, 120)
    >>> luminaire = vlcpose.Luminaire.rectangle(0.5, 0.4, (2.5, 2.5, 3.0))
    >>> position = np.array([[2.55, 2.46, 1.0]])
    >>> pose = vlcpose.Pose(look_at(position, luminaire.center[None], np.array([0.3])), position)
    >>> times = np.arange(2100) / 500.0  # 4.2 s: two VLC frames of 412 chips at 200 chips/s
    >>> chips = vlcpose.vlc.encode(luminaire, 5)
    >>> capture = render(camera, luminaire, pose, times, chips, 200.0, seed=2)
    >>> located = vlcpose.locate(capture, sigma_px=0.1)
    >>> located.luminaire_id, located.mode, located.result.pose.position.shape == (len(located), 3)
    (5, 'leds', True)
    >>> bool(located.ok.mean() > 0.9), bool(np.linalg.norm(located.result.pose.position[-1] - position[0]) < 0.02)
    (True, True)
    """
    if not isinstance(capture, Capture):
        raise CaptureError(f"capture must be a vlcpose Capture, got {type(capture).__name__}")
    camera = camera or capture.camera
    chip_rate = chip_rate or capture.chip_rate
    require(camera=camera, chip_rate=chip_rate)
    assert camera is not None and chip_rate is not None  # else `require` raised
    roi = capture.key_frame is not None
    locator = Locator(
        camera,
        site,
        chip_rate=chip_rate,
        method=method,
        window=window,
        roi_origin=capture.roi_origin if roi else (0, 0),
        key_frame=capture.key_frame,
        mode=mode,
        **options,
    )
    frames, times = capture.frames, capture.times
    count = frames.shape[0]
    results = []
    for k in range(count):
        results += locator.push(k, times[k], frames[k])
        if progress and ((k + 1) % locator.window == 0 or k + 1 == count):
            progress(k + 1, count)
    results += locator.finish()
    return collected(locator, results, roi)


def collected(locator: Locator, results: list[FramePose], roi: bool) -> Located:
    """The `Located` of a whole capture from its `locator` and every frame's result in frame order
    (`Locator.push`/`finish`, or a `vlcpose.stream` run to its end); roi: a region-of-interest
    capture's (one window: its key frame's). Returns the frames from the first decode on
    (`locate`'s Returns). DetectionError: no luminaire in any frame; CaptureError: none decoded.
    Only poses are held: a capture of any length read frame by frame is located in the memory
    of its window (`vlcpose locate --track`)."""
    count = len(results)
    if not locator.tracks:
        raise DetectionError(f"capture: no luminaire found in any of its {count} frames")
    decoded = [t.decoded_at for t in locator.tracks if np.isfinite(t.decoded_at)]
    if not decoded:
        period = FRAME_CHIPS / locator.chip_rate
        span = results[-1].time - results[0].time
        raise CaptureError(
            f"capture: no VLC frame decoded from its {len(locator.tracks)} luminaire(s) tracked in its {count}"
            f" frames ({span:.2f} s of frames): at {locator.chip_rate:g} chips/s a VLC frame takes"
            f" {period:.2f} s, and a capture holds a whole one ({FRAME_CHIPS} chips) of a transmitter in view"
            f" wherever it starts only if it lasts {2 * period:.2f} s"
        )
    chosen = [r for r in results if r.time >= min(decoded)] or results[-1:]
    return locator.located(chosen, frame_count=count, window=count if roi else None)
