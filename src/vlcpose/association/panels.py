"""A capture's luminaires tracked from window to window (`continue_tracks`), each track's
transmitter light kept as a small series and decoded on its own as samples arrive
(`add_samples`, `decode_due`, `decode_new`), its id checked against the site (`identify`), or, undecoded,
named by the site through the others' pose (`name_by_site`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import DetectionError
from ..model.luminaire import Luminaire
from ..model.site import Site
from ..status import Status
from ..vision.detect import detect_leds, detect_luminaire
from ..vision.luminaires import Panel
from ..vlc import FRAME_CHIPS, decode
from ..vlc.receiver import MAX_CLOCK_ERROR
from .order import align, lines_for, oriented, p_order, shift_to

GATE = 0.5  # a panel continues a track if its centre moved less than this times the track's size
# An undecoded panel is the site's luminaire whose projection (through the pose from the others)
# its corners meet within this many pixels, if no other luminaire or numbering comes within
# MATCH_APART times as far.
MATCH_PX = 3.0
MATCH_APART = 3.0
# A decode is tried once this many VLC frames of new light arrived since the last try (before
# the first decode; after it, once a whole frame did), on the light since a frame before the
# last try, and OVERLAP frames more for the receiver's detrending at the edge.
RETRY = 0.5
OVERLAP = 0.1

# A luminaire's status (`TrackReport.status`; their meanings: `vlcpose.status.MEANINGS`).
USED, NOT_DECODED, NOT_IN_SITE = Status.USED, Status.NOT_DECODED, Status.NOT_IN_SITE
DISAGREES, CONFLICTING, IDENTIFIED = Status.DISAGREES, Status.CONFLICTING, Status.IDENTIFIED


@dataclass(eq=False)
class TrackReport:
    """One tracked luminaire: windows (indices) it was numbered in with its corners (4, 2) in
    each, slot 0 the transmitter, in the image's counter-clockwise order; centre and size
    (pixels) where last seen; its id and luminaire once decoded, packets decoded, decoded_at (s,
    when its first frame was received, or identified by the site; NaN if never) and status (USED,
    IDENTIFIED, NOT_DECODED, NOT_IN_SITE, DISAGREES, CONFLICTING); kind as detected ("panel" or
    "leds", a four-LED array); the transmitter's light: samples and sample_times (S,) and the
    index of the frame of each, sample_frames (S,)."""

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
    kind: str = "panel"
    samples: list = field(default_factory=list)
    sample_times: list = field(default_factory=list)
    sample_frames: list = field(default_factory=list)
    tried_until: float = -np.inf  # the time of the last sample a decode was tried with

    def light(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(samples, times, frame indices), each (S,): the transmitter's light as read."""
        if not self.samples:
            return np.zeros(0), np.zeros(0), np.zeros(0, int)
        return np.concatenate(self.samples), np.concatenate(self.sample_times), np.concatenate(self.sample_frames)


class View:
    """One track as one window saw it: corners (4, 2) numbered from its transmitter (None where
    not numbered), counter-clockwise ccw (4, 2), and for the paper's solve of a luminaire alone
    in view its edge lines (4, 3) (line k joins slots k, k + 1; None without) and hidden (4,)."""

    __slots__ = ("track", "corners", "ccw", "lines", "hidden")

    def __init__(self, track: TrackReport, corners, ccw, lines=None, hidden=None):
        self.track, self.corners, self.ccw, self.lines = track, corners, ccw, lines
        self.hidden = np.zeros(4, bool) if hidden is None else hidden


