"""The one path from frames to poses, frame by frame: `Locator` (Section VI-C, for one luminaire
or a ceiling of them: one luminaire is a site of one).

Geometry: frames come in windows of `window`; on the brightest image of each window (a running
maximum, so that every transmitter is seen lit) every luminaire is detected
(`vision.luminaires.detect_luminaires`: panels, also cut by the image's border, and four-LED
arrays) and tracked from window to window (`association.panels.continue_tracks`). A region of
interest capture has its geometry from its full key frame once (the camera is taken to be
still). A window that shows exactly one luminaire has it measured again as the paper does
(`vision.detect.detect_luminaire`'s corners and edge lines, or `detect_leds`), for the paper's
solve.

The transmitter of a luminaire is the corner whose light changes most within a window
(`association.transmitter.transmitter_of`); its light in each frame, read in a patch at that
corner (no whole-frame work per frame besides the running maximum), is kept per track as a
small 1-D series and decoded (`vlc.decode`) as samples arrive. P2 follows P1 in the image's
cyclic order in the direction a camera on the luminaire's lit side sees P1 -> P2 -> P3 turn.

A frame is solved from the luminaires in view whose first VLC frame was received by the frame's
time (its last chip seen, at the slowest clock admitted): with one, by `vlcpose.solve` (`method`,
the edge lines: V-P4L); with several, by `solve_points` (ml) on all their corners, its covariance
at the noise their residuals show (`views_pose`, `points_noise`). With a site,
a decoded id must be the site's, its broadcast vertices agree with the site's (then the site's
are used) and it must have been detected as the kind the site gives it; an undecoded luminaire
is named by the site where its corners fit one of the site's through the others' pose.

When a frame's pose is made, `geometry` says: "own-window" (default) from the frame's own
window, so a window's frames are final when the window completes (the numbers of a file);
"previous" from the latest completed window, so a frame is final the moment it arrives (a live
camera's latency), its corners up to a window old.

A full-frame window may be detected on a worker thread while the next one arrives (OpenCV
releases the GIL), the rest of it (tracks, light, decode, solves) following in order when the next
completes: with "own-window" (`detect_ahead`) the results are those of detecting in line.
"""

from __future__ import annotations

from concurrent.futures import Future, ThreadPoolExecutor

import numpy as np

from ..association.panels import (
    DISAGREES,
    IDENTIFIED,
    NOT_DECODED,
    NOT_IN_SITE,
    USED,
    View,
    add_samples,
    continue_tracks,
    decode_due,
    decode_new,
    identify,
    name_by_site,
    paper_geometry,
)
from ..association.transmitter import transmitter_of, vertex_brightness
from ..checks import positive_scalar
from ..errors import CaptureArgumentError
from ..model.camera import Camera
from ..model.site import Site
from ..status import Status
from ..vision.luminaires import detect_luminaires
from .located import FramePose, Located
from .roi import RegionOfInterest
from .views_pose import POINTS_NOISE, pose_of_views

WINDOW = 16
GEOMETRIES = ("own-window", "previous")
MODES = (None, "panel", "leds")


