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

from dataclasses import dataclass, field

import numpy as np

from ..model.camera import Camera
from ..model.capture import Capture, CaptureArgumentError, CaptureError, require
from ..model.luminaire import Luminaire
from ..model.site import Site
from ..estimation.solving import PoseResult, solve_points
from ..vision.luminaires import Panel, detect_luminaires
from ..vlc import FRAME_CHIPS, decode
from ..vlc.receiver import MAX_CLOCK_ERROR

WINDOW = 16
_SIGNAL_RADIUS = 3  # pixels either side of the transmitter summed into its brightness
_STANDS_OUT = 3.0  # how many times the next corner's change the transmitter's must be
_GATE = 0.5  # a panel continues a track if its centre moved less than this times the track's size
# An undecoded panel is the site's luminaire whose projection (through the pose from the others)
# its corners meet within this many pixels, if no other luminaire or numbering comes within
# _MATCH_APART times as far.
_MATCH_PX = 3.0
_MATCH_APART = 3.0

# A luminaire's status (`TrackReport.status`).
USED = "used"
NOT_DECODED = "not-decoded"
NOT_IN_SITE = "not-in-site"
DISAGREES = "disagrees-with-site"
CONFLICTING = "conflicting-frames"
IDENTIFIED = "identified-by-site"
# A frame's status when no solve was made (`CeilingLocated.status`); else the pose's.
NO_LUMINAIRE = "no-luminaire"
UNKNOWN_LUMINAIRE = "unknown-luminaire"


@dataclass(eq=False)
class TrackReport:
    """One tracked panel: windows (indices) it was seen in with its corners (4, 2) in each, slot 0
    the transmitter, in the image's counter-clockwise order; centre and size (pixels) where last
    seen; its id and luminaire once decoded, packets decoded, decoded_at (s, when its first frame
    was received, or identified by the site; NaN if never) and status (USED, IDENTIFIED,
    NOT_DECODED, NOT_IN_SITE, DISAGREES, CONFLICTING)."""

    windows: list = field(default_factory=list)
    corners: list = field(default_factory=list)
    centre: np.ndarray | None = None
    size: float = 0.0
    luminaire_id: int | None = None
    luminaire: Luminaire | None = None
    packets: list = field(default_factory=list)
    decoded_at: float = np.nan
    status: str = NOT_DECODED
    seen: list = field(default_factory=list)  # (window, corners counter-clockwise) of every window
    last_seen: int = -2
    kind: str = "panel"  # as detected: "panel" or "leds" (a four-LED array)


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


def _spread(frames: np.ndarray, corner, origin) -> float:
    """How much the light around `corner` (u, v) full-frame pixels changes over `frames`."""
    r, c = int(round(corner[1])) - origin[0], int(round(corner[0])) - origin[1]
    rows, cols = frames.shape[1:]
    if not (_SIGNAL_RADIUS <= r < rows - _SIGNAL_RADIUS and _SIGNAL_RADIUS <= c < cols - _SIGNAL_RADIUS):
        return np.nan
    patch = frames[:, r - _SIGNAL_RADIUS: r + _SIGNAL_RADIUS + 1, c - _SIGNAL_RADIUS: c + _SIGNAL_RADIUS + 1]
    total = patch.reshape(frames.shape[0], -1).sum(axis=1, dtype=np.float64)
    return float(total.max() - total.min())


def _transmitter(frames, panel: Panel, origin) -> int:
    """The corner of `panel` whose light changes most over `frames`, if it stands out; else -1."""
    spread = np.array([_spread(frames, c, origin) if np.isfinite(c[0]) else np.nan for c in panel.corners])
    if np.isnan(spread).all():
        return -1
    order = np.argsort(np.where(np.isnan(spread), -np.inf, spread))[::-1]
    best, runner = spread[order[0]], spread[order[1]]
    # The panel's steady light at its centre sets the floor: noise alone changes that much, so a
    # panel with a single corner in view cannot make it stand out by itself.
    floor = _spread(frames, panel.centre, origin)
    others = max(runner if np.isfinite(runner) else 0.0, floor if np.isfinite(floor) else 0.0, 1.0)
    return int(order[0]) if best > _STANDS_OUT * others else -1


def _oriented(panel: Panel) -> np.ndarray:
    """The panel's corners turned, if need be, to run counter-clockwise in (u, v) (positive
    shoelace area): one orientation for every window, whatever order the outline gave."""
    # The turn of each pair of known corners that are neighbours on the panel (slots k, k + 1,
    # the last and the first included) about the region's centre: with four corners their sum is
    # twice the shoelace area; with some unknown, the pairs that remain still tell the turn.
    around = panel.corners - panel.centre
    following = np.roll(around, -1, axis=0)
    turn = np.nansum(around[:, 0] * following[:, 1] - around[:, 1] * following[:, 0])
    return panel.corners if turn >= 0 else panel.corners[::-1]


