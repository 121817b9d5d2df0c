"""The camera receiver: VLC frames from one LED's brightness per camera frame, and which blob transmits.

decode() never returns a packet whose CRC-32C, version or geometry fails: a frame corrupted in any
way is dropped (docs/vlc-frame.md, "Integrity").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..checks import as_float_array, positive_scalar
from ..errors import VlcError
from ..model.luminaire import Luminaire
from .frame import FRAME_CHIPS, SFD, crc_ok, parse
from .manchester import soft_bits

MAX_CLOCK_ERROR = 0.025
# Rate grid: the timing slip it leaves over a frame stays under a fifth of a chip.
_RATE_STEP = 0.2 / FRAME_CHIPS
_PHASES = np.linspace(-0.5, 0.5, 9)
_GRID = 4  # points per chip of the uniform grid the start-of-frame search runs on
_CENTRAL = (0.15, 0.85)  # the part of a chip whose samples count fully


@dataclass(frozen=True, eq=False)
class Packet:
    """One decoded frame: the broadcast luminaire, its id, and the time (s, on the samples'
    clock) at which its start-of-frame delimiter began."""

    luminaire: Luminaire
    luminaire_id: int
    time: float


def _check_stream(samples, sample_times, chip_rate):
    x = as_float_array(samples, "samples")
    t = as_float_array(sample_times, "sample_times")
    if x.ndim != 1 or t.shape != x.shape:
        raise VlcError(f"samples and sample_times must be 1-D of one length, got {x.shape} and {t.shape}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(t))) or x.size and np.abs(x).max() > 1e30:
        raise VlcError("samples and sample_times must be finite (samples below 1e30)")
    if x.size > 1 and not np.all(np.diff(t) > 0):
        raise VlcError("sample_times must be strictly increasing")
    return x, t, positive_scalar(chip_rate, "chip_rate")


def _detrend(x: np.ndarray, t: np.ndarray, window: float) -> np.ndarray:
    """x minus its mean over a sliding time window (ambient light and its drift)."""
    cumulative = np.concatenate(([0.0], np.cumsum(x)))
    lo = np.searchsorted(t, t - window / 2, side="left")
    hi = np.searchsorted(t, t + window / 2, side="right")
    return x - (cumulative[hi] - cumulative[lo]) / (hi - lo)


def _sfd_candidates(x, t, chip_rate):
    """Start times of likely start-of-frame delimiters: peaks of the correlation with the SFD."""
    step = 1.0 / (chip_rate * _GRID)
    grid = np.arange(t[0], t[-1], step)
    if grid.size < FRAME_CHIPS * _GRID:
        return np.empty(0)
    y = np.interp(grid, t, x)
    template = np.repeat(2.0 * SFD - 1.0, _GRID)
    score = np.correlate(y, template, mode="valid")
    level = np.std(y) + 1e-300
    threshold = 0.6 * template.size * level
    spacing = FRAME_CHIPS * _GRID // 2
    order = np.argsort(-score)
    taken = np.zeros(score.size, dtype=bool)
    starts = []
    for i in order:
        if score[i] < threshold:
            break
        if taken[i]:
            continue
        starts.append(grid[i])
        taken[max(0, i - spacing) : i + spacing] = True
    return np.sort(np.array(starts))


def _chip_levels(x, t, starts, rates):
    """Mean level of each chip (attempts, FRAME_CHIPS) for frames beginning at `starts` at `rates`.

    Samples in the central part of a chip count fully, others (near a transition, smeared by the
    exposure) with a small weight, so a chip whose central samples were dropped still gets a value.
    """
    attempts = starts.size
    end = starts + FRAME_CHIPS / rates
    lo, hi = np.searchsorted(t, starts.min()), np.searchsorted(t, end.max())
    ts, xs = t[lo:hi], x[lo:hi]
    position = (ts[None, :] - starts[:, None]) * rates[:, None]
    chip = np.floor(position).astype(np.int64)
    fraction = position - chip
    inside = (chip >= 0) & (chip < FRAME_CHIPS)
    weight = np.where((fraction >= _CENTRAL[0]) & (fraction <= _CENTRAL[1]), 1.0, 1e-3) * inside
    flat = (np.arange(attempts)[:, None] * FRAME_CHIPS + np.clip(chip, 0, FRAME_CHIPS - 1)).ravel()
    total = np.bincount(flat, weights=(weight * xs[None, :]).ravel(), minlength=attempts * FRAME_CHIPS)
    count = np.bincount(flat, weights=weight.ravel(), minlength=attempts * FRAME_CHIPS)
    levels = np.where(count > 0, total / np.where(count > 0, count, 1.0), 0.0)
    return levels.reshape(attempts, FRAME_CHIPS)


def _try_frame(x, t, start, rates):
    """Decode the frame starting near `start` trying each rate and sub-chip phase; returns
    (time, bits, rate) of the first attempt whose CRC holds, or None."""
    rate_grid = np.repeat(rates, _PHASES.size)
    starts = start + np.tile(_PHASES, rates.size) / rate_grid
    levels = _chip_levels(x, t, starts, rate_grid)
    bits = (soft_bits(levels[:, SFD.size :]) > 0).astype(np.uint8)
    good = np.flatnonzero(crc_ok(bits))
    if good.size == 0:
        return None
    # Of the attempts that agree, the middle one is the best-centred timing.
    k = good[good.size // 2]
    return starts[k], bits[k], rate_grid[k]


def decode(samples, sample_times, chip_rate, max_clock_error: float = MAX_CLOCK_ERROR) -> list[Packet]:
    """Every valid frame in a brightness stream.

    samples: (M,) float, one LED's brightness per camera frame; sample_times: (M,) float seconds,
    strictly increasing (missing frames are simply absent); chip_rate: nominal chips per second.
    Works at any phase, 2 to 4 samples per chip (not necessarily an integer), a transmitter clock
    off by up to `max_clock_error`, exposure over part of a frame, dropped frames, drifting
    ambient light and additive noise. Returns the packets in time order.
    """
    x, t, chip_rate = _check_stream(samples, sample_times, chip_rate)
    if x.size < 2:
        return []
    y = _detrend(x, t, 32.0 / chip_rate)
    full_grid = chip_rate * (1.0 + np.arange(-max_clock_error, max_clock_error + 1e-12, _RATE_STEP))
    known_rate = None
    packets = []
    for start in _sfd_candidates(y, t, chip_rate):
        rates = full_grid if known_rate is None else known_rate * (1.0 + np.linspace(-2, 2, 5) * _RATE_STEP / 4)
        found = _try_frame(y, t, start, rates)
        if found is None and known_rate is not None:
            found = _try_frame(y, t, start, full_grid)
        if found is None:
            continue
        time, bits, known_rate = found
        parsed = parse(bits)
        if parsed is not None:
            packets.append(Packet(parsed[1], parsed[0], float(time)))
    return packets


def find_transmitter(tracks) -> int:
    """Index of the track that carries the VLC signal among blobs tracked over the same frames.

    tracks: (K, T) float, or a sequence of K 1-D brightness series. The transmitter's series
    changes from frame to frame at the chip rate; the others are steady up to noise. Raises
    VlcError if no single track stands out by a factor of 3 in frame-to-frame change relative
    to its level.
    """
    series = [as_float_array(track, f"tracks[{k}]") for k, track in enumerate(tracks)]
    if not series or any(
        s.ndim != 1 or s.size < 8 or not np.all(np.isfinite(s)) or np.abs(s).max() > 1e30 for s in series
    ):
        raise VlcError("tracks must be one or more finite 1-D brightness series (below 1e30) of at least 8 frames")
    score = np.array([np.std(np.diff(s)) / max(np.median(np.abs(s)), 1e-12) for s in series])
    order = np.argsort(-score)
    if len(series) > 1 and not score[order[0]] >= 3.0 * score[order[1]]:
        raise VlcError(f"no track stands out as the transmitter (scores {np.round(score, 4).tolist()})")
    return int(order[0])