class Locator:
    """Poses frame by frame: `push` each frame, `finish` at the end (see the module docstring).

    Parameters
    ----------
    camera : Camera
    site : Site, optional
        The decoded ids are checked against it (None: every decoded luminaire is used as
        broadcast).
    chip_rate : float
        The transmitters' chips per second.
    method : str
        `vlcpose.solve`'s method for a luminaire alone in view.
    window : int
        Frames per geometry window, at least 8.
    sigma_px : float, optional
        The corners' pixel noise: ml's for a luminaire alone in view (None: `vlcpose.solve`'s
        default), `solve_points`' for several (None: 0.1), whose statuses it tests.
    points_noise : {"residuals", "sigma_px"}
        The noise several luminaires' pose covariance is stated at: "residuals" (default), the
        noise their fit's residuals show (2K - 6 degrees of freedom, `estimation.residual_noise`;
        how sharp detected corners are depends on the image), with exact map positions; with a
        site's position_sigma, or "sigma_px", at sigma_px.
    roi_origin, key_frame : (row, col), (H, W) array, optional
        A region of interest's place in the full frame, and the full frame its geometry is
        measured on.
    geometry : {"own-window", "previous"}
        Which window's geometry solves a frame (module docstring).
    mode : {None, "panel", "leds"}
        Only luminaires of this kind.
    detect_ahead : bool, optional
        Detect on the worker (module docstring); None: with "own-window" only. True with
        "previous": a window serves the frames from the first push after its detection ends, so
        that no frame waits for it (a live camera's; which frames it serves depends on timing).
    **options
        To `vlcpose.solve`.

    Holds at most 2 x `window` images (the window being filled and the one being detected) and,
    per luminaire, its transmitter's light as a 1-D series.

    >>> import numpy as np, vlcpose
    >>> camera = vlcpose.Camera(400.0, 400.0, 79.5, 59.5, 160, 120)
    >>> locator = vlcpose.Locator(camera, chip_rate=400.0)
    >>> dark = np.full((120, 160), 10, np.uint8)
    >>> [f.status for f in locator.push(0, 0.0, dark)], [str(f.status) for f in locator.finish()]
    ([], ['no-luminaire'])
    """

    def __init__(
        self,
        camera: Camera,
        site: Site | None = None,
        *,
        chip_rate: float,
        method: str = "ml",
        window: int = WINDOW,
        sigma_px: float | None = None,
        roi_origin=(0, 0),
        key_frame=None,
        geometry: str = "own-window",
        mode: str | None = None,
        detect_ahead: bool | None = None,
        points_noise: str = "residuals",
        **options,
    ):
        if not isinstance(camera, Camera):
            raise CaptureArgumentError("{camera} must be a vlcpose.Camera, got {kind}", kind=type(camera).__name__)
        if site is not None and not isinstance(site, Site):
            raise CaptureArgumentError("{site} must be a vlcpose.Site, got {kind}", kind=type(site).__name__)
        if isinstance(window, bool) or not (isinstance(window, int | np.integer) and window >= 8):
            raise CaptureArgumentError("{window} must be an integer of at least 8 frames, got {given!r}", given=window)
        if geometry not in GEOMETRIES:
            raise CaptureArgumentError(
                "{geometry} must be one of {known}, got {given!r}", known=GEOMETRIES, given=geometry
            )
        if points_noise not in POINTS_NOISE:
            raise CaptureArgumentError(
                "{points_noise} must be one of {known}, got {given!r}", known=POINTS_NOISE, given=points_noise
            )
        if mode not in MODES:
            raise CaptureArgumentError("{mode} must be 'panel', 'leds' or None, got {given!r}", given=mode)
        self.camera, self.site, self.method, self.window, self.geometry = camera, site, method, int(window), geometry
        self.chip_rate = positive_scalar(chip_rate, "chip_rate")
        self.mode, self.sigma_px, self.points_noise, self.options = mode, sigma_px, points_noise, options
        ahead = geometry == "own-window" if detect_ahead is None else bool(detect_ahead)
        self.detect_ahead = ahead and key_frame is None
        self.origin = (int(roi_origin[0]), int(roi_origin[1]))
        self.tracks: list = []
        self._held: list = []  # (index, time, image) of the window being filled
        self._maximum: np.ndarray | None = None
        self._w = 0  # the window being filled
        self._views: list[View] | None = None  # the latest completed window's
        self._view_window = -1
        self._cache: dict = {}  # (window, ids) -> PoseResult
        self._pending: list = []  # (index, time, window, views) of frames waiting for a decode try
        self._due: list = []  # the tracks a decode was tried on at the last window
        self._roi = None if key_frame is None else RegionOfInterest(np.asarray(key_frame), self)
        self._ahead: tuple[list, np.ndarray | None, Future] | None = None
        self._worker: ThreadPoolExecutor | None = None

    # ----- frames in

    def push(self, index: int, time: float, image) -> list[FramePose]:
        """Take frame `index` at `time` (s), image (rows, cols) (the region of interest's for a
        region of interest); return the frames' results that became final with it, in order."""
        image = np.asarray(image)
        if image.ndim != 2:
            raise CaptureArgumentError(
                "{image} must be a (rows, cols) gray frame, got shape {shape}", shape=image.shape
            )
        out: list[FramePose] = []
        if self._roi is not None:
            self._roi.read(int(index), float(time), image)
        elif self._maximum is None:
            self._maximum = image.copy()
        else:
            np.maximum(self._maximum, image, out=self._maximum)
        self._held.append((int(index), float(time), image))
        if self.geometry == "previous" and self._ahead is not None and self._ahead[2].done():
            out += self._detected()  # the window detected meanwhile: its geometry for this frame on
        if self.geometry == "previous" and self._views is not None:
            out.append(self._frame(int(index), float(time), self._view_window, self._views))
        elif self.geometry == "previous":
            out.append(FramePose(int(index), float(time), Status.NOT_DECODED, None))
        if len(self._held) == self.window:
            out += self._complete()
        return out

    @property
    def held(self) -> int:
        """How many images the locator holds now (at most 2 x `window`)."""
        return len(self._held) + (len(self._ahead[0]) if self._ahead is not None else 0)

    def finish(self) -> list[FramePose]:
        """Complete the last, partial window and try every luminaire's light not yet decoded:
        the results of the frames still waiting."""
        try:
            if self._held:
                return self._complete(last=True)
            out = self._detected()
            self._decode_rest()
            return out + self._release(force=True)
        finally:
            if self._worker is not None:
                self._worker.shutdown(wait=False)
                self._worker = None

    def located(self, frames, frame_count: int | None = None, window: int | None = None) -> Located:
        """`Located` of `frames` (FramePose, in order) with what this locator found; frame_count:
        the capture's frames, for the transmitter's `brightness` (T,) where one luminaire was used;
        window: the `Located.window` to report (this locator's by default)."""
        luminaires: dict = {}
        for f in frames:
            for i in f.used:
                luminaires.setdefault(i, None)
        found = {t.luminaire_id: t.luminaire for t in self.tracks if t.status in (USED, IDENTIFIED)}
        luminaires = {i: found[i] for i in sorted(luminaires) if i in found}
        kinds = {t.kind for t in self.tracks if t.luminaire_id in luminaires and t.status in (USED, IDENTIFIED)}
        mode = kinds.pop() if len(kinds) == 1 else ("mixed" if kinds else None)
        brightness = None
        if frame_count is not None and len(luminaires) == 1:
            track = next(t for t in self.tracks if t.luminaire_id in luminaires and t.status in (USED, IDENTIFIED))
            brightness = np.full(frame_count, np.nan)
            samples, _, where = track.light()
            brightness[where] = samples
        window = self.window if window is None else window
        return Located.from_frames(frames, luminaires, self.tracks, window, mode, brightness)

    # ----- geometry

    def detect(self, image) -> list:
        """The luminaires of `image` (of this locator's mode)."""
        panels = detect_luminaires(image)
        return [p for p in panels if self.mode is None or p.kind == self.mode]

    def _complete(self, last: bool = False) -> list[FramePose]:
        """The window just filled, after the one detected on the worker before it."""
        held, self._held = self._held, []
        maximum, self._maximum = self._maximum, None
        out = self._detected()
        if self.detect_ahead and not last:
            self._worker = self._worker or ThreadPoolExecutor(1, thread_name_prefix="vlcpose detect")
            self._ahead = (held, maximum, self._worker.submit(self.detect, maximum))
            return out
        panels = None if self._roi is not None else self.detect(maximum)
        return out + self._window(held, maximum, panels, last)

    def _detected(self) -> list[FramePose]:
        """The window detected on the worker, completed (its results); [] if none waits."""
        if self._ahead is None:
            return []
        (held, maximum, future), self._ahead = self._ahead, None
        return self._window(held, maximum, future.result(), False)

    def _window(self, held: list, maximum, panels, last: bool) -> list[FramePose]:
        """Window `held` (index, time, image), its maximum and panels (None: ROI): final results."""
        indices, times = np.array([h[0] for h in held]), np.array([h[1] for h in held])
        w, self._w = self._w, self._w + 1
        if self._roi is not None:
            views = self._roi.block(indices, times)
            w = 0
        else:
            images = [h[2] for h in held]
            views = []
            for track, labelled in continue_tracks(self.tracks, w, panels, lambda p: self._transmitter(images, p)):
                if labelled is not None:
                    add_samples(track, vertex_brightness(images, labelled[:1], self.origin)[0], times, indices)
                views.append(View(track, labelled, track.seen[-1][1]))
            if len(views) == 1 and views[0].corners is not None:
                paper_geometry(views[0], maximum)
        self._due = [v.track for v in views if decode_due(v.track, self.chip_rate)]
        for track in self._due:
            decode_new(track, self.chip_rate)
            identify(track, self.site)
        if self.site is not None and any(v.track.status == NOT_DECODED for v in views):
            frames = [self._frame(int(i), float(t), w, views) for i, t in zip(indices, times)]
            self._name(w, views, frames)
        self._views, self._view_window = views, w
        if last:
            self._decode_rest()
        if self.geometry == "previous":
            self._cache = {k: v for k, v in self._cache.items() if k[0] == w}
            return []
        self._pending += [(int(i), float(t), w, views) for i, t in zip(indices, times)]
        return self._release(force=last)

    def _decode_rest(self) -> None:
        """At the end: a decode tried on every track's light not tried yet."""
        for track in self.tracks:
            if track.samples and track.sample_times[-1][-1] > track.tried_until:
                decode_new(track, self.chip_rate)
                identify(track, self.site)

    def _release(self, force: bool = False) -> list[FramePose]:
        """The waiting frames solved, once no luminaire in view waits for a decode try: a try was
        made now, or every one in view is decoded or has no light to try."""
        if not self._pending:
            return []
        views = self._pending[-1][3]
        waiting = [v for v in views if not np.isfinite(v.track.decoded_at) and v.track.samples]
        if not (force or self._due or not waiting):
            return []
        pending, self._pending = self._pending, []
        out = [self._frame(i, t, w, v) for i, t, w, v in pending]
        self._cache = {k: v for k, v in self._cache.items() if k[0] == pending[-1][2]}
        return out

    def _transmitter(self, images, panel) -> int:
        return transmitter_of(vertex_brightness(images, np.vstack([panel.corners, panel.centre]), self.origin))

    def _name(self, w: int, views, frames) -> bool:
        """Undecoded tracks of the window named by the site through the window's first ok pose."""
        site = self.site
        waiting = [v for v in views if v.track.status == NOT_DECODED]
        first = next((f for f in frames if f.ok and f.result is not None), None)
        if site is None or not waiting or first is None:
            return False
        named = False
        for view in waiting:
            match = name_by_site(view.track, view.ccw, site, first.result.pose, first.used, self.camera)
            if match is None:
                continue
            track = view.track
            track.luminaire_id, track.status = match[0], IDENTIFIED
            track.luminaire, track.decoded_at = site.luminaires[match[0]], first.time
            if view.corners is None:
                track.windows.append(w)
                track.corners.append(match[1])
            view.corners = match[1]
            named = True
        return named

    # ----- solves

    def _frame(self, index: int, time: float, w: int, views) -> FramePose:
        usable: list[View] = []
        unknown = waiting = False
        for view in views:
            track = view.track
            if view.corners is None or not np.isfinite(track.decoded_at) or time < track.decoded_at:
                waiting |= track.status in (NOT_DECODED, USED, IDENTIFIED)
                continue
            if track.status not in (USED, IDENTIFIED):
                unknown |= track.status in (NOT_IN_SITE, DISAGREES)
                continue
            if all(v.track.luminaire_id != track.luminaire_id for v in usable):
                usable.append(view)
        if not usable:
            status = Status.UNKNOWN_LUMINAIRE if unknown else Status.NOT_DECODED if waiting else Status.NO_LUMINAIRE
            return FramePose(index, time, status, None, (), w if views else -1)
        # A usable track is decoded or named: its id is known.
        usable.sort(key=lambda v: v.track.luminaire_id or 0)
        used = tuple(v.track.luminaire_id or 0 for v in usable)
        key = (w, used)
        result = self._cache.get(key)
        if result is None:
            position_sigma = 0.0 if self.site is None else self.site.position_sigma
            result = self._cache[key] = pose_of_views(
                usable, self.camera, self.method, self.sigma_px, self.points_noise, position_sigma, self.options
            )
        return FramePose(index, time, str(result.status), result, used, w)
