"""Detection of a panel luminaire (corners and sub-pixel edge lines) and of point LEDs (centroids)."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..checks import as_float_array
from ..errors import DetectionError
from .lines import fit_line

# Edge refinement: profiles across each edge over its middle part, this far either side.
_EDGE_SPAN = (0.12, 0.88)
_EDGE_SAMPLES = 60
_PROFILE_HALF = 4.0
_HIDDEN_PX = 3.0
_SPOT_RADIUS = 4
_POOL = 4
_BOX_MARGIN = 12


@dataclass(frozen=True, eq=False)
class LuminaireDetection:
    """corners (4, 2) pixels in cyclic order; edge_lines (4, 3), line k from corner k to k + 1,
    (a, b, c) with a^2 + b^2 = 1; hidden (4,) bools: corners behind an occluder, placed at the
    intersection of their two edge lines."""

    corners: np.ndarray
    edge_lines: np.ndarray
    hidden: np.ndarray


def _gray(image, name="image") -> np.ndarray:
    """The image as a 2-D array; integer images keep their type (no full-frame copy), float
    images must be finite and below 1e30; colour is averaged."""
    array = np.asarray(image)
    if array.dtype.kind not in "uif" or array.dtype.kind == "f" and array.dtype.itemsize > 8:
        array = as_float_array(image, name)
    if array.ndim not in (2, 3) or min(array.shape[:2]) < 8:
        raise DetectionError(
            f"{name} must be a 2-D (or colour) image of at least 8 x 8 pixels, got shape {array.shape}"
        )
    if array.dtype.kind == "f" and (not np.all(np.isfinite(array)) or np.abs(array).max() > 1e30):
        raise DetectionError(f"{name} must hold finite pixel values (below 1e30)")
    if array.ndim == 3:
        array = array.mean(axis=2, dtype=np.float32)
    return array


def _levels(gray: np.ndarray):
    """(background, bright) levels: the median of an 8 x 8 subsample, and the maximum."""
    return float(np.median(gray[::8, ::8])), float(gray.max())


def _pooled(gray: np.ndarray) -> np.ndarray:
    """The maximum over each 4 x 4 block: small bright features survive, at a sixteenth of the pixels."""
    # A 4 x 4 dilation sampled every 4th pixel: OpenCV's dilation is far faster than NumPy's
    # reduction over strided axes. Block (i, j) covers rows 4i-1 .. 4i+2 (the anchor is centred).
    source = gray if gray.dtype in (np.uint8, np.uint16, np.float32) else gray.astype(np.float32)
    return cv2.dilate(source, np.ones((_POOL, _POOL), np.uint8))[::_POOL, ::_POOL]


def detect_leds(image, count: int = 4) -> np.ndarray:
    """Intensity-weighted sub-pixel centroids (count, 2) of the `count` brightest compact blobs.

    Blobs are found on the 4 x 4 block maxima of the image; each centroid then weighs the
    full-resolution pixels of a window around the blob by their level above the background (the
    image's median), re-centring the window until it settles. Raises DetectionError when fewer
    blobs are found.
    """
    gray = _gray(image)
    background, bright = _levels(gray)
    if bright - background <= 0:
        raise DetectionError("image: no LED brighter than the background")
    pooled = _pooled(gray)
    mask = (pooled > background + 0.3 * (bright - background)).astype(np.uint8)
    found, labels, stats, centres = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if found - 1 < count:
        raise DetectionError(f"image: found {found - 1} bright blobs, expected {count} LEDs")
    lit = mask.astype(bool)
    flux = np.bincount(labels[lit], weights=pooled[lit].astype(float), minlength=found)[1:]
    chosen = 1 + np.argsort(-flux)[:count]
    return np.array([_centroid(gray, centres[k] * _POOL, background) for k in chosen])


def _centroid(gray: np.ndarray, start: np.ndarray, background: float) -> np.ndarray:
    """Intensity-weighted centroid over a window of radius _SPOT_RADIUS px, re-centred until it
    moves less than 0.01 px; the background is subtracted, not clipped, so that noise does not
    pull the centroid."""
    centre = np.asarray(start, float)
    for _ in range(8):
        c, r = int(round(centre[0])), int(round(centre[1]))
        r0, r1 = max(0, r - _SPOT_RADIUS), min(gray.shape[0], r + _SPOT_RADIUS + 1)
        c0, c1 = max(0, c - _SPOT_RADIUS), min(gray.shape[1], c + _SPOT_RADIUS + 1)
        if r1 <= r0 or c1 <= c0:
            # Noise pulled the centroid off the image: no LED there.
            raise DetectionError("image: an LED blob's centroid left the image")
        patch = gray[r0:r1, c0:c1].astype(np.float64) - background
        total = patch.sum()
        if not total > 0:
            raise DetectionError("image: an LED blob has no flux above the background")
        moved = np.array(
            [
                (patch.sum(axis=0) * np.arange(c0, c1)).sum() / total,
                (patch.sum(axis=1) * np.arange(r0, r1)).sum() / total,
            ]
        )
        settled = np.abs(moved - centre).max() < 0.01 and (int(round(moved[0])), int(round(moved[1]))) == (c, r)
        centre = moved
        if settled:
            break
    return centre


def _bilinear(gray: np.ndarray, points: np.ndarray) -> np.ndarray:
    return cv2.remap(
        gray,
        points[..., 0].astype(np.float32),
        points[..., 1].astype(np.float32),
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REPLICATE,
    )


def _refine_edge(gray, a, b, inside_level, outside_level):
    """Sub-pixel points where the profile across segment a-b crosses the mid level, then a TLS line."""
    direction = (b - a) / np.linalg.norm(b - a)
    normal = np.array([-direction[1], direction[0]])
    along = a + np.linspace(*_EDGE_SPAN, _EDGE_SAMPLES)[:, None] * (b - a)
    offsets = np.linspace(-_PROFILE_HALF, _PROFILE_HALF, int(8 * _PROFILE_HALF) + 1)
    samples = along[:, None, :] + offsets[None, :, None] * normal
    profile = _bilinear(gray, samples)
    mid = 0.5 * (inside_level + outside_level)
    # Orient each profile from inside to outside, then find the first crossing of the mid level.
    if np.mean(profile[:, 0]) < np.mean(profile[:, -1]):
        profile, offsets = profile[:, ::-1], offsets[::-1]
    above = profile >= mid
    crossing = np.argmax(~above[:, 1:] & above[:, :-1], axis=1)
    valid = (~above[:, 1:] & above[:, :-1]).any(axis=1)
    k = crossing[valid]
    rows = np.flatnonzero(valid)
    p0, p1 = profile[rows, k], profile[rows, k + 1]
    fraction = (p0 - mid) / (p0 - p1)
    position = offsets[k] + fraction * (offsets[k + 1] - offsets[k])
    points = along[rows] + position[:, None] * normal
    if points.shape[0] < 5:
        raise DetectionError("image: an edge of the luminaire is too short or too faint to fit")
    return fit_line(points[None])[0]


def detect_luminaire(image) -> LuminaireDetection:
    """A panel luminaire: the brightest large region's four straight edges, refined to sub-pixel
    lines along their middle parts, and the corners as the intersections of consecutive lines.

    An occluder that cuts a corner adds short sides to the region's outline; the four longest
    sides are the luminaire's edges, and a corner that lies off the outline is hidden.
    """
    gray = _gray(image)
    background, bright = _levels(gray)
    if bright - background <= 0:
        raise DetectionError("image: nothing brighter than the background")
    threshold = background + 0.5 * (bright - background)
    # Locate the region on the 4 x 4 block maxima, then outline it at full resolution inside its box.
    # A panel is large: plain subsampling finds it (point LEDs need the block maxima instead).
    coarse = (gray[::_POOL, ::_POOL] > threshold).astype(np.uint8)
    contours, _ = cv2.findContours(coarse, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    if not contours:
        raise DetectionError("image: no luminaire found")
    x, y, w, h = cv2.boundingRect(max(contours, key=cv2.contourArea))
    r0, c0 = max(0, _POOL * (y - 1)), max(0, _POOL * (x - 1))
    r1, c1 = min(gray.shape[0], _POOL * (y + h + 1)), min(gray.shape[1], _POOL * (x + w + 1))
    region_mask = (gray[r0:r1, c0:c1] > threshold).astype(np.uint8)
    contours, _ = cv2.findContours(region_mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE, offset=(c0, r0))
    if not contours:
        raise DetectionError("image: no luminaire found")
    contour = max(contours, key=cv2.contourArea)
    if cv2.contourArea(contour) < 100:
        raise DetectionError("image: no luminaire found (the brightest region is under 100 px)")
    polygon = cv2.approxPolyDP(contour, 0.01 * cv2.arcLength(contour, True), True)[:, 0, :].astype(float)
    if polygon.shape[0] < 4:
        raise DetectionError("image: the bright region is not a quadrilateral")
    sides = np.linalg.norm(np.roll(polygon, -1, axis=0) - polygon, axis=1)
    keep = np.sort(np.argsort(-sides)[:4])
    inside = float(np.median(gray[r0:r1:4, c0:c1:4][region_mask[::4, ::4] > 0]))
    # Sub-pixel work on a float copy of the luminaire's bounding box only.
    x, y, w, h = cv2.boundingRect(contour)
    r0, c0 = max(0, y - _BOX_MARGIN), max(0, x - _BOX_MARGIN)
    box = gray[r0 : y + h + _BOX_MARGIN, c0 : x + w + _BOX_MARGIN].astype(np.float32)
    offset = np.array([c0, r0], float)
    lines = np.array(
        [
            _refine_edge(box, polygon[i] - offset, polygon[(i + 1) % polygon.shape[0]] - offset, inside, background)
            for i in keep
        ]
    )
    # Back to full-image coordinates: a u + b v + c = 0 with u = u' + c0, v = v' + r0.
    lines[:, 2] -= lines[:, 0] * offset[0] + lines[:, 1] * offset[1]
    meets = []
    for k in range(4):
        meet = np.cross(lines[k - 1], lines[k])
        if abs(meet[2]) < 1e-12:
            raise DetectionError("image: two adjacent edges of the luminaire are parallel")
        meets.append(meet[:2] / meet[2])
    corners = np.array(meets)
    outline = contour[:, 0, :].astype(float)
    distance = np.min(np.linalg.norm(outline[None, :, :] - corners[:, None, :], axis=-1), axis=1)
    # Corner k starts edge k: reorder the lines so that line k runs from corner k to corner k + 1.
    return LuminaireDetection(corners, lines, distance > _HIDDEN_PX)
