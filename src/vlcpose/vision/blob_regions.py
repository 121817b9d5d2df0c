"""The regions of a photo that may be tone beacons, and each one's blob: its support and light
above the background, its bands, shape and centre (`find_blobs` calls `_regions`)."""

from __future__ import annotations

import math

import cv2
import numpy as np

from .blob_centre import core_centre, light_centroid, outline_centre
from .blobs import Blob, Rejected
from .detect import _POOL
from .tones import fit_bands

# A blob is the pixels above the background by this many of the photo's noise standard
# deviations (or these DN, for a photo whose dark pixels are all one value): low enough to hold
# a glow's faint outskirts, whose bands are the blob's bands too.
_SUPPORT_SIGMAS = 6.0


_SUPPORT_DN = 4.0


# ... and its brightest pixel this far above it: fainter light has too little signal for its
# bands to be read (a wall lit by the room, the far glow of another light).
_SEED_SIGMAS = 12.0


_SEED_DN = 16.0


# A blob's outline fits its circle to within this fraction of its radius (or a pixel), else
# its outline is not a disc's and its centre is its light's centroid.
_MAX_OUTLINE_RESIDUAL = 0.06


# A region flatter than this (its second moments' minor over major axis) is not one LED: a
# reflection's streak or a strip of window is far flatter, while a defocused LED's patch can be
# 0.55 as wide as long (Luxapose's rig photos) and one seen 40 degrees off its axis 0.77.
_MIN_AXIS_RATIO = 0.4


# An outline flatter than this is not a disc's: its centre is its light's centroid.
_MIN_OUTLINE_RATIO = 0.55


_SATURATED = 250


# A bright region of fewer lit pixels is a speck (a hot pixel, a glint).
_SPECK = 30


_CORE_SHARE = 0.25


def _regions(
    readout_axis,
    grey,
    mask,
    pooled,
    seed,
    reach,
    background,
    noise,
    period_rows,
    banded,
    min_radius_px,
    max_radius_px,
    min_band_contrast,
    centre,
):
    """(blobs, rejected) of the bright regions of `mask` (pooled), their pieces closed along
    `readout_axis` (one band period of the lowest tone apart at most)."""
    line = np.ones((reach, 1) if readout_axis == 0 else (1, reach), np.uint8)
    merged = cv2.dilate(cv2.morphologyEx(mask, cv2.MORPH_CLOSE, line), np.ones((3, 3), np.uint8))
    count, labels, stats, _ = cv2.connectedComponentsWithStats(merged, connectivity=8)
    height, width = grey.shape
    blobs, rejected = [], []
    for k in range(1, count):
        x, y, w, h = stats[k, :4]
        box = (y * _POOL, min(height, (y + h) * _POOL), x * _POOL, min(width, (x + w) * _POOL))
        region = labels[y : y + h, x : x + w] == k
        if not (pooled[y : y + h, x : x + w][region] >= seed).any():
            continue
        for result in _region_blobs(
            grey,
            box,
            region,
            readout_axis,
            background,
            noise,
            period_rows,
            banded,
            min_radius_px,
            max_radius_px,
            min_band_contrast,
            centre,
        ):
            (rejected if isinstance(result, Rejected) else blobs).append(result)
    return blobs, rejected


def _region_blobs(
    grey, box, region, readout_axis, background, noise, period_rows, banded, min_radius, max_radius, min_contrast, asked
) -> list:
    """The Blob or Rejected of each light of one bright region (its box in the photo and its
    pooled mask): a region of the pooled image can hold several lights whose glows touch (a
    beacon beside a lamp), each its own blob at full resolution."""
    r0, r1, c0, c1 = box
    window = grey[r0:r1, c0:c1].astype(np.float32)
    inside = np.repeat(np.repeat(region, _POOL, axis=0), _POOL, axis=1)[: r1 - r0, : c1 - c0]
    outside = window[~inside]
    # The light's own background: the box's pixels outside the region, where there are enough
    # (a lit wall behind a lamp), else the photo's.
    local = float(np.median(outside)) if outside.size >= 64 else background
    light = window - np.float32(local)
    # Saturated pixels of the 3 x 3 median: a hot pixel is not a core.
    saturated = cv2.medianBlur(window, 3) >= _SATURATED
    if readout_axis == 1:
        light, inside, saturated = light.T, inside.T, saturated.T
    light, inside, saturated = (np.ascontiguousarray(a) for a in (light, inside, saturated))
    smooth = cv2.medianBlur(light, 3)
    lit = (smooth > max(_SUPPORT_SIGMAS * noise, _SUPPORT_DN)) & inside
    if lit.sum() < _SPECK:
        return [Rejected(_image_point(box, readout_axis, _peak(smooth)), "too small")]
    # The dark bands within a blob are closed along the readout (one band period of the lowest
    # tone), so that its region does not depend on where its bands fall.
    line = np.ones((int(period_rows) + 1, 1), np.uint8)
    closed = cv2.morphologyEx(lit.astype(np.uint8), cv2.MORPH_CLOSE, line).astype(bool) & inside
    seed = max(_SEED_SIGMAS * noise, _SEED_DN)
    results = []
    for support in _lights(closed, smooth, seed, line):
        results.append(
            _blob(
                support,
                light,
                smooth,
                saturated,
                box,
                grey.shape,
                readout_axis,
                noise,
                period_rows,
                banded,
                min_radius,
                max_radius,
                min_contrast,
                asked,
            )
        )
    return results or [Rejected(_image_point(box, readout_axis, _peak(smooth)), "too small")]


