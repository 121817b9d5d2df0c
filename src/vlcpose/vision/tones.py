"""A tone beacon's frequency from the bands of its blob in a rolling-shutter photo.

Every sensor row of a beacon's blob is scaled by how long the LED was on during that row's
exposure, so its profile along the rows (`beacons.Blob.profile`) is a periodic wave of
`f row_time` cycles a row on what is left of the disc's shape. `measure_frequency` fits that wave.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._checks import positive_scalar
from ..errors import OptionError
from .beacons import Blob

# Tone model: a periodic wave of these harmonics (the bands of a clipped, exposure-smoothed
# square wave) on a straight-line trend (what is left of the disc's shape).
_HARMONICS = 3
_GRID_PER_BIN = 20
# Fewer rows leave the fit's nine parameters too few residuals to judge its own error by (a
# blob 20 px across gave 3769 Hz for 3000 Hz with a sigma of 84 Hz).
_MIN_PROFILE_ROWS = 24
_MIN_EXPLAINED = 0.5


@dataclass(frozen=True, eq=False)
class Tone:
    """A blob's tone: frequency (Hz) and sigma (Hz, its standard error from the profile's fit),
    cycles_per_row (the band frequency itself, frequency * row_time), explained (the share of
    the profile's variance the periodic wave explains), reason ("" when measured; else why the
    frequency is NaN)."""

    frequency: float
    sigma: float
    cycles_per_row: float
    explained: float
    reason: str


def measure_frequency(blob: Blob, row_time: float, *, frequency_range=None) -> Tone:
    """The tone of a blob from the bands of its profile along the sensor's rows.

    row_time: s between sensor rows (`Camera.row_time`); the blob's `readout_axis` says along
    which image axis its rows run. frequency_range: (low, high) Hz searched; default from one
    band period across the profile to a period of three rows.

    Model: profile[r] = a + b r + a periodic wave of `_HARMONICS` harmonics of f (the bands of
    an exposure-smoothed, possibly clipped square wave) fitted by weighted least squares (each
    row weighted by its chord's pixel count) on a grid of 20 points per Fourier bin, the best
    one refined by a parabola through its neighbours' residuals. `sigma` is the frequency's
    standard error from the fit's residuals (the model's Jacobian in f, the other parameters
    profiled out). NaN with a reason: "too few rows" (under 12 rows of profile), "no bands"
    (the wave explains under half the profile's variance about its trend: a steady lamp),
    "at the range's edge" (the best fit is at an end of frequency_range).
    """
    row_time = positive_scalar(row_time, "row_time")
    if not isinstance(blob, Blob):
        raise OptionError(f"blob must be a vlcpose.vision.beacons.Blob, got {type(blob).__name__}")
    rows = blob.profile.size
    if rows < _MIN_PROFILE_ROWS:
        return Tone(np.nan, np.nan, np.nan, 0.0, "too few rows")
    if frequency_range is None:
        low, high = 1.0 / rows, 1.0 / 3.0
    else:
        try:
            low, high = (positive_scalar(f, "frequency_range") * row_time for f in frequency_range)
        except (TypeError, ValueError) as exc:
            raise OptionError(f"frequency_range must be (low, high) in Hz, got {frequency_range!r}") from exc
        if not low < high:
            raise OptionError(f"frequency_range must be (low, high) with low < high, got {frequency_range!r}")
    r = np.arange(rows) - (rows - 1) / 2
    weight = np.sqrt(blob.chord_px)
    y = blob.profile * weight
    trend = np.column_stack((np.ones(rows), r / rows)) * weight[:, None]
    trend_residual = y - trend @ np.linalg.lstsq(trend, y, rcond=None)[0]
    trend_rss = float(trend_residual @ trend_residual)
    grid = np.arange(low, high + 1e-12, 1.0 / (_GRID_PER_BIN * rows))
    if grid.size < 3:
        grid = np.linspace(low, high, 3)
    rss = _grid_rss(grid, r, y, weight, trend)
    best = int(np.argmin(rss))
    if best in (0, grid.size - 1):
        return Tone(np.nan, np.nan, np.nan, 0.0, "at the range's edge")
    if not np.isfinite(rss[best]):
        return Tone(np.nan, np.nan, np.nan, 0.0, "no bands")
    a, b, c = rss[best - 1], rss[best], rss[best + 1]
    curvature = a - 2 * b + c
    # A neighbour whose fit was singular (+inf) leaves the grid's point as it is.
    shift = 0.5 * (a - c) / curvature if np.isfinite(curvature) and curvature > 0 else 0.0
    f = grid[best] + shift * (grid[1] - grid[0])
    fit_rss, sensitivity = _wave_fit(f, r, y, weight, trend)
    explained = 1.0 - fit_rss / trend_rss if trend_rss > 0 else 0.0
    if explained < _MIN_EXPLAINED:
        return Tone(np.nan, np.nan, np.nan, float(explained), "no bands")
    dof = max(rows - trend.shape[1] - 2 * _HARMONICS - 1, 1)
    sigma = math.sqrt(fit_rss / dof) / sensitivity if sensitivity > 0 else np.inf
    return Tone(f / row_time, sigma / row_time, float(f), float(explained), "")


def _wave_design(f, r: np.ndarray, weight: np.ndarray, trend: np.ndarray) -> np.ndarray:
    """(..., R, 2 + 2 H) weighted design matrices of trend + harmonics of f (...,) cycles per row."""
    f = np.asarray(f, float)[..., None, None]
    phase = 2 * np.pi * f * np.arange(1, _HARMONICS + 1) * r[:, None]
    wave = np.concatenate((np.cos(phase), np.sin(phase)), axis=-1) * weight[:, None]
    return np.concatenate((np.broadcast_to(trend, wave.shape[:-1] + (trend.shape[1],)), wave), axis=-1)


def _grid_rss(grid: np.ndarray, r: np.ndarray, y: np.ndarray, weight: np.ndarray, trend: np.ndarray) -> np.ndarray:
    """(G,) residual sums of squares of the weighted fits at each frequency of `grid` (G,), all
    at once by their normal equations (a frequency whose equations are singular scores +inf)."""
    design = _wave_design(grid, r, weight, trend)
    normal = np.einsum("grp,grq->gpq", design, design)
    right = np.einsum("grp,r->gp", design, y)
    scale = np.sqrt(np.einsum("gpp->gp", normal)) + 1e-300
    normal = normal / scale[:, :, None] / scale[:, None, :]
    solvable = np.linalg.cond(normal) < 1e12
    normal[~solvable] = np.eye(normal.shape[-1])
    coefficients = np.linalg.solve(normal, (right / scale)[..., None])[..., 0] / scale
    residual = y - np.einsum("grp,gp->gr", design, coefficients)
    return np.where(solvable, np.einsum("gr,gr->g", residual, residual), np.inf)


def _wave_fit(f: float, r: np.ndarray, y: np.ndarray, weight: np.ndarray, trend: np.ndarray):
    """(residual sum of squares, |d model / d f| with the linear parameters profiled out) of the
    weighted fit of trend + harmonics of `f` cycles per row to y."""
    design = _wave_design(f, r, weight, trend)
    phase = 2 * np.pi * f * np.arange(1, _HARMONICS + 1)[None, :] * r[:, None]
    coefficients, *_ = np.linalg.lstsq(design, y, rcond=None)
    residual = y - design @ coefficients
    harmonic = np.arange(1, _HARMONICS + 1)
    cosines, sines = coefficients[2: 2 + _HARMONICS], coefficients[2 + _HARMONICS:]
    derivative = (2 * np.pi * r[:, None] * harmonic[None, :]
                  * (-cosines * np.sin(phase) + sines * np.cos(phase))).sum(axis=1) * weight
    projected = derivative - design @ np.linalg.lstsq(design, derivative, rcond=None)[0]
    return float(residual @ residual), float(np.linalg.norm(projected))
