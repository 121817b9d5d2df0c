"""Every luminaire in an image: panels, corners from sub-pixel edge lines, also when the image
border cuts a panel; and four-LED arrays, corners the centroids of four point LEDs grouped.

Each bright region (threshold half-way between the background and the brightest level) is
outlined and its outline simplified to a polygon. Sides that run along the image border are the
border's, not the panel's; of the others, the four longest are the panel's edges (an occluder
that cuts a corner adds short sides: `detect.detect_luminaire`'s rule). Each edge is refined to
a sub-pixel line. A corner is where two consecutive edges meet: on the outline when nothing
separates them, else (the border between them) outside the image, recovered from the two lines
when they are far from parallel. Two consecutive edges that are near parallel are opposite
edges with a whole edge out of view between them: the two corners of the missing edge are NaN.

Four-LED arrays (`detect_led_arrays`): the small bright blobs (under a panel's least area) are
the candidate LEDs, each at its intensity-weighted centroid. Four of them are one array when
they lie closer to one another than any of them lies to another blob: each blob with its three
nearest, taken as a group only if the group's widest span is shorter than the gap from it to the
nearest blob outside (then every member finds the same group). Arrays must therefore lie
farther apart than an array's widest span (its diagonal): in a grid with narrower gaps four LEDs
across a gap form a quadrilateral too, so no grouping is safe, and no array is found there,
never a wrong one. An array with a LED out of view, hidden, or dark
for a whole window has three blobs and is dropped for that window.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import DetectionError
from .detect import _BOX_MARGIN, _centroid, _gray, _levels, _refine_edge

# A side whose two ends lie within this many pixels of one image border is the border's.
_BORDER_PX = 2.5
# The least length of a side refined to an edge line, pixels.
_MIN_EDGE_PX = 12.0
# The least area of a region taken for a luminaire, pixels.
_MIN_AREA_PX = 150.0
# Two consecutive edges closer than this to parallel meet nowhere useful (a whole edge is missing).
_MIN_CORNER_DEG = 25.0
# A corner recovered from the lines may lie at most this far outside the image, in image sizes.
_OUTSIDE_LIMIT = 1.0
# A point LED's blob is found above this fraction of the way from the background to the
# brightest level: lower than a panel's half-way, as a blurred LED peaks below the level of a
# panel with its transmitter on (as `detect.detect_leds` finds LEDs).
_LED_THRESHOLD = 0.25
# The least area of a LED's blob, pixels: a single noisy pixel is not a LED.
_MIN_LED_AREA_PX = 2
# An array's four LEDs make a quadrilateral whose every corner turns by more than this, degrees
# from straight (three near collinear blobs are not an array's corners).
_MIN_LED_TURN_DEG = 20.0


@dataclass(frozen=True, eq=False)
class Panel:
    """One detected luminaire: corners (4, 2) pixels in the image's cyclic order (NaN for a corner
    that cannot be recovered), recovered (4,) bools (a corner not on the outline: outside the
    image or behind an occluder, placed where its two edge lines meet), centre (2,) the centroid
    of the bright region, area in pixels, box (row0, row1, col0, col1) of the region; kind
    "panel" or "leds". For an array, recovered is all False, centre the mean of its LEDs, area
    that of their quadrilateral and box the LEDs' with `_BOX_MARGIN`."""

    corners: np.ndarray
    recovered: np.ndarray
    centre: np.ndarray
    area: float
    box: tuple
    kind: str = "panel"  # "panel", or "leds" for a four-LED array (its corners the LEDs' centroids)

    @property
    def seen(self) -> int:
        """How many corners are known."""
        return int(np.isfinite(self.corners[:, 0]).sum())


def _on_border(a, b, shape) -> bool:
    rows, cols = shape
    for axis, limit in ((0, 0.0), (0, cols - 1.0), (1, 0.0), (1, rows - 1.0)):
        if abs(a[axis] - limit) <= _BORDER_PX and abs(b[axis] - limit) <= _BORDER_PX:
            return True
    return False


def _meet(l1, l2):
    point = np.cross(l1, l2)
    return None if abs(point[2]) < 1e-12 else point[:2] / point[2]


def _angle_deg(l1, l2) -> float:
    """The angle between two lines, degrees in [0, 90]."""
    cosine = abs(l1[0] * l2[0] + l1[1] * l2[1]) / (np.hypot(*l1[:2]) * np.hypot(*l2[:2]))
    return float(np.degrees(np.arccos(min(cosine, 1.0))))