def _shift_to(previous: np.ndarray, current: np.ndarray) -> int:
    """The cyclic shift s for which np.roll(current, -s) best matches `previous` (4, 2), or -1
    when no shift leaves a corner known in both."""
    best, shift = np.inf, -1
    for s in range(4):
        d = np.linalg.norm(np.roll(current, -s, axis=0) - previous, axis=1)
        if np.isfinite(d).any() and np.nanmean(d) < best:
            best, shift = float(np.nanmean(d)), s
    return shift


def _track(windows_panels, window_frames, frames, origin) -> list[TrackReport]:
    """Tracks of panels over windows, each window's corners relabelled with slot 0 the transmitter."""
    tracks: list[TrackReport] = []
    for w, panels in enumerate(windows_panels):
        live = [t for t in tracks if t.last_seen == w - 1]
        pairs = sorted(((np.linalg.norm(p.centre - t.centre), i, j) for i, p in enumerate(panels)
                        for j, t in enumerate(live)), key=lambda x: x[0])
        assigned, taken = {}, set()
        for distance, i, j in pairs:
            if i in assigned or j in taken or distance > _GATE * live[j].size:
                continue
            assigned[i] = live[j]
            taken.add(j)
        for i, panel in enumerate(panels):
            track = assigned.get(i)
            if track is None:
                track = TrackReport()
                tracks.append(track)
            corners = _oriented(panel)
            span = window_frames[w]
            # A window's frames are consecutive: a slice is a view, where an index array would
            # copy the window's full frames once a panel.
            t = _transmitter(frames[span[0]: span[-1] + 1], Panel(corners, panel.recovered, panel.centre, panel.area,
                                                              panel.box, panel.kind), origin)
            if t >= 0:
                labelled = np.roll(corners, -t, axis=0)
            elif track.corners:
                s = _shift_to(track.corners[-1], corners)
                labelled = None if s < 0 else np.roll(corners, -s, axis=0)
            else:
                labelled = None
            track.centre, track.size, track.last_seen = panel.centre, float(np.sqrt(panel.area)), w
            track.kind = panel.kind
            track.seen.append((w, corners))
            if labelled is None:
                # Its corners cannot be numbered from its transmitter in this window: it is
                # tracked, and used only if the site identifies it.
                continue
            track.windows.append(w)
            track.corners.append(labelled)
    return tracks


def _decode_track(track: TrackReport, frames, times, window_frames, origin, chip_rate) -> None:
    """The transmitter's light in each of the track's frames, decoded into its packets."""
    samples, stamps = [], []
    rows, cols = frames.shape[1:]
    for w, corners in zip(track.windows, track.corners):
        u, v = corners[0]
        if not np.isfinite(u):
            continue
        r, c = int(round(v)) - origin[0], int(round(u)) - origin[1]
        if not (_SIGNAL_RADIUS <= r < rows - _SIGNAL_RADIUS and _SIGNAL_RADIUS <= c < cols - _SIGNAL_RADIUS):
            continue
        span = window_frames[w]
        patch = frames[span[0]: span[-1] + 1, r - _SIGNAL_RADIUS: r + _SIGNAL_RADIUS + 1, c - _SIGNAL_RADIUS: c + _SIGNAL_RADIUS + 1]
        samples.append(patch.reshape(patch.shape[0], -1).sum(axis=1, dtype=np.float64))
        stamps.append(times[span])
    if not samples:
        return
    track.packets = decode(np.concatenate(samples), np.concatenate(stamps), chip_rate)
    if track.packets:
        # The first frame is received when its last chip has been, at the slowest clock admitted.
        track.decoded_at = track.packets[0].time + FRAME_CHIPS / (chip_rate * (1 - MAX_CLOCK_ERROR))


def _identify(track: TrackReport, site: Site | None) -> None:
    """The track's id and luminaire from its packets, checked against the site when given."""
    if not track.packets:
        track.status = NOT_DECODED
        return
    keys = {(p.luminaire_id, p.luminaire.vertices_world.round(4).tobytes()) for p in track.packets}
    first = track.packets[0]
    track.luminaire_id = first.luminaire_id
    if len(keys) > 1:
        track.status = CONFLICTING
        return
    if site is None:
        track.luminaire, track.status = first.luminaire, USED
        return
    known = site.luminaires.get(first.luminaire_id)
    if known is None:
        track.status = NOT_IN_SITE
        return
    # The broadcast is on a millimetre grid: it agrees with the site within its tolerance and that.
    if np.abs(known.vertices_world - first.luminaire.vertices_world).max() > known.tolerance + 1e-3:
        track.status = DISAGREES
        return
    # Seen as the other kind (a panel where the site has an array, or the reverse), the track is
    # not the luminaire the site describes, whatever it sends.
    if site.kinds[first.luminaire_id] != track.kind:
        track.status = DISAGREES
        return
    track.luminaire, track.status = known, USED


def _direction(luminaire: Luminaire) -> int:
    """+1 when a camera on the luminaire's lit side sees P1 -> P2 -> P3 counter-clockwise in (u,
    v), else -1. The image of a plane keeps the turn its order has seen from the camera's side;
    with v down, a counter-clockwise image is an order whose normal points away from the camera."""
    return 1 if float(np.dot(luminaire.order_normal, luminaire.normal)) > 0 else -1


