"""What `find_blobs` returns: each tone beacon's blob (`Blob`: its centre, covariance and bands),
the lights it rejected and why (`Rejected`), and both with the image's background (`BlobSet`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # tones imports Blob: the annotation alone needs BandFit
    from .tones import BandFit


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
