"""End to end: camera frames in, the luminaire found and decoded, poses out (Section VI-C).

Geometry comes from the frames themselves (or from the key frame of a region-of-interest
capture): the luminaire's corners or LEDs, detected on the brightest image of each window of
frames so that the transmitting LED is seen lit. The transmitter is the tracked vertex whose
brightness changes from frame to frame; its stream gives the luminaire (vlc.decode), and the
cyclic order of the image vertices, started at the transmitter, gives the correspondences
(Section IV-B). Of the two directions around the cycle, the one whose pose is trustworthy and on
the luminaire's lit side is kept: the other is the mirrored correspondence.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..association.order import align, cyclic, lines_for, reversed_is_better
from ..association.transmitter import vertex_brightness
from ..errors import CaptureError, DetectionError, VlcError
from ..estimation.result import PoseResult
from ..estimation.solving import solve
from ..model.camera import Camera
from ..model.capture import Capture, require
from ..model.luminaire import Luminaire
from ..vision.detect import detect_leds, detect_luminaire
from ..vlc import FRAME_CHIPS, Packet, decode, find_transmitter

WINDOW = 16


@dataclass(frozen=True, eq=False)
class Located:
    """Poses of the frames after the luminaire was decoded.

    frame_indices (M,) and times (M,) of those frames; result: the batch PoseResult (M);
    luminaire and luminaire_id as decoded; packets: every VLC frame decoded; points (M, 4, 2)
    the image vertices used; mode "leds" or "panel"; brightness (T,): the transmitter's summed
    light in every frame of the capture, the samples decoded (NaN where no luminaire was found);
    detections (M,) int: the image each pose was solved from, 0 for every pose of a
    region-of-interest capture (its key frame), else the window of `window` frames (None: each
    pose from its own). The poses of one detection are one measurement, repeated: a filter must
    take it in once (`measured`), not once a frame."""

    frame_indices: np.ndarray
    times: np.ndarray
    result: PoseResult
    luminaire: Luminaire
    luminaire_id: int
    packets: list
    points: np.ndarray
    mode: str
    brightness: np.ndarray
    detections: np.ndarray | None = None

    @property
    def measured(self) -> np.ndarray:
        """(M,) bool: the first pose of each detection, the ones that are measurements
        (`vlcpose.track(..., measured=)`); the others repeat an earlier one's."""
        if self.detections is None:
            return np.ones(self.frame_indices.size, dtype=bool)
        first = np.zeros(self.frame_indices.size, dtype=bool)
        first[np.unique(self.detections, return_index=True)[1]] = True
        return first


def _mode(image: np.ndarray) -> str:
    """ "panel" when one bright region dominates, else "leds"."""
    import cv2

    gray = image.astype(np.float32)
    background, bright = float(np.median(gray[::4, ::4])), float(gray.max())
    mask = (gray > background + 0.5 * (bright - background)).astype(np.uint8)
    count, _, stats, _ = cv2.connectedComponentsWithStats(mask)
    areas = np.sort(stats[1:, cv2.CC_STAT_AREA])[::-1]
    if areas.size == 0:
        raise DetectionError("capture: no luminaire is visible (no region brighter than the background)")
    return "panel" if areas[0] > 400 and (areas.size == 1 or areas[0] > 10 * areas[1]) else "leds"


def _detect(image: np.ndarray, mode: str):
    """(vertices (4, 2) in cyclic order, edge_lines (4, 3) or None, hidden (4,))."""
    if mode == "panel":
        found = detect_luminaire(image)
        return found.corners, found.edge_lines, found.hidden
    leds = detect_leds(image, 4)
    angle = np.arctan2(leds[:, 1] - leds[:, 1].mean(), leds[:, 0] - leds[:, 0].mean())
    return leds[np.argsort(angle)], None, np.zeros(4, dtype=bool)