def paper_geometry(view: View, image) -> None:
    """The corners of a luminaire alone in `image` measured again as the paper does
    (`detect_luminaire`'s corners and edge lines of a panel, `detect_leds`' of four LEDs),
    numbered as the view's; the view is left as it is where they are not its luminaire's."""
    try:
        if view.track.kind == "panel":
            found = detect_luminaire(image)
            corners, lines, hidden = found.corners, found.edge_lines, found.hidden
        else:
            leds = detect_leds(image, 4)
            angle = np.arctan2(leds[:, 1] - leds[:, 1].mean(), leds[:, 0] - leds[:, 0].mean())
            corners, lines, hidden = leds[np.argsort(angle)], None, np.zeros(4, bool)
    except DetectionError:
        return
    order = align(view.corners, corners)
    if np.nanmax(np.linalg.norm(corners[order] - view.corners, axis=1)) > 0.25 * view.track.size:
        return
    view.corners, view.lines, view.hidden = corners[order], lines_for(order, lines), hidden[order]


def continue_tracks(tracks: list, w: int, panels, transmitter) -> list:
    """The panels of window `w` continued into `tracks` (new tracks appended), each one's corners
    relabelled with slot 0 its transmitter: `transmitter(panel)` (a `Panel` whose corners run
    counter-clockwise) gives that corner, -1 where it does not stand out; then the cyclic shift
    that best matches the track's previous window numbers it. Returns [(track, labelled (4, 2) or
    None)] for the window's panels (None: not numbered in this window)."""
    live = [t for t in tracks if t.last_seen == w - 1]
    pairs = sorted(
        ((np.linalg.norm(p.centre - t.centre), i, j) for i, p in enumerate(panels) for j, t in enumerate(live)),
        key=lambda x: x[0],
    )
    assigned, taken = {}, set()
    for distance, i, j in pairs:
        if i in assigned or j in taken or distance > GATE * live[j].size:
            continue
        assigned[i] = live[j]
        taken.add(j)
    out = []
    for i, panel in enumerate(panels):
        track = assigned.get(i)
        if track is None:
            track = TrackReport()
            tracks.append(track)
        corners = oriented(panel)
        t = transmitter(Panel(corners, panel.recovered, panel.centre, panel.area, panel.box, panel.kind))
        labelled: np.ndarray | None
        if t >= 0:
            labelled = np.roll(corners, -t, axis=0)
        elif track.corners:
            s = shift_to(track.corners[-1], corners)
            labelled = None if s < 0 else np.roll(corners, -s, axis=0)
        else:
            labelled = None
        track.centre, track.size, track.last_seen = panel.centre, float(np.sqrt(panel.area)), w
        track.kind = panel.kind
        track.seen.append((w, corners))
        if labelled is not None:
            # Not numbered, a track is kept, and used only if the site identifies it.
            track.windows.append(w)
            track.corners.append(labelled)
        out.append((track, labelled))
    return out


def add_samples(track: TrackReport, samples: np.ndarray, times: np.ndarray, frames: np.ndarray) -> None:
    """The transmitter's light (S,) at times (S,) s in frames (S,) appended to the track's."""
    keep = np.isfinite(samples)
    if keep.any():
        track.samples.append(np.asarray(samples, float)[keep])
        track.sample_times.append(np.asarray(times, float)[keep])
        track.sample_frames.append(np.asarray(frames, int)[keep])


def decode_due(track: TrackReport, chip_rate: float) -> bool:
    """Whether a decode try of the track's light is due: half a VLC frame of new light since the
    last try before the first decode (so the first fix waits at most that), a whole one after."""
    if not track.samples:
        return False
    period = FRAME_CHIPS / chip_rate
    wait = (1.0 if np.isfinite(track.decoded_at) else RETRY) * period
    return bool(track.sample_times[-1][-1] - track.tried_until >= wait)


