"""Detection of a panel luminaire (corners and sub-pixel edge lines) and of point LEDs (centroids)."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .._checks import as_float_array
from ..errors import VlcposeError
from ..sim.paper import fit_line

# Edge refinement: profiles across each edge over its middle part, this far either side.
_EDGE_SPAN = (0.12, 0.88)
_EDGE_SAMPLES = 60
_PROFILE_HALF = 4.0
_HIDDEN_PX = 3.0
_SPOT_RADIUS = 4


class DetectionError(VlcposeError):
    """No luminaire, or not the expected number of LEDs, in an image."""


@dataclass(frozen=True, eq=False)
class LuminaireDetection:
    """corners (4, 2) pixels in cyclic order; edge_lines (4, 3), line k from corner k to k + 1,
    (a, b, c) with a^2 + b^2 = 1; hidden (4,) bools: corners behind an occluder, placed at the
    intersection of their two edge lines."""

    corners: np.ndarray
    edge_lines: np.ndarray
    hidden: np.ndarray


def _gray(image, name="image") -> np.ndarray:
    array = as_float_array(image, name)
    if array.ndim not in (2, 3) or min(array.shape[:2]) < 8:
        raise DetectionError(f"{name} must be a 2-D (or colour) image of at least 8 x 8 pixels, got shape {array.shape}")
    if not np.all(np.isfinite(array)) or np.abs(array).max() > 1e30:
        raise DetectionError(f"{name} must hold finite pixel values (below 1e30)")
    if array.ndim == 3:
        array = array.mean(axis=2)
    return np.ascontiguousarray(array, dtype=np.float32)


def _levels(gray: np.ndarray):
    """(background, bright) levels: the median of a 4 x 4 subsample, and the maximum."""
    return float(np.median(gray[::4, ::4])), float(gray.max())


def detect_leds(image, count: int = 4) -> np.ndarray:
    """Intensity-weighted sub-pixel centroids (count, 2) of the `count` brightest compact blobs.

    Each centroid weighs the pixels of a window around the blob by their level above the
    background (the image's median). Raises DetectionError when fewer blobs are found.
    """
    gray = _gray(image)
    background, bright = _levels(gray)
    if bright - background <= 0:
        raise DetectionError("image: no LED brighter than the background")
    mask = (gray > background + 0.3 * (bright - background)).astype(np.uint8)
    found, labels, stats, centres = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if found - 1 < count:
        raise DetectionError(f"image: found {found - 1} bright blobs, expected {count} LEDs")
    lit = mask.astype(bool)
    flux = np.bincount(labels[lit], weights=gray[lit], minlength=found)[1:] - background * stats[1:, cv2.CC_STAT_AREA]
    chosen = 1 + np.argsort(-flux)[:count]
    return np.array([_centroid(gray, centres[k], background) for k in chosen])


def _centroid(gray: np.ndarray, start: np.ndarray, background: float) -> np.ndarray:
    """Intensity-weighted centroid over a window of radius _SPOT_RADIUS px, re-centred twice;
    the background is subtracted, not clipped, so that noise does not pull the centroid."""
    centre = np.asarray(start, float)
    for _ in range(3):
        c, r = int(round(centre[0])), int(round(centre[1]))
        r0, r1 = max(0, r - _SPOT_RADIUS), min(gray.shape[0], r + _SPOT_RADIUS + 1)
        c0, c1 = max(0, c - _SPOT_RADIUS), min(gray.shape[1], c + _SPOT_RADIUS + 1)
        patch = gray[r0:r1, c0:c1] - background
        total = patch.sum()
        if not total > 0:
            raise DetectionError("image: an LED blob has no flux above the background")
        centre = np.array([(patch.sum(axis=0) * np.arange(c0, c1)).sum() / total,
                           (patch.sum(axis=1) * np.arange(r0, r1)).sum() / total])
    return centre


def _bilinear(gray: np.ndarray, points: np.ndarray) -> np.ndarray:
    return cv2.remap(gray, points[..., 0].astype(np.float32), points[..., 1].astype(np.float32),
                     cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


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
    mask = (gray > threshold).astype(np.uint8)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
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
    inside = float(np.median(gray[::2, ::2][mask[::2, ::2] > 0]))
    lines = np.array([_refine_edge(gray, polygon[i], polygon[(i + 1) % polygon.shape[0]], inside, background)
                      for i in keep])
    corners = []
    for k in range(4):
        meet = np.cross(lines[k - 1], lines[k])
        if abs(meet[2]) < 1e-12:
            raise DetectionError("image: two adjacent edges of the luminaire are parallel")
        corners.append(meet[:2] / meet[2])
    corners = np.array(corners)
    outline = contour[:, 0, :].astype(float)
    distance = np.min(np.linalg.norm(outline[None, :, :] - corners[:, None, :], axis=-1), axis=1)
    # Corner k starts edge k: reorder the lines so that line k runs from corner k to corner k + 1.
    return LuminaireDetection(corners, lines, distance > _HIDDEN_PX)
