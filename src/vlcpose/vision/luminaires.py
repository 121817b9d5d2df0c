"""Every panel luminaire in an image: corners from sub-pixel edge lines, also when the image
border cuts a panel.

Each bright region (threshold half-way between the background and the brightest level) is
outlined and its outline simplified to a polygon. Sides that run along the image border are the
border's, not the panel's; of the others, the four longest are the panel's edges (an occluder
that cuts a corner adds short sides: `detect.detect_luminaire`'s rule). Each edge is refined to
a sub-pixel line. A corner is where two consecutive edges meet: on the outline when nothing
separates them, else (the border between them) outside the image, recovered from the two lines
when they are far from parallel. Two consecutive edges that are near parallel are opposite
edges with a whole edge out of view between them: the two corners of the missing edge are NaN.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .detect import DetectionError, _BOX_MARGIN, _gray, _levels, _refine_edge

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


@dataclass(frozen=True, eq=False)
class Panel:
    """One detected luminaire: corners (4, 2) pixels in the image's cyclic order (NaN for a corner
    that cannot be recovered), recovered (4,) bools (a corner not on the outline: outside the
    image or behind an occluder, placed where its two edge lines meet), centre (2,) the centroid
    of the bright region, area in pixels, box (row0, row1, col0, col1) of the region."""

    corners: np.ndarray
    recovered: np.ndarray
    centre: np.ndarray
    area: float
    box: tuple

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
        if _angle_deg(lines[k - 1], lines[k]) < _MIN_CORNER_DEG or point is None or np.any(np.abs(point - centre) > limit):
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
