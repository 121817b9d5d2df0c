"""Tone beacons in a rolling-shutter photo: the LED blobs, each one's tone from its bands, and
which of a site's beacons each blob is.

A beacon's blob is a disc of light crossed by bands: every sensor row is scaled by how long the
LED was on during that row's exposure, so bright and dark bands alternate `1 / (f row_time)`
rows apart and cut the disc into pieces. The functions here take one photo at a time:
`find_blobs` (pieces merged into discs, each disc's centre and its standard error, its profile
along the sensor's rows), `tones.measure_frequency` (the tone of one blob's profile), `assign`
(blobs to beacons from the tones alone; the geometry that breaks what the tones leave open
needs a pose solve and is the caller's, from `Assignment.candidates`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from .._checks import as_float_array, positive_scalar
from ..camera import Camera
from ..errors import OptionError, ShapeError
from ..site import Site
from .detect import _POOL, _pooled

# A blob's pixels: above this fraction of the photo's peak over its background.
_THRESHOLD = 0.25
# A row of a blob is lit when its peak reaches this fraction of the blob's peak; its outline
# is where the row crosses half its own peak (half the row's light, whatever its band).
_LIT_ROW = 0.3
_EDGE_LEVEL = 0.5
# A disc's outline fits its circle to within this fraction of its radius (or a pixel), else it
# is not one LED (two touching, a reflection's smear).
_MAX_OUTLINE_RESIDUAL = 0.06
# Nor is an outline whose best ellipse is flatter than this: two discs side by side make one
# about 0.65 as wide as long; a single LED seen 40 degrees off its axis, 0.77.
_MIN_AXIS_RATIO = 0.55
# The profile of a row is the mean over this central fraction of its chord (its ends are blurred).
_PROFILE_CHORD = 0.7
_SATURATED = 250
_GAUSS_NEWTON_STEPS = 6
_OUTLIER_SIGMAS = 4.0
_OUTLIER_FLOOR_PX = 2.5
# A bright region of fewer lit pixels is a speck (a hot pixel, a glint): it does not vote on
# which way the sensor's rows run.
_SPECK = 30


@dataclass(frozen=True, eq=False)
class Blob:
    """One LED's blob in a photo.

    centre: (2,) float, pixels (u, v), the centre of the disc fitted to the blob's outline.
    sigma_px: float, pixels, the standard error of each coordinate of `centre` (the RMS of
        the two; model in `find_blobs`). radius_px: float, the fitted disc's radius.
    readout_axis: 0 when the sensor's rows are the image's rows (bands across v, a landscape
        photo), 1 when they are its columns (bands across u, a portrait photo).
    first_row: the image coordinate along `readout_axis` (v, or u) of `profile[0]`.
    profile: (R,) float, DN above the background: the mean of each sensor row over the central
        part of its chord across the disc (the disc's shape divided out, the bands left).
    chord_px: (R,) float, how many pixels each profile value averages (its weight).
    band_contrast: float in [0, 1], (bright - dark) / (bright + dark) of the profile's rows.
    saturated_fraction: float, the share of the disc's pixels at or above 250 DN.
    touches_border: bool, the blob is cut by the image's edge (its outline there is not used).
    """

    centre: np.ndarray
    sigma_px: float
    radius_px: float
    readout_axis: int
    first_row: int
    profile: np.ndarray
    chord_px: np.ndarray
    band_contrast: float
    saturated_fraction: float
    touches_border: bool


@dataclass(frozen=True, eq=False)
class Rejected:
    """A bright region that `find_blobs` did not take for a beacon: centre (2,) pixels (its
    brightest-weighted centroid) and why ("too small", "too large", "not a disc", "no bands")."""

    centre: np.ndarray
    reason: str


@dataclass(frozen=True, eq=False)
class BlobSet:
    """The blobs of a photo and the regions rejected. centres (K, 2) and sigma_px (K,) are the
    blobs' values stacked (what a point solver takes); readout_axis as `Blob`'s, for the photo."""

    blobs: tuple[Blob, ...]
    rejected: tuple[Rejected, ...]
    readout_axis: int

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


def _edges(window: np.ndarray, lit: np.ndarray, left_open: bool, right_open: bool):
    """Sub-pixel outline points of the lit rows of `window` (rows are sensor rows, background
    subtracted): where each row first and last crosses half its peak. Returns (u, v) arrays;
    an end at an open side (the image's edge) is not an outline and is left out."""
    rows = np.flatnonzero(lit)
    values = window[rows]
    level = (_EDGE_LEVEL * values.max(axis=1))[:, None]
    above = values >= level
    width = values.shape[1]
    first = np.argmax(above, axis=1)
    last = width - 1 - np.argmax(above[:, ::-1], axis=1)
    points_u, points_v = [], []
    for ends, step, open_side in ((first, -1, left_open), (last, 1, right_open)):
        outside = ends + step
        inner = (outside >= 0) & (outside < width)
        if open_side:
            inner &= (ends > 0) if step < 0 else (ends < width - 1)
        k = np.flatnonzero(inner)
        a, b = values[k, ends[k]], values[k, outside[k]]
        # Linear interpolation of the crossing between the last pixel above and the first below.
        fraction = (a - level[k, 0]) / np.maximum(a - b, 1e-6)
        points_u.append(ends[k] + step * fraction)
        points_v.append(rows[k].astype(float))
    return np.concatenate(points_u), np.concatenate(points_v)


def _fit_circle(u: np.ndarray, v: np.ndarray):
    """Geometric least-squares circle through outline points (n,), refitted once without the
    points off it by more than 4 robust standard deviations (a hot pixel or a glint in a row):
    (centre (2,), radius, covariance (3, 3) of (cu, cv, radius), residual RMS), or None when the
    points admit none. u runs along the sensor's rows, v across them (v whole rows); the
    covariance is the independent-point one but for cu's variance, clustered by row (below)."""
    fit = _geometric_circle(u, v)
    if fit is None:
        return None
    residual = np.hypot(u - fit[0], v - fit[1]) - fit[2]
    spread = 1.4826 * np.median(np.abs(residual - np.median(residual)))
    keep = np.abs(residual) <= max(_OUTLIER_SIGMAS * spread, _OUTLIER_FLOOR_PX)
    if not keep.all():
        fit = _geometric_circle(u[keep], v[keep], start=fit)
        if fit is None:
            return None
    cu, cv, radius = fit
    u, v = u[keep], v[keep]
    du, dv = u - cu, v - cv
    distance = np.maximum(np.hypot(du, dv), 1e-9)
    residual = distance - radius
    jacobian = np.column_stack((-du / distance, -dv / distance, -np.ones_like(u)))
    normal = jacobian.T @ jacobian
    if u.size < 6 or np.linalg.cond(normal) > 1e10:
        return None
    inverse = np.linalg.inv(normal)
    variance = float(residual @ residual) / (u.size - 3)
    covariance = variance * inverse
    # Across the sensor's rows (u here), the fit's independent-point error overstates the
    # centre's about tenfold: most of the outline's scatter is common to a row's two ends (its
    # band's brightness, the blur from the rows above and below, a saturated row's wider
    # outline), and a shift common to both ends moves the row's midpoint not at all. So that
    # coordinate's variance is the sandwich estimate clustered by sensor row,
    # A (sum_rows g g^T) A with A = (J^T J)^-1 and g a row's sum of J_i^T r_i, in which only the
    # difference of a row's two ends counts (with the usual small-sample factors). Along the
    # rows (v), those row-common shifts do move the centre, row by row as the independent model
    # takes them; the same clustering applied to v overstates its error about 1.7-fold on the
    # rendered photos (benchmarks/bench_photos.py), where the independent model comes within
    # about 1.2-fold, so v keeps the independent model.
    rows, index = np.unique(np.round(v).astype(np.int64), return_inverse=True)
    sums = np.zeros((rows.size, 3))
    np.add.at(sums, index, jacobian * residual[:, None])
    if rows.size > 1:
        clustered = inverse @ (sums.T @ sums) @ inverse
        clustered *= rows.size / (rows.size - 1) * (u.size - 1) / (u.size - 3)
        covariance[0, 0] = clustered[0, 0]
    return fit[:2], float(radius), covariance, math.sqrt(float(np.mean(residual**2)))


def _geometric_circle(u: np.ndarray, v: np.ndarray, start=None):
    """(cu, cv, radius) minimising the points' distances to the circle by Gauss-Newton, from
    `start` or from Kasa's algebraic fit; None for fewer than six points or no circle."""
    if u.size < 6:
        return None
    if start is None:
        design = np.column_stack((u, v, np.ones_like(u)))
        solution, *_ = np.linalg.lstsq(design, u * u + v * v, rcond=None)
        cu, cv = solution[0] / 2, solution[1] / 2
        radius_sq = solution[2] + cu * cu + cv * cv
        if not radius_sq > 0:
            return None
        start = (cu, cv, math.sqrt(radius_sq))
    params = np.array(start, float)
    for _ in range(_GAUSS_NEWTON_STEPS):
        du, dv = u - params[0], v - params[1]
        distance = np.maximum(np.hypot(du, dv), 1e-9)
        jacobian = np.column_stack((-du / distance, -dv / distance, -np.ones_like(u)))
        step, *_ = np.linalg.lstsq(jacobian, params[2] - distance, rcond=None)
        params += step
    return params if np.all(np.isfinite(params)) and params[2] > 0 else None


def _axis_ratio(u: np.ndarray, v: np.ndarray) -> float:
    """The minor over the major axis of the ellipse fitted to the outline points (n,)."""
    axes = cv2.fitEllipse(np.column_stack((u, v)).astype(np.float32)[:, None, :])[1]
    return float(min(axes) / max(axes)) if max(axes) > 0 else 0.0


def _profile(window: np.ndarray, centre: np.ndarray, radius: float):
    """(first_row, profile (R,), chord (R,)): each row's mean over the central `_PROFILE_CHORD`
    of its chord across the disc, for the rows whose half chord is at least two pixels."""
    rows = np.arange(window.shape[0])
    half = np.sqrt(np.clip(radius**2 - (rows - centre[1]) ** 2, 0.0, None)) * _PROFILE_CHORD
    cols = np.arange(window.shape[1])
    inside = np.abs(cols[None, :] - centre[0]) <= half[:, None]
    count = inside.sum(axis=1)
    keep = np.flatnonzero((half >= 2) & (count > 0))
    if keep.size == 0:
        return 0, np.empty(0), np.empty(0)
    keep = np.arange(keep[0], keep[-1] + 1)
    profile = (window[keep] * inside[keep]).sum(axis=1) / np.maximum(count[keep], 1)
    return int(keep[0]), profile, count[keep].astype(float)


def _band_contrast(profile: np.ndarray) -> float:
    if profile.size < 3:
        return 0.0
    bright, dark = np.percentile(profile, 95), max(np.percentile(profile, 5), 0.0)
    return float((bright - dark) / (bright + dark)) if bright > 0 else 0.0


def _readout_score(window: np.ndarray) -> np.ndarray:
    """(2,): the total variation, over their peak, of the window's row means and of its column
    means. A disc's shape alone rises and falls once (about 2); the bands add a rise and a fall
    each to the means of the sensor's rows only. Specks (under `_SPECK` lit pixels) score 0."""
    if (window > 0.5 * window.max()).sum() < _SPECK:
        return np.zeros(2)
    score = np.zeros(2)
    for axis in (0, 1):
        means = window.mean(axis=1 - axis)
        score[axis] = np.abs(np.diff(means)).sum() / max(float(means.max()), 1e-6)
    return score


def find_blobs(image, camera: Camera, *, readout_axis: int | None = None, min_frequency: float = 1000.0,
               min_radius_px: float = 4.0, max_radius_px: float = 400.0, min_band_contrast: float = 0.3) -> BlobSet:
    """The tone beacons' blobs of a photo, band pieces merged, lamps and specks rejected.

    image: (H, W) or (H, W, 3) (BGR) uint8, uint16 or float; camera: its camera (`row_time`
    sets how far apart the pieces of one blob may lie). readout_axis: 0 (sensor rows are image
    rows), 1 (image columns: a portrait photo) or None to tell from the bands (the axis whose
    means vary most: `_readout_score`, summed over the photo's bright regions).
    min_frequency: Hz, the lowest tone expected; pieces less than one of its band periods apart
    are one blob. A region is rejected when its fitted radius is outside [min_radius_px,
    max_radius_px] ("too small", "too large"), its outline is not a circle to within 6 % of
    its radius or its best ellipse is flatter than 0.55 ("not a disc": two LEDs touching, a
    smear), or, with a rolling shutter, its profile's band contrast is below min_band_contrast
    ("no bands": a steady lamp, a reflection of the room's light).

    The centre is the disc fitted by least squares to the blob's outline: in every lit sensor
    row, the two points where the row crosses half its own peak (so each row's outline holds
    whatever its band's brightness). Its `sigma_px` is the standard error of that fit, from the
    scatter of the outline about the circle (photon and read noise, JPEG, the band edges'
    smear, the wider outline of saturated rows) and from how much of the outline the dark bands
    and the image's edge hide; the RMS of its two coordinates' errors. Across the sensor's rows
    only the part of the scatter that differs between a row's two ends counts (`_fit_circle`):
    that error is about a tenth of the one along the rows.
    Fast: regions are found on the 4 x 4 block maxima, then each is worked on in a small window.
    """
    grey = _grey(image)
    if not isinstance(camera, Camera):
        raise OptionError(f"camera must be a vlcpose.Camera, got {type(camera).__name__}")
    if readout_axis not in (None, 0, 1):
        raise OptionError(f"readout_axis must be 0, 1 or None, got {readout_axis!r}")
    min_frequency = positive_scalar(min_frequency, "min_frequency")
    # The 3 x 3 median of the block maxima drops specks (hot pixels), which would otherwise
    # bridge the gap between two lights when the pieces are merged below.
    pooled = cv2.medianBlur(_pooled(grey), 3)
    background = float(np.median(pooled[::4, ::4]))
    peak = float(pooled.max())
    if not peak > background:
        return BlobSet((), (), 0 if readout_axis is None else readout_axis)
    mask = (pooled > background + _THRESHOLD * (peak - background)).astype(np.uint8)
    # One band period, in pooled pixels, closes the dark bands between the pieces of one blob.
    period = 1.0 / (min_frequency * camera.row_time) if camera.row_time > 0 else 0.0
    reach = int(math.ceil(min(period, 2 * max_radius_px) / _POOL)) + 1
    merged = cv2.dilate(mask, np.ones((reach, reach), np.uint8))
    count, _, stats, _ = cv2.connectedComponentsWithStats(merged, connectivity=8)
    pixel_background = float(np.median(grey[::16, ::16]))
    height, width = grey.shape
    windows = []
    for k in range(1, count):
        x, y, w, h = stats[k, :4]
        r0, c0 = max(0, (y - 1) * _POOL), max(0, (x - 1) * _POOL)
        r1, c1 = min(height, (y + h + 1) * _POOL), min(width, (x + w + 1) * _POOL)
        window = grey[r0:r1, c0:c1].astype(np.float32) - np.float32(pixel_background)
        windows.append(((r0, r1, c0, c1), window))
    if readout_axis is None:
        scores = sum((_readout_score(window) for _, window in windows), np.zeros(2))
        readout_axis = int(np.argmax(scores))
    banded = camera.row_time > 0
    blobs, rejected = [], []
    for box, window in windows:
        result = _blob(window, box, (height, width), readout_axis, min_radius_px, max_radius_px,
                       _SATURATED - pixel_background)
        if isinstance(result, str):
            rejected.append(Rejected(_brightest_centroid(window, box), result))
        elif banded and result.band_contrast < min_band_contrast:
            rejected.append(Rejected(result.centre, "no bands"))
        else:
            blobs.append(result)
    return BlobSet(tuple(blobs), tuple(rejected), readout_axis)


def _brightest_centroid(window: np.ndarray, box) -> np.ndarray:
    weight = np.clip(window, 0, None)
    rows, cols = np.indices(window.shape)
    total = max(float(weight.sum()), 1e-12)
    return np.array([box[2] + (weight * cols).sum() / total, box[0] + (weight * rows).sum() / total])


def _blob(window: np.ndarray, box, image_shape, readout_axis: int, min_radius: float, max_radius: float,
          saturation: float):
    """The Blob of one bright region's window (background subtracted; `saturation` is 250 DN
    on that scale), or the reason it is none (a string)."""
    r0, r1, c0, c1 = box
    open_sides = (c0 == 0, c1 == image_shape[1]) if readout_axis == 0 else (r0 == 0, r1 == image_shape[0])
    if readout_axis == 1:
        window = window.T
    # The outline is read on the 3 x 3 median, which keeps edges and drops hot pixels.
    smooth = cv2.medianBlur(np.ascontiguousarray(window), 3)
    if (smooth > 0.5 * smooth.max()).sum() < _SPECK:
        return "too small"
    lit = smooth.max(axis=1) >= _LIT_ROW * float(smooth.max())
    u, v = _edges(smooth, lit, *open_sides)
    fit = _fit_circle(u, v)
    if fit is None:
        return "too small"
    centre, radius, covariance, residual = fit
    if radius < min_radius:
        return "too small"
    if radius > max_radius:
        return "too large"
    if residual > max(_MAX_OUTLINE_RESIDUAL * radius, 1.0) or _axis_ratio(u, v) < _MIN_AXIS_RATIO:
        return "not a disc"
    first, profile, chord = _profile(window, centre, radius)
    rows, cols = np.indices(window.shape)
    disc = (rows - centre[1]) ** 2 + (cols - centre[0]) ** 2 <= radius**2
    saturated = float(np.mean(window[disc] >= saturation)) if disc.any() else 0.0
    # One sigma for both coordinates (the solve weighs a point alike in u and v): the RMS of the
    # two coordinates' errors, so that the errors in units of it have an RMS of 1. Across the
    # rows the error is about a tenth of that along them, so the larger of the two would
    # overstate the centre's error by about sqrt(2) over both coordinates.
    sigma = math.sqrt(0.5 * (covariance[0, 0] + covariance[1, 1]))
    origin_along, origin_across = (r0, c0) if readout_axis == 0 else (c0, r0)
    across, along = centre[0] + origin_across, centre[1] + origin_along
    image_centre = np.array([across, along]) if readout_axis == 0 else np.array([along, across])
    cut = r0 == 0 or c0 == 0 or r1 == image_shape[0] or c1 == image_shape[1]
    return Blob(image_centre, sigma, radius, readout_axis, first + origin_along, profile, chord,
                _band_contrast(profile), saturated, bool(cut))


# What each blob's assignment status means (`Assignment.status`).
ASSIGNMENT_MEANINGS = {
    "assigned": "one beacon's tone within the gate, and no other blob's: `beacon` is it",
    "no-tone": "the blob's frequency is NaN (no bands measured): no beacon",
    "unknown-tone": "no beacon's tone within the gate: a light of a tone the site does not hold",
    "ambiguous": "two or more beacons' tones within the gate: the tone cannot tell them apart",
    "duplicate": "another blob's tone names the same one beacon: neither is taken",
}


@dataclass(frozen=True, eq=False)
class Assignment:
    """Blobs to beacons, from the tones.

    beacon: (K,) int, the index into the site's beacons of each blob, -1 when its status is
    not "assigned". status: (K,) str (`ASSIGNMENT_MEANINGS`). candidates: (K, B) bool, the
    beacons whose tones lie within each blob's gate, for a caller who breaks ambiguities and
    duplicates with the geometry (a pose solve over the candidate assignments). gate: (K,) Hz.
    """

    beacon: np.ndarray
    status: np.ndarray
    candidates: np.ndarray
    gate: np.ndarray


def assign(measured_frequencies, site: Site, *, sigmas=None, tolerance_sigmas: float = 4.0,
           relative_error: float = 0.01) -> Assignment:
    """Each blob's beacon: the one site tone within its gate, reported, never guessed, when
    there are none, several, or another blob claims it.

    measured_frequencies: (K,) Hz (NaN: no tone); sigmas: (K,) Hz, their standard errors
    (`Tone.sigma`), default 0. A blob's gate is tolerance_sigmas * sqrt(sigma^2 + (relative_error
    * f)^2) Hz: its random error and a systematic share (the camera's row_time is known to
    `relative_error`, and a measured tone scales with it). A site whose tones are spaced by less
    than twice the gates makes its blobs "ambiguous" rather than guessed.
    """
    if not isinstance(site, Site):
        raise OptionError(f"site must be a vlcpose.Site, got {type(site).__name__}")
    frequencies = as_float_array(measured_frequencies, "measured_frequencies")
    if frequencies.ndim != 1:
        raise ShapeError(f"measured_frequencies must have shape (K,), got {frequencies.shape}")
    errors = np.zeros_like(frequencies) if sigmas is None else as_float_array(sigmas, "sigmas")
    if errors.shape != frequencies.shape:
        raise ShapeError(f"sigmas must have the shape of measured_frequencies, {frequencies.shape}, got {errors.shape}")
    if np.any(np.isfinite(frequencies) & ~(np.isfinite(errors) & (errors >= 0))):
        raise OptionError("sigmas must be finite and >= 0 where a frequency is measured")
    if np.any(np.isinf(frequencies)) or np.any(frequencies <= 0):
        raise OptionError("measured_frequencies must be positive Hz or NaN (no tone)")
    tolerance_sigmas = positive_scalar(tolerance_sigmas, "tolerance_sigmas")
    if not (math.isfinite(relative_error) and relative_error >= 0):
        raise OptionError(f"relative_error must be a finite number >= 0, got {relative_error!r}")
    gate = tolerance_sigmas * np.hypot(errors, relative_error * frequencies)
    measured = np.isfinite(frequencies)
    distance = np.abs(frequencies[:, None] - site.beacon_frequencies[None, :])
    candidates = measured[:, None] & (distance <= gate[:, None])
    count = candidates.sum(axis=1)
    single = np.where(count == 1, np.argmax(candidates, axis=1), -1)
    claims = np.bincount(single[single >= 0], minlength=site.beacon_frequencies.size)
    duplicate = (single >= 0) & (claims[np.maximum(single, 0)] > 1)
    status = np.select([~measured, count == 0, count > 1, duplicate], ["no-tone", "unknown-tone", "ambiguous",
                                                                         "duplicate"], "assigned")
    beacon = np.where(status == "assigned", single, -1)
    return Assignment(beacon, status, candidates, np.where(measured, gate, np.nan))
