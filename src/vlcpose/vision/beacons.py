"""Tone beacons in a rolling-shutter photo: the LED blobs, each one's tone from its bands, and
which of a site's beacons each blob is.

A beacon's blob is the LED's light crossed by bands: every sensor row is scaled by how long the
LED was on during that row's exposure, so bright and dark bands alternate `1 / (f row_time)`
rows apart across the whole of it, core and glow alike, and cut it into pieces. Real LEDs
(docs/photos.md, "What a real LED looks like") are a saturated core some 25-35 px wide in a
diffuse glow 100-200 px across, or an even disc (a frosted bulb), or an irregular patch (a
defocused LED); a photo also holds windows, fixtures and reflections. The functions here take
one photo at a time: `find_blobs` (pieces merged into blobs, each blob's centre and its
standard error, its light per sensor row and its bands), `tones.measure_frequency` (the tone of
one blob's bands), `assign` (blobs to beacons from the tones alone; the geometry that breaks
what the tones leave open needs a pose solve and is the caller's, from
`Assignment.candidates`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from ..checks import as_float_array, positive_scalar
from ..errors import OptionError, ShapeError
from ..model.camera import Camera
from .blob_centre import core_centre, light_centroid, outline_centre
from .detect import _POOL, _pooled
from .tones import BandFit, fit_bands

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


@dataclass(frozen=True, eq=False)
class Blob:
    """One LED's blob in a photo.

    centre: (2,) float, pixels (u, v). covariance: (2, 2) its covariance, pixels^2 (u, v).
    sigma_px: float, pixels, the RMS of the two coordinates' standard errors (the one number a
        point solver weighs both coordinates by). estimator: how `centre` was found, "outline"
        (a circle fitted to the blob's outline: an even disc), "glow" (the centroid of its
        light without its saturated core), "centroid" (of all its light: an irregular patch) or
        "core" (of its saturated core); `find_blobs` says when each.
    radius_px: float, the blob's radius: its outline circle's, or that of a disc of its area.
    readout_axis: 0 when the sensor's rows are the image's rows (bands across v, a landscape
        photo), 1 when they are its columns (bands across u, a portrait photo).
    first_row: the image coordinate along `readout_axis` (v, or u) of `profile[0]`.
    profile: (R,) float, DN: each sensor row's mean light above the background over its chord
        across the blob (the bands' wave times the blob's mean light in the row).
        profile_noise: (R,) its standard deviations. chord_px: (R,) float, how many of the
        blob's pixels each row holds (its chord's length).
    bands: the `tones.BandFit` of the profile (frequency in cycles a row, contrast, the wave).
    band_contrast: float in [0, 1], (bright - dark) / (bright + dark) of the fitted bands.
    saturated_fraction: float, the share of the blob's pixels at or above 250 DN.
    touches_border: bool, the blob is cut by the image's edge.
    """

    centre: np.ndarray
    covariance: np.ndarray
    sigma_px: float
    estimator: str
    radius_px: float
    readout_axis: int
    first_row: int
    profile: np.ndarray
    profile_noise: np.ndarray
    chord_px: np.ndarray
    bands: BandFit
    band_contrast: float
    saturated_fraction: float
    touches_border: bool


@dataclass(frozen=True, eq=False)
class Rejected:
    """A bright region that `find_blobs` did not take for a beacon: centre (2,) pixels (its
    light's centroid) and why: "too small", "too large", "not a disc" (elongated: a streak, a
    strip of window, two lights merged), "cut by the image's edge", "no bands" (steady light: a
    lamp, a window, a reflection of the room)."""

    centre: np.ndarray
    reason: str


@dataclass(frozen=True, eq=False)
class BlobSet:
    """The blobs of a photo and the regions rejected. centres (K, 2) and sigma_px (K,) are the
    blobs' values stacked (what a point solver takes); readout_axis as `Blob`'s, for the photo;
    noise_dn: the photo's dark pixels' noise standard deviation, DN."""

    blobs: tuple[Blob, ...]
    rejected: tuple[Rejected, ...]
    readout_axis: int
    noise_dn: float = 0.0

    @property
    def centres(self) -> np.ndarray:
        return np.array([b.centre for b in self.blobs]).reshape(-1, 2)

    @property
    def sigma_px(self) -> np.ndarray:
        return np.array([b.sigma_px for b in self.blobs])


def _grey(image) -> np.ndarray:
    """The photo as one 2-D array of its own type: colour (BGR) converted by OpenCV's luma."""
    array = np.asarray(image)
    if array.dtype not in (np.uint8, np.uint16, np.float32):
        array = as_float_array(array, "image").astype(np.float32)
    if array.ndim == 3 and array.shape[2] in (3, 4):
        code = cv2.COLOR_BGR2GRAY if array.shape[2] == 3 else cv2.COLOR_BGRA2GRAY
        array = cv2.cvtColor(array, code)
    if array.ndim != 2 or min(array.shape) < 16:
        raise ShapeError(f"image must be (H, W) or (H, W, 3) of at least 16 x 16 pixels, got shape {np.shape(image)}")
    if array.dtype == np.float32 and not np.isfinite(array).all():
        raise ShapeError("image must hold finite pixel values")
    return array


def _level_and_noise(sample: np.ndarray) -> tuple[float, float]:
    """(median, robust standard deviation floored at half a DN) of a sample of dark pixels."""
    sample = sample.astype(np.float64).ravel()
    level = float(np.median(sample))
    return level, max(1.4826 * float(np.median(np.abs(sample - level))), 0.5)