def _lights(closed: np.ndarray, smooth: np.ndarray, seed: float, line: np.ndarray) -> list[np.ndarray]:
    """The region of each light in a window's band-closed mask: its connected parts that reach
    `seed`, each split between the cores it holds (its pixels at `seed` and a quarter of its
    peak or more, closed along the readout, of `_SPECK` pixels or more), every pixel to the
    nearest core: two lights whose faint glows touch are two blobs."""
    count, labels = cv2.connectedComponents(closed.astype(np.uint8), connectivity=8)
    parts = []
    for k in range(1, count):
        support = labels == k
        # A core reaches a quarter of the part's peak too: a bulb's fainter halo beside it, or a
        # glint in its glow, is not a light of its own.
        level = max(seed, _CORE_SHARE * float(smooth[support].max()))
        bright = cv2.morphologyEx((smooth >= level).astype(np.uint8), cv2.MORPH_CLOSE, line).astype(bool) & support
        cores, core_labels, stats, _ = cv2.connectedComponentsWithStats(bright.astype(np.uint8), connectivity=8)
        big = [j for j in range(1, cores) if stats[j, cv2.CC_STAT_AREA] >= _SPECK]
        if len(big) <= 1:
            if big or smooth[support].max() >= seed:
                parts.append(support)
            continue
        # Each pixel to its nearest core: the distance transform's labels of the cores' pixels.
        kept = np.isin(core_labels, big)
        _, nearest = cv2.distanceTransformWithLabels(
            (~kept).astype(np.uint8), cv2.DIST_L2, 5, labelType=cv2.DIST_LABEL_PIXEL
        )
        pixel_core = np.zeros(nearest.max() + 1, np.int32)
        rows, cols = np.nonzero(kept)
        pixel_core[nearest[rows, cols]] = core_labels[rows, cols]
        assigned = pixel_core[nearest]
        parts.extend(support & (assigned == j) for j in big)
    return parts


def _blob(
    support,
    light,
    smooth,
    saturated,
    box,
    shape,
    readout_axis,
    noise,
    period_rows,
    banded,
    min_radius,
    max_radius,
    min_contrast,
    asked,
):
    """The Blob of one light (its region `support` in the window, sensor rows as rows), or the
    Rejected it is."""
    r0, _, c0, _ = box
    area = float(support.sum())
    radius = math.sqrt(area / math.pi)
    rows_used = np.flatnonzero(support.any(axis=1))
    first, last = int(rows_used[0]), int(rows_used[-1]) + 1
    weight = np.where(support, np.maximum(smooth, 0.0), 0.0)
    rows, cols = np.indices(weight.shape)
    centre_guess = _image_point(
        box, readout_axis, ((weight * cols).sum() / weight.sum(), (weight * rows).sum() / weight.sum())
    )
    if radius < min_radius:
        return Rejected(centre_guess, "too small")
    cut = _cut(support, box, shape, readout_axis)
    if not any(cut) and _moment_axis_ratio(support) < _MIN_AXIS_RATIO:
        return Rejected(centre_guess, "not a disc")
    if radius > max_radius:
        return Rejected(centre_guess, "too large")
    variance = _pixel_variance(light, support & ~saturated, noise)
    chord = support.sum(axis=1)[first:last].astype(float)
    # Each row's mean over its chord: the bands' wave times the blob's mean light in the row,
    # which for an even disc is flat and for a glow a smooth bell (the chords' lengths, which
    # the dark bands would otherwise cut into the envelope, divided out).
    profile = np.where(support, light, 0.0).sum(axis=1)[first:last] / chord
    profile_noise = np.sqrt(np.where(support, variance, 0.0).sum(axis=1)[first:last]) / chord
    if banded:
        bands = fit_bands(profile, profile_noise)
        if bands.reason == "too few rows":
            return Rejected(centre_guess, "too small")
        if bands.reason or bands.contrast < min_contrast:
            return Rejected(centre_guess, "no bands")
    else:
        # A global shutter has no bands to require; the profile's fit is kept for a caller that
        # knows better (`tones.measure_frequency` with a row_time).
        bands = fit_bands(profile, profile_noise)
    # A row's end at the image's edge is no outline; a circle fits the rest of it.
    outline = outline_centre(np.where(support, smooth, 0.0), cut[2], cut[3]) if asked in ("auto", "outline") else None
    is_disc = (
        outline is not None
        and outline[3] <= max(_MAX_OUTLINE_RESIDUAL * outline[1], 1.0)
        and outline[4] >= _MIN_OUTLINE_RATIO
        and min_radius <= outline[1] <= max_radius
    )
    estimator = asked
    if asked == "auto":
        estimator = "outline" if is_disc else "centroid"
    period = 1.0 / bands.cycles_per_row if banded else period_rows
    if estimator == "outline":
        if not is_disc:
            return Rejected(centre_guess, "not a disc")
        centre, radius, covariance = outline[0], outline[1], outline[2]
    elif estimator == "core":
        found = core_centre(support[first:last], saturated[first:last], period)
        if found is None:
            return Rejected(centre_guess, "no core")
        centre, covariance = found[0] + (0.0, first), found[1]
    else:
        wave = bands.wave if banded else None
        # The window's first profile row and first column in the photo, in the sensor's frame.
        origin = (first + (r0 if readout_axis == 0 else c0), c0 if readout_axis == 0 else r0)
        found = light_centroid(
            light[first:last],
            support[first:last],
            saturated[first:last],
            wave,
            period,
            cut,
            without_core=estimator == "glow",
            origin=origin,
        )
        if found is None:
            return Rejected(centre_guess, "cut by the image's edge")
        centre, covariance = found[0] + (0.0, first), found[1]
    centre_image = _image_point(box, readout_axis, centre)
    if readout_axis == 1:
        covariance = covariance[::-1, ::-1]
    sigma = math.sqrt(0.5 * float(np.trace(covariance)))
    along = r0 if readout_axis == 0 else c0
    saturated_fraction = float(saturated[support].mean())
    return Blob(
        centre_image,
        covariance,
        sigma,
        estimator,
        float(radius),
        readout_axis,
        first + along,
        profile,
        profile_noise,
        chord,
        bands,
        bands.contrast,
        saturated_fraction,
        any(cut),
    )