def locate_site(capture: Capture, camera: Camera | None = None, site: Site | None = None,
                chip_rate: float | None = None, window: int = WINDOW, sigma_px: float = 0.1,
                progress=None) -> CeilingLocated:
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
    for w, span in enumerate(window_frames):
        image = capture.key_frame if roi else frames[span[0]: span[-1] + 1].max(axis=0)
        windows_panels.append(detect_luminaires(image))
        if progress:
            progress(int(span[-1]) + 1, count)
    tracks = _track(windows_panels, window_frames, frames, origin)
    for track in tracks:
        _decode_track(track, frames, times, window_frames, origin, chip_rate)
        _identify(track, site)
    return _solve(tracks, window_frames, times, camera, sigma_px, window if not roi else count, site)


def _p_order(luminaire: Luminaire) -> np.ndarray:
    """The slots (counter-clockwise from the transmitter) of P1..P4."""
    return np.arange(4) if _direction(luminaire) > 0 else (-np.arange(4)) % 4


def _identify_by_site(tracks, site: Site, chosen, result, used, frame_window, times, camera) -> bool:
    """Names each undecoded track after the site's luminaire that its corners fit, projected
    through an ok pose of the same window from the luminaires decoded; True if any was named.
    A track is named only if every window that fits one luminaire fits the same one."""
    first_ok = {}
    for m in np.flatnonzero(result.ok):
        first_ok.setdefault(frame_window[chosen[m]], m)
    named = False
    for track in tracks:
        if track.status != NOT_DECODED:
            continue
        matches = []
        for w, ccw in track.seen:
            m = first_ok.get(w)
            if m is None:
                continue
            scores = []
            for i, luminaire in site.luminaires.items():
                # Only a luminaire of the kind the track was seen as can be the track's.
                if i in used[m] or site.kinds[i] != track.kind:
                    continue
                camera_points = result.pose[m].world_to_camera(luminaire.vertices_world)
                if np.any(camera_points[:, 2] <= 0):
                    continue
                projected = camera.project(camera_points)
                for shift in range(4):
                    labelled = np.roll(ccw, -shift, axis=0)
                    error = np.linalg.norm(labelled[_p_order(luminaire)] - projected, axis=1)
                    if np.isfinite(error).any():
                        scores.append((float(np.nanmax(error)), i, labelled))
            scores.sort(key=lambda x: x[0])
            if scores and scores[0][0] < _MATCH_PX and (len(scores) == 1 or scores[1][0] > _MATCH_APART * _MATCH_PX):
                matches.append((w, scores[0][1], scores[0][2], times[chosen[m]]))
        if matches and len({i for _, i, _, _ in matches}) == 1:
            track.luminaire_id, track.status = matches[0][1], IDENTIFIED
            track.luminaire = site.luminaires[track.luminaire_id]
            track.windows = [w for w, _, _, _ in matches]
            track.corners = [labelled for _, _, labelled, _ in matches]
            track.decoded_at = float(min(t for _, _, _, t in matches))
            named = True
    return named


def _solve(tracks, window_frames, times, camera, sigma_px, window, site=None) -> CeilingLocated:
    frame_window = np.empty(times.size, int)
    for w, span in enumerate(window_frames):
        frame_window[span] = w
    decoded = [t.decoded_at for t in tracks if np.isfinite(t.decoded_at)]
    if not decoded:
        raise CaptureError(f"capture: no luminaire's VLC frame decoded in its {times.size} frames"
                           f" ({len(tracks)} luminaire(s) tracked): a capture must hold a whole VLC frame"
                           f" ({FRAME_CHIPS} chips) of a transmitter in view")
    chosen = np.flatnonzero(times >= min(decoded))
    position_sigma = 0.0 if site is None else site.position_sigma
    result, used, unknown, luminaires = _solve_frames(tracks, chosen, frame_window, times, camera, sigma_px,
                                                      position_sigma)
    # A second pass names, through the first pass's poses, the panels whose transmitter never
    # decoded, and adds their corners.
    if site is not None and _identify_by_site(tracks, site, chosen, result, used, frame_window, times, camera):
        result, used, unknown, luminaires = _solve_frames(tracks, chosen, frame_window, times, camera, sigma_px,
                                                          position_sigma)
    status = np.array(result.status, dtype=object)
    empty = np.array([not u for u in used])
    status[empty] = np.where(unknown[empty], UNKNOWN_LUMINAIRE, NO_LUMINAIRE)
    return CeilingLocated(chosen, times[chosen], result, [tuple(sorted(u)) for u in used], status.astype(str),
                          luminaires, tracks, window)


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
            points[m, 4 * k: 4 * k + 4] = corners[_p_order(t.luminaire)]
            used[m].append(t.luminaire_id)
    world_sigma = position_sigma if position_sigma > 0 else None
    return (solve_points(points, camera, world, sigma_px=sigma_px, world_sigma_m=world_sigma), used, unknown,
            luminaires)