def locate(
    capture: Capture,
    camera: Camera | None = None,
    method: str = "ml",
    chip_rate: float | None = None,
    mode: str | None = None,
    window: int = WINDOW,
    progress=None,
    **options,
) -> Located:
    """Poses from a capture: see the module docstring.

    camera and chip_rate default to the capture's own; mode: "leds", "panel" or None (decided
    from the image); window: frames per geometry window of a full-frame capture (the camera is
    taken to move little within one); progress: called as progress(done, total) while frames are
    processed. options go to `vlcpose.solve` (e.g. sigma_px).
    """
    if not isinstance(capture, Capture):
        raise CaptureError(f"capture must be a vlcpose Capture, got {type(capture).__name__}")
    camera = camera or capture.camera
    chip_rate = chip_rate or capture.chip_rate
    require(camera=camera, chip_rate=chip_rate)
    frames, times = capture.frames, capture.times
    roi = capture.key_frame is not None
    origin = capture.roi_origin if roi else (0, 0)
    starts = [0] if roi else list(range(0, frames.shape[0], window))
    geometry = capture.key_frame[None] if roi else None
    vertices: list[np.ndarray] = []
    lines: list[np.ndarray | None] = []
    hidden: list[np.ndarray] = []
    previous = None
    for count, start in enumerate(starts):
        image = geometry[0] if roi else frames[start : start + window].max(axis=0)
        try:
            # The kind of luminaire is decided on the first window that shows one.
            mode = mode or _mode(image)
            points, edge_lines, gone = _detect(image, mode)
        except DetectionError:
            # The luminaire is out of view or cut in this window: its frames get no pose.
            vertices.append(None), lines.append(None), hidden.append(None)
            continue
        order = np.arange(4) if previous is None else align(previous, points)
        previous = points[order]
        vertices.append(points[order])
        lines.append(lines_for(order, edge_lines))
        hidden.append(gone[order])
        if progress:
            progress(min((count + 1) * (window if not roi else frames.shape[0]), frames.shape[0]), frames.shape[0])
    valid = [w for w, v in enumerate(vertices) if v is not None]
    if not valid:
        raise DetectionError(f"capture: no luminaire found in any of its {frames.shape[0]} frames")
    first = valid[0]

    # The light of each vertex, read where that window's detection put it.
    per_frame = np.zeros(frames.shape[0], int) if roi else np.repeat(np.arange(len(starts)), window)[: frames.shape[0]]
    seen = np.isin(per_frame, valid)
    signal = np.full((4, frames.shape[0]), np.nan)
    for w in valid:
        span = per_frame == w
        signal[:, span] = vertex_brightness(frames[span], vertices[w], origin)
    inside = np.flatnonzero(np.all(np.isfinite(signal[:, seen]), axis=1) & ~hidden[first])
    if inside.size == 0:
        raise DetectionError("capture: no vertex of the luminaire lies inside the frames to read its light")
    try:
        transmitter = int(inside[find_transmitter(signal[inside][:, seen])]) if inside.size > 1 else int(inside[0])
    except VlcError as exc:
        raise DetectionError(f"capture: {exc}") from exc
    packets: list[Packet] = decode(signal[transmitter, seen], times[seen], chip_rate)
    if not packets:
        period = FRAME_CHIPS / chip_rate
        raise CaptureError(
            "capture: the transmitting LED was found but no VLC frame decoded from it"
            f" ({times[-1] - times[0]:.2f} s of frames; at {chip_rate:g} chips/s a VLC frame takes"
            f" {period:.2f} s, and a capture holds a whole one wherever it starts only if it"
            f" lasts {2 * period:.2f} s)"
        )
    keys = {(p.luminaire_id, p.luminaire.vertices_world.tobytes()) for p in packets}
    if len(keys) > 1:
        raise CaptureError("capture: the decoded VLC frames disagree; more than one transmitter in view?")
    luminaire, luminaire_id = packets[0].luminaire, packets[0].luminaire_id

    decoded_at = packets[0].time + FRAME_CHIPS / chip_rate
    chosen = np.flatnonzero(seen & (times >= decoded_at))
    if chosen.size == 0:
        chosen = np.flatnonzero(seen)[-1:]
    direction = reversed_is_better(
        vertices[first], lines[first], hidden[first], transmitter, camera, luminaire, method, options
    )
    order = cyclic(transmitter, direction)
    windows = per_frame[chosen]
    points = np.stack([np.where(hidden[w][order][:, None], np.nan, vertices[w][order]) for w in windows])
    edge = None if lines[first] is None else np.stack([lines_for(order, lines[w]) for w in windows])
    result = solve(points, camera, luminaire, method=method, edge_lines=edge, **options)
    return Located(
        chosen,
        times[chosen],
        result,
        luminaire,
        luminaire_id,
        packets,
        result.points,
        mode,
        signal[transmitter],
        windows,
    )
