"""A ceiling's luminaires tracked from window to window (`track_panels`), each track's
transmitter decoded on its own (`decode_track`) and its id checked against the site
(`identify`), or, undecoded, named by the site through the others' pose (`identify_by_site`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..model.luminaire import Luminaire
from ..model.site import Site
from ..status import Status
from ..vision.luminaires import Panel
from ..vlc import FRAME_CHIPS, decode
from ..vlc.receiver import MAX_CLOCK_ERROR
from .order import oriented, p_order, shift_to
from .transmitter import SIGNAL_RADIUS, transmitter_corner

GATE = 0.5  # a panel continues a track if its centre moved less than this times the track's size
# An undecoded panel is the site's luminaire whose projection (through the pose from the others)
# its corners meet within this many pixels, if no other luminaire or numbering comes within
# MATCH_APART times as far.
MATCH_PX = 3.0
MATCH_APART = 3.0

# A luminaire's status (`TrackReport.status`; their meanings: `vlcpose.status.MEANINGS`).
USED, NOT_DECODED, NOT_IN_SITE = Status.USED, Status.NOT_DECODED, Status.NOT_IN_SITE
DISAGREES, CONFLICTING, IDENTIFIED = Status.DISAGREES, Status.CONFLICTING, Status.IDENTIFIED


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


def track_panels(windows_panels, window_frames, frames, origin) -> list[TrackReport]:
    """Tracks of panels over windows, each window's corners relabelled with slot 0 the transmitter."""
    tracks: list[TrackReport] = []
    for w, panels in enumerate(windows_panels):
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
        for i, panel in enumerate(panels):
            track = assigned.get(i)
            if track is None:
                track = TrackReport()
                tracks.append(track)
            corners = oriented(panel)
            span = window_frames[w]
            # A window's frames are consecutive: a slice is a view, where an index array would
            # copy the window's full frames once a panel.
            t = transmitter_corner(
                frames[span[0] : span[-1] + 1],
                Panel(corners, panel.recovered, panel.centre, panel.area, panel.box, panel.kind),
                origin,
            )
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
            if labelled is None:
                # Its corners cannot be numbered from its transmitter in this window: it is
                # tracked, and used only if the site identifies it.
                continue
            track.windows.append(w)
            track.corners.append(labelled)
    return tracks


def decode_track(track: TrackReport, frames, times, window_frames, origin, chip_rate) -> None:
    """The transmitter's light in each of the track's frames, decoded into its packets."""
    samples, stamps = [], []
    rows, cols = frames.shape[1:]
    for w, corners in zip(track.windows, track.corners):
        u, v = corners[0]
        if not np.isfinite(u):
            continue
        r, c = int(round(v)) - origin[0], int(round(u)) - origin[1]
        if not (SIGNAL_RADIUS <= r < rows - SIGNAL_RADIUS and SIGNAL_RADIUS <= c < cols - SIGNAL_RADIUS):
            continue
        span = window_frames[w]
        patch = frames[
            span[0] : span[-1] + 1, r - SIGNAL_RADIUS : r + SIGNAL_RADIUS + 1, c - SIGNAL_RADIUS : c + SIGNAL_RADIUS + 1
        ]
        samples.append(patch.reshape(patch.shape[0], -1).sum(axis=1, dtype=np.float64))
        stamps.append(times[span])
    if not samples:
        return
    track.packets = decode(np.concatenate(samples), np.concatenate(stamps), chip_rate)
    if track.packets:
        # The first frame is received when its last chip has been, at the slowest clock admitted.
        track.decoded_at = track.packets[0].time + FRAME_CHIPS / (chip_rate * (1 - MAX_CLOCK_ERROR))


def identify(track: TrackReport, site: Site | None) -> None:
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


def identify_by_site(tracks, site: Site, chosen, result, used, frame_window, times, camera) -> bool:
    """Names each undecoded track after the site's luminaire that its corners fit, projected
    through an ok pose of the same window from the luminaires decoded; True if any was named.
    A track is named only if every window that fits one luminaire fits the same one."""
    first_ok: dict[int, int] = {}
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
                    error = np.linalg.norm(labelled[p_order(luminaire)] - projected, axis=1)
                    if np.isfinite(error).any():
                        scores.append((float(np.nanmax(error)), i, labelled))
            scores.sort(key=lambda x: x[0])
            if scores and scores[0][0] < MATCH_PX and (len(scores) == 1 or scores[1][0] > MATCH_APART * MATCH_PX):
                matches.append((w, scores[0][1], scores[0][2], times[chosen[m]]))
        if matches and len({i for _, i, _, _ in matches}) == 1:
            track.luminaire_id, track.status = matches[0][1], IDENTIFIED
            track.luminaire = site.luminaires[track.luminaire_id]
            track.windows = [w for w, _, _, _ in matches]
            track.corners = [labelled for _, _, labelled, _ in matches]
            track.decoded_at = float(min(t for _, _, _, t in matches))
            named = True
    return named
