"""A camera's view of one LED's brightness over time: the synthetic stream the receiver is tested on.

The LED repeats a chip sequence at `chip_rate` (scaled by 1 + `clock_error`, the transmitter's
clock being off); each camera frame integrates the light over `exposure` seconds from its start;
frames come every 1 / `sample_rate` seconds from a random phase, and a share `drop_rate` of them is
lost. The ambient level drifts slowly (a sinusoid of relative size `drift`), and white Gaussian
noise is added at a signal-to-noise ratio `snr_db`, SNR = (A / 2)^2 / sigma^2 for on-off
amplitude A (the power of the zero-mean chip waveform over the noise variance).
"""

from __future__ import annotations

import numpy as np

from .frame import FRAME_CHIPS


def whole_frames(start: float, rate: float, times: np.ndarray) -> int:
    """How many whole frames of a stream whose first frame began at `start` (repeating every
    FRAME_CHIPS / `rate` seconds) lie between the first and last of `times`: the packets a
    perfect receiver would report."""
    period = FRAME_CHIPS / rate
    return int(max(0, np.floor((times[-1] - start) / period) - np.ceil((times[0] - start) / period)))


def on_fraction(chips: np.ndarray, rate: float, start: float, times: np.ndarray, exposure: float) -> np.ndarray:
    """Share of [t, t + exposure) the LED is on, for a chip sequence repeated from `start` at
    `rate` chips/s: the exposure integral of the on-off waveform, exact."""
    period = chips.size / rate
    cumulative = np.concatenate(([0.0], np.cumsum(chips))) / rate

    def on_time(t):
        cycles, phase = np.divmod(t - start, period)
        index = np.minimum((phase * rate).astype(np.int64), chips.size - 1)
        within = phase - index / rate
        return cycles * cumulative[-1] + cumulative[index] + chips[index] * within

    return (on_time(times + exposure) - on_time(times)) / exposure


def stream(
    chips: np.ndarray,
    chip_rate: float,
    sample_rate: float,
    duration: float,
    seed: int,
    snr_db: float = 20.0,
    clock_error: float = 0.0,
    exposure: float | None = None,
    drop_rate: float = 0.0,
    drift: float = 0.0,
    amplitude: float = 1.0,
    ambient: float = 2.0,
):
    """(samples (M,), sample_times (M,), start_time of the chip sequence) for `duration` seconds."""
    rng = np.random.default_rng(seed)
    rate = chip_rate * (1.0 + clock_error)
    exposure = 0.5 / sample_rate if exposure is None else exposure
    start = -rng.uniform(0.0, chips.size / rate)  # the transmitter's phase
    times = np.arange(int(duration * sample_rate)) / sample_rate + rng.uniform(0.0, 1.0 / sample_rate)
    light = amplitude * on_fraction(chips, rate, start, times, exposure)
    base = ambient * (1.0 + drift * np.sin(2 * np.pi * times / 7.3 + rng.uniform(0, 2 * np.pi)))
    sigma = amplitude / 2.0 / np.sqrt(10 ** (snr_db / 10.0))
    samples = base + light + rng.normal(0.0, sigma, times.size)
    kept = rng.uniform(0.0, 1.0, times.size) >= drop_rate
    return samples[kept], times[kept], start