def _panel(gray, labels, index, stats, centroid, background) -> Panel | None:
    x, y, w, h, area = stats
    r0, c0 = max(0, y - _BOX_MARGIN), max(0, x - _BOX_MARGIN)
    r1, c1 = min(gray.shape[0], y + h + _BOX_MARGIN), min(gray.shape[1], x + w + _BOX_MARGIN)
    mine = labels[r0:r1, c0:c1] == index
    contours, _ = cv2.findContours(mine.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE, offset=(c0, r0))
    contour = max(contours, key=cv2.contourArea)
    polygon = cv2.approxPolyDP(contour, 0.01 * cv2.arcLength(contour, True), True)[:, 0, :].astype(float)
    if polygon.shape[0] < 3:
        return None
    n = polygon.shape[0]
    ends = [(polygon[i], polygon[(i + 1) % n]) for i in range(n)]
    border = np.array([_on_border(a, b, gray.shape) for a, b in ends])
    length = np.array([np.linalg.norm(b - a) for a, b in ends])
    candidates = np.flatnonzero(~border & (length >= _MIN_EDGE_PX))
    if candidates.size < 2:
        return None
    keep = np.sort(candidates[np.argsort(-length[candidates])[:4]])
    # The region alone, others' light set to the background, for the sub-pixel profiles.
    box = gray[r0:r1, c0:c1].astype(np.float32)
    others = (labels[r0:r1, c0:c1] != index) & (labels[r0:r1, c0:c1] > 0)
    box[others] = background
    inside = float(np.median(box[mine]))
    offset = np.array([c0, r0], float)
    lines = []
    for i in keep:
        try:
            line = _refine_edge(box, ends[i][0] - offset, ends[i][1] - offset, inside, background)
        except DetectionError:
            return None
        line[2] -= line[0] * offset[0] + line[1] * offset[1]
        lines.append(line)
    corners, recovered = _corners(keep, lines, border, n, gray.shape)
    if corners is None:
        return None
    return Panel(corners, recovered, np.asarray(centroid, float), float(area), (r0, r1, c0, c1))


def _corners(keep, lines, border, sides, shape):
    """(corners (4, 2), recovered (4,)) from the kept sides (polygon indices `keep`, in cyclic
    order) and their lines, corner k where edge k - 1 meets edge k; (None, None) when the edges
    do not make a quadrilateral. Between kept sides that are consecutive edges lies one corner;
    between near-parallel ones a whole edge is missing, and with it two corners."""
    m = len(keep)
    limit = _OUTSIDE_LIMIT * max(shape)
    centre = np.array(shape[::-1], float) / 2

    def joined(k):
        """Whether kept side k - 1 runs straight into kept side k on the outline."""
        return (keep[k] - keep[k - 1]) % sides == 1

    def corner(k):
        point = _meet(lines[k - 1], lines[k])
        if (
            _angle_deg(lines[k - 1], lines[k]) < _MIN_CORNER_DEG
            or point is None
            or np.any(np.abs(point - centre) > limit)
        ):
            return None
        return point

    if m == 2:
        # Two edges: one corner where they meet on the outline's side, the other three unknown.
        k = 1 if joined(1) else 0
        point = corner(k)
        if point is None:
            return None, None
        corners = np.full((4, 2), np.nan)
        corners[1] = point
        recovered = np.ones(4, bool)
        recovered[1] = not joined(k)
        return corners, recovered
    corners, recovered = [], []
    for k in range(m):
        point = corner(k)
        if point is None:
            corners.extend([(np.nan, np.nan)] * 2)
            recovered.extend([True, True])
        else:
            corners.append(tuple(point))
            recovered.append(not joined(k))
    if len(corners) != 4:
        return None, None
    return np.array(corners, float), np.array(recovered, bool)


def detect_panels(image, min_area_px: float = _MIN_AREA_PX) -> list[Panel]:
    """Every panel luminaire in `image` (2-D or colour): a `Panel` per bright region of at least
    `min_area_px` pixels whose edges could be fitted, largest first. A region of which fewer than
    two edges are seen, or whose edges cannot be fitted, is left out."""
    gray = _gray(image)
    background, bright = _levels(gray)
    if bright - background <= 0:
        return []
    mask = (gray > background + 0.5 * (bright - background)).astype(np.uint8)
    count, labels, stats, centroids = cv2.connectedComponentsWithStats(mask, connectivity=8)
    panels = []
    for index in np.argsort(-stats[1:, cv2.CC_STAT_AREA]) + 1:
        if stats[index, cv2.CC_STAT_AREA] < min_area_px:
            break
        panel = _panel(gray, labels, index, stats[index], centroids[index], background)
        if panel is not None:
            panels.append(panel)
    return panels