def decode_new(track: TrackReport, chip_rate: float) -> bool:
    """The packets that ended since the last try added to the track's packets, decoded from its
    light since a VLC frame (at the slowest clock admitted) before that try; the first one sets
    decoded_at. True if a packet was added. Each stretch of light is decoded about once, so the
    work per try stays bounded however long the capture."""
    if not track.samples or track.sample_times[-1][-1] <= track.tried_until:
        return False
    period = FRAME_CHIPS / chip_rate
    since = track.tried_until - period * (1 + MAX_CLOCK_ERROR) - OVERLAP * period
    # Only the chunks that reach past `since` are joined.
    first = len(track.sample_times) - 1
    while first > 0 and track.sample_times[first - 1][-1] >= since:
        first -= 1
    samples, times = np.concatenate(track.samples[first:]), np.concatenate(track.sample_times[first:])
    start = np.searchsorted(times, since)
    track.tried_until = float(times[-1])
    found = decode(samples[start:], times[start:], chip_rate)
    # A packet seen by an earlier try (starting within half a period of one known) is not new.
    known = np.array([p.time for p in track.packets])
    fresh = [p for p in found if known.size == 0 or np.abs(known - p.time).min() > 0.5 * period]
    if not fresh:
        return False
    track.packets = sorted(track.packets + fresh, key=lambda p: p.time)
    if not np.isfinite(track.decoded_at):
        # The first frame is received when its last chip has been, at the slowest clock admitted:
        # no frame uses a luminaire before its broadcast can have arrived.
        track.decoded_at = track.packets[0].time + FRAME_CHIPS / (chip_rate * (1 - MAX_CLOCK_ERROR))
    return True


def identify(track: TrackReport, site: Site | None) -> None:
    """The track's id and luminaire from its packets, checked against the site when given."""
    if not track.packets:
        if track.status != IDENTIFIED:
            track.status = NOT_DECODED
        return
    keys = {(p.luminaire_id, p.luminaire.vertices_world.round(4).tobytes()) for p in track.packets}
    first = track.packets[0]
    track.luminaire_id = first.luminaire_id
    if len(keys) > 1:
        track.luminaire, track.status = None, CONFLICTING
        return
    if site is None:
        track.luminaire, track.status = first.luminaire, USED
        return
    known = site.luminaires.get(first.luminaire_id)
    if known is None:
        track.status = NOT_IN_SITE
        return
    # The broadcast is on a millimetre grid: it agrees with the site within its tolerance and that.
    tolerance = known.tolerance
    assert tolerance is not None  # a Luminaire fills its default in
    if np.abs(known.vertices_world - first.luminaire.vertices_world).max() > tolerance + 1e-3:
        track.status = DISAGREES
        return
    # Seen as the other kind (a panel where the site has an array, or the reverse), the track is
    # not the luminaire the site describes, whatever it sends.
    if site.kinds[first.luminaire_id] != track.kind:
        track.status = DISAGREES
        return
    track.luminaire, track.status = known, USED


def name_by_site(track: TrackReport, ccw: np.ndarray, site: Site, pose, used, camera):
    """The site's luminaire that an undecoded track's corners `ccw` (4, 2, counter-clockwise) fit,
    projected through `pose` (a single `Pose` from the luminaires `used`, decoded): (id, the
    corners numbered from its P1's slot) where one luminaire of the track's kind fits within
    MATCH_PX and no other (nor another numbering) within MATCH_APART times as far, else None."""
    scores = []
    for i, luminaire in site.luminaires.items():
        # Only a luminaire of the kind the track was seen as can be the track's.
        if i in used or site.kinds[i] != track.kind:
            continue
        camera_points = pose.world_to_camera(luminaire.vertices_world)
        if np.any(camera_points[:, 2] <= 0):
            continue
        projected = camera.project(camera_points)
        for shift in range(4):
            labelled = np.roll(ccw, -shift, axis=0)
            error = np.linalg.norm(labelled[p_order(luminaire)] - projected, axis=1)
            if np.isfinite(error).any():
                scores.append((float(np.nanmax(error)), i, labelled))
    scores.sort(key=lambda x: x[0])
    if scores and scores[0][0] < MATCH_PX and (len(scores) == 1 or scores[1][0] > MATCH_APART * MATCH_PX):
        return scores[0][1], scores[0][2]
    return None