def _peak(values: np.ndarray) -> np.ndarray:
    """(c, r) of the largest value of a window (sensor rows as rows)."""
    r, c = np.unravel_index(int(np.argmax(values)), values.shape)
    return np.array([float(c), float(r)])


def _image_point(box, readout_axis: int, point) -> np.ndarray:
    """A window point (c along the sensor's rows, r across them) in the photo's pixels (u, v)."""
    r0, _, c0, _ = box
    c, r = point
    return np.array([c0 + c, r0 + r]) if readout_axis == 0 else np.array([c0 + r, r0 + c])


def _cut(support: np.ndarray, box, shape, readout_axis: int) -> tuple[bool, bool, bool, bool]:
    """Whether the blob's region reaches the photo's edge at the window's (sensor frame) first
    row, last row, first column, last column."""
    r0, r1, c0, c1 = box
    top, bottom, left, right = (r0 == 0, r1 == shape[0], c0 == 0, c1 == shape[1])
    # In the sensor's frame of a portrait photo, rows are the image's columns.
    edges = (top, bottom, left, right) if readout_axis == 0 else (left, right, top, bottom)
    return (
        bool(edges[0] and support[0].any()),
        bool(edges[1] and support[-1].any()),
        bool(edges[2] and support[:, 0].any()),
        bool(edges[3] and support[:, -1].any()),
    )


def _moment_axis_ratio(mask: np.ndarray) -> float:
    """The minor over the major axis of the ellipse of the region's second moments."""
    moments = cv2.moments(mask.astype(np.uint8), binaryImage=True)
    if moments["m00"] <= 0:
        return 0.0
    a, b, c = moments["mu20"], moments["mu11"], moments["mu02"]
    spread = math.sqrt(((a - c) / 2) ** 2 + b * b)
    major, minor = (a + c) / 2 + spread, (a + c) / 2 - spread
    return math.sqrt(max(minor, 0.0) / major) if major > 0 else 0.0


def _pixel_variance(light: np.ndarray, unsaturated: np.ndarray, noise: float) -> np.ndarray:
    """(R, C) each pixel's noise variance, DN^2: the dark pixels' noise^2 plus a gain times its
    light (photon noise), the gain measured on the blob itself from the second differences along
    the rows (which no band changes) of its unsaturated pixels, noise^2 at the least."""
    second = light[:, 1:-1] - 0.5 * (light[:, :-2] + light[:, 2:])
    usable = unsaturated[:, 1:-1] & unsaturated[:, :-2] & unsaturated[:, 2:]
    level = light[:, 1:-1]
    bright = usable & (level > 10 * noise)
    gain = 0.0
    if bright.sum() >= 50:
        # A difference of a pixel and its two neighbours' mean has 1.5 times a pixel's variance,
        # and the median of a squared normal deviate is 0.455 of its mean.
        ratio = second[bright] ** 2 / (1.5 * 0.455 * level[bright])
        gain = max(float(np.median(ratio)) - noise**2 / float(np.median(level[bright])), 0.0)
    return noise**2 + gain * np.maximum(light, 0.0)
