"""Rolling shutter: a phone camera reads rows one after another, so an LED modulated faster than
the frame rate paints bright and dark bands across a panel luminaire's image. Each row of the
panel is then one sample, taken `row_time` after the previous one, and the frame decoder applies.
"""

from __future__ import annotations

import numpy as np

from ..checks import as_float_array, positive_scalar
from ..errors import VlcError
from .channel import stream
from .receiver import Packet, decode


def rolling_shutter_frames(
    chips,
    chip_rate,
    row_time,
    rows,
    cols,
    panel,
    frame_period,
    count,
    seed,
    snr_db=20.0,
    clock_error=0.0,
    background=0.2,
):
    """Synthetic rolling-shutter images of a panel luminaire carrying `chips`.

    panel: (row0, row1, col0, col1), the panel's image rectangle. Row r of frame k is exposed at
    k * frame_period + r * row_time for one row time. Returns images (count, rows, cols) float
    and frame_times (count,) seconds.
    """
    row0, row1, col0, col1 = panel
    row_times = (np.arange(count)[:, None] * frame_period + np.arange(rows)[None, :] * row_time).ravel()
    # One brightness per row from the channel model, exposure one row time.
    samples, times, _ = stream(
        np.asarray(chips, dtype=np.uint8),
        chip_rate,
        1.0 / row_time,
        row_times[-1] + 2 * row_time,
        seed,
        snr_db=snr_db,
        clock_error=clock_error,
        exposure=row_time,
        ambient=0.0,
    )
    index = np.clip(np.searchsorted(times, row_times), 0, times.size - 1)
    levels = samples[index].reshape(count, rows)
    rng = np.random.default_rng(seed + 1)
    images = background + rng.normal(0.0, 0.01, (count, rows, cols))
    images[:, row0:row1, col0:col1] += levels[:, row0:row1, None]
    return images, np.arange(count) * frame_period


def decode_rolling_shutter(images, frame_times, row_time, chip_rate, panel=None) -> list[Packet]:
    """Frames decoded from the bands of a panel luminaire's image.

    images: (count, rows, cols) float; frame_times: (count,) s, start of each frame's readout;
    row_time: s between consecutive rows; panel: (row0, row1, col0, col1) of the luminaire, or
    None to take the rectangle of pixels brighter on average than half the brightest.
    """
    frames = as_float_array(images, "images")
    if frames.ndim != 3:
        raise VlcError(f"images must have shape (count, rows, cols), got {frames.shape}")
    starts = as_float_array(frame_times, "frame_times")
    if starts.shape != frames.shape[:1]:
        raise VlcError(f"frame_times must have shape ({frames.shape[0]},), got {starts.shape}")
    row_time = positive_scalar(row_time, "row_time")
    if panel is None:
        mean = frames.mean(axis=0)
        bright = mean > 0.5 * (mean.max() + mean.min())
        rows_hit, cols_hit = np.flatnonzero(bright.any(axis=1)), np.flatnonzero(bright.any(axis=0))
        if rows_hit.size == 0:
            raise VlcError("images: no bright panel found")
        panel = (rows_hit[0], rows_hit[-1] + 1, cols_hit[0], cols_hit[-1] + 1)
    row0, row1, col0, col1 = (int(v) for v in panel)
    levels = frames[:, row0:row1, col0:col1].mean(axis=2)
    times = starts[:, None] + np.arange(row0, row1)[None, :] * row_time
    return decode(levels.ravel(), times.ravel(), chip_rate)
