"""Tone-to-beacon assignment: each blob's beacon from its measured tone, reported, never guessed."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..checks import as_float_array, positive_scalar
from ..errors import OptionError, ShapeError
from ..model.site import Site
from ..status import ASSIGNMENT, MEANINGS

# What each blob's assignment status means (`Assignment.status`), from the one vocabulary.
ASSIGNMENT_MEANINGS = {status: MEANINGS[status] for status in ASSIGNMENT}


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


def assign(
    measured_frequencies, site: Site, *, sigmas=None, tolerance_sigmas: float = 4.0, relative_error: float = 0.01
) -> Assignment:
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
    status = np.select(
        [~measured, count == 0, count > 1, duplicate], ["no-tone", "unknown-tone", "ambiguous", "duplicate"], "assigned"
    )
    beacon = np.where(status == "assigned", single, -1)
    return Assignment(beacon, status, candidates, np.where(measured, gate, np.nan))