def _led_blobs(gray, background, bright, min_area_px) -> np.ndarray:
    """(N, 2) sub-pixel centroids of the bright blobs smaller than a panel's least area."""
    mask = (gray > background + _LED_THRESHOLD * (bright - background)).astype(np.uint8)
    count, _, stats, centroids = cv2.connectedComponentsWithStats(mask, connectivity=8)
    area = stats[1:, cv2.CC_STAT_AREA]
    chosen = 1 + np.flatnonzero((area >= _MIN_LED_AREA_PX) & (area < min_area_px))
    points = []
    for k in chosen:
        try:
            points.append(_centroid(gray, centroids[k], background))
        except DetectionError:
            continue  # no flux above the background: not a LED
    return np.array(points, float).reshape(-1, 2)


def _cyclic(points: np.ndarray) -> np.ndarray | None:
    """The four points in cyclic order (by angle about their mean), or None when they do not make
    a convex quadrilateral with every corner turning by more than _MIN_LED_TURN_DEG."""
    around = points - points.mean(axis=0)
    ordered = points[np.argsort(np.arctan2(around[:, 1], around[:, 0]))]
    before, after = ordered - np.roll(ordered, 1, axis=0), np.roll(ordered, -1, axis=0) - ordered
    cross = before[:, 0] * after[:, 1] - before[:, 1] * after[:, 0]
    dot = np.sum(before * after, axis=1)
    turn = np.degrees(np.arctan2(np.abs(cross), dot))
    if not (np.all(cross > 0) or np.all(cross < 0)) or turn.min() <= _MIN_LED_TURN_DEG:
        return None
    return ordered


def detect_led_arrays(image, min_area_px: float = _MIN_AREA_PX) -> list[Panel]:
    """Every four-LED array in `image` (2-D or colour): a `Panel` of kind "leds" per group of four
    blobs (smaller than `min_area_px`) that lie closer to one another than to any other blob and
    make a convex quadrilateral (module docstring), largest first."""
    gray = _gray(image)
    background, bright = _levels(gray)
    if bright - background <= 0:
        return []
    points = _led_blobs(gray, background, bright, min_area_px)
    if points.shape[0] < 4:
        return []
    distance = np.linalg.norm(points[:, None] - points[None], axis=-1)
    groups = set()
    for i in range(points.shape[0]):
        group = np.sort(np.argsort(distance[i], kind="stable")[:4])
        inside = distance[np.ix_(group, group)]
        rest = np.delete(distance[group], group, axis=1)
        # Widest span within against the nearest blob without: a group that a fifth blob comes
        # as near to could as well have been made with it.
        if rest.size and rest.min() <= inside.max():
            continue
        groups.add(tuple(group.tolist()))
    arrays = []
    for members in groups:
        corners = _cyclic(points[list(members)])
        if corners is None:
            continue
        following = np.roll(corners, -1, axis=0)
        area = 0.5 * abs(float(np.sum(corners[:, 0] * following[:, 1] - corners[:, 1] * following[:, 0])))
        low, high = np.floor(corners.min(axis=0)).astype(int), np.ceil(corners.max(axis=0)).astype(int)
        box = (
            max(0, low[1] - _BOX_MARGIN),
            min(gray.shape[0], high[1] + _BOX_MARGIN + 1),
            max(0, low[0] - _BOX_MARGIN),
            min(gray.shape[1], high[0] + _BOX_MARGIN + 1),
        )
        arrays.append(Panel(corners, np.zeros(4, bool), corners.mean(axis=0), area, box, "leds"))
    arrays.sort(key=lambda a: -a.area)
    return arrays


def detect_luminaires(image, min_area_px: float = _MIN_AREA_PX) -> list[Panel]:
    """Every luminaire in `image`: the panels of `detect_panels` (largest first), then the
    four-LED arrays of `detect_led_arrays`."""
    return detect_panels(image, min_area_px) + detect_led_arrays(image, min_area_px)
