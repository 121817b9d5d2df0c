"""A tone beacon's frequency from the bands of its blob in a rolling-shutter photo.

Every sensor row of a beacon's blob is scaled by how long the LED was on during that row's
exposure, W(r), and the light of the whole blob, core and glow alike, is scaled the same: a row's
light is M(r) = W(r) m(r), the bands' wave times the blob's envelope m (its light per row when
always on: a disc's chords, a glow's bell, the irregular outline of a defocused LED). In logs
the two add, log M = log m + log W: a smooth envelope plus a periodic wave of `f row_time` cycles
a row. `fit_bands` fits that sum to a blob's row profile (`blobs.Blob.profile`);
`measure_frequency` gives its tone in Hz.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..checks import positive_scalar
from ..errors import OptionError
from .blobs import Blob

# The bands: a periodic wave of these harmonics (an exposure-smoothed square wave, clipped or
# not, in logs). The envelope: a polynomial of this degree in the row over the blob's rows.
HARMONICS = 3
ENVELOPE_DEGREE = 4
_GRID_PER_BIN = 20
# The least-squares search looks this many Fourier bins either side of each of the periodogram's
# highest peaks (of the _CANDIDATES highest): the grid over the whole range costs as the square
# of the rows, and a band's peak is never more than a bin from the periodogram's.
_SEGMENT_BINS = 1.5
_CANDIDATES = 3
# Fewer rows leave the fit's twelve parameters (the envelope's five, the wave's seven) too few
# residuals to judge its own error by, and a wave fitted to what they leave is no tone.
MIN_PROFILE_ROWS = 32
# Bands cross a blob at least three times: a wave of fewer periods across it is what a
# polynomial leaves of an envelope (a steady bulb's disc, a window's edge), or a tone the
# envelope's polynomial trades with (docs/performance.md, "Behind the comments" 8).
MIN_PERIODS = 3.0
# A wave that explains less of the profile's variance about its envelope is not bands.
MIN_EXPLAINED = 0.5
# A row's light is floored at this many of its noise's standard deviations before its log is
# taken: a dark band reads as noise, and the log of noise is no measurement.
_LOG_FLOOR_SIGMAS = 2.0
# A real LED's envelope is no polynomial (a defocused LED's patch is irregular, a glow is not
# round at its edges): each row's log is taken as known to this, a share of its light, at best,
# so that the bright rows' misfit does not outweigh the dark bands, which are what bands are.
_ENVELOPE_MISFIT = 0.3


@dataclass(frozen=True, eq=False)
class BandFit:
    """The bands of one row profile: cycles_per_row (the wave's frequency) and sigma (its
    standard error, both cycles a row); explained (the share of the profile's log-variance
    about its envelope the wave explains); contrast ((max - min) / (max + min) of the fitted
    wave, 0 to 1); wave: (R,) the fitted W(r), its maximum 1; reason: "" when fitted, else
    why cycles_per_row is NaN ("too few rows", "too few periods", "no bands", "at the range's
    edge")."""

    cycles_per_row: float
    sigma: float
    explained: float
    contrast: float
    wave: np.ndarray
    reason: str


@dataclass(frozen=True, eq=False)
class Tone:
    """A blob's tone: frequency (Hz) and sigma (Hz, its standard error from the profile's fit),
    cycles_per_row (the band frequency itself, frequency * row_time), explained (the share of
    the profile's variance about its envelope that the bands explain), reason ("" when
    measured; else why the frequency is NaN)."""

    frequency: float
    sigma: float
    cycles_per_row: float
    explained: float
    reason: str


def _no_bands(rows: int, reason: str, explained: float = 0.0) -> BandFit:
    return BandFit(math.nan, math.nan, explained, 0.0, np.ones(rows), reason)


def fit_bands(profile, noise, *, low: float | None = None, high: float | None = None) -> BandFit:
    """The bands' wave in a blob's row profile.

    profile: (R,) float, each sensor row's light (DN above the background, summed over the
    blob); noise: (R,) float, each value's standard deviation (DN). low, high: cycles per row
    searched; default from one period across the profile to a period of three rows. A wave of
    fewer than MIN_PERIODS periods across the profile is refused ("too few periods").

    Model: log max(profile, 2 noise) = a polynomial of degree ENVELOPE_DEGREE in the row (the
    envelope) + HARMONICS harmonics of f, fitted by least squares weighted by each log's
    standard error (noise / profile, with _ENVELOPE_MISFIT in quadrature), on grids of 20
    frequencies a Fourier bin about the highest peaks of the residual's periodogram, the best
    refined by a parabola through its neighbours. A wave whose strongest harmonic is not its
    first is a subharmonic of the bands (an irregular envelope's bumps fitted by its lower
    harmonics): the search moves to that harmonic's frequency, since the fundamental of an
    LED's bands, a square wave smoothed by the exposure, is always its strongest.
    """
    values = np.asarray(profile, float)
    noise = np.asarray(noise, float)
    rows = values.size
    if rows < MIN_PROFILE_ROWS:
        return _no_bands(rows, "too few rows")
    # The search starts at one period across, so that a tone of too few periods is found as what
    # it is and refused, rather than a spurious faster one taken in its place.
    search_low = 1.0 / rows if low is None else low
    high = 1.0 / 3.0 if high is None else high
    floor = np.maximum(_LOG_FLOOR_SIGMAS * noise, 1e-6)
    level = np.maximum(values, floor)
    weight = 1.0 / np.hypot(_ENVELOPE_MISFIT, np.maximum(noise, 1e-6) / level)
    r = np.arange(rows) - (rows - 1) / 2
    x = 2 * r / rows
    envelope = np.column_stack([x**k for k in range(ENVELOPE_DEGREE + 1)]) * weight[:, None]
    y = np.log(level) * weight
    envelope_residual = y - envelope @ np.linalg.lstsq(envelope, y, rcond=None)[0]
    envelope_rss = float(envelope_residual @ envelope_residual)
    step = 1.0 / (_GRID_PER_BIN * rows)
    low = search_low
    candidates = _periodogram_peaks(envelope_residual, weight, low, high)
    segments = [_segment(c, low, high, rows, r, y, weight, envelope) for c in candidates]
    grid, rss = min(segments, key=lambda segment: float(segment[1].min()))
    best = int(np.argmin(rss))
    for _ in range(HARMONICS):
        f = _refined(grid, rss, best)
        strongest = int(np.argmax(_harmonic_amplitudes(f, r, y, weight, envelope))) + 1
        if strongest == 1 or strongest * f > high:
            break
        grid, rss = _segment(strongest * f, low, high, rows, r, y, weight, envelope)
        best = int(np.argmin(rss))
    if not np.isfinite(rss[best]):
        return _no_bands(rows, "no bands")
    f = _refined(grid, rss, best)
    if f - low < step or high - f < step:
        return _no_bands(rows, "at the range's edge")
    if f * rows < MIN_PERIODS:
        return _no_bands(rows, "too few periods")
    fit_rss, sensitivity, wave = _wave_fit(f, r, y, weight, envelope)
    explained = 1.0 - fit_rss / envelope_rss if envelope_rss > 0 else 0.0
    if explained < MIN_EXPLAINED:
        return _no_bands(rows, "no bands", float(explained))
    dof = max(rows - envelope.shape[1] - 2 * HARMONICS - 1, 1)
    sigma = math.sqrt(fit_rss / dof) / sensitivity if sensitivity > 0 else math.inf
    w = np.exp(wave - wave.max())
    contrast = float((w.max() - w.min()) / (w.max() + w.min()))
    return BandFit(float(f), float(sigma), float(explained), contrast, w, "")


def measure_frequency(blob, row_time: float, *, frequency_range=None) -> Tone:
    """The tone of a blob from the bands of its profile along the sensor's rows (`fit_bands`).

    blob: a `blobs.Blob`; row_time: s between sensor rows (`Camera.row_time`).
    frequency_range: (low, high) Hz searched; default from one band period across the profile
    to a period of three rows. NaN with a reason: "too few rows" (under MIN_PROFILE_ROWS),
    "no bands" (the wave explains under half the profile's variance about its envelope: a
    steady lamp, a window), "at the range's edge" (the best fit is at an end of the range).
    """
    row_time = positive_scalar(row_time, "row_time")
    if not isinstance(blob, Blob):
        raise OptionError(f"blob must be a vlcpose.vision.blobs.Blob, got {type(blob).__name__}")
    low = high = None
    if frequency_range is not None:
        try:
            low, high = (positive_scalar(f, "frequency_range") * row_time for f in frequency_range)
        except (TypeError, ValueError) as exc:
            raise OptionError(f"frequency_range must be (low, high) in Hz, got {frequency_range!r}") from exc
        if not low < high:
            raise OptionError(f"frequency_range must be (low, high) with low < high, got {frequency_range!r}")
    # find_blobs fitted the bands over the default range already.
    bands = blob.bands if frequency_range is None else fit_bands(blob.profile, blob.profile_noise, low=low, high=high)
    if bands.reason:
        return Tone(math.nan, math.nan, math.nan, bands.explained, bands.reason)
    return Tone(bands.cycles_per_row / row_time, bands.sigma / row_time, bands.cycles_per_row, bands.explained, "")


def _periodogram_peaks(residual: np.ndarray, weight: np.ndarray, low: float, high: float) -> list[float]:
    """Up to `_CANDIDATES` frequencies (cycles a row) of the highest local maxima, within [low,
    high], of the periodogram of the profile's weighted log residual about its envelope (padded
    to 8 times its length): where the least-squares search looks closely."""
    rows = residual.size
    padded = 8 * rows
    power = np.abs(np.fft.rfft(residual, padded)) ** 2
    frequency = np.fft.rfftfreq(padded)
    inside = np.flatnonzero((frequency >= low) & (frequency <= high))
    if inside.size == 0:
        return [0.5 * (low + high)]
    values = power[inside]
    peaks = [
        k
        for k in range(values.size)
        if (k == 0 or values[k] >= values[k - 1]) and (k == values.size - 1 or values[k] >= values[k + 1])
    ]
    peaks = sorted(peaks, key=lambda k: -values[k])[:_CANDIDATES]
    return [float(frequency[inside[k]]) for k in peaks]


def _segment(centre: float, low: float, high: float, rows: int, r, y, weight, envelope):
    """(grid, residual sums of squares) of the weighted fits at 20 frequencies a Fourier bin of
    the profile, over `_SEGMENT_BINS` bins either side of `centre`, within [low, high]."""
    step = 1.0 / (_GRID_PER_BIN * rows)
    half = _SEGMENT_BINS / rows
    grid = np.arange(max(low, centre - half), min(high, centre + half) + 1e-12, step)
    if grid.size < 3:
        grid = np.linspace(max(low, centre - half), min(high, centre + half), 3)
    return grid, _grid_rss(grid, r, y, weight, envelope)


def _refined(grid: np.ndarray, rss: np.ndarray, best: int) -> float:
    """The grid's best frequency refined by a parabola through its neighbours' residuals."""
    if best in (0, grid.size - 1):
        return float(grid[best])
    a, b, c = rss[best - 1], rss[best], rss[best + 1]
    curvature = a - 2 * b + c
    # A neighbour whose fit was singular (+inf) leaves the grid's point as it is.
    shift = 0.5 * (a - c) / curvature if np.isfinite(curvature) and curvature > 0 else 0.0
    return float(grid[best] + shift * (grid[1] - grid[0]))


def _wave_design(f, r: np.ndarray, weight: np.ndarray, envelope: np.ndarray) -> np.ndarray:
    """(..., R, P + 2 H) weighted design matrices of envelope + harmonics of f (...,) cycles a row."""
    f = np.asarray(f, float)[..., None, None]
    phase = 2 * np.pi * f * np.arange(1, HARMONICS + 1) * r[:, None]
    wave = np.concatenate((np.cos(phase), np.sin(phase)), axis=-1) * weight[:, None]
    return np.concatenate((np.broadcast_to(envelope, wave.shape[:-1] + (envelope.shape[1],)), wave), axis=-1)


def _grid_rss(grid: np.ndarray, r: np.ndarray, y: np.ndarray, weight: np.ndarray, envelope: np.ndarray) -> np.ndarray:
    """(G,) residual sums of squares of the weighted fits at each frequency of `grid` (G,), all
    at once by their normal equations (a frequency whose equations are singular scores +inf)."""
    design = _wave_design(grid, r, weight, envelope)
    normal = np.einsum("grp,grq->gpq", design, design)
    right = np.einsum("grp,r->gp", design, y)
    scale = np.sqrt(np.einsum("gpp->gp", normal)) + 1e-300
    normal = normal / scale[:, :, None] / scale[:, None, :]
    solvable = np.linalg.cond(normal) < 1e12
    normal[~solvable] = np.eye(normal.shape[-1])
    coefficients = np.linalg.solve(normal, (right / scale)[..., None])[..., 0] / scale
    residual = y - np.einsum("grp,gp->gr", design, coefficients)
    return np.where(solvable, np.einsum("gr,gr->g", residual, residual), np.inf)


def _harmonic_amplitudes(f: float, r, y, weight, envelope) -> np.ndarray:
    """(H,) the amplitude of each harmonic of the weighted fit at `f` cycles a row."""
    design = _wave_design(f, r, weight, envelope)
    coefficients = np.linalg.lstsq(design, y, rcond=None)[0][envelope.shape[1] :]
    return np.hypot(coefficients[:HARMONICS], coefficients[HARMONICS:])


def _wave_fit(f: float, r: np.ndarray, y: np.ndarray, weight: np.ndarray, envelope: np.ndarray):
    """(residual sum of squares, |d model / d f| with the linear parameters profiled out, the
    fitted wave's log (R,)) of the weighted fit of envelope + harmonics of `f` cycles a row."""
    design = _wave_design(f, r, weight, envelope)
    p = envelope.shape[1]
    coefficients, *_ = np.linalg.lstsq(design, y, rcond=None)
    residual = y - design @ coefficients
    harmonic = np.arange(1, HARMONICS + 1)
    phase = 2 * np.pi * f * harmonic[None, :] * r[:, None]
    cosines, sines = coefficients[p : p + HARMONICS], coefficients[p + HARMONICS :]
    wave = (cosines * np.cos(phase) + sines * np.sin(phase)).sum(axis=1)
    derivative = (2 * np.pi * r[:, None] * harmonic[None, :] * (-cosines * np.sin(phase) + sines * np.cos(phase))).sum(
        axis=1
    ) * weight
    projected = derivative - design @ np.linalg.lstsq(design, derivative, rcond=None)[0]
    return float(residual @ residual), float(np.linalg.norm(projected)), wave
