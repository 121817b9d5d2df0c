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

import cv2
import numpy as np

from ..checks import as_float_array, positive_scalar
from ..errors import OptionError, ShapeError
from ..model.camera import Camera
from .blob_regions import _SEED_DN, _SEED_SIGMAS, _SUPPORT_DN, _SUPPORT_SIGMAS, _regions
from .blobs import BlobSet
from .detect import _POOL, _pooled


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


def __getattr__(name: str):
    # The assignment of blobs to beacons moved to association (vlcpose.association.beacons), the
    # blobs' types to vision.blobs; their old names keep working, with a DeprecationWarning. The
    # later stage is looked up by name, as `_moved` does: an old name, not an import of vision's.
    if name in ("assign", "Assignment", "ASSIGNMENT_MEANINGS"):
        import importlib
        import warnings

        beacons = importlib.import_module("vlcpose.association.beacons")
        warnings.warn(
            f"vlcpose.vision.beacons.{name} moved to vlcpose.association.beacons", DeprecationWarning, stacklevel=2
        )
        return getattr(beacons, name)
    if name in ("Blob", "BlobSet", "Rejected"):
        import warnings

        from . import blobs

        warnings.warn(f"vlcpose.vision.beacons.{name} moved to vlcpose.vision.blobs", DeprecationWarning, stacklevel=2)
        return getattr(blobs, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
