"""End to end with several luminaires in view: every luminaire found, tracked, decoded on its own,
and one pose per frame from the corners of all those decoded (`locate_site`).

Geometry: in each window of `window` frames (or on the key frame of a region-of-interest
capture, whose camera is taken to be still) every luminaire is detected on the window's brightest
image (`vision.luminaires.detect_luminaires`: a panel's corners from edge lines, also for a panel
cut by the image border; a four-LED array's from its four LEDs, grouped). Below, "panel" stands
for either kind: an array is tracked, numbered and decoded as a panel is. Panels are tracked from
window to window by their region's centre; a panel lost for a window ends its track (one that
comes back starts a new track, decoded anew).

The transmitter of a panel is the corner whose light changes most within a window (its LED at
P1 is keyed on and off; the other corners are steady up to noise): the corners of each window
are relabelled to start there, or, in a window where it does not stand out (out of view, or
steady for a moment), to the cyclic shift that best matches the track's previous window. The
transmitter's light per frame, over the track's frames, is decoded by `vlc.decode`, each track
on its own, so that streams overlapping in time do not meet. P2 follows P1 in the image's cyclic
order in the direction a camera below the luminaire (on its lit side) sees P1 -> P2 -> P3 turn.

Each frame's pose is `solve_points` on the corners of every track in view whose first VLC frame
has been received by that frame's time (its last chip seen, at the slowest clock the receiver
admits): the first fix waits for the first decode only, and each later decode adds its corners.
With a site, a decoded id must be the site's and its broadcast vertices must agree with the
site's (then the site's exact ones are used) and it must have been detected as the kind the
site gives it (panel or LED array), else that luminaire is left out with a status.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..association.order import p_order
from ..association.panels import (
    DISAGREES,
    IDENTIFIED,
    NOT_IN_SITE,
    USED,
    decode_track,
    identify,
    identify_by_site,
    track_panels,
)
from ..errors import CaptureArgumentError, CaptureError
from ..estimation.result import PoseResult
from ..estimation.solving_points import solve_points
from ..model.camera import Camera
from ..model.capture import Capture, require
from ..model.site import Site
from ..status import Status
from ..vision.luminaires import detect_luminaires
from ..vlc import FRAME_CHIPS
from .frames import WINDOW

# A frame's status when no solve was made (`CeilingLocated.status`); else the pose's.
NO_LUMINAIRE, UNKNOWN_LUMINAIRE = Status.NO_LUMINAIRE, Status.UNKNOWN_LUMINAIRE


@dataclass(frozen=True, eq=False)
class CeilingLocated:
    """Poses of the frames from the first decode on.

    frame_indices (M,), times (M,); result: the batch PoseResult (M) of `solve_points` (a NaN
    pose where no luminaire was usable); used: per frame the tuple of luminaire ids whose corners
    it was solved from; status (M,): the pose's status, or NO_LUMINAIRE / UNKNOWN_LUMINAIRE where
    no decoded luminaire (or only ones the site does not know) was in view; luminaires: {id:
    Luminaire} used; tracks: every `TrackReport`; window: frames per geometry window (the whole
    capture for a region of interest)."""

    frame_indices: np.ndarray
    times: np.ndarray
    result: PoseResult
    used: list
    status: np.ndarray
    luminaires: dict
    tracks: list
    window: int

    @property
    def ok(self) -> np.ndarray:
        return self.status == "ok"

    @property
    def measured(self) -> np.ndarray:
        """(M,) bool: the frames whose pose is a measurement (`vlcpose.track(..., measured=)`): the
        first of each window with its set of luminaires. The other frames of that window are
        solved from the same corners again, and repeat its pose."""
        keys = list(zip((self.frame_indices // self.window).tolist(), map(tuple, self.used)))
        return np.array([k == 0 or keys[k] != keys[k - 1] for k in range(len(keys))], dtype=bool)


def locate_site(
    capture: Capture,
    camera: Camera | None = None,
    site: Site | None = None,
    chip_rate: float | None = None,
    window: int = WINDOW,
    sigma_px: float = 0.1,
    progress=None,
) -> CeilingLocated:
    """Poses from a capture of several luminaires (panels and four-LED arrays): see the module
    docstring. camera and chip_rate default to the capture's; site: a `vlcpose.Site` the decoded
    ids are checked against (and whose vertices and kinds are then used); window: frames per
    geometry window of a full-frame capture; sigma_px: the corners' noise for `solve_points`."""
    if not isinstance(capture, Capture):
        raise CaptureError(f"capture must be a vlcpose Capture, got {type(capture).__name__}")
    if site is not None and not isinstance(site, Site):
        raise CaptureArgumentError("{site} must be a vlcpose.Site, got {kind}", kind=type(site).__name__)
    camera = camera or capture.camera
    chip_rate = chip_rate or capture.chip_rate
    require(camera=camera, chip_rate=chip_rate)
    if not (isinstance(window, int | np.integer) and window >= 8):
        raise CaptureArgumentError("{window} must be an integer of at least 8 frames, got {given!r}", given=window)
    frames, times = capture.frames, capture.times
    roi = capture.key_frame is not None
    origin = tuple(capture.roi_origin) if roi else (0, 0)
    count = frames.shape[0]
    starts = [0] if roi else list(range(0, count, window))
    window_frames = [np.arange(count)] if roi else [np.arange(s, min(s + window, count)) for s in starts]
    windows_panels = []
    for span in window_frames:
        image = capture.key_frame if roi else frames[span[0] : span[-1] + 1].max(axis=0)
        windows_panels.append(detect_luminaires(image))
        if progress:
            progress(int(span[-1]) + 1, count)
    tracks = track_panels(windows_panels, window_frames, frames, origin)
    for track in tracks:
        decode_track(track, frames, times, window_frames, origin, chip_rate)
        identify(track, site)
    return _solve(tracks, window_frames, times, camera, sigma_px, window if not roi else count, site)


