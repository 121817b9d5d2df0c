"""The transmitter: the vertex whose light changes from frame to frame (its LED keyed by the VLC
stream), and that light, summed around it, as the samples the receiver decodes."""

from __future__ import annotations

import numpy as np

SIGNAL_RADIUS = 3  # pixels either side of a vertex (or corner) summed into its light
STANDS_OUT = 3.0  # how many times the next corner's change the transmitter's must be


def vertex_brightness(frames, vertices: np.ndarray, origin) -> np.ndarray:
    """(P, T) summed brightness around each of `vertices` (P, 2) full-frame pixels (u, v) in
    `frames`, (T, rows, cols) or a list of T (rows, cols) images, whose pixel (0, 0) is the full
    frame's (row, col) `origin`; NaN for a vertex unknown (NaN) or too near the frames' border
    for its patch. A list is read patch by patch, never stacked whole."""
    if isinstance(frames, list | tuple):
        rows, cols = frames[0].shape
        count = len(frames)
    else:
        rows, cols = frames.shape[1:]
        count = frames.shape[0]
    out = np.full((len(vertices), count), np.nan)
    for k, (u, v) in enumerate(np.asarray(vertices, float) - np.array(origin[::-1], float)):
        if not (np.isfinite(u) and np.isfinite(v)):
            continue
        c, r = int(round(u)), int(round(v))
        if 0 <= r - SIGNAL_RADIUS and r + SIGNAL_RADIUS < rows and 0 <= c - SIGNAL_RADIUS and c + SIGNAL_RADIUS < cols:
            rs, cs = slice(r - SIGNAL_RADIUS, r + SIGNAL_RADIUS + 1), slice(c - SIGNAL_RADIUS, c + SIGNAL_RADIUS + 1)
            window = np.stack([f[rs, cs] for f in frames]) if isinstance(frames, list | tuple) else frames[:, rs, cs]
            out[k] = window.reshape(count, -1).sum(axis=1, dtype=np.float64)
    return out


def transmitter_of(light: np.ndarray) -> int:
    """The corner whose light changes most, if it stands out; else -1. light: (5, T), the
    summed light (`vertex_brightness`) of the four corners then of the luminaire's centre over
    the same T frames, NaN for a corner not read."""
    light = np.asarray(light, float)
    finite = np.isfinite(light).all(axis=1) & (light.shape[1] > 0)
    spread = np.where(finite, np.ptp(np.where(finite[:, None], light, 0.0), axis=1), np.nan)
    corners, floor = spread[:4], spread[4]
    if np.isnan(corners).all():
        return -1
    order = np.argsort(np.where(np.isnan(corners), -np.inf, corners))[::-1]
    best, runner = corners[order[0]], corners[order[1]]
    # The luminaire's steady light at its centre sets the floor: noise alone changes that much,
    # so a luminaire with a single corner in view cannot make it stand out by itself.
    others = max(runner if np.isfinite(runner) else 0.0, floor if np.isfinite(floor) else 0.0, 1.0)
    return int(order[0]) if best > STANDS_OUT * others else -1
