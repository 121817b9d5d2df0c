"""The transmitter: the vertex whose light changes from frame to frame (its LED keyed by the VLC
stream), and that light, summed around it, as the samples the receiver decodes."""

from __future__ import annotations

import numpy as np

from ..vision.luminaires import Panel

SIGNAL_RADIUS = 3  # pixels either side of a vertex (or corner) summed into its light
STANDS_OUT = 3.0  # how many times the next corner's change the transmitter's must be


def vertex_brightness(frames: np.ndarray, vertices: np.ndarray, origin) -> np.ndarray:
    """(4, T) summed brightness around each vertex; NaN for a vertex outside the frames."""
    rows, cols = frames.shape[1:]
    out = np.full((4, frames.shape[0]), np.nan)
    for k, (u, v) in enumerate(vertices - np.array(origin[::-1], float)):
        c, r = int(round(u)), int(round(v))
        if 0 <= r - SIGNAL_RADIUS and r + SIGNAL_RADIUS < rows and 0 <= c - SIGNAL_RADIUS and c + SIGNAL_RADIUS < cols:
            window = frames[:, r - SIGNAL_RADIUS : r + SIGNAL_RADIUS + 1, c - SIGNAL_RADIUS : c + SIGNAL_RADIUS + 1]
            out[k] = window.reshape(frames.shape[0], -1).sum(axis=1, dtype=np.float64)
    return out


def corner_spread(frames: np.ndarray, corner, origin) -> float:
    """How much the light around `corner` (u, v) full-frame pixels changes over `frames`."""
    r, c = int(round(corner[1])) - origin[0], int(round(corner[0])) - origin[1]
    rows, cols = frames.shape[1:]
    if not (SIGNAL_RADIUS <= r < rows - SIGNAL_RADIUS and SIGNAL_RADIUS <= c < cols - SIGNAL_RADIUS):
        return np.nan
    patch = frames[:, r - SIGNAL_RADIUS : r + SIGNAL_RADIUS + 1, c - SIGNAL_RADIUS : c + SIGNAL_RADIUS + 1]
    total = patch.reshape(frames.shape[0], -1).sum(axis=1, dtype=np.float64)
    return float(total.max() - total.min())


def transmitter_corner(frames, panel: Panel, origin) -> int:
    """The corner of `panel` whose light changes most over `frames`, if it stands out; else -1."""
    spread = np.array([corner_spread(frames, c, origin) if np.isfinite(c[0]) else np.nan for c in panel.corners])
    if np.isnan(spread).all():
        return -1
    order = np.argsort(np.where(np.isnan(spread), -np.inf, spread))[::-1]
    best, runner = spread[order[0]], spread[order[1]]
    # The panel's steady light at its centre sets the floor: noise alone changes that much, so a
    # panel with a single corner in view cannot make it stand out by itself.
    floor = corner_spread(frames, panel.centre, origin)
    others = max(runner if np.isfinite(runner) else 0.0, floor if np.isfinite(floor) else 0.0, 1.0)
    return int(order[0]) if best > STANDS_OUT * others else -1