def _solve(tracks, window_frames, times, camera, sigma_px, window, site=None) -> CeilingLocated:
    frame_window = np.empty(times.size, int)
    for w, span in enumerate(window_frames):
        frame_window[span] = w
    decoded = [t.decoded_at for t in tracks if np.isfinite(t.decoded_at)]
    if not decoded:
        raise CaptureError(
            f"capture: no luminaire's VLC frame decoded in its {times.size} frames"
            f" ({len(tracks)} luminaire(s) tracked): a capture must hold a whole VLC frame"
            f" ({FRAME_CHIPS} chips) of a transmitter in view"
        )
    chosen = np.flatnonzero(times >= min(decoded))
    position_sigma = 0.0 if site is None else site.position_sigma
    result, used, unknown, luminaires = _solve_frames(
        tracks, chosen, frame_window, times, camera, sigma_px, position_sigma
    )
    # A second pass names, through the first pass's poses, the panels whose transmitter never
    # decoded, and adds their corners.
    if site is not None and identify_by_site(tracks, site, chosen, result, used, frame_window, times, camera):
        result, used, unknown, luminaires = _solve_frames(
            tracks, chosen, frame_window, times, camera, sigma_px, position_sigma
        )
    status = np.array(result.status, dtype=object)
    empty = np.array([not u for u in used])
    status[empty] = np.where(unknown[empty], UNKNOWN_LUMINAIRE, NO_LUMINAIRE)
    return CeilingLocated(
        chosen, times[chosen], result, [tuple(sorted(u)) for u in used], status.astype(str), luminaires, tracks, window
    )


def _solve_frames(tracks, chosen, frame_window, times, camera, sigma_px, position_sigma):
    """solve_points on every chosen frame from the corners of the usable tracks in view then,
    the vertices known to the site's position_sigma (m): (result, used ids per frame, whether an
    unknown luminaire was in view, {id: Luminaire})."""
    usable = [t for t in tracks if t.status in (USED, IDENTIFIED)]
    luminaires = {}
    for t in usable:
        luminaires.setdefault(t.luminaire_id, t.luminaire)
    ids = sorted(luminaires)
    world = np.concatenate([luminaires[i].vertices_world for i in ids]) if ids else np.zeros((3, 3))
    points = np.full((chosen.size, max(4 * len(ids), 3), 2), np.nan)
    used = [[] for _ in chosen]
    unknown = np.zeros(chosen.size, bool)
    for t in tracks:
        if not np.isfinite(t.decoded_at):
            continue
        slots = dict(zip(t.windows, t.corners))
        for m, f in enumerate(chosen):
            corners = slots.get(frame_window[f])
            if corners is None or times[f] < t.decoded_at:
                continue
            if t.status not in (USED, IDENTIFIED):
                unknown[m] |= t.status in (NOT_IN_SITE, DISAGREES)
                continue
            if t.luminaire_id in used[m]:
                continue
            k = ids.index(t.luminaire_id)
            points[m, 4 * k : 4 * k + 4] = corners[p_order(t.luminaire)]
            used[m].append(t.luminaire_id)
    world_sigma = position_sigma if position_sigma > 0 else None
    return (
        solve_points(points, camera, world, sigma_px=sigma_px, world_sigma_m=world_sigma),
        used,
        unknown,
        luminaires,
    )