# What `find_blobs(centre=...)` may be asked for.
CENTRES = ("auto", "outline", "glow", "centroid", "core")


def find_blobs(
    image,
    camera: Camera,
    *,
    readout_axis: int | None = None,
    min_frequency: float = 1000.0,
    min_radius_px: float = 4.0,
    max_radius_px: float = 400.0,
    min_band_contrast: float = 0.7,
    centre: str = "auto",
) -> BlobSet:
    """The tone beacons' blobs of a photo, band pieces merged, lamps, windows and streaks rejected.

    image: (H, W) or (H, W, 3) (BGR) uint8, uint16 or float; camera: its camera (`row_time`
    sets how far apart the pieces of one blob may lie). readout_axis: 0 (sensor rows are image
    rows), 1 (image columns: a portrait photo) or None to tell from the bands (the way that
    gives the most blobs with bands, then the most contrast).
    min_frequency: Hz, the lowest tone expected; pieces less than one of its band periods apart
    along the readout are one blob.

    A blob is a connected region of pixels 6 noise standard deviations (at least 4 DN) above
    the background, dark bands closed, whose brightest pixel is 12 (at least 16 DN) above it.
    It is rejected when its radius (that of a disc of its area) is outside [min_radius_px,
    max_radius_px] ("too small", "too large"), its second moments' axis ratio is below 0.4
    ("not a disc": a streak, a strip of window, two lights merged), it reaches the image's
    edge so near its centre that what is left cannot centre it ("cut by the image's edge"), or,
    with a rolling shutter, its row profile holds no bands of contrast min_band_contrast or more
    ("no bands": a steady lamp, a window, a reflection of the room's light). A contrast of 0.7
    is bands whose dark rows hold under a sixth of the bright rows' light: an exposure of up to
    0.64 of a period (the real photos' beacons: 0.91-1.0); what a polynomial leaves of a steady
    light's envelope fits a wave of 0.4-0.65.

    Its centre (`blob_centre`), centre="auto": where its outline is a circle (to 6 % of its
    radius, axis ratio 0.55 or more: an even disc, a frosted bulb), that circle's centre
    ("outline"); else (a saturated core in a glow, an irregular patch) the centroid of all its
    light ("centroid"), with its noise's and its bands' bias in its covariance. The others may
    be asked for by name to compare them (docs/photos.md, "Centre estimators"): "glow" (the
    centroid without the saturated core) and "core" (the core's own); a blob the one asked for
    cannot centre is rejected ("not a disc" for an outline that is none, "no core" without one).
    Fast: regions are found on the 4 x 4 block maxima, then each is worked on in a small window.
    """
    grey = _grey(image)
    if not isinstance(camera, Camera):
        raise OptionError(f"camera must be a vlcpose.Camera, got {type(camera).__name__}")
    if readout_axis not in (None, 0, 1):
        raise OptionError(f"readout_axis must be 0, 1 or None, got {readout_axis!r}")
    if centre not in CENTRES:
        raise OptionError(f"centre must be one of {', '.join(CENTRES)}, got {centre!r}")
    min_frequency = positive_scalar(min_frequency, "min_frequency")
    # The 3 x 3 median of the block maxima drops specks (hot pixels), which would otherwise
    # bridge the gap between two lights when the pieces are merged below.
    pooled = cv2.medianBlur(_pooled(grey), 3).astype(np.float32)
    pooled_background, pooled_noise = _level_and_noise(pooled[::4, ::4])
    background, noise = _level_and_noise(grey[::16, ::16])
    low = pooled_background + max(_SUPPORT_SIGMAS * pooled_noise, _SUPPORT_DN)
    seed = pooled_background + max(_SEED_SIGMAS * pooled_noise, _SEED_DN)
    if not pooled.max() >= seed:
        return BlobSet((), (), 0 if readout_axis is None else readout_axis, noise)
    mask = (pooled > low).astype(np.uint8)
    period = 1.0 / (min_frequency * camera.row_time) if camera.row_time > 0 else 0.0
    reach = int(math.ceil(min(period, 2 * max_radius_px) / _POOL)) + 1
    period_rows = max(period, 1.0)
    settings = (
        grey,
        mask,
        pooled,
        seed,
        reach,
        background,
        noise,
        period_rows,
        camera.row_time > 0,
        min_radius_px,
        max_radius_px,
        min_band_contrast,
        centre,
    )
    if readout_axis is not None:
        blobs, rejected = _regions(readout_axis, *settings)
    elif camera.row_time > 0:
        # The sensor's rows are the way that gives the most blobs with bands (then the most
        # contrast): across the wrong way, a blob's bands read as its shape and it is no disc.
        found = [_regions(axis, *settings) for axis in (0, 1)]
        readout_axis = max((0, 1), key=lambda a: (len(found[a][0]), sum(b.band_contrast for b in found[a][0])))
        blobs, rejected = found[readout_axis]
    else:
        readout_axis = 0
        blobs, rejected = _regions(readout_axis, *settings)
    return BlobSet(tuple(blobs), tuple(rejected), readout_axis, noise)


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


def __getattr__(name: str):
    # The assignment of blobs to beacons moved to association (vlcpose.association.beacons);
    # `vlcpose.vision.beacons.assign` keeps working, with a DeprecationWarning.
    if name in ("assign", "Assignment", "ASSIGNMENT_MEANINGS"):
        import warnings

        from ..association import beacons

        warnings.warn(
            f"vlcpose.vision.beacons.{name} moved to vlcpose.association.beacons", DeprecationWarning, stacklevel=2
        )
        return getattr(beacons, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
